//! Command line of `hilbench`.

use crate::scenario_args::ScenarioArgs;
use anyhow::Context;
use clap::{Parser, Subcommand};
use hil_common::scenario::ClockMode;
use hil_common::session::ZenohProfile;
use std::path::PathBuf;
use std::process::ExitCode;
use zenoh::Wait;

use hil_common::exit::{BadInput, EXIT_ABORTED, exit_code_for_signal, exit_code_of};
use hil_common::report;

#[derive(Debug, Parser)]
#[command(
    name = "hilbench",
    version,
    about = "Hardware-in-the-loop bench for joint-velocity control of robot arms over Zenoh: the paper's two-link arm, or any serial arm from a URDF (--arm)"
)]
pub struct Cli {
    #[command(subcommand)]
    pub cmd: Option<Cmd>,
}

#[derive(Debug, Subcommand)]
pub enum Cmd {
    /// Run a whole trial in this process (deterministic, virtual time).
    Sim(SimArgs),
    /// Predict: the delay and jitter margins and the expected cost of each law for a
    /// scenario, from the linearised sampled loop (--timing RUN_DIR: under a run's
    /// recorded timing).
    Analyze(AnalyzeArgs),
    /// Run a trial as three processes (plant, controller, monitor) over Zenoh.
    Run(RunArgs),
    /// The plant role alone (--ros2: speaking ROS 2 itself, docs/ros2.md).
    Plant(crate::bridge::plant::PlantCmd),
    /// The controller role alone.
    Controller(hil_controller::process::ControllerArgs),
    /// The monitor role alone.
    Monitor(hil_monitor::process::MonitorArgs),
    /// A Zenoh router (the same routing engine as zenohd) until killed.
    Router(RouterArgs),
    /// Re-derive a run's summary from its recording (run.mcap).
    Replay(ReplayArgs),
    /// Rerun a recorded run in lockstep under its own recorded timing: reproduce it bit
    /// for bit, or ask what another controller would have done (--controller).
    Rerun(crate::rerun::command::RerunArgs),
    /// Section 4 of the paper: figures 5-8 and report.md.
    Paper(crate::experiments::paper::PaperArgs),
    /// A grid of lockstep runs over delay, jitter, loss, controllers and seeds.
    Sweep(crate::experiments::sweep::SweepArgs),
    /// Measure the loop against raw Zenoh ping-pong (figures for BENCHMARKS.md).
    Perf(crate::experiments::perf::PerfArgs),
    /// Run one trial of roles started elsewhere, once all three are present.
    Coordinate(crate::launch::coordinate::CoordinateArgs),
    /// A long real-time run with each role's memory sampled (RSS over time, misses, trips).
    Soak(crate::experiments::soak::SoakArgs),
    /// A hostile session on a bench's keys: replays, bit flips, garbage (and forgeries).
    Attack(crate::attack::AttackArgs),
    /// The controller role for a board without Zenoh: samples to it, its commands back,
    /// over UDP (one frame per datagram) or serial (COBS-framed).
    Bridge(crate::bridge::BridgeArgs),
    /// An arm's rigid-body dynamics at one state, from its URDF: M(q), C(q, q') q' + g(q), g(q).
    Dynamics(crate::dynamics_command::DynamicsArgs),
    /// The echo side of `perf`'s raw Zenoh baseline.
    #[command(hide = true)]
    Pong(crate::experiments::perf::PongArgs),
}

impl Cmd {
    /// A command that computes without polling the stop flag: a signal ends it at once.
    fn ends_at_stop(&self) -> bool {
        matches!(self, Cmd::Analyze(_) | Cmd::Replay(_) | Cmd::Rerun(_) | Cmd::Dynamics(_))
    }

    /// A role process (or a router, a bridge, perf's echo): its output goes to whoever
    /// started it.
    fn is_role(&self) -> bool {
        matches!(
            self,
            Cmd::Plant(_) | Cmd::Controller(_) | Cmd::Monitor(_) | Cmd::Router(_) | Cmd::Bridge(_) | Cmd::Pong(_)
        )
    }
}

