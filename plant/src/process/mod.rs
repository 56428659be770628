//! The plant process: owns simulated time and runs the trial engine ([`crate::engine`])
//! on one of two clocks.
//!
//! - lockstep ([`crate::engine::lockstep`]): the plant plays the network in virtual time
//!   ([`crate::network`]): it hands the controller each sample at its delivery time,
//!   waits for the answers, gives each command its virtual arrival, and integrates.
//!   Transport time never counts.
//! - real time ([`realtime`]): ticks on absolute deadlines of the monotonic clock;
//!   samples leave after their injected sensor delay, commands take effect at their
//!   real arrival plus the injected compute time and command-link delay.

mod realtime;

pub use realtime::{CANARY_PHASE_DIV, DEADLINE_SLACK_DIV, STATUS_PHASE_DIV};

use crate::board::{Board, BoardConfig};
use crate::network::Impairments;
use hil_common::exit::{EXIT_ABORTED, exit_code_for_signal};
use hil_common::joints::Joints;
use hil_common::keys::{BenchKeys, Role};
use hil_common::lifecycle::stop_requested;
use hil_common::report;
use hil_common::role::{self, role_main};
use hil_common::scenario::{ClockMode, Scenario};
use hil_common::session::{
    Presence, RoleArgs, declare_starting, loop_publisher, put, stream_publisher, subscribe, wait_matched,
};
use hil_common::waits::{FORGED_SAMPLE_WAIT, LOCKSTEP_REPLY_TIMEOUT, PEER_TIMEOUT};
use hil_common::wire::{
    Command, Control, Effort, EndReason, PlantCounters, RunEvent, Sample, decode, decode_unvalidated, encode,
};
use std::sync::Arc;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::mpsc;
use std::time::{Duration, Instant};

#[derive(Debug, Clone, clap::Args)]
pub struct PlantArgs {
    #[command(flatten)]
    pub role: RoleArgs,
    /// Once the controller and the monitor are present, wait for a start request on
    /// hil/<id>/control (`hilbench coordinate`) before tick 0.
    #[arg(long)]
    pub wait_start: bool,
    /// How long to wait for the controller and the monitor to be present (s).
    #[arg(long, value_name = "S", default_value_t = PEER_TIMEOUT.as_secs())]
    pub presence_timeout_s: u64,
    /// Real time: run the tick thread under SCHED_FIFO at this priority (1..=99; needs
    /// root or an RLIMIT_RTPRIO; 0: the ordinary scheduler). Where it is refused the
    /// plant says so and ticks as before.
    #[arg(long, value_name = "P", default_value_t = 0, value_parser = clap::value_parser!(i32).range(0..=99))]
    pub fifo_priority: i32,
    /// Each sample goes with the torque in force at its tick (hil/<id>/effort), as in a
    /// scenario with a `[ros2]` section: `hilbench plant --ros2` sets it for its bridge.
    #[arg(skip)]
    pub efforts: bool,
}

impl PlantArgs {
    /// The command line that gives a child process (the launcher's plant) these arguments.
    pub fn to_args(&self) -> Vec<String> {
        let mut a = self.role.to_args();
        if self.wait_start {
            a.push("--wait-start".into());
        }
        a.extend(["--presence-timeout-s".into(), self.presence_timeout_s.to_string()]);
        a.extend(["--fifo-priority".into(), self.fifo_priority.to_string()]);
        a
    }
}

