//! Command line of `hilbench`.

use crate::scenario_args::ScenarioArgs;
use clap::{Parser, Subcommand};
use hil_common::keys::valid_bench_id;
use hil_common::scenario::ClockMode;
use hil_common::session::ZenohProfile;
use std::path::PathBuf;
use std::process::ExitCode;
use zenoh::Wait;

pub use hil_common::scenario::EXIT_BAD_INPUT;

#[derive(Debug, Parser)]
#[command(
    name = "hilbench",
    version,
    about = "Hardware-in-the-loop bench for joint-velocity control of a two-link arm over Zenoh"
)]
pub struct Cli {
    #[command(subcommand)]
    pub cmd: Option<Cmd>,
}

#[derive(Debug, Subcommand)]
pub enum Cmd {
    /// Run a whole trial in this process (deterministic, virtual time).
    Sim(SimArgs),
    /// Run a trial as three processes (plant, controller, monitor) over Zenoh.
    Run(RunArgs),
    /// The plant role alone.
    Plant(hil_plant::process::PlantArgs),
    /// The controller role alone.
    Controller(hil_controller::process::ControllerArgs),
    /// The monitor role alone.
    Monitor(hil_monitor::process::MonitorArgs),
    /// A Zenoh router (the same routing engine as zenohd) until killed.
    Router(RouterArgs),
    /// Re-derive a run's summary from its recording (run.mcap).
    Replay(ReplayArgs),
    /// Section 4 of the paper: figures 5-8 and report.md.
    Paper(crate::paper::PaperArgs),
    /// A grid of lockstep runs over delay, jitter, loss, controllers and seeds.
    Sweep(crate::sweep::SweepArgs),
    /// Measure the loop against raw Zenoh ping-pong (figures for BENCHMARKS.md).
    Perf(crate::perf::PerfArgs),
    /// Run one trial of roles started elsewhere, once all three are present.
    Coordinate(crate::coordinate::CoordinateArgs),
    /// A long real-time run with each role's memory sampled (RSS over time, misses, trips).
    Soak(crate::soak::SoakArgs),
    /// A hostile session on a bench's keys: replays, bit flips, garbage (and forgeries).
    Attack(crate::attack::AttackArgs),
    /// The echo side of `perf`'s raw Zenoh baseline.
    #[command(hide = true)]
    Pong(crate::perf::PongArgs),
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
        eprintln!(
            "hilbench replay: {} ends before its footer; read up to its last complete chunk",
            args.file.display()
        );
    }
    if args.json {
        println!("{}", serde_json::to_string_pretty(&summary)?);
    } else {
        print!("{}", summary.to_text());
    }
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
    let _session = zenoh::open(cfg).wait().map_err(|e| anyhow::anyhow!("{e}"))?;
    eprintln!("hilbench router: listening on {:?}", args.net.listen);
    loop {
        std::thread::park();
    }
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
    let s = match args.scenario.resolve() {
        Ok(s) => s,
        Err(e) => {
            eprintln!("hilbench: {e}");
            return Ok(ExitCode::from(EXIT_BAD_INPUT));
        }
    };
    let summary = crate::trial::run(&s);
    if args.json {
        println!("{}", serde_json::to_string_pretty(&summary)?);
    } else {
        print!("{}", summary.to_text());
    }
    Ok(ExitCode::SUCCESS)
}

fn bad_input(msg: impl std::fmt::Display) -> anyhow::Result<ExitCode> {
    eprintln!("hilbench: {msg}");
    Ok(ExitCode::from(EXIT_BAD_INPUT))
}

