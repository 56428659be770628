//! The controller process: each sample is handled in Zenoh's receive callback, which
//! computes and publishes the command at once (no thread hand-over on the loop's path).

use crate::api::{ControlLaw, LawStep, Step};
use crate::control::AnyController;
use crate::step::StepError;
use anyhow::Context;
use hil_common::keys::Role;
use hil_common::role::{Cut, Follow, Follower, Turn, role_main};
use hil_common::session::{RoleArgs, SessionError, loop_publisher, put, stream_publisher, subscribe, wait_matched};
use hil_common::waits::{END_ANSWER_WAIT, PEER_TIMEOUT};
use hil_common::wire::{RunEvent, Sample, decode, encode};
use std::sync::atomic::{AtomicBool, AtomicU32, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

/// How often the main thread looks at the run's state.
const POLL: Duration = Duration::from_millis(20);
/// Fault injection: from this tick on, the controller sends NaN torques (the plant must
/// put the arm in the safe state and end the run; see the README's fault table).
pub const FAULT_NAN_ENV: &str = "HILBENCH_FAULT_NAN_AT_TICK";

#[derive(Debug, clap::Args)]
pub struct ControllerArgs {
    #[command(flatten)]
    pub role: RoleArgs,
}

/// Runs the bench's controller role until the plant ends the trial.
pub fn run(args: &ControllerArgs) -> anyhow::Result<()> {
    let (s, _) = args.role.load()?;
    serve(AnyController::from_scenario(&s)?, &args.role)
}

/// Puts a user's [`ControlLaw`] in the loop of the bench `role` names (its bench id, scenario
/// and endpoints), until the plant ends the trial.
pub fn serve_law<L: ControlLaw>(law: L, role: &RoleArgs) -> anyhow::Result<()> {
    let (s, _) = role.load()?;
    serve(LawStep::new(law, &s), role)
}

/// Role arguments from the environment an external controller gets from `hilbench run
/// --controller-cmd` (HILBENCH_BENCH_ID, HILBENCH_CONNECT, HILBENCH_SCENARIO).
pub fn role_from_env() -> anyhow::Result<RoleArgs> {
    let var =
        |k: &str| std::env::var(k).with_context(|| format!("{k} is not set (hilbench run --controller-cmd sets it)"));
    Ok(RoleArgs {
        bench_id: var("HILBENCH_BENCH_ID")?,
        scenario: var("HILBENCH_SCENARIO")?.into(),
        net: hil_common::session::NetworkArgs {
            connect: var("HILBENCH_CONNECT")?.split(',').filter(|e| !e.is_empty()).map(str::to_owned).collect(),
            ..Default::default()
        },
    })
}

/// The controller's traces, held for the next burst of the monitor's streams
/// ([`hil_common::time::STREAM_BURST_NS`]: one a tick at the paper's rate and slower).
struct Traces {
    publisher: zenoh::pubsub::Publisher<'static>,
    held: Vec<Vec<u8>>,
    burst: usize,
}

impl Traces {
    fn push(&mut self, bytes: Vec<u8>) -> Result<(), SessionError> {
        self.held.push(bytes);
        if self.held.len() >= self.burst { self.flush() } else { Ok(()) }
    }

    fn flush(&mut self) -> Result<(), SessionError> {
        for bytes in self.held.drain(..) {
            put(&self.publisher, bytes)?;
        }
        Ok(())
    }
}

/// What answers each sample in Zenoh's receive callback.
struct Answerer {
    command: zenoh::pubsub::Publisher<'static>,
    traces: Arc<Mutex<Traces>>,
    /// Samples rejected so far (malformed, beyond the trial, without a needed state).
    rejected: AtomicU32,
    /// The first publishing error, for the main thread.
    failure: Arc<Mutex<Option<String>>>,
    serving: Arc<AtomicBool>,
    last_tick: u32,
    /// Fault injection ([`FAULT_NAN_ENV`]).
    nan_from: Option<u32>,
}

impl Answerer {
    fn answer<S: Step>(&self, ctl: &mut S, bytes: &[u8]) {
        if !self.serving.load(Ordering::Relaxed) {
            return;
        }
        // held for the whole answer: the main thread takes it at the end, so that the
        // answer in flight (its command and its trace) is out before the process ends,
        // and none starts after it (serving is looked at again under the lock)
        let Ok(mut traces) = self.traces.lock() else { return };
        if !self.serving.load(Ordering::Relaxed) {
            return;
        }
        let start = Instant::now();
        // a malformed sample, or one beyond the trial's last tick, is rejected (counted);
        // a stale one (overtaken or a duplicate) is discarded: the link counters, not
        // `rejected`, account for it
        let sample = decode::<Sample>(bytes).ok().filter(|s| s.tick <= self.last_tick);
        let mut out = match sample.map(|sample| ctl.step(&sample)) {
            Some(Ok(out)) => out,
            Some(Err(StepError::Stale { .. } | StepError::Unanswered(_))) => return,
            Some(Err(StepError::MissingExact(_) | StepError::Joints { .. })) | None => {
                self.rejected.fetch_add(1, Ordering::Relaxed);
                return;
            }
        };
        if self.nan_from.is_some_and(|k| out.command.tick >= k) {
            out.command.tau_nm = out.command.tau_nm.map(|_| f64::NAN);
        }
        let sent = put(&self.command, encode(&out.command)).and_then(|()| match out.trace.as_mut() {
            Some(trace) => {
                trace.compute_ns = start.elapsed().as_nanos().min(u128::from(u32::MAX)) as u32;
                trace.rejected = self.rejected.load(Ordering::Relaxed);
                traces.push(encode(trace))
            }
            None => Ok(()),
        });
        if let Err(e) = sent
            && let Ok(mut f) = self.failure.lock()
        {
            f.get_or_insert(e.to_string());
        }
    }
}

/// Serves `ctl` as the controller of the bench `role` names, until the plant ends the
/// trial: each sample is handled in Zenoh's receive callback.
pub fn serve<S: Step>(ctl: S, role: &RoleArgs) -> anyhow::Result<()> {
    serve_with(ctl, role, Handling::InCallback)
}

/// Serves a `ctl` that may block for long on each sample (a board behind `hilbench
/// bridge`): samples are handled in a thread of their own, in order, so that Zenoh's
/// receive thread stays free and the plant's end event is heard at once (then the
/// samples still queued are dropped, none is sent after the end).
pub fn serve_blocking<S: Step>(ctl: S, role: &RoleArgs) -> anyhow::Result<()> {
    serve_with(ctl, role, Handling::Worker)
}

/// Where the samples are handled.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Handling {
    /// In Zenoh's receive callback: no thread hand-over on the loop's path.
    InCallback,
    /// In a worker thread fed by the callback.
    Worker,
}