#[derive(Debug, clap::Args)]
pub struct ReplayArgs {
    /// The recording (run.mcap in a run folder).
    pub file: PathBuf,
    /// Print only the summary object (JSON) on stdout.
    #[arg(long)]
    pub json: bool,
}

fn replay(args: &ReplayArgs) -> anyhow::Result<ExitCode> {
    let (summary, truncated) = hil_monitor::process::replay(&args.file)?;
    if truncated {
        report!("hilbench replay: {} ends before its footer; read up to its last complete chunk", args.file.display());
    }
    crate::stdout::print_result(args.json, &summary, |v| v.to_text())?;
    Ok(ExitCode::SUCCESS)
}

#[derive(Debug, clap::Args)]
pub struct RouterArgs {
    #[command(flatten)]
    pub net: hil_common::session::NetworkArgs,
}

fn router(args: &RouterArgs) -> anyhow::Result<ExitCode> {
    let mut cfg = args.net.config()?;
    cfg.insert_json5("mode", "\"router\"").map_err(|e| anyhow::anyhow!("{e}"))?;
    let session = args.net.open_with(cfg)?;
    let listening: Vec<String> = session.info().locators().wait().iter().map(ToString::to_string).collect();
    hil_common::report!("hilbench router: listening on {}", listening.join(", "));
    // SIGINT or SIGTERM ends it (128 + the signal)
    while !hil_common::lifecycle::stop_requested() {
        std::thread::sleep(std::time::Duration::from_millis(20));
    }
    drop(session);
    Ok(ExitCode::from(exit_code_for_signal(hil_common::lifecycle::stop_signal().unwrap_or(libc::SIGTERM))))
}

#[derive(Debug, Default, clap::Args)]
pub struct RunArgs {
    #[command(flatten)]
    pub scenario: ScenarioArgs,
    /// Clock of the run (default: real time).
    #[arg(long, value_enum)]
    pub clock: Option<ClockMode>,
    /// Bench id: keys under hil/<ID>/ (default: fresh).
    #[arg(long, value_name = "ID")]
    pub bench_id: Option<String>,
    /// Run folder (default: runs/<bench-id>/).
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
    /// A standard Zenoh JSON5 config applied to all three processes.
    #[arg(long, value_name = "FILE")]
    pub zenoh_config: Option<PathBuf>,
    /// Transport settings of the three processes.
    #[arg(long, value_enum, default_value_t = ZenohProfile::default())]
    pub zenoh_profile: ZenohProfile,
    /// Print only the summary object (JSON) on stdout.
    #[arg(long)]
    pub json: bool,
    /// Draw a terminal dashboard while the run goes (q or Ctrl-C stops the run).
    #[arg(long)]
    pub tui: bool,
    /// Secure profile: the roles join a router of the run's own as authenticated
    /// clients (Zenoh user/password, fresh passwords), and its access control lets
    /// each role put only its own keys (config/secure/router.json5).
    #[arg(long, conflicts_with = "zenoh_config")]
    pub secure: bool,
    /// Replace another run's files in the run folder (otherwise such a folder is refused).
    #[arg(long)]
    pub overwrite: bool,
    /// Run this shell command as the controller instead of the bench's own; it gets
    /// HILBENCH_BENCH_ID, HILBENCH_CONNECT and HILBENCH_SCENARIO (docs/protocol.md).
    #[arg(long, value_name = "COMMAND", conflicts_with_all = ["secure", "external_controller"])]
    pub controller_cmd: Option<String>,
    /// Start no controller: wait (up to 120 s) for one of this bench id to join from
    /// anywhere (the endpoints and the scenario file are printed).
    #[arg(long, conflicts_with = "secure")]
    pub external_controller: bool,
    /// A ROS 2 node is the controller, over rmw_zenoh's wire (docs/ros2.md): the
    /// controller role is the bench's ROS 2 bridge, and --controller-cmd is the ROS 2
    /// node's command, started with ROS_DOMAIN_ID, RMW_IMPLEMENTATION=rmw_zenoh_cpp and
    /// ZENOH_CONFIG_OVERRIDE pointing at the --ros2-listen address; without it the node
    /// is started elsewhere within 120 s: the settings it needs are printed as KEY=VALUE
    /// lines, as --external-controller does for the bench's protocol. A scenario with a
    /// `[ros2]` section runs so without it.
    #[arg(long, conflicts_with = "secure")]
    pub ros2: bool,
    /// Where ROS 2 nodes connect: a Zenoh router the bridge runs (default: the
    /// scenario's `[ros2]` listen, else tcp/127.0.0.1:7447, rmw_zenoh's router address).
    #[arg(long, value_name = "ENDPOINT")]
    pub ros2_listen: Option<String>,
    /// The ROS 2 domain (default: the scenario's `[ros2]` domain, else ROS_DOMAIN_ID, else 0).
    #[arg(long, value_name = "N")]
    pub ros2_domain: Option<u32>,
    /// Serve the run live to Foxglove (WebSocket, default 127.0.0.1:8765); open it in
    /// Foxglove with the layout assets/foxglove/hilbench.json.
    #[arg(long, value_name = "ADDR", num_args = 0..=1, default_missing_value = hil_monitor::foxglove::DEFAULT_ADDR)]
    pub foxglove: Option<String>,
    #[command(flatten)]
    pub priority: crate::launch::PriorityArgs,
}