struct Io {
    sample: zenoh::pubsub::Publisher<'static>,
    /// A ROS 2 trial's efforts, beside the samples (None in every other trial).
    effort: Option<zenoh::pubsub::Publisher<'static>>,
    status: zenoh::pubsub::Publisher<'static>,
    input: zenoh::pubsub::Publisher<'static>,
    event: zenoh::pubsub::Publisher<'static>,
    commands: mpsc::Receiver<(Command, Instant)>,
    rejected: Arc<AtomicU64>,
    /// Largest loop payloads seen (bytes).
    sample_bytes: AtomicU64,
    command_bytes: Arc<AtomicU64>,
    presence: Presence,
    /// The monitor's stream messages held for the next burst, in order: (is a status, bytes).
    held: std::cell::RefCell<Vec<(bool, Vec<u8>)>>,
    /// A stop was requested on the control key.
    stop: Arc<std::sync::atomic::AtomicBool>,
    /// A start was requested on the control key.
    start: Arc<std::sync::atomic::AtomicBool>,
    _commands_sub: zenoh::pubsub::Subscriber<()>,
    _control_sub: zenoh::pubsub::Subscriber<()>,
}

/// What the loop measured for the status of one tick.
#[derive(Debug, Clone, Copy, Default)]
struct TickTiming {
    lateness_ns: u64,
    rtt_ns: u64,
    injected_ns: u64,
}

fn clamp32(x: u64) -> u32 {
    x.min(u64::from(u32::MAX)) as u32
}

/// Runs the plant role to the end of the trial.
pub fn run(args: &PlantArgs) -> anyhow::Result<EndReason> {
    let (s, keys) = args.role.load()?;
    let mut net = Impairments::from_scenario(&s)?;
    let session = args.role.net.open()?;
    let efforts = s.ros2.is_some() || args.efforts;
    let io = Io::declare(&session, &keys, efforts)?;
    let presence_timeout = Duration::from_secs(args.presence_timeout_s);
    // `starting` is held until the trial starts: the others wait for the start while
    // it is there
    let digest = s.digest();
    let joining = role::Joining {
        role: Role::Plant,
        needs: &[Role::Controller, Role::Monitor],
        timeout: presence_timeout,
        scenario_digest: &digest,
    };
    let (alive, starting) = role::join(&io.presence, &session, &keys, joining, || declare_starting(&session, &keys))?;
    // a plant that joined as we did: the network knows of it by now
    io.presence.refuse_duplicate(&session, &keys, Role::Plant, Some(&alive.instance))?;
    for publisher in [&io.sample, &io.status, &io.input, &io.event] {
        wait_matched(publisher, PEER_TIMEOUT)?;
    }
    if args.wait_start {
        role::wait_for_start(&io.presence, || io.start.load(Ordering::Relaxed))?;
    }
    put(&io.event, encode(&RunEvent::Started { ticks: s.ticks() }))?;
    drop(starting);
    let mut board = Board::new(BoardConfig::from_scenario(&s)?);
    board.record_inputs();
    if efforts {
        board.keep_efforts();
    }
    let mut c = PlantCounters::default();
    let mut reason = match s.clock {
        ClockMode::Lockstep => lockstep(&s, &mut board, &mut net, &io, &mut c)?,
        ClockMode::Realtime => realtime::realtime(&s, &mut board, &mut net, &io, &mut c, args.fifo_priority)?,
    };
    // a controller whose token was there but none of whose commands ever took effect
    // (it never answered, or every answer was rejected or stale) did not control the arm
    reason = board.end_trial(reason, s.ticks());
    // a real-time trial ends with its last burst still held
    io.flush_streams()?;
    board.settle_counters(&mut c);
    c.commands_rejected += io.rejected.load(Ordering::Relaxed);
    c.sample_bytes = io.sample_bytes.load(Ordering::Relaxed);
    c.command_bytes = io.command_bytes.load(Ordering::Relaxed);
    board.end_inputs();
    io.publish_inputs(&mut board)?;
    let done = RunEvent::Done { last_tick: board.tick(), complete: reason == EndReason::Complete, reason, counters: c };
    put(&io.event, encode(&done))?;
    role::let_drain(&io.presence);
    Ok(reason)
}

