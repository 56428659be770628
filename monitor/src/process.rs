//! The monitor process: subscribes to every stream of a bench, writes `summary.json`.

use crate::collector::{Collector, Record};
use crate::recording::{MCAP_FILE, Recorder};
use anyhow::Context;
use hil_common::exit::{EXIT_ABORTED, exit_code_for_signal};
use hil_common::keys::Role;
use hil_common::metrics::Outcome;
use hil_common::report;
pub use hil_common::role::Cut;
use hil_common::role::{Follow, Follower, Turn, role_main};
use hil_common::run_folder::{RunFolder, write_atomic};
use hil_common::session::{RoleArgs, put, stream_publisher, subscribe};
use hil_common::waits::{SUMMARY_LINGER, TAIL_TIMEOUT};
use hil_common::wire::{decode, encode};
use std::path::PathBuf;
use std::sync::mpsc;
use std::time::{Duration, Instant};
use zenoh::Wait;

/// Period of the live metrics stream: about 10 Hz.
pub const METRICS_PERIOD: Duration = Duration::from_millis(100);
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
    /// Replace another run's files in the run folder (otherwise such a folder is refused).
    #[arg(long)]
    pub overwrite: bool,
    /// Serve the run live over the Foxglove WebSocket protocol (default address
    /// 127.0.0.1:8765; port 0: any free port).
    #[arg(long, value_name = "ADDR", num_args = 0..=1, default_missing_value = crate::foxglove::DEFAULT_ADDR)]
    pub foxglove: Option<String>,
    /// The launcher owns the run folder (it holds the folder's lock for this run).
    #[arg(long, hide = true)]
    pub folder_owned_by_launcher: bool,
    /// The controller is not the bench's own: this says what it was (the launcher's
    /// `--controller-cmd` command, or "external"); into the summary's
    /// `controller_command`.
    #[arg(long, value_name = "TEXT")]
    pub controller_command: Option<String>,
    /// Record each status also as a ROS 2 `sensor_msgs/msg/JointState` (CDR, schema
    /// `ros2msg`) on `/joint_states` in run.mcap, for ROS 2 tools (as a scenario with a
    /// `[ros2]` section does).
    #[arg(long)]
    pub ros2_joint_states: bool,
}

impl MonitorArgs {
    /// The command line that gives a child process (the launcher's monitor) these
    /// arguments.
    pub fn to_args(&self) -> Vec<String> {
        let mut a = self.role.to_args();
        a.extend(["--out".into(), self.out.display().to_string()]);
        for (on, flag) in [
            (self.no_figures, "--no-figures"),
            (self.overwrite, "--overwrite"),
            (self.folder_owned_by_launcher, "--folder-owned-by-launcher"),
            (self.ros2_joint_states, "--ros2-joint-states"),
        ] {
            if on {
                a.push(flag.into());
            }
        }
        if let Some(addr) = &self.foxglove {
            a.extend(["--foxglove".into(), addr.clone()]);
        }
        if let Some(c) = &self.controller_command {
            a.extend(["--controller-command".into(), c.clone()]);
        }
        a
    }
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
/// Returns what cut the trial short, if something did (None: it ended as the plant
/// reported it).
pub fn run(args: &MonitorArgs) -> anyhow::Result<Option<Cut>> {
    let (s, keys) = args.role.load()?;
    let _folder = if args.folder_owned_by_launcher {
        std::fs::create_dir_all(&args.out).with_context(|| format!("creating {}", args.out.display()))?;
        None
    } else {
        Some(RunFolder::claim(&args.out, args.overwrite)?)
    };
    let session = args.role.net.open()?;
    let (tx, rx) = mpsc::channel::<(Instant, Record)>();
    let _subs = [
        subscribe(&session, keys.status(), forward(&tx, Record::Status))?,
        subscribe(&session, keys.trace(), forward(&tx, Record::Trace))?,
        subscribe(&session, keys.event(), forward(&tx, Record::Event))?,
        subscribe(&session, keys.input(), forward(&tx, Record::Input))?,
    ];
    let mut recorder = Recorder::create(&args.out.join(MCAP_FILE), &s)?;
    if args.ros2_joint_states || s.ros2.is_some() {
        recorder.record_ros2_joint_states(&s)?;
    }
    // the Foxglove layout of this arm beside the recording, for live and recorded viewing
    let layout = serde_json::to_vec_pretty(&crate::layout::layout_for(s.joints()))?;
    write_atomic(&args.out.join(crate::layout::LAYOUT_FILE), &layout)?;
    if let Some(addr) = &args.foxglove {
        recorder.serve_live(serve_foxglove(addr)?);
    }
    let metrics = stream_publisher(&session, keys.metrics())?;
    let metrics_json = stream_publisher(&session, keys.metrics_json())?;
    let summary_pub = stream_publisher(&session, keys.summary())?;
    let follower = Follower::join(&session, &keys, Role::Monitor, s.timing.reconnect(), &s.digest(), || {})?;
    let mut col = Collector::new(&s);
    col.controller_command.clone_from(&args.controller_command);
    let ending = Ending { args, metrics, metrics_json, summary_pub };
    let watching =
        Watching { rx, recorder, col, t0: follower.plant_seen(), next_metrics: Instant::now(), ended: None, ending };
    follower.run(watching)
}

/// The monitor's part of the trial: each message into the recording and the collector,
/// the live metrics at their period; the end's tail, bounded by [`TAIL_TIMEOUT`].
struct Watching<'a> {
    rx: mpsc::Receiver<(Instant, Record)>,
    recorder: Recorder,
    col: Collector,
    /// When the plant was seen: the recording's time zero.
    t0: Instant,
    next_metrics: Instant,
    /// When the plant's end event (or the newest status after it) came, and its last tick.
    ended: Option<(Instant, u32)>,
    ending: Ending<'a>,
}