#[derive(Debug, clap::Args)]
pub struct SimArgs {
    #[command(flatten)]
    pub scenario: ScenarioArgs,
    /// Print only the summary object (JSON) on stdout.
    #[arg(long)]
    pub json: bool,
}

fn sim(args: &SimArgs) -> anyhow::Result<ExitCode> {
    let s = args.scenario.resolve()?;
    if let Some(note) = s.arm.facts.as_ref().and_then(|f| f.note()) {
        report!("hilbench sim: {}: {note}", s.arm.describe());
    }
    let summary = crate::trial::run(&s);
    crate::stdout::print_result(args.json, &summary, |v| v.to_text())?;
    // a signal ended the trial at the next tick ("aborted: stopped"): 128 + the signal;
    // else the one rule of `run` for its outcome (3: cut short)
    Ok(match hil_common::lifecycle::stop_signal() {
        Some(sig) => ExitCode::from(exit_code_for_signal(sig)),
        None => trial_code(&summary),
    })
}

#[derive(Debug, clap::Args)]
pub struct AnalyzeArgs {
    #[command(flatten)]
    pub sim: SimArgs,
    /// Analyse a run's recorded timing instead of the scenario's link models: each law's
    /// expected cost under the run's measured command delays, beside its rerun's L2.
    #[arg(long, value_name = "RUN_DIR", conflicts_with = "scenario")]
    pub timing: Option<PathBuf>,
}

fn analyze(a: &AnalyzeArgs) -> anyhow::Result<ExitCode> {
    let args = &a.sim;
    if let Some(dir) = &a.timing {
        let t = crate::rerun::timing::analyze_timing(dir)?;
        crate::stdout::print_result(args.json, &t, |v| v.to_text())?;
        return Ok(ExitCode::SUCCESS);
    }
    let s = args.scenario.resolve()?;
    // a URDF arm's loop has n joints' rows: seconds, not a blink; say what runs
    let joints = s.joints();
    let a = hil_analysis::analyze_with_progress(&s, |law, k, of| {
        if joints > 2 {
            eprintln!(
                "analyze: law {k} of {of} ({}), the {joints}-joint loop at {} points",
                law.name(),
                hil_analysis::report::FROZEN_POINTS
            );
        }
    })?;
    crate::stdout::print_result(args.json, &a, |v| v.to_text())?;
    Ok(ExitCode::SUCCESS)
}