impl Io {
    fn declare(session: &zenoh::Session, keys: &BenchKeys, ros2: bool) -> anyhow::Result<Io> {
        let (tx, commands) = mpsc::channel();
        let rejected = Arc::new(AtomicU64::new(0));
        let rej = rejected.clone();
        let command_bytes = Arc::new(AtomicU64::new(0));
        let cb = command_bytes.clone();
        // a sound frame goes to the board even if its torque is not finite: the board
        // never applies it, and puts the arm in the safe state at once
        let sub = subscribe(session, keys.command(), move |bytes| match decode_unvalidated::<Command>(bytes) {
            Ok(c) => {
                let _ = tx.send((c, Instant::now()));
                cb.fetch_max(bytes.len() as u64, Ordering::Relaxed);
            }
            Err(e) => {
                // counted; a controller of the old protocol is said once, by name
                rej.fetch_add(1, Ordering::Relaxed);
                if e == hil_common::wire::WireError::OldProtocol {
                    static SAID: std::sync::Once = std::sync::Once::new();
                    SAID.call_once(|| eprintln!("plant: refused a command: {e}"));
                }
            }
        })?;
        let stop = Arc::new(std::sync::atomic::AtomicBool::new(false));
        let start = Arc::new(std::sync::atomic::AtomicBool::new(false));
        let (st, go, rej) = (stop.clone(), start.clone(), rejected.clone());
        // a frame that is no control is counted with the commands refused (the summary's
        // messages rejected), as garbage on any of the bench's keys
        let control = subscribe(session, keys.control(), move |bytes| match decode::<Control>(bytes) {
            Ok(Control::Stop) => st.store(true, Ordering::Relaxed),
            Ok(Control::Start) => go.store(true, Ordering::Relaxed),
            Err(_) => {
                rej.fetch_add(1, Ordering::Relaxed);
            }
        })?;
        Ok(Io {
            sample: loop_publisher(session, keys.sample())?,
            effort: if ros2 { Some(loop_publisher(session, keys.effort())?) } else { None },
            status: stream_publisher(session, keys.status())?,
            input: stream_publisher(session, keys.input())?,
            event: stream_publisher(session, keys.event())?,
            commands,
            rejected,
            sample_bytes: AtomicU64::new(0),
            command_bytes,
            presence: Presence::watch(session, keys)?,
            held: std::cell::RefCell::new(Vec::new()),
            stop,
            start,
            _commands_sub: sub,
            _control_sub: control,
        })
    }

    /// The sample on the loop's key; in a ROS 2 trial its effort first, on the same
    /// session and lane, so that the ROS 2 link has it when the sample comes.
    fn publish_sample(&self, sample: &Sample, effort: Option<Joints<f64>>) -> anyhow::Result<()> {
        if let (Some(publisher), Some(tau_nm)) = (&self.effort, effort) {
            put(publisher, encode(&Effort { tick: sample.tick, tau_nm }))?;
        }
        let bytes = encode(sample);
        self.sample_bytes.fetch_max(bytes.len() as u64, Ordering::Relaxed);
        put(&self.sample, bytes)?;
        Ok(())
    }

    /// The board's inputs since the last call: the run's timing, for the recording.
    fn publish_inputs(&self, board: &mut Board) -> anyhow::Result<()> {
        self.hold_inputs(board);
        self.flush_streams()
    }

    fn hold_inputs(&self, board: &mut Board) {
        let mut held = self.held.borrow_mut();
        held.extend(board.drain_inputs().map(|input| (false, encode(&input))));
    }

    /// The tick's status, behind the inputs the board took before it.
    fn publish_status(&self, board: &mut Board, t: TickTiming) -> anyhow::Result<()> {
        self.hold_status(board, t);
        self.flush_streams()
    }

    /// The tick's status and the inputs before it, held for the next burst.
    fn hold_status(&self, board: &mut Board, t: TickTiming) {
        self.hold_inputs(board);
        let status = board.status(clamp32(t.lateness_ns), clamp32(t.rtt_ns), clamp32(t.injected_ns));
        self.held.borrow_mut().push((true, encode(&status)));
    }