fn run(args: &RunArgs) -> anyhow::Result<ExitCode> {
    let mut s = match args.scenario.resolve() {
        Ok(s) => s,
        Err(e) => return bad_input(e),
    };
    if let Some(c) = args.clock {
        s.clock = c;
    }
    let bench_id = args.bench_id.clone().unwrap_or_else(crate::launcher::fresh_bench_id);
    if !valid_bench_id(&bench_id) {
        return bad_input(format!("--bench-id: must be 1-64 of [A-Za-z0-9_-], got `{bench_id}`"));
    }
    if let Some(p) = &args.zenoh_config
        && let Err(e) =
            (hil_common::session::NetworkArgs { zenoh_config: Some(p.clone()), ..Default::default() }).config()
    {
        return bad_input(format!("--zenoh-config: {e}"));
    }
    let out = args.out.clone().unwrap_or_else(|| PathBuf::from("runs").join(&bench_id));
    let launch = crate::launcher::Launch {
        scenario: s,
        bench_id,
        out: out.clone(),
        zenoh_config: args.zenoh_config.clone(),
        profile: args.zenoh_profile,
        env: Vec::new(),
        tui: args.tui,
        figures: true,
        secure: args.secure,
    };
    let json = args.json || args.tui;
    let result = crate::launcher::launch(&launch, |pids| {
        if !json {
            let list: Vec<String> = pids.iter().map(|(n, p)| format!("{n} {p}")).collect();
            eprintln!(
                "hilbench: bench {} started ({}), run folder {}",
                launch.bench_id,
                list.join(", "),
                out.display()
            );
        }
    })?;
    for (role, what) in &result.failed {
        eprintln!("hilbench: the {role} {what} (log: {})", out.join(format!("{role}.log")).display());
    }
    match &result.summary {
        Some(summary) if json => println!("{}", serde_json::to_string_pretty(summary)?),
        Some(summary) => print!("{}", summary.to_text()),
        None => eprintln!("hilbench: no summary was written to {}", out.display()),
    }
    let stopped = hil_common::wire::EndReason::Stopped.describe();
    let complete = result.summary.as_ref().is_some_and(|s| s.outcome == "complete" || s.outcome == stopped);
    Ok(if result.failed.is_empty() && complete { ExitCode::SUCCESS } else { ExitCode::FAILURE })
}

fn soak(args: &crate::soak::SoakArgs) -> anyhow::Result<ExitCode> {
    if !(args.minutes.is_finite() && args.minutes > 0.0 && args.minutes <= crate::soak::MAX_MINUTES) {
        return bad_input(format!("--minutes: must be in (0, {}], got {}", crate::soak::MAX_MINUTES, args.minutes));
    }
    if !(args.every_s.is_finite() && args.every_s >= 0.1) {
        return bad_input(format!("--every-s: must be at least 0.1, got {}", args.every_s));
    }
    if let Err(e) = args.scenario.resolve() {
        return bad_input(e);
    }
    let report = crate::soak::soak(args)?;
    if args.json {
        println!("{}", serde_json::to_string_pretty(&report)?);
    } else {
        print!("{}", report.to_text());
    }
    Ok(if report.outcome == "complete" { ExitCode::SUCCESS } else { ExitCode::FAILURE })
}

fn sweep(args: &crate::sweep::SweepArgs) -> anyhow::Result<ExitCode> {
    if let Err(e) = args.scenario.resolve() {
        return bad_input(e);
    }
    let start = std::time::Instant::now();
    let rows = crate::sweep::sweep(args)?;
    eprintln!(
        "hilbench sweep: {} rows in {} ({:.1} s); figure {}",
        rows.len(),
        args.out.join(crate::sweep::CSV_FILE).display(),
        start.elapsed().as_secs_f64(),
        args.out.join("sweep.png").display()
    );
    Ok(ExitCode::SUCCESS)
}

pub fn main() -> ExitCode {
    let cli = Cli::parse();
    let result = match &cli.cmd {
        Some(Cmd::Sim(a)) => sim(a),
        Some(Cmd::Run(a)) => run(a),
        Some(Cmd::Plant(a)) => return hil_plant::process::main_with(a),
        Some(Cmd::Controller(a)) => return hil_controller::process::main_with(a),
        Some(Cmd::Monitor(a)) => return hil_monitor::process::main_with(a),
        Some(Cmd::Router(a)) => router(a),
        Some(Cmd::Sweep(a)) => sweep(a),
        Some(Cmd::Replay(a)) => replay(a),
        Some(Cmd::Paper(a)) => crate::paper::paper(a).map(|p| {
            eprintln!("hilbench paper: {}", p.display());
            ExitCode::SUCCESS
        }),
        Some(Cmd::Perf(a)) => crate::perf::perf(a).map(|()| ExitCode::SUCCESS),
        Some(Cmd::Coordinate(a)) => crate::coordinate::coordinate(a).and_then(|s| {
            if a.json {
                println!("{}", serde_json::to_string_pretty(&s)?);
            } else {
                print!("{}", s.to_text());
            }
            Ok(if s.outcome == "complete" { ExitCode::SUCCESS } else { ExitCode::FAILURE })
        }),
        Some(Cmd::Soak(a)) => soak(a),
        Some(Cmd::Attack(a)) => crate::attack::attack(a).and_then(|r| {
            println!("{}", serde_json::to_string_pretty(&r)?);
            Ok(ExitCode::SUCCESS)
        }),
        Some(Cmd::Pong(a)) => crate::perf::pong(a).map(|()| ExitCode::SUCCESS),
        None => run(&RunArgs::default()),
    };
    match result {
        Ok(code) => code,
        Err(e) => {
            eprintln!("hilbench: {e:#}");
            ExitCode::FAILURE
        }
    }
}