/// `--affinity` names only CPUs this process may use.
fn check_affinity(a: crate::launch::affinity::Affinity) -> anyhow::Result<()> {
    a.check(crate::launch::affinity::CpuSet::allowed()).map_err(|e| bad_input(format!("--affinity: {e}")))
}

fn bad_input(msg: impl std::fmt::Display) -> anyhow::Error {
    BadInput(msg.to_string()).into()
}

/// The exit code of a trial by its summary: 0 if it completed (or the user stopped it
/// from the dashboard), [`EXIT_ABORTED`] if it was cut short.
fn trial_code(summary: &hil_common::metrics::Summary) -> ExitCode {
    if summary.outcome.ended_normally() { ExitCode::SUCCESS } else { ExitCode::from(EXIT_ABORTED) }
}

/// `v` as one shell word: as it is if it holds nothing a shell reads, else in single
/// quotes (a quote inside as '\'').
fn shell_word(v: &str) -> String {
    if !v.is_empty() && v.chars().all(|c| c.is_ascii_alphanumeric() || "_./:-,".contains(c)) {
        v.to_owned()
    } else {
        format!("'{}'", v.replace('\'', "'\\''"))
    }
}

/// `run --ros2`'s controller role: the bridge's command line, and the environment that
/// passes it the ROS 2 node's command.
struct Ros2Controller {
    bridge: String,
    env: Vec<(String, String)>,
}

/// `run` of a ROS 2 node (`--ros2`, or a scenario's `[ros2]`): the section, with the flags
/// over it and the domain resolved, goes into the run's scenario (every role reads the
/// same), and the controller role is the bridge, which reads it there.
fn ros2_controller(args: &RunArgs, s: &mut hil_common::scenario::Scenario) -> anyhow::Result<Ros2Controller> {
    if args.secure {
        return Err(bad_input("--secure with a ROS 2 controller: ROS 2 nodes join an unauthenticated router"));
    }
    let (cfg, domain) = crate::bridge::ros2_settings(s, args.ros2_listen.as_deref(), args.ros2_domain)?;
    let listen = cfg.listen.clone();
    s.ros2 = Some(cfg);
    s.validate()?;
    let mut bridge = "hilbench bridge --bench-id \"$HILBENCH_BENCH_ID\" --scenario \"$HILBENCH_SCENARIO\" --connect \"$HILBENCH_CONNECT\" --ros2".to_owned();
    let mut env = Vec::new();
    match &args.controller_cmd {
        Some(cmd) => env.push((crate::bridge::ros2::NODE_CMD_ENV.to_owned(), cmd.clone())),
        None => {
            bridge.push_str(&format!(" --ros2-wait-s {}", hil_common::waits::EXTERNAL_CONTROLLER_WAIT.as_secs()));
            report!(
                "hilbench run: waiting up to {} s for a ROS 2 controller; start it with:",
                hil_common::waits::EXTERNAL_CONTROLLER_WAIT.as_secs()
            );
            // as lines a shell takes (`export` each): quoted where the value needs it
            for (k, v) in crate::bridge::ros2::node_env(&listen, domain) {
                report!("{k}={}", shell_word(&v));
            }
        }
    }
    Ok(Ros2Controller { bridge, env })
}