/// The traces held for the last burst, to the monitor once the answer in flight, if
/// any, has ended (a board's may block: not for ever, [`END_ANSWER_WAIT`]).
fn flush_last_traces(traces: &Mutex<Traces>) -> anyhow::Result<()> {
    let waited = Instant::now();
    while waited.elapsed() < END_ANSWER_WAIT {
        match traces.try_lock() {
            Ok(mut t) => {
                t.flush().map_err(|e| anyhow::anyhow!("publishing the last traces failed: {e}"))?;
                break;
            }
            Err(_) => std::thread::sleep(Duration::from_millis(1)),
        }
    }
    Ok(())
}

fn serve_with<S: Step>(mut ctl: S, role: &RoleArgs, handling: Handling) -> anyhow::Result<()> {
    let (s, keys) = role.load()?;
    let args = ControllerArgs { role: role.clone() };
    let session = args.role.net.open()?;
    ctl.join(&session, &keys)?;
    let command = loop_publisher(&session, keys.command())?;
    let trace = stream_publisher(&session, keys.trace())?;
    // the plant starts once it sees our token: by then the plant must hear our commands
    // and the monitor our trace, or the first messages would go nowhere
    wait_matched(&command, PEER_TIMEOUT)?;
    wait_matched(&trace, PEER_TIMEOUT)?;
    let burst = hil_common::time::stream_burst_ticks(s.timing.tick_ns) as usize;
    let traces = Arc::new(Mutex::new(Traces { publisher: trace, held: Vec::with_capacity(burst), burst }));
    let failure: Arc<Mutex<Option<String>>> = Arc::new(Mutex::new(None));
    let serving = Arc::new(AtomicBool::new(false));
    let answer = Answerer {
        command,
        traces: traces.clone(),
        rejected: AtomicU32::new(0),
        failure: failure.clone(),
        serving: serving.clone(),
        last_tick: s.ticks(),
        nan_from: fault_nan_tick()?,
    };
    let _sample_sub = match handling {
        Handling::InCallback => subscribe(&session, keys.sample(), move |bytes| answer.answer(&mut ctl, bytes))?,
        Handling::Worker => {
            let (tx, rx) = std::sync::mpsc::channel::<Vec<u8>>();
            let serving = answer.serving.clone();
            std::thread::Builder::new().name("answer".into()).spawn(move || {
                // ends when the subscriber (the sender) is dropped
                while let Ok(bytes) = rx.recv() {
                    if serving.load(Ordering::Relaxed) {
                        answer.answer(&mut ctl, &bytes);
                    }
                }
            })?;
            subscribe(&session, keys.sample(), move |bytes| {
                let _ = tx.send(bytes.to_vec());
            })?
        }
    };
    let stop_serving = serving.clone();
    let (done, started) = (Arc::new(AtomicBool::new(false)), Arc::new(AtomicBool::new(false)));
    let (d, st) = (done.clone(), started.clone());
    let _event_sub = subscribe(&session, keys.event(), move |bytes| match decode::<RunEvent>(bytes) {
        Ok(RunEvent::Done { .. }) => d.store(true, Ordering::Relaxed),
        Ok(RunEvent::Started { .. }) => st.store(true, Ordering::Relaxed),
        Err(_) => {}
    })?;
    // answers only once this process is known to be the bench's one controller
    let follower = Follower::join(&session, &keys, Role::Controller, s.timing.reconnect(), &s.digest(), || {
        serving.store(true, Ordering::Relaxed)
    })?;
    follower.run(Serving { failure, done, started, serving: stop_serving, traces, bench_id: keys.id.clone() })
}

