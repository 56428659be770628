//! The monitor process: subscribes to every stream of a bench, writes `summary.json`.

use crate::collector::Collector;
use anyhow::Context;
use hil_common::keys::Role;
use hil_common::session::{Presence, RoleArgs, declare_alive, subscribe};
use hil_common::wire::{ControllerTrace, PlantStatus, RunEvent, decode};
use std::path::PathBuf;
use std::sync::mpsc;
use std::time::{Duration, Instant};

/// After the plant's end event, how long to wait for the streams' last messages.
pub const TAIL_TIMEOUT: Duration = Duration::from_secs(2);
/// How long the monitor waits for the plant to appear.
pub const PLANT_TIMEOUT: Duration = Duration::from_secs(30);
/// Name of the summary file in the run folder.
pub const SUMMARY_FILE: &str = "summary.json";

#[derive(Debug, clap::Args)]
pub struct MonitorArgs {
    #[command(flatten)]
    pub role: RoleArgs,
    /// Run folder: summary.json goes here.
    #[arg(long, value_name = "DIR")]
    pub out: PathBuf,
}

enum Msg {
    Status(PlantStatus),
    Trace(ControllerTrace),
    Event(RunEvent),
    Rejected,
}

fn forward<T, F>(tx: &mpsc::Sender<Msg>, wrap: F) -> impl FnMut(&[u8]) + Send + Sync + 'static
where
    T: serde::de::DeserializeOwned + hil_common::wire::Validate,
    F: Fn(T) -> Msg + Send + Sync + 'static,
{
    let tx = tx.clone();
    move |bytes| {
        let _ = tx.send(match decode::<T>(bytes) {
            Ok(m) => wrap(m),
            Err(_) => Msg::Rejected,
        });
    }
}

/// Runs the monitor until the plant ends the trial (or vanishes); writes the summary.
pub fn run(args: &MonitorArgs) -> anyhow::Result<bool> {
    let (s, keys) = args.role.load()?;
    std::fs::create_dir_all(&args.out).with_context(|| format!("creating {}", args.out.display()))?;
    let session = args.role.net.open()?;
    let (tx, rx) = mpsc::channel::<Msg>();
    let _subs = [
        subscribe(&session, keys.status(), forward(&tx, Msg::Status))?,
        subscribe(&session, keys.trace(), forward(&tx, Msg::Trace))?,
        subscribe(&session, keys.event(), forward(&tx, Msg::Event))?,
    ];
    let presence = Presence::watch(&session, &keys)?;
    let _token = declare_alive(&session, &keys, Role::Monitor)?;
    presence.wait_all(&[Role::Plant], PLANT_TIMEOUT)?;
    let mut col = Collector::new(&s);
    let mut started: Option<Instant> = None;
    let mut ended_at: Option<(Instant, u32)> = None;
    let mut outcome: Option<String> = None;
    loop {
        match rx.recv_timeout(Duration::from_millis(10)) {
            Ok(Msg::Status(st)) => {
                started.get_or_insert_with(Instant::now);
                col.on_status(&st);
            }
            Ok(Msg::Trace(tr)) => col.on_trace(&tr),
            Ok(Msg::Rejected) => col.rejected_payloads += 1,
            Ok(Msg::Event(RunEvent::Started { .. })) => {
                started = Some(Instant::now());
            }
            Ok(Msg::Event(RunEvent::Done { last_tick, reason, counters, .. })) => {
                col.on_end(reason, counters);
                ended_at = Some((Instant::now(), last_tick));
            }
            Err(mpsc::RecvTimeoutError::Timeout) => {}
            Err(mpsc::RecvTimeoutError::Disconnected) => break,
        }
        if let Some((at, last_tick)) = ended_at {
            let have_all = col.last_status_tick == Some(last_tick) && col.last_trace_tick >= Some(last_tick);
            if have_all || at.elapsed() > TAIL_TIMEOUT {
                break;
            }
        } else if presence.was_lost(Role::Plant) {
            outcome = Some("aborted: plant lost".into());
            break;
        }
    }
    let wall_s = started.map(|t| t.elapsed().as_secs_f64()).unwrap_or(0.0);
    let summary = col.summary(wall_s, outcome.as_deref());
    let path = args.out.join(SUMMARY_FILE);
    std::fs::write(&path, serde_json::to_string_pretty(&summary)?)
        .with_context(|| format!("writing {}", path.display()))?;
    Ok(outcome.is_none())
}

/// `monitor` binary and `hilbench monitor`.
pub fn main_with(args: &MonitorArgs) -> std::process::ExitCode {
    match run(args).context("monitor") {
        Ok(true) => std::process::ExitCode::SUCCESS,
        Ok(false) => {
            eprintln!("monitor: the plant vanished before the end of the trial; partial summary written");
            std::process::ExitCode::from(3)
        }
        Err(e) => {
            eprintln!("monitor: {e:#}");
            std::process::ExitCode::FAILURE
        }
    }
}