    /// Publishes what is held, in order.
    fn flush_streams(&self) -> anyhow::Result<()> {
        for (is_status, bytes) in self.held.borrow_mut().drain(..) {
            put(if is_status { &self.status } else { &self.input }, bytes)?;
        }
        Ok(())
    }

    /// Why the trial must end now, if it must: a stop request (control key or signal),
    /// or a second instance of a role on the bench.
    fn interruption(&self) -> Option<EndReason> {
        if self.stop.load(Ordering::Relaxed) || stop_requested() {
            return Some(EndReason::Stopped);
        }
        self.presence.duplicate().map(|r| match r {
            Role::Plant => EndReason::SecondPlant,
            Role::Controller => EndReason::SecondController,
            Role::Monitor => EndReason::SecondMonitor,
        })
    }
}

/// The lockstep clock's port over Zenoh: samples published, answers from the
/// command subscriber, statuses to the monitor.
struct ZenohPort<'a> {
    io: &'a Io,
}

impl crate::engine::lockstep::Port for ZenohPort<'_> {
    fn hand(&mut self, sample: &Sample, effort: Option<Joints<f64>>) -> anyhow::Result<()> {
        self.io.publish_sample(sample, effort)
    }

    fn answer(&mut self, wait: Duration) -> anyhow::Result<Option<(Command, Instant)>> {
        match self.io.commands.recv_timeout(wait) {
            Ok(a) => Ok(Some(a)),
            Err(mpsc::RecvTimeoutError::Timeout) => Ok(None),
            Err(mpsc::RecvTimeoutError::Disconnected) => anyhow::bail!("command subscriber closed"),
        }
    }

    fn idle(&mut self, waited: Duration, missing: &[u32], answered_unsent: bool) -> anyhow::Result<Option<EndReason>> {
        if let Some(r) = self.io.interruption() {
            return Ok(Some(r));
        }
        if self.io.presence.gone(Role::Controller) {
            return Ok(Some(EndReason::ControllerLost));
        }
        if answered_unsent && waited > FORGED_SAMPLE_WAIT {
            return Ok(Some(EndReason::ForgedSample));
        }
        if waited > LOCKSTEP_REPLY_TIMEOUT {
            // the plant's own decision, not a failure of the plant: it ends the trial
            // with its end event, and says which samples went unanswered
            report!("plant: no command for samples {missing:?} within {LOCKSTEP_REPLY_TIMEOUT:?}");
            return Ok(Some(EndReason::NoAnswer));
        }
        Ok(None)
    }

    fn interruption(&self) -> Option<EndReason> {
        self.io.interruption()
    }

    fn status(&mut self, board: &mut Board, rtt_ns: u64) -> anyhow::Result<()> {
        self.io.publish_status(board, TickTiming { rtt_ns, ..TickTiming::default() })
    }
}

fn lockstep(
    s: &Scenario,
    board: &mut Board,
    net: &mut Impairments,
    io: &Io,
    c: &mut PlantCounters,
) -> anyhow::Result<EndReason> {
    crate::engine::lockstep::lockstep(s.ticks(), s.timing.lockstep_pipeline, board, net, &mut ZenohPort { io }, c)
}

/// `plant` binary and `hilbench plant`.
pub fn main_with(args: &PlantArgs) -> std::process::ExitCode {
    role_main("plant", || {
        let end = run(args)?;
        Ok::<_, anyhow::Error>(match (end, hil_common::lifecycle::stop_signal()) {
            // a stop by signal N ends the trial normally and the process as every command
            // of the bench ends on one, 128 + N: whoever started the plant (a launcher, a
            // service manager, a script) tells it from a trial run to its end
            (EndReason::Stopped, Some(sig)) => std::process::ExitCode::from(exit_code_for_signal(sig)),
            // a stop asked for on the control key is a normal end
            (r, _) if r.is_normal() => std::process::ExitCode::SUCCESS,
            (r, _) => {
                report!("plant: {}", r.describe());
                std::process::ExitCode::from(EXIT_ABORTED)
            }
        })
    })
}