/// `run`'s flags checked before anything starts (the bench id, the Zenoh config, the
/// affinity, the Foxglove address, the terminal for --tui): the bench id.
fn checked_bench_id(args: &RunArgs) -> anyhow::Result<String> {
    let bench_id = args.bench_id.clone().unwrap_or_else(crate::launch::fresh_bench_id);
    hil_common::keys::check_bench_id(&bench_id).map_err(|e| bad_input(format!("--bench-id: {e}")))?;
    if let Some(p) = &args.zenoh_config {
        (hil_common::session::NetworkArgs { zenoh_config: Some(p.clone()), ..Default::default() })
            .config()
            .context("--zenoh-config")?;
    }
    check_affinity(args.priority.affinity)?;
    if let Some(addr) = &args.foxglove {
        std::net::ToSocketAddrs::to_socket_addrs(addr.as_str())
            .map_err(|e| bad_input(format!("--foxglove {addr}: not an address to listen on (HOST:PORT): {e}")))?;
        // in use, or not this machine's: said before any role starts (the monitor binds
        // it again a moment later)
        std::net::TcpListener::bind(addr.as_str())
            .map_err(|e| bad_input(format!("--foxglove {addr}: cannot listen there: {e}")))?;
    }
    if args.tui && !std::io::IsTerminal::is_terminal(&std::io::stdout()) {
        return Err(bad_input(
            "--tui draws on a terminal, and stdout is not one (leave --tui out, or run it in a terminal)",
        ));
    }
    Ok(bench_id)
}

fn run(args: &RunArgs) -> anyhow::Result<ExitCode> {
    let mut s = args.scenario.resolve()?;
    if let Some(note) = s.arm.facts.as_ref().and_then(|f| f.note()) {
        report!("hilbench run: {}: {note}", s.arm.describe());
    }
    if let Some(c) = args.clock {
        s.clock = c;
    }
    let bench_id = checked_bench_id(args)?;
    let out = args.out.clone().unwrap_or_else(|| PathBuf::from("runs").join(&bench_id));
    let is_ros2 = args.ros2 || s.ros2.is_some();
    if !is_ros2 && (args.ros2_listen.is_some() || args.ros2_domain.is_some()) {
        return Err(bad_input("--ros2-listen and --ros2-domain need --ros2 (or a scenario with a [ros2] section)"));
    }
    let ros2 = is_ros2.then(|| ros2_controller(args, &mut s)).transpose()?;
    let launch = crate::launch::Launch {
        scenario: s,
        bench_id,
        out: out.clone(),
        zenoh_config: args.zenoh_config.clone(),
        profile: args.zenoh_profile,
        env: ros2.as_ref().map(|r| r.env.clone()).unwrap_or_default(),
        tui: args.tui,
        figures: true,
        secure: args.secure,
        overwrite: args.overwrite,
        controller: match (&args.controller_cmd, args.external_controller) {
            _ if ros2.is_some() => crate::launch::ControllerSource::Command(ros2.map(|r| r.bridge).unwrap_or_default()),
            (Some(cmd), _) => crate::launch::ControllerSource::Command(cmd.clone()),
            (None, true) => crate::launch::ControllerSource::External,
            (None, false) => crate::launch::ControllerSource::Bench,
        },
        foxglove: args.foxglove.clone(),
        ros2: is_ros2,
        priority: args.priority,
        // the dashboard's screen is no place for them: they follow it
        report_failures: !args.tui,
    };
    let json = args.json || args.tui;
    let tick_s = launch.scenario.timing.grid().period_s();
    let result = crate::launch::launch(&launch, |pids| {
        if !json {
            let list: Vec<String> = pids.iter().map(|(n, p)| format!("{n} {p}")).collect();
            report!("hilbench: bench {} started ({}), run folder {}", launch.bench_id, list.join(", "), out.display());
        }
    })?;
    // where the launcher confined its roles (--affinity); after the run, so that the
    // lines a run prints while it starts stay as they were
    if !json && !result.cpus.is_empty() {
        let pinned: Vec<String> = result.cpus.iter().map(|(r, set)| format!("{r} {set}")).collect();
        report!("hilbench: CPUs {}", pinned.join(", "));
    }
    if !launch.report_failures {
        result.failed.iter().for_each(crate::launch::Failure::report);
    }
    match &result.summary {
        Some(summary) => crate::stdout::print_result(json, summary, |v| v.to_text())?,
        None => report!("hilbench: no summary was written to {}", out.display()),
    }
    if let Some(w) = result.summary.as_ref().and_then(|s| s.timing.as_ref()?.busy_warning(s.ticks, tick_s)) {
        report!("hilbench: warning: {w}");
    }
    Ok(match (&result.summary, result.stopped_by) {
        (_, Some(sig)) => ExitCode::from(exit_code_for_signal(sig)),
        (Some(summary), None) if result.failed.is_empty() => trial_code(summary),
        (Some(summary), None) if !summary.outcome.ended_normally() => ExitCode::from(EXIT_ABORTED),
        _ => ExitCode::FAILURE,
    })
}