/// The controller's part of the trial, beside the answers: publishing failures, the
/// plant's start and end events; at the end, the last traces.
struct Serving {
    failure: Arc<Mutex<Option<String>>>,
    done: Arc<AtomicBool>,
    started: Arc<AtomicBool>,
    serving: Arc<AtomicBool>,
    traces: Arc<Mutex<Traces>>,
    bench_id: String,
}

impl Follow for Serving {
    type Output = ();
    type Error = anyhow::Error;

    fn turn(&mut self) -> anyhow::Result<Turn> {
        std::thread::sleep(POLL);
        if let Some(e) = self.failure.lock().ok().and_then(|f| f.clone()) {
            anyhow::bail!("publishing failed: {e}");
        }
        Ok(if self.done.load(Ordering::Relaxed) {
            Turn::Ended
        } else {
            Turn::Running { started: self.started.load(Ordering::Relaxed) }
        })
    }

    fn end(self, cut: Option<Cut>) -> anyhow::Result<()> {
        match cut {
            // nothing more goes to the plant (or a board) after the end; the traces held
            // for the last burst go to the monitor
            None => {
                self.serving.store(false, Ordering::Relaxed);
                flush_last_traces(&self.traces)
            }
            Some(Cut::Stopped) => Err(SessionError::Interrupted.into()),
            Some(Cut::PlantLost | Cut::PlantLeftBeforeStart) => {
                anyhow::bail!("the plant of bench {} is gone (its liveliness token vanished)", self.bench_id)
            }
        }
    }
}

fn fault_nan_tick() -> anyhow::Result<Option<u32>> {
    match std::env::var(FAULT_NAN_ENV) {
        Ok(v) => Ok(Some(v.parse().with_context(|| format!("{FAULT_NAN_ENV}={v}: not a tick number"))?)),
        Err(_) => Ok(None),
    }
}

/// `controller` binary and `hilbench controller`.
pub fn main_with(args: &ControllerArgs) -> std::process::ExitCode {
    role_main("controller", || run(args).map(|()| std::process::ExitCode::SUCCESS))
}