impl Watching<'_> {
    fn ns(&self, t: Instant) -> u64 {
        t.saturating_duration_since(self.t0).as_nanos() as u64
    }
}

impl Follow for Watching<'_> {
    /// What cut the trial short, if something did (None: it ended as the plant reported it).
    type Output = Option<Cut>;
    type Error = anyhow::Error;

    fn turn(&mut self) -> anyhow::Result<Turn> {
        match self.rx.recv_timeout(Duration::from_millis(10)) {
            Ok((at, record)) => {
                self.recorder.record(&record, self.ns(at))?;
                let newest = self.col.last_status_tick;
                if let Some(last_tick) = self.col.handle(&record, self.ns(at)) {
                    self.ended = Some((at, last_tick));
                } else if let Some((_, last_tick)) = self.ended.filter(|_| self.col.last_status_tick > newest) {
                    // the trial's statuses still come (an end event that came early, a
                    // forger's): the tail's wait counts from the newest (at most the
                    // trial's ticks: none beyond is taken)
                    self.ended = Some((at, last_tick));
                }
            }
            Err(mpsc::RecvTimeoutError::Timeout) => {}
            Err(mpsc::RecvTimeoutError::Disconnected) => return Ok(Turn::Ended),
        }
        if Instant::now() >= self.next_metrics {
            self.next_metrics += METRICS_PERIOD;
            let live = self.col.live();
            self.ending.live(&live)?;
            self.recorder.metrics(&live, self.ns(Instant::now()))?;
        }
        Ok(match self.ended {
            Some((at, last_tick)) if self.col.complete(last_tick) || at.elapsed() > TAIL_TIMEOUT => Turn::Ended,
            Some(_) => Turn::Tail,
            None => Turn::Running { started: self.col.started() },
        })
    }

    /// The plant is gone, or did not end the trial in time after a stop: the monitor
    /// closes what it has.
    fn end(self, cut: Option<Cut>) -> anyhow::Result<Option<Cut>> {
        let now_ns = self.ns(Instant::now());
        self.ending.write(self.col, self.recorder, cut, now_ns)?;
        Ok(cut)
    }
}

/// Starts the Foxglove server on `addr` with the recording's channels, and says where.
fn serve_foxglove(addr: &str) -> anyhow::Result<crate::foxglove::FoxgloveServer> {
    let channels = crate::recording::channels()
        .into_iter()
        .zip(1..)
        .map(|((topic, name, schema), id)| crate::foxglove::Channel { id, topic, schema_name: name.into(), schema })
        .collect();
    let server = crate::foxglove::FoxgloveServer::start(addr, channels)
        .map_err(|e| hil_common::exit::BadInput(format!("--foxglove {addr}: {e}")))?;
    report!(
        "monitor: Foxglove{}{} (in Foxglove: Open connection, Foxglove WebSocket, this URL; layout assets/foxglove/hilbench.json)",
        crate::foxglove::ANNOUNCE,
        server.local_addr()
    );
    Ok(server)
}

