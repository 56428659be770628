//! The monitor process: subscribes to every stream of a bench, writes `summary.json`.

use crate::collector::{Collector, Record};
use crate::recording::{MCAP_FILE, Recorder};
use anyhow::Context;
use hil_common::keys::Role;
use hil_common::session::{Presence, RoleArgs, declare_alive, put, stream_publisher, subscribe};
use hil_common::wire::{decode, encode};
use std::path::PathBuf;
use std::sync::mpsc;
use std::time::{Duration, Instant};
use zenoh::Wait;

/// After the plant's end event, how long to wait for the streams' last messages.
pub const TAIL_TIMEOUT: Duration = Duration::from_secs(2);
/// How long the monitor waits for the plant to appear.
pub const PLANT_TIMEOUT: Duration = Duration::from_secs(30);
/// Period of the live metrics stream: about 10 Hz.
pub const METRICS_PERIOD: Duration = Duration::from_millis(100);
/// How long the monitor lingers after publishing the summary to a coordinator.
pub const SUMMARY_LINGER: Duration = Duration::from_millis(300);
/// Name of the summary file in the run folder.
pub const SUMMARY_FILE: &str = "summary.json";

#[derive(Debug, clap::Args)]
pub struct MonitorArgs {
    #[command(flatten)]
    pub role: RoleArgs,
    /// Run folder: summary.json, run.mcap and the figures go here.
    #[arg(long, value_name = "DIR")]
    pub out: PathBuf,
    /// Skip the run's figures (sweeps draw their own).
    #[arg(long)]
    pub no_figures: bool,
}

fn forward<T, F>(tx: &mpsc::Sender<(Instant, Record)>, wrap: F) -> impl FnMut(&[u8]) + Send + Sync + 'static
where
    T: hil_common::wire::Message,
    F: Fn(T) -> Record + Send + Sync + 'static,
{
    let tx = tx.clone();
    move |bytes| {
        let _ = tx.send((
            Instant::now(),
            match decode::<T>(bytes) {
                Ok(m) => wrap(m),
                Err(_) => Record::Rejected,
            },
        ));
    }
}

/// Runs the monitor until the plant ends the trial (or vanishes); writes the summary.
pub fn run(args: &MonitorArgs) -> anyhow::Result<bool> {
    let (s, keys) = args.role.load()?;
    std::fs::create_dir_all(&args.out).with_context(|| format!("creating {}", args.out.display()))?;
    let session = args.role.net.open()?;
    let (tx, rx) = mpsc::channel::<(Instant, Record)>();
    let _subs = [
        subscribe(&session, keys.status(), forward(&tx, Record::Status))?,
        subscribe(&session, keys.trace(), forward(&tx, Record::Trace))?,
        subscribe(&session, keys.event(), forward(&tx, Record::Event))?,
    ];
    let mut recorder = Recorder::create(&args.out.join(MCAP_FILE), &s)?;
    let metrics = stream_publisher(&session, keys.metrics())?;
    let metrics_json = stream_publisher(&session, keys.metrics_json())?;
    let summary_pub = stream_publisher(&session, keys.summary())?;
    let mut next_metrics = Instant::now();
    let presence = Presence::watch(&session, &keys)?;
    let _token = declare_alive(&session, &keys, Role::Monitor)?;
    presence.wait_all(&[Role::Plant], PLANT_TIMEOUT)?;
    let t0 = Instant::now();
    let ns = |t: Instant| t.saturating_duration_since(t0).as_nanos() as u64;
    let mut col = Collector::new(&s);
    let mut ended: Option<(Instant, u32)> = None;
    let mut outcome: Option<String> = None;
    loop {
        match rx.recv_timeout(Duration::from_millis(10)) {
            Ok((at, record)) => {
                recorder.record(&record, ns(at))?;
                if let Some(last_tick) = col.handle(&record, ns(at)) {
                    ended = Some((at, last_tick));
                }
            }
            Err(mpsc::RecvTimeoutError::Timeout) => {}
            Err(mpsc::RecvTimeoutError::Disconnected) => break,
        }
        if Instant::now() >= next_metrics {
            next_metrics += METRICS_PERIOD;
            let live = col.live();
            put(&metrics, encode(&live))?;
            put(&metrics_json, serde_json::to_vec(&live)?)?;
        }
        if let Some((at, last_tick)) = ended {
            if col.complete(last_tick) || at.elapsed() > TAIL_TIMEOUT {
                break;
            }
        } else if presence.lost_for(Role::Plant).is_some_and(|d| d >= s.timing.reconnect()) {
            outcome = Some("aborted: plant lost".into());
            break;
        }
    }
    let summary = col.summary(outcome.as_deref());
    recorder.finish(outcome.as_deref(), ns(Instant::now()))?;
    let live = col.live();
    put(&metrics, encode(&live))?;
    put(&metrics_json, serde_json::to_vec(&live)?)?;
    if !args.no_figures {
        write_figures(&col, &summary, &args.out)?;
    }
    let path = args.out.join(SUMMARY_FILE);
    let json = serde_json::to_string_pretty(&summary)?;
    std::fs::write(&path, &json).with_context(|| format!("writing {}", path.display()))?;
    // a coordinator elsewhere gets the summary over Zenoh: give the put time to leave
    if summary_pub.matching_status().wait().is_ok_and(|m| m.matching()) {
        put(&summary_pub, json.into_bytes())?;
        std::thread::sleep(SUMMARY_LINGER);
    }
    Ok(outcome.is_none())
}

/// errors.png/svg (per-joint velocity error over time, the paper's figures 5-7) and
/// timing.png/svg (round trip, tick lateness, compute time) in the run folder.
pub fn write_figures(
    col: &Collector,
    summary: &hil_common::metrics::Summary,
    out: &std::path::Path,
) -> anyhow::Result<()> {
    let title = format!(
        "Joint velocity errors, {} ({}, L2_T {:.4} rad/s)",
        summary.controller, summary.clock, summary.tracking.l2_true_rad_s
    );
    crate::plot::error_figure(&col.records, &title, &out.join("errors.png"), &out.join("errors.svg"))?;
    let title = format!("Timing of the loop ({}, {} ticks)", summary.clock, summary.ticks);
    crate::plot::timing_figure(&col.timing_hists(), &title, &out.join("timing.png"), &out.join("timing.svg"))
}

/// Re-derives a run's summary from its recording (up to the last complete chunk).
pub fn replay(path: &std::path::Path) -> anyhow::Result<(hil_common::metrics::Summary, bool)> {
    let r = crate::recording::read(path)?;
    let mut col = Collector::new(&r.scenario);
    for (at, record) in &r.records {
        col.handle(record, *at);
    }
    let outcome = r.outcome.or_else(|| r.truncated.then(|| "aborted: recording cut short".to_owned()));
    Ok((col.summary(outcome.as_deref()), r.truncated))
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
            std::process::ExitCode::from(hil_common::scenario::exit_code_of(e.as_ref()))
        }
    }
}