fn soak(args: &crate::experiments::soak::SoakArgs) -> anyhow::Result<ExitCode> {
    if !(args.minutes.is_finite() && args.minutes > 0.0 && args.minutes <= crate::experiments::soak::MAX_MINUTES) {
        return Err(bad_input(format!(
            "--minutes: must be in (0, {}], got {}",
            crate::experiments::soak::MAX_MINUTES,
            args.minutes
        )));
    }
    if !(args.every_s.is_finite() && args.every_s >= 0.1) {
        return Err(bad_input(format!("--every-s: must be at least 0.1, got {}", args.every_s)));
    }
    check_affinity(args.priority.affinity)?;
    args.scenario.resolve()?;
    let report = crate::experiments::soak::soak(args)?;
    crate::stdout::print_result(args.json, &report, |v| v.to_text())?;
    Ok(match report.stopped_by_signal {
        Some(sig) => ExitCode::from(exit_code_for_signal(sig)),
        None if report.outcome.is_complete() => ExitCode::SUCCESS,
        None => ExitCode::from(EXIT_ABORTED),
    })
}

fn sweep(args: &crate::experiments::sweep::SweepArgs) -> anyhow::Result<ExitCode> {
    use crate::experiments::sweep::{SweepAction, merge::merge};
    let start = std::time::Instant::now();
    let (rows, out) = match &args.action {
        Some(SweepAction::Merge(m)) => (merge(m)?, m.out.clone()),
        None => (crate::experiments::sweep::sweep(args)?, args.out.clone().unwrap_or_default()),
    };
    for o in crate::experiments::sweep::onsets(&rows) {
        let (law, jitter_us, loss) = &o.curve;
        report!(
            "hilbench sweep: {law}, jitter {:.1} ms, loss {:.1} %: {}, {} ({})",
            jitter_us / 1e3,
            loss * 100.0,
            o.prediction(),
            o.measurement(),
            o.stopped_ms
                .map_or("tracking kept over the grid".to_owned(), |v| format!("stopped tracking from {v:.1} ms"))
        );
    }
    if let Some((rho, n)) = crate::experiments::sweep::rank_correlation(&rows) {
        report!("hilbench sweep: predicted RMS against measured L2: Spearman rank correlation {rho:.3} over {n} rows");
    }
    report!(
        "hilbench sweep: {} rows in {} ({:.1} s); figure {}",
        rows.len(),
        out.join(crate::experiments::sweep::CSV_FILE).display(),
        start.elapsed().as_secs_f64(),
        out.join("sweep.png").display()
    );
    Ok(ExitCode::SUCCESS)
}

