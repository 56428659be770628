//! `hilbench coordinate`: runs one trial of roles started anywhere (other hosts, by
//! hand, `--wait-start` on the plant). It waits until the plant, the controller and
//! the monitor of a bench id are all present on the Zenoh network it joins, asks the
//! plant to start, shows the progress from the live metrics, and prints the monitor's
//! summary when the trial ends.

use anyhow::Context;
use hil_common::keys::{BenchKeys, Role};
use hil_common::metrics::Summary;
use hil_common::session::{NetworkArgs, Presence, SessionError, put, stream_publisher, subscribe, wait_matched};
use hil_common::waits::MATCH_TIMEOUT;
use hil_common::wire::LiveMetrics;
use hil_common::wire::{Control, decode, encode};
use std::sync::mpsc;
use std::time::{Duration, Instant};

/// How often the progress line is printed.
const PROGRESS_EVERY: Duration = Duration::from_secs(1);

#[derive(Debug, clap::Args)]
pub struct CoordinateArgs {
    /// The bench: its roles' keys are under hil/<ID>/.
    #[arg(long, value_name = "ID")]
    pub bench_id: String,
    #[command(flatten)]
    pub net: NetworkArgs,
    /// How long to wait for the three roles (s).
    #[arg(long, default_value_t = 120.0, value_parser = hil_common::time::parse_seconds)]
    pub wait_s: f64,
    /// How long the trial may take once started (s).
    #[arg(long, default_value_t = 3600.0, value_parser = hil_common::time::parse_seconds)]
    pub trial_s: f64,
    /// Print only the summary object (JSON) on stdout.
    #[arg(long)]
    pub json: bool,
}

/// Waits for the roles, starts the trial, returns the monitor's summary.
pub fn coordinate(args: &CoordinateArgs) -> anyhow::Result<Summary> {
    hil_common::keys::check_bench_id(&args.bench_id)
        .map_err(|e| hil_common::exit::BadInput(format!("--bench-id: {e}")))?;
    let keys = BenchKeys::new(&args.bench_id);
    let session = args.net.open()?;
    let (tx, summaries) = mpsc::channel::<Vec<u8>>();
    let _summary_sub = subscribe(&session, keys.summary(), move |b| {
        let _ = tx.send(b.to_vec());
    })?;
    let (mtx, metrics) = mpsc::channel::<LiveMetrics>();
    let _metrics_sub = subscribe(&session, keys.metrics(), move |b| {
        if let Ok(m) = decode::<LiveMetrics>(b) {
            let _ = mtx.send(m);
        }
    })?;
    let presence = Presence::watch(&session, &keys)?;
    let wait = Duration::from_secs_f64(args.wait_s);
    let (mut shown, mut missing) = (String::new(), String::new());
    let waited = presence.wait_all(&Role::ALL, wait, |absent| {
        missing = hil_common::session::role_names(absent);
        let line = format!("hilbench coordinate: bench {}: waiting for the {missing}", keys.id);
        if line != shown {
            eprintln!("{line}");
            shown = line;
        }
        Ok(())
    });
    match waited {
        // a stop before the trial started: nothing to end, nothing to wait for
        Err(e @ SessionError::Interrupted) => {
            return Err(e).with_context(|| {
                format!("stopped while waiting for the {missing} of bench {}: no trial started", keys.id)
            });
        }
        Err(SessionError::Timeout(..)) => {
            anyhow::bail!("the {missing} of bench {} did not appear within {wait:?}", keys.id)
        }
        waited => waited?,
    }
    let control = stream_publisher(&session, keys.control())?;
    wait_matched(&control, MATCH_TIMEOUT)?;
    put(&control, encode(&Control::Start))?;
    eprintln!("hilbench coordinate: bench {}: all three roles present; started", keys.id);
    let deadline = Instant::now() + Duration::from_secs_f64(args.trial_s);
    let mut next_progress = Instant::now() + PROGRESS_EVERY;
    let mut latest: Option<LiveMetrics> = None;
    loop {
        if let Ok(bytes) = summaries.recv_timeout(Duration::from_millis(20)) {
            return Ok(serde_json::from_slice(&bytes)?);
        }
        while let Ok(m) = metrics.try_recv() {
            latest = Some(m);
        }
        if Instant::now() >= next_progress {
            next_progress += PROGRESS_EVERY;
            if let Some(m) = &latest {
                eprintln!(
                    "hilbench coordinate: tick {} of {}, L2_T so far {:.4} rad/s, rtt p50 {:.0} us, misses {}",
                    m.tick, m.ticks, m.l2_true_rad_s, m.rtt_us.p50, m.deadline_misses
                );
            }
        }
        anyhow::ensure!(Instant::now() < deadline, "no summary within --trial-s {}", args.trial_s);
        anyhow::ensure!(!presence.was_lost(Role::Monitor), "the monitor of bench {} is gone; no summary", keys.id);
    }
}