/// The end of a run: the summary, the recording's summary section, the last live
/// metrics, the figures, then summary.json (last, atomically) and its copy over Zenoh.
struct Ending<'a> {
    args: &'a MonitorArgs,
    metrics: zenoh::pubsub::Publisher<'static>,
    metrics_json: zenoh::pubsub::Publisher<'static>,
    summary_pub: zenoh::pubsub::Publisher<'static>,
}

impl Ending<'_> {
    /// The live metrics, in the wire's encoding and in JSON.
    fn live(&self, live: &hil_common::wire::LiveMetrics) -> anyhow::Result<()> {
        put(&self.metrics, encode(live))?;
        put(&self.metrics_json, serde_json::to_vec(live)?)?;
        Ok(())
    }

    fn write(self, mut col: Collector, recorder: Recorder, cut: Option<Cut>, now_ns: u64) -> anyhow::Result<()> {
        let args = self.args;
        col.flush();
        let outcome = cut.map(Cut::outcome);
        let summary = col.summary(outcome.clone());
        recorder.finish(outcome.as_ref(), now_ns)?;
        self.live(&col.live())?;
        // the summary before the figures, whole or not at all: a disk that fills while
        // the figures are drawn loses a figure, never the result
        let json = serde_json::to_string_pretty(&summary)?;
        write_atomic(&args.out.join(SUMMARY_FILE), json.as_bytes())?;
        // a coordinator elsewhere gets the summary over Zenoh: give the put time to leave
        if self.summary_pub.matching_status().wait().is_ok_and(|m| m.matching()) {
            put(&self.summary_pub, json.into_bytes())?;
            std::thread::sleep(SUMMARY_LINGER);
        }
        if !args.no_figures {
            write_figures(&col, &summary, &args.out)?;
        }
        Ok(())
    }
}

/// What the monitor tells the user of a trial its view of was cut.
fn explain(cut: Cut) -> &'static str {
    match cut {
        Cut::PlantLost => "the plant vanished before the end of the trial; partial summary written",
        Cut::PlantLeftBeforeStart => "the plant left before starting the trial (its log says what it waited for)",
        Cut::Stopped => "stopped before the plant ended the trial; partial summary written",
    }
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
        summary.controller.name(),
        summary.clock,
        summary.tracking.l2_true_rad_s
    );
    let [png, svg] = ["errors.png", "errors.svg"].map(|f| out.join(f));
    crate::plot::error_figure(&col.records, &title, &png, &svg)
        .with_context(|| format!("drawing {} and {}", png.display(), svg.display()))?;
    let title = format!("Timing of the loop ({}, {} ticks)", summary.clock, summary.ticks);
    let [png, svg] = ["timing.png", "timing.svg"].map(|f| out.join(f));
    crate::plot::timing_figure(&col.timing_hists(), &title, &png, &svg)
        .with_context(|| format!("drawing {} and {}", png.display(), svg.display()))
}

/// Re-derives a run's summary from its recording (up to the last complete chunk).
pub fn replay(path: &std::path::Path) -> anyhow::Result<(hil_common::metrics::Summary, bool)> {
    let r = crate::recording::read(path)?;
    let mut col = Collector::new(&r.scenario);
    for (at, record) in &r.records {
        col.handle(record, *at);
    }
    col.flush();
    let outcome = r.outcome.or_else(|| r.truncated.then_some(Outcome::RecordingCutShort));
    Ok((col.summary(outcome), r.truncated))
}

/// `monitor` binary and `hilbench monitor`.
pub fn main_with(args: &MonitorArgs) -> std::process::ExitCode {
    role_main("monitor", || {
        Ok::<_, anyhow::Error>(match (run(args)?, hil_common::lifecycle::stop_signal()) {
            (None, _) => std::process::ExitCode::SUCCESS,
            (Some(cut), sig) => {
                report!("monitor: {}", explain(cut));
                match (cut, sig) {
                    // stopped by signal N: 128 + N, as every process of the bench
                    (Cut::Stopped, Some(sig)) => std::process::ExitCode::from(exit_code_for_signal(sig)),
                    _ => std::process::ExitCode::from(EXIT_ABORTED),
                }
            }
        })
    })
}