pub fn main() -> ExitCode {
    let cli = match Cli::try_parse() {
        Ok(cli) => cli,
        Err(e) => {
            // help and version go to stdout and exit 0; bad flags exit 2 (clap's choice too)
            let _ = e.print();
            return ExitCode::from(if e.use_stderr() { hil_common::exit::EXIT_BAD_INPUT } else { 0 });
        }
    };
    if let Err(e) = hil_common::lifecycle::install_stop_handlers() {
        report!("hilbench: cannot handle signals: {e}");
    }
    if cli.cmd.as_ref().is_some_and(Cmd::ends_at_stop) {
        hil_common::lifecycle::exit_on_stop();
    }
    if !cli.cmd.as_ref().is_some_and(Cmd::is_role) {
        // a command whose output goes to a reader that stops (`hilbench sim | head`) ends
        // as Unix tools do, killed by SIGPIPE, not with a panic on its next line (Rust
        // ignores SIGPIPE); a role's output goes to its launcher, which never closes it
        // SAFETY: SIG_DFL is a valid disposition; called before any thread is started.
        unsafe { libc::signal(libc::SIGPIPE, libc::SIG_DFL) };
    }
    let result = match &cli.cmd {
        Some(Cmd::Sim(a)) => sim(a),
        Some(Cmd::Analyze(a)) => analyze(a),
        Some(Cmd::Run(a)) => run(a),
        Some(Cmd::Plant(a)) => return crate::bridge::plant::main_with(a),
        Some(Cmd::Controller(a)) => return hil_controller::process::main_with(a),
        Some(Cmd::Monitor(a)) => return hil_monitor::process::main_with(a),
        Some(Cmd::Router(a)) => router(a),
        Some(Cmd::Sweep(a)) => sweep(a),
        Some(Cmd::Replay(a)) => replay(a),
        Some(Cmd::Rerun(a)) => crate::rerun::command::rerun_command(a),
        Some(Cmd::Paper(a)) => crate::experiments::paper::paper(a).map(|p| {
            report!("hilbench paper: {}", p.display());
            ExitCode::SUCCESS
        }),
        Some(Cmd::Perf(a)) => check_affinity(a.affinity)
            .and_then(|()| match &a.rates {
                Some(rates) => crate::experiments::ladder::run(a, &rates.0),
                None => crate::experiments::perf::perf(a),
            })
            .map(|()| ExitCode::SUCCESS),
        Some(Cmd::Coordinate(a)) => crate::launch::coordinate::coordinate(a).and_then(|s| {
            crate::stdout::print_result(a.json, &s, |v| v.to_text())?;
            Ok(trial_code(&s))
        }),
        Some(Cmd::Soak(a)) => soak(a),
        Some(Cmd::Attack(a)) => crate::attack::attack(a).and_then(|r| {
            crate::stdout::print_out(&(serde_json::to_string_pretty(&r)? + "\n"))?;
            Ok(ExitCode::SUCCESS)
        }),
        Some(Cmd::Bridge(a)) => crate::bridge::bridge(a).and_then(|r| {
            // on stderr: as a launcher's controller, that is the role's log
            report!("hilbench bridge: {}", serde_json::to_string(&r)?);
            Ok(ExitCode::SUCCESS)
        }),
        Some(Cmd::Dynamics(a)) => crate::dynamics_command::dynamics(a).and_then(|r| {
            crate::stdout::print_result(a.json, &r, |v| v.to_text())?;
            Ok(ExitCode::SUCCESS)
        }),
        Some(Cmd::Pong(a)) => crate::experiments::perf::pong(a).map(|()| ExitCode::SUCCESS),
        None => run(&RunArgs::default()),
    };
    // errors become exit codes here, and only here
    result.unwrap_or_else(|e| {
        report!("hilbench: {e:#}");
        ExitCode::from(exit_code_of(e.as_ref()))
    })
}

#[cfg(test)]
mod tests {
    use super::shell_word;

    /// A printed KEY=VALUE line is one shell word whatever the value holds: a shell reads
    /// back exactly the value.
    #[test]
    fn a_printed_value_is_one_shell_word() {
        for v in
            ["0", "rmw_zenoh_cpp", "tcp/127.0.0.1:7447", "mode=\"peer\";connect/endpoints=[\"tcp/a:1\"]", "it's", ""]
        {
            let out = std::process::Command::new("sh").arg("-c").arg(format!("printf %s {}", shell_word(v))).output();
            let out = out.expect("sh runs");
            assert_eq!(String::from_utf8_lossy(&out.stdout), v, "{v:?} as {}", shell_word(v));
        }
    }
}
