//! `hilbench sweep`: a grid over link parameters, controllers and seeds.
//!
//! Each point is a lockstep run (three processes over Zenoh, isolated by bench id) or,
//! with `--engine in-process`, the in-process trial, which is bit-identical to it
//! (bench/tests/lockstep.rs). Rows are appended to `sweep.csv` as runs finish, so a
//! half-finished sweep resumes where it stopped; once every run is done the rows are
//! put in the grid's order (the same file for any `--jobs`), and the curves go to
//! `sweep.png`/`.svg`. `--shard K/N` runs one of N parts of the grid (`shard.rs`) and
//! `sweep merge` joins the parts (`merge.rs`).

pub mod figure;
pub mod merge;
pub mod shard;

use crate::launch::affinity::{Affinity, CpuSet};
use crate::launch::{Launch, PriorityArgs, launch};
use crate::scenario_args::ScenarioArgs;
use anyhow::Context;
use hil_analysis::predict::{Prediction, Predictor};
use hil_common::impair::{parse_duration_ns, parse_probability};
use hil_common::metrics::Summary;
use hil_common::scenario::{ClockMode, Law, Scenario, ScenarioError};
use serde::{Deserialize, Serialize};
use std::collections::HashSet;
use std::path::{Path, PathBuf};
use std::sync::Mutex;

/// Name of the results file in the sweep folder.
pub const CSV_FILE: &str = "sweep.csv";
/// The base scenario a sweep folder's rows were made with: a resumed sweep must have
/// the same one (its rows are keyed by the grid point alone).
pub const BASE_FILE: &str = "sweep-scenario.toml";

#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum Engine {
    /// Three processes per run, lockstep over Zenoh.
    Processes,
    /// The in-process trial (bit-identical to lockstep, no transport).
    InProcess,
}

#[derive(Debug, clap::Args)]
#[command(args_conflicts_with_subcommands = true, subcommand_negates_reqs = true)]
pub struct SweepArgs {
    #[command(subcommand)]
    pub action: Option<SweepAction>,
    #[command(flatten)]
    pub scenario: ScenarioArgs,
    /// Controllers: `all` or a comma-separated list.
    #[arg(long, default_value = "all")]
    pub controllers: String,
    /// One-way sensor-link delays: `A..B:STEP` or a list (e.g. 0ms..10ms:0.5ms).
    #[arg(long, default_value = "0ms..10ms:0.5ms")]
    pub delay: String,
    /// Jitter levels (uniform, netem's default shape): a list, e.g. 0,0.5ms,1ms.
    #[arg(long, default_value = "0")]
    pub jitter: String,
    /// Shape of the jitter: uniform (netem's default), normal, pareto, paretonormal.
    #[arg(long, default_value = "uniform", value_parser = DISTRIBUTIONS)]
    pub distribution: String,
    /// Loss levels of the sensor link: a list, e.g. 0,1%.
    #[arg(long, default_value = "0")]
    pub loss: String,
    /// Seeds per point (seed, seed+1, ...).
    #[arg(long, default_value_t = 3)]
    pub seeds: u64,
    /// Sweep folder: sweep.csv, sweep.png, sweep.svg, runs/.
    #[arg(long, value_name = "DIR", required = true)]
    pub out: Option<PathBuf>,
    /// Runs at once (default: one per core).
    #[arg(long)]
    pub jobs: Option<usize>,
    #[arg(long, value_enum, default_value_t = Engine::Processes)]
    pub engine: Engine,
    /// Leave out the linearised loop's predictions (the predicted columns are NaN).
    #[arg(long)]
    pub no_predictions: bool,
    /// Largest grid accepted (runs); a bigger one is refused with its count.
    #[arg(long, default_value_t = DEFAULT_MAX_RUNS)]
    pub max_runs: u64,
    /// Run only the K-th of N disjoint parts of the grid (K counts from 0), into a sweep
    /// folder that records it; `sweep merge` joins the parts. Without it, taken from
    /// Slurm's SLURM_ARRAY_TASK_ID and SLURM_ARRAY_TASK_COUNT, or from Kubernetes'
    /// JOB_COMPLETION_INDEX with --shards N.
    #[arg(long, value_name = "K/N", value_parser = shard::parse_shard)]
    pub shard: Option<shard::Shard>,
    /// The number of shards, with a Kubernetes Indexed Job's JOB_COMPLETION_INDEX (its
    /// completions).
    #[arg(long, value_name = "N")]
    pub shards: Option<u64>,
}

#[derive(Debug, clap::Subcommand)]
pub enum SweepAction {
    /// Join the shards of one sweep (`sweep --shard K/N`) into one sweep folder: the rows
    /// the unsharded sweep gives, in its order, with its figure.
    Merge(merge::MergeArgs),
}

/// The jitter shapes a sweep offers (netem's distribution names).
pub const DISTRIBUTIONS: [&str; 4] = ["uniform", "normal", "pareto", "paretonormal"];

/// Largest grid `sweep` runs unless `--max-runs` allows more.
pub const DEFAULT_MAX_RUNS: u64 = 100_000;

/// A row's identity: controller, distribution, delay, jitter and loss (their bits), seed.
pub(super) type RowKey = (String, String, u64, u64, u64, u64);

/// One point of the grid.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Point {
    pub law: Law,
    /// The jitter's shape (a netem distribution name).
    pub distribution: &'static str,
    pub delay_ns: u64,
    pub jitter_ns: u64,
    pub loss: f64,
    pub seed: u64,
}

impl Point {
    /// The key of its row in sweep.csv (the same as [`Row::key`]).
    fn key(&self) -> RowKey {
        (
            self.law.name().into(),
            self.distribution.into(),
            (self.delay_ns as f64 / 1e3).to_bits(),
            (self.jitter_ns as f64 / 1e3).to_bits(),
            self.loss.to_bits(),
            self.seed,
        )
    }
}

/// One row of sweep.csv.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Row {
    pub controller: String,
    pub delay_us: f64,
    pub jitter_us: f64,
    pub loss: f64,
    pub seed: u64,
    pub l2_true_rad_s: f64,
    pub l2_measured_rad_s: f64,
    pub max_error_pct_1: f64,
    pub max_error_pct_2: f64,
    pub saturated_ticks_1: u64,
    pub saturated_ticks_2: u64,
    pub watchdog_trips: u64,
    pub safe_ticks: u64,
    pub samples_lost: u64,
    pub commands_late: u64,
    pub outcome: hil_common::metrics::Outcome,
    /// The linearised sampled loop's prediction for this point (`hilbench analyze`):
    /// stable (mean-square, with random delays), the largest spectral radius over the
    /// motion at the constant delay, and the expected RMS velocity error (NaN: unstable).
    /// Empty without a prediction (`--no-predictions`, or a URDF arm's sweep).
    #[serde(default)]
    pub predicted_stable: Option<bool>,
    #[serde(default = "nan")]
    pub predicted_rho: f64,
    #[serde(default = "nan")]
    pub predicted_rms_rad_s: f64,
    /// The jitter's shape (last: the columns before it keep their places).
    #[serde(default = "uniform")]
    pub distribution: String,
    /// The worst joint's max error (% of its peak) and the saturated ticks of all joints
    /// (an arm of more than two joints: the columns `_1`, `_2` are its first two).
    #[serde(default = "nan")]
    pub max_error_pct_worst: f64,
    #[serde(default)]
    pub saturated_ticks_all: u64,
}

fn uniform() -> String {
    "uniform".into()
}

fn nan() -> f64 {
    f64::NAN
}

impl Row {
    fn key(&self) -> RowKey {
        (
            self.controller.clone(),
            self.distribution.clone(),
            self.delay_us.to_bits(),
            self.jitter_us.to_bits(),
            self.loss.to_bits(),
            self.seed,
        )
    }

    /// The controller stopped tracking: watchdog, saturation or a cut-short run.
    pub fn lost_tracking(&self) -> bool {
        self.watchdog_trips > 0 || self.saturated_ticks() > 0 || !self.outcome.is_complete()
    }

    /// Saturated ticks over every joint (rows of older sweeps: the two columns).
    pub fn saturated_ticks(&self) -> u64 {
        self.saturated_ticks_all.max(self.saturated_ticks_1 + self.saturated_ticks_2)
    }

    fn new(p: &Point, s: &Summary, pred: Option<&Prediction>) -> Row {
        let none = Prediction { stable: false, rho: f64::NAN, rms_rad_s: f64::NAN };
        let (stable, pred) = (pred.map(|p| p.stable), pred.unwrap_or(&none));
        let t = &s.tracking;
        Row {
            controller: p.law.name().into(),
            delay_us: p.delay_ns as f64 / 1e3,
            jitter_us: p.jitter_ns as f64 / 1e3,
            distribution: p.distribution.into(),
            loss: p.loss,
            seed: p.seed,
            l2_true_rad_s: t.l2_true_rad_s,
            l2_measured_rad_s: t.l2_measured_rad_s,
            // an arm of one joint has no second: NaN and 0 there
            max_error_pct_1: t.max_error_pct.first().copied().unwrap_or(f64::NAN),
            max_error_pct_2: t.max_error_pct.get(1).copied().unwrap_or(f64::NAN),
            saturated_ticks_1: t.saturated_ticks.first().copied().unwrap_or(0),
            saturated_ticks_2: t.saturated_ticks.get(1).copied().unwrap_or(0),
            watchdog_trips: s.watchdog_trips,
            safe_ticks: t.safe_ticks,
            samples_lost: s.link.samples_lost,
            commands_late: s.link.commands_late,
            outcome: s.outcome.clone(),
            predicted_stable: stable,
            predicted_rho: pred.rho,
            predicted_rms_rad_s: pred.rms_rad_s,
            max_error_pct_worst: t.max_error_pct.iter().copied().fold(f64::NAN, f64::max),
            saturated_ticks_all: t.saturated_ticks.iter().sum(),
        }
    }
}

fn duration_or_zero(w: &str) -> Result<u64, String> {
    if w.trim() == "0" { Ok(0) } else { parse_duration_ns(w.trim()).map_err(|e| e.to_string()) }
}

/// Durations of one axis of the grid (ns): a range, counted without being expanded, or
/// a list.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum Durations {
    Range { from_ns: u64, to_ns: u64, step_ns: u64 },
    List(Vec<u64>),
}

impl Durations {
    pub fn len(&self) -> u64 {
        match self {
            Durations::Range { from_ns, to_ns, step_ns } => to_ns.saturating_sub(*from_ns) / step_ns.max(&1) + 1,
            Durations::List(v) => v.len() as u64,
        }
    }

    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    pub fn iter(&self) -> Box<dyn Iterator<Item = u64> + Send + '_> {
        match self {
            Durations::Range { from_ns, to_ns, step_ns } => {
                // checked: a range read from a shard's file ends where u64 would wrap
                let at = move |i: u64| step_ns.checked_mul(i).and_then(|x| from_ns.checked_add(x));
                Box::new((0..).map_while(at).take_while(move |d| d <= to_ns))
            }
            Durations::List(v) => Box::new(v.iter().copied()),
        }
    }
}

/// `A..B:STEP` or `x,y,z` of durations (ns).
pub fn parse_durations(s: &str) -> Result<Durations, String> {
    if let Some((range, step)) = s.split_once(':')
        && let Some((a, b)) = range.split_once("..")
    {
        let (a, b, step) = (duration_or_zero(a)?, duration_or_zero(b)?, duration_or_zero(step)?);
        if step == 0 || b < a {
            return Err(format!("`{s}`: need A <= B and STEP > 0"));
        }
        return Ok(Durations::Range { from_ns: a, to_ns: b, step_ns: step });
    }
    s.split(',').map(duration_or_zero).collect::<Result<_, _>>().map(Durations::List)
}

pub fn parse_losses(s: &str) -> Result<Vec<f64>, String> {
    s.split(',').map(|w| parse_probability(w.trim()).map_err(|e| e.to_string())).collect()
}

pub fn parse_controllers(s: &str) -> Result<Vec<Law>, String> {
    if s == "all" {
        return Ok(Law::ALL.to_vec());
    }
    s.split(',')
        .map(|w| Law::ALL.into_iter().find(|l| l.name() == w.trim()).ok_or_else(|| format!("unknown controller `{w}`")))
        .collect()
}

/// The scenario of one point: the base scenario with the point's sensor link and seed.
pub fn scenario_of(base: &Scenario, p: &Point) -> Scenario {
    let mut s = base.clone();
    s.controller.law = p.law;
    s.seed = p.seed;
    s.clock = ClockMode::Lockstep;
    let mut netem = format!("delay {}ns", p.delay_ns);
    if p.jitter_ns > 0 {
        netem += &format!(" {}ns distribution {}", p.jitter_ns, p.distribution);
    }
    if p.loss > 0.0 {
        netem += &format!(" loss {}", p.loss);
    }
    s.link.sensor.netem = netem;
    s
}

/// The folder's rows were made with `base`, or it has none yet (then it records
/// `base`); rows of another scenario (another duration, friction, gains...) are refused,
/// not reported as this sweep's.
fn claim_base(out: &Path, base: &Scenario) -> anyhow::Result<()> {
    let (csv, file) = (out.join(CSV_FILE), out.join(BASE_FILE));
    let ours = base.to_toml();
    match std::fs::read_to_string(&file) {
        Ok(theirs) if theirs == ours => Ok(()),
        Ok(_) => Err(hil_common::exit::BadInput(format!(
            "{}: its rows are of another base scenario ({}); run this sweep into another --out, or remove the folder's {CSV_FILE} and {BASE_FILE}",
            out.display(),
            file.display()
        ))
        .into()),
        Err(_) if csv.exists() => Err(hil_common::exit::BadInput(format!(
            "{}: its rows were made with a scenario it did not record ({} missing); run this sweep into another --out, or remove {}",
            out.display(),
            file.display(),
            csv.display()
        ))
        .into()),
        Err(_) => hil_common::run_folder::write_atomic(&file, ours.as_bytes()).map_err(Into::into),
    }
}

/// A row cut mid-line (the sweep was killed while writing it) is removed, so that the
/// next row does not join it.
fn drop_torn_tail(path: &Path) -> anyhow::Result<()> {
    let Ok(bytes) = std::fs::read(path) else { return Ok(()) };
    if bytes.is_empty() || bytes.ends_with(b"\n") {
        return Ok(());
    }
    let keep = bytes.iter().rposition(|b| *b == b'\n').map_or(0, |i| i + 1);
    let f =
        std::fs::OpenOptions::new().write(true).open(path).with_context(|| format!("opening {}", path.display()))?;
    f.set_len(keep as u64).with_context(|| format!("cutting the torn last row of {}", path.display()))?;
    hil_common::report!("hilbench sweep: {}: dropped a torn last row ({} bytes)", path.display(), bytes.len() - keep);
    Ok(())
}

impl Row {
    /// The row as sweep.csv writes it (no header).
    fn to_csv(&self) -> Vec<u8> {
        let mut w = csv::WriterBuilder::new().has_headers(false).from_writer(Vec::new());
        let _ = w.serialize(self);
        w.into_inner().unwrap_or_default()
    }

    /// sweep.csv's column names, in order (as its writer takes them from a row).
    fn header(&self) -> Vec<String> {
        let mut w = csv::WriterBuilder::new().has_headers(true).from_writer(Vec::new());
        let _ = w.serialize(self);
        let bytes = w.into_inner().unwrap_or_default();
        String::from_utf8_lossy(&bytes).lines().next().unwrap_or_default().split(',').map(str::to_owned).collect()
    }
}

/// `rows` as the whole of sweep.csv (written aside, then renamed over it).
fn write_rows(path: &Path, rows: &[Row]) -> anyhow::Result<()> {
    let mut w = csv::WriterBuilder::new().has_headers(true).from_writer(Vec::new());
    for r in rows {
        w.serialize(r)?;
    }
    let bytes = w.into_inner().map_err(|e| anyhow::anyhow!("writing {}: {e}", path.display()))?;
    hil_common::run_folder::write_atomic(path, &bytes).map_err(Into::into)
}

/// The rows of the grid's points in the grid's order, then any others (a folder's rows
/// of an earlier grid of the same base) as they were.
fn in_grid_order(grid: &Grid, rows: Vec<Row>) -> Vec<Row> {
    let index = grid.index();
    let (mut ours, others): (Vec<Row>, Vec<Row>) = rows.into_iter().partition(|r| index.contains_key(&r.key()));
    ours.sort_by_key(|r| index[&r.key()]);
    ours.into_iter().chain(others).collect()
}

fn read_rows(path: &Path) -> anyhow::Result<Vec<Row>> {
    if !path.exists() {
        return Ok(Vec::new());
    }
    let mut r = csv::Reader::from_path(path).with_context(|| format!("reading {}", path.display()))?;
    // a half-written last line (the sweep was killed) is dropped, not fatal
    Ok(r.deserialize::<Row>().filter_map(Result::ok).collect())
}

/// One point; `affinity` is its job's (each job's bench loop gets a CPU of its own).
fn run_point(
    engine: Engine,
    base: &Scenario,
    p: &Point,
    out: &Path,
    id: &str,
    affinity: Affinity,
) -> anyhow::Result<Summary> {
    let s = scenario_of(base, p);
    match engine {
        Engine::InProcess => Ok(crate::trial::run(&s)),
        Engine::Processes => {
            let l = Launch {
                figures: false,
                overwrite: true,
                priority: PriorityArgs { affinity, ..PriorityArgs::default() },
                ..Launch::new(s, id, out.join("runs").join(id))
            };
            let r = launch(&l, |_| {})?;
            r.summary.with_context(|| format!("{id}: no summary ({:?})", r.failed))
        }
    }
}

/// The grid of a sweep, checked and counted before anything is allocated.
pub struct Grid {
    pub laws: Vec<Law>,
    pub distribution: &'static str,
    pub delays: Durations,
    pub jitters: Durations,
    pub losses: Vec<f64>,
    pub seeds: u64,
    pub first_seed: u64,
}

fn bad(flag: &str, e: impl std::fmt::Display) -> anyhow::Error {
    hil_common::exit::BadInput(format!("{flag}: {e}")).into()
}

impl Grid {
    pub fn of(args: &SweepArgs, base: &Scenario) -> anyhow::Result<Grid> {
        let laws = parse_controllers(&args.controllers).map_err(|e| bad("--controllers", e))?;
        let delays = parse_durations(&args.delay).map_err(|e| bad("--delay", e))?;
        let jitters = parse_durations(&args.jitter).map_err(|e| bad("--jitter", e))?;
        let losses = parse_losses(&args.loss).map_err(|e| bad("--loss", e))?;
        if args.seeds == 0 {
            return Err(bad("--seeds", "must be at least 1, got 0"));
        }
        if args.jobs == Some(0) {
            return Err(bad("--jobs", "must be at least 1, got 0"));
        }
        let distribution = DISTRIBUTIONS
            .into_iter()
            .find(|d| *d == args.distribution)
            .ok_or_else(|| bad("--distribution", format!("unknown distribution `{}`", args.distribution)))?;
        let g = Grid { laws, distribution, delays, jitters, losses, seeds: args.seeds, first_seed: base.seed };
        let runs = g.runs();
        if runs > u128::from(args.max_runs) {
            return Err(bad(
                "--max-runs",
                format!(
                    "the grid has {runs} runs, above the limit of {}; narrow it or raise --max-runs",
                    args.max_runs
                ),
            ));
        }
        Ok(g)
    }

    /// Runs in the grid (u128: a product of four axes cannot overflow it).
    pub fn runs(&self) -> u128 {
        [self.laws.len() as u64, self.delays.len(), self.jitters.len(), self.losses.len() as u64, self.seeds]
            .into_iter()
            .map(u128::from)
            .product()
    }

    /// Each point's place in the grid's order, by its row's key.
    fn index(&self) -> std::collections::HashMap<RowKey, usize> {
        self.points().enumerate().map(|(i, p)| (p.key(), i)).collect()
    }

    /// The grid's points, generated as they are asked for.
    pub fn points(&self) -> impl Iterator<Item = Point> + Send + '_ {
        self.laws.iter().flat_map(move |&law| {
            self.jitters.iter().flat_map(move |jitter_ns| {
                self.losses.iter().flat_map(move |&loss| {
                    self.delays.iter().flat_map(move |delay_ns| {
                        (0..self.seeds).map(move |i| Point {
                            law,
                            distribution: self.distribution,
                            delay_ns,
                            jitter_ns,
                            loss,
                            seed: self.first_seed + i,
                        })
                    })
                })
            })
        })
    }
}

/// Each law's linearised loops, built once for every point of the sweep.
/// The predictors of `laws` on the base scenario's arm, but for a law the frozen-time
/// test cannot decide there: said, and its points get no prediction.
fn predictors(base: &Scenario, laws: &[Law]) -> Result<Vec<(Law, Predictor)>, ScenarioError> {
    let mut out = Vec::new();
    for &law in laws {
        let p = Predictor::new(base, law)?;
        match &p.inconclusive {
            Some(why) => hil_common::report!("hilbench sweep: no prediction for {}: {why}", law.name()),
            None => out.push((law, p)),
        }
    }
    Ok(out)
}

/// The sweep's progress: runs done of `total`, elapsed, ETA.
fn progress_bar(total: u64) -> indicatif::ProgressBar {
    let bar = indicatif::ProgressBar::new(total);
    bar.set_style(
        indicatif::ProgressStyle::with_template("{bar:40} {pos}/{len} runs, {elapsed} elapsed, ETA {eta} {msg}")
            .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
    );
    bar
}

/// sweep.csv as the sweep appends to it: a whole row at a time (the header before the
/// first row of a new file), or none.
struct RowFile {
    file: std::fs::File,
    header_due: bool,
}

impl RowFile {
    /// Appends `row`, or says why not: a write a full disk cut short is cut off the file
    /// again, so that no torn row (or header) is left for a later one to follow.
    fn append(&mut self, row: &Row) -> anyhow::Result<()> {
        use std::io::Write;
        let mut w = csv::WriterBuilder::new().has_headers(self.header_due).from_writer(Vec::new());
        w.serialize(row)?;
        let bytes = w.into_inner().map_err(|e| anyhow::anyhow!("{e}"))?;
        let len = self.file.metadata()?.len();
        if let Err(e) = self.file.write_all(&bytes).and_then(|()| self.file.flush()) {
            let _ = self.file.set_len(len);
            return Err(e.into());
        }
        self.header_due = false;
        Ok(())
    }
}

/// A point's row (with its law's prediction) appended, or why not (a full disk: the
/// point then counts as failed); a point a stop request cut short is no row: a resumed
/// sweep runs it again.
fn write_row(
    rows: &Mutex<RowFile>,
    p: &Point,
    s: &Summary,
    predictors: &[(Law, Predictor)],
    base: &Scenario,
) -> anyhow::Result<()> {
    if s.outcome == hil_common::metrics::Outcome::STOPPED {
        return Ok(());
    }
    // no prediction where the analysis takes no such delay (its loop would take hours)
    let point = scenario_of(base, p);
    let analyzable = hil_analysis::report::prediction_out_of_range(&point).is_none();
    let pred = predictors.iter().find(|(l, _)| *l == p.law && analyzable).map(|(_, pr)| pr.at(&point));
    let mut rows = rows.lock().map_err(|_| anyhow::anyhow!("sweep.csv: another point's write panicked"))?;
    rows.append(&Row::new(p, s, pred.as_ref())).context("appending its row to sweep.csv")
}

/// Runs the grid (skipping rows already in sweep.csv) and draws the curves.
pub fn sweep(args: &SweepArgs) -> anyhow::Result<Vec<Row>> {
    let out_dir = args.out.as_deref().ok_or_else(|| bad("--out", "the sweep's folder is required"))?;
    let base = args.scenario.resolve()?;
    let grid = Grid::of(args, &base)?;
    let shard = shard::shard_from(args.shard, args.shards, |k| std::env::var(k).ok())?;
    if let Some((s, _)) = &shard {
        shard::check_fits(*s, grid.runs())?;
    }
    let record = shard.as_ref().map(|(s, _)| shard::ShardRecord::new(&base, &grid, *s));
    let _folder = hil_common::run_folder::RunFolder::lock(out_dir)?;
    let csv_path = out_dir.join(CSV_FILE);
    claim_base(out_dir, &base)?;
    shard::claim_shard(out_dir, record.as_ref())?;
    if let (Some((s, from)), Some(r)) = (&shard, &record) {
        hil_common::report!(
            "hilbench sweep: shard {s} of sweep {} ({from}): {} of the grid's {} runs",
            r.sweep,
            r.shard_runs,
            r.grid_runs
        );
    }
    drop_torn_tail(&csv_path)?;
    let done: HashSet<_> = read_rows(&csv_path)?.iter().map(Row::key).collect();
    let mine = |i: usize| shard.as_ref().is_none_or(|(s, _)| s.has(i as u64));
    let todo = || grid.points().enumerate().filter(|(i, p)| mine(*i) && !done.contains(&p.key())).map(|(_, p)| p);
    let total = todo().count();
    let out_of_range = |p: &Point| hil_analysis::report::prediction_out_of_range(&scenario_of(&base, p)).is_some();
    let beyond = if args.no_predictions { 0 } else { todo().filter(out_of_range).count() };
    let todo = todo();
    let bar = progress_bar(total as u64);
    let fresh_file = !csv_path.exists();
    let file = std::fs::OpenOptions::new().create(true).append(true).open(&csv_path)?;
    let rows_file = Mutex::new(RowFile { file, header_due: fresh_file });
    let jobs = args.jobs.unwrap_or_else(|| std::thread::available_parallelism().map(|n| n.get()).unwrap_or(1)).max(1);
    let predictors = if args.no_predictions { Vec::new() } else { predictors(&base, &grid.laws)? };
    if !predictors.is_empty() && beyond > 0 {
        hil_common::report!(
            "hilbench sweep: no prediction for {beyond} of the {total} points: their delay makes a loop of more than \
             the {} states the analysis takes",
            hil_analysis::report::MAX_DELAY_STATES
        );
    }
    let errors = run_points(todo, jobs, (args.engine, &base, out_dir), &rows_file, &predictors, &bar);
    bar.finish();
    if hil_common::lifecycle::stop_requested() {
        return Err(hil_common::session::SessionError::Interrupted).with_context(|| {
            format!("sweep stopped; the rows so far are in {} (run it again to resume)", csv_path.display())
        });
    }
    anyhow::ensure!(errors.is_empty(), "{} runs failed: {}", errors.len(), errors.join("; "));
    drop(rows_file);
    let rows = in_grid_order(&grid, read_rows(&csv_path)?);
    write_rows(&csv_path, &rows)?;
    figure::sweep_figure(&rows, &out_dir.join("sweep.png"), &out_dir.join("sweep.svg"))?;
    Ok(rows)
}

/// The points of `todo` on `jobs` threads, each job's runs on a CPU of their own, a row
/// appended as each completes (a stop request ends them between points): the points that
/// failed, and why.
fn run_points(
    todo: impl Iterator<Item = Point> + Send,
    jobs: usize,
    (engine, base, out_dir): (Engine, &Scenario, &Path),
    rows: &Mutex<RowFile>,
    predictors: &[(Law, Predictor)],
    bar: &indicatif::ProgressBar,
) -> Vec<String> {
    let queue = Mutex::new(todo.enumerate());
    let errors = Mutex::new(Vec::new());
    let allowed = CpuSet::allowed();
    std::thread::scope(|scope| {
        for slot in 0..jobs {
            let affinity = Affinity::spread(slot, allowed);
            let (queue, errors) = (&queue, &errors);
            scope.spawn(move || {
                while !hil_common::lifecycle::stop_requested() {
                    let Some((i, p)) = queue.lock().ok().and_then(|mut q| q.next()) else { break };
                    let id = format!("sweep-{}-{i}", std::process::id());
                    let row = run_point(engine, base, &p, out_dir, &id, affinity)
                        .and_then(|s| write_row(rows, &p, &s, predictors, base));
                    if let Err(e) = row
                        && let Ok(mut v) = errors.lock()
                    {
                        v.push(format!("{p:?}: {e:#}"));
                    }
                    bar.inc(1);
                }
            });
        }
    });
    errors.into_inner().unwrap_or_default()
}

/// Where each curve (controller, jitter, loss) loses it, by delay (ms; None: not in the
/// grid).
#[derive(Debug, Clone, PartialEq)]
pub struct Onset {
    pub curve: (String, f64, f64),
    /// The first delay the linear loop predicts unstable (mean-square, with jitter).
    pub predicted_ms: Option<f64>,
    /// The first at which a run that completed saturated a motor, or the mean L2 of runs
    /// that all completed reached 3x the curve's value at its first delay: the loop lost
    /// stability.
    pub unstable_ms: Option<f64>,
    /// The first at which a run stopped tracking in any way (also a single watchdog trip).
    pub stopped_ms: Option<f64>,
    /// The largest delay with a prediction (None: no point of the curve has one; past it
    /// the analysis took no delay, its loop too large) and the curve's largest delay.
    pub predicted_to_ms: Option<f64>,
    pub last_ms: f64,
    /// The first delay at which a run did not complete, and how it ended: such a run
    /// measured neither a stable nor an unstable loop.
    pub aborted: Option<(f64, String)>,
}

impl Onset {
    /// What the analysis says of the curve, as the sweep's summary words it.
    pub fn prediction(&self) -> String {
        match (self.predicted_ms, self.predicted_to_ms) {
            (Some(v), _) => format!("predicted unstable from {v:.1} ms"),
            (None, None) => "no prediction".into(),
            (None, Some(to)) if to < self.last_ms => {
                format!("predicted stable to {to:.1} ms (no prediction for the larger delays)")
            }
            (None, Some(_)) => "predicted stable over the grid".into(),
        }
    }

    /// What the runs measured: the onset of instability among the runs that completed,
    /// and where runs did not complete.
    pub fn measurement(&self) -> String {
        let aborted = self.aborted.as_ref().map(|(d, how)| format!("runs did not complete from {d:.1} ms ({how})"));
        match (self.unstable_ms, aborted) {
            (Some(v), None) => format!("measured unstable from {v:.1} ms"),
            (Some(v), Some(a)) => format!("measured unstable from {v:.1} ms; {a}"),
            (None, Some(a)) => a,
            (None, None) => "measured stable over the grid".into(),
        }
    }
}

/// The onsets of every curve of a sweep.
pub fn onsets(rows: &[Row]) -> Vec<Onset> {
    curves(rows)
        .into_iter()
        .map(|(k, stats)| {
            let base = stats.first().map_or(f64::NAN, |s| s.mean);
            let key = &k;
            let at = |d: f64| -> Vec<&Row> {
                rows.iter()
                    .filter(|r| {
                        r.controller == key.0 && r.jitter_us == key.1 && r.loss == key.2 && r.delay_us / 1e3 == d
                    })
                    .collect()
            };
            // among the runs that completed: one cut short measured no loop
            let saturated = |d: f64| at(d).iter().any(|r| r.outcome.is_complete() && r.saturated_ticks() > 0);
            let all_complete = |d: f64| at(d).iter().all(|r| r.outcome.is_complete());
            Onset {
                predicted_ms: stats.iter().find(|s| s.predicted && !s.predicted_stable).map(|s| s.delay_ms),
                unstable_ms: stats
                    .iter()
                    .find(|s| saturated(s.delay_ms) || (all_complete(s.delay_ms) && s.mean >= 3.0 * base))
                    .map(|s| s.delay_ms),
                stopped_ms: stats.iter().find(|s| s.lost_tracking).map(|s| s.delay_ms),
                predicted_to_ms: stats.iter().filter(|s| s.predicted).map(|s| s.delay_ms).next_back(),
                aborted: stats.iter().find_map(|st| {
                    at(st.delay_ms)
                        .iter()
                        .find(|r| !r.outcome.is_complete())
                        .map(|r| (st.delay_ms, r.outcome.to_string()))
                }),
                last_ms: stats.last().map_or(f64::NAN, |s| s.delay_ms),
                curve: k,
            }
        })
        .collect()
}

/// Spearman's rank correlation between the predicted RMS error and the measured L2 over
/// the rows where both are finite (None: fewer than three such rows, or no spread).
pub fn rank_correlation(rows: &[Row]) -> Option<(f64, usize)> {
    let pairs: Vec<(f64, f64)> = rows
        .iter()
        .filter(|r| r.predicted_rms_rad_s.is_finite() && r.l2_true_rad_s.is_finite())
        .map(|r| (r.predicted_rms_rad_s, r.l2_true_rad_s))
        .collect();
    if pairs.len() < 3 {
        return None;
    }
    // ranks with ties averaged
    let ranks = |v: Vec<f64>| -> Vec<f64> {
        let mut idx: Vec<usize> = (0..v.len()).collect();
        idx.sort_by(|&a, &b| v[a].total_cmp(&v[b]));
        let mut r = vec![0.0; v.len()];
        let mut i = 0;
        while i < idx.len() {
            let mut j = i;
            while j + 1 < idx.len() && v[idx[j + 1]] == v[idx[i]] {
                j += 1;
            }
            for &k in &idx[i..=j] {
                r[k] = (i + j) as f64 / 2.0;
            }
            i = j + 1;
        }
        r
    };
    let (a, b) = (ranks(pairs.iter().map(|p| p.0).collect()), ranks(pairs.iter().map(|p| p.1).collect()));
    let n = a.len() as f64;
    let (ma, mb) = (a.iter().sum::<f64>() / n, b.iter().sum::<f64>() / n);
    let cov: f64 = a.iter().zip(&b).map(|(x, y)| (x - ma) * (y - mb)).sum();
    let (va, vb): (f64, f64) = (a.iter().map(|x| (x - ma).powi(2)).sum(), b.iter().map(|y| (y - mb).powi(2)).sum());
    (va > 0.0 && vb > 0.0).then(|| (cov / (va * vb).sqrt(), pairs.len()))
}

/// Mean and spread over seeds of the rows of one curve point.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Stat {
    pub delay_ms: f64,
    pub mean: f64,
    pub min: f64,
    pub max: f64,
    pub lost_tracking: bool,
    /// Predicted at all (not with `--no-predictions`, nor for a URDF arm); stable at this
    /// delay, and the expected RMS error (mean over seeds).
    pub predicted: bool,
    pub predicted_stable: bool,
    pub predicted_rms: f64,
}

/// The curves of a sweep: (controller, jitter_us, loss) -> points sorted by delay.
pub fn curves(rows: &[Row]) -> Vec<((String, f64, f64), Vec<Stat>)> {
    let mut keys: Vec<(String, f64, f64)> = Vec::new();
    for r in rows {
        let k = (r.controller.clone(), r.jitter_us, r.loss);
        if !keys.contains(&k) {
            keys.push(k);
        }
    }
    keys.into_iter()
        .map(|k| {
            let mine: Vec<&Row> =
                rows.iter().filter(|r| r.controller == k.0 && r.jitter_us == k.1 && r.loss == k.2).collect();
            let mut delays: Vec<f64> = mine.iter().map(|r| r.delay_us).collect();
            delays.sort_by(f64::total_cmp);
            delays.dedup();
            let stats = delays
                .iter()
                .map(|d| {
                    let at: Vec<&&Row> = mine.iter().filter(|r| r.delay_us == *d).collect();
                    let l2: Vec<f64> = at.iter().map(|r| r.l2_true_rad_s).collect();
                    Stat {
                        delay_ms: d / 1e3,
                        mean: l2.iter().sum::<f64>() / l2.len() as f64,
                        min: l2.iter().copied().fold(f64::INFINITY, f64::min),
                        max: l2.iter().copied().fold(f64::NEG_INFINITY, f64::max),
                        lost_tracking: at.iter().any(|r| r.lost_tracking()),
                        predicted: at.iter().all(|r| r.predicted_rho.is_finite()),
                        predicted_stable: at.iter().all(|r| r.predicted_stable == Some(true)),
                        predicted_rms: at.iter().map(|r| r.predicted_rms_rad_s).sum::<f64>() / at.len() as f64,
                    }
                })
                .collect();
            (k, stats)
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn grids_parse() {
        assert_eq!(
            parse_durations("0ms..2ms:0.5ms").unwrap().iter().collect::<Vec<_>>(),
            vec![0, 500_000, 1_000_000, 1_500_000, 2_000_000]
        );
        assert_eq!(parse_durations("0,0.5ms,1ms").unwrap().iter().collect::<Vec<_>>(), vec![0, 500_000, 1_000_000]);
        assert_eq!(parse_losses("0,1%").unwrap(), vec![0.0, 0.01]);
        assert_eq!(parse_controllers("all").unwrap().len(), 3);
        assert!(parse_controllers("pid").is_err());
        assert!(parse_durations("2ms..1ms:1ms").is_err());
    }

    #[test]
    fn curves_average_over_seeds_and_mark_lost_tracking() {
        let row = |d: f64, seed: u64, l2: f64, trips: u64| Row {
            controller: "pd-plus".into(),
            delay_us: d,
            jitter_us: 0.0,
            distribution: "uniform".into(),
            loss: 0.0,
            seed,
            l2_true_rad_s: l2,
            l2_measured_rad_s: l2,
            max_error_pct_1: 0.0,
            max_error_pct_2: 0.0,
            saturated_ticks_1: 0,
            saturated_ticks_2: 0,
            watchdog_trips: trips,
            safe_ticks: 0,
            samples_lost: 0,
            commands_late: 0,
            outcome: hil_common::metrics::Outcome::COMPLETE,
            predicted_stable: Some(trips == 0),
            predicted_rho: 0.9,
            predicted_rms_rad_s: l2 / 2.0,
            max_error_pct_worst: 0.0,
            saturated_ticks_all: 0,
        };
        let rows = vec![row(0.0, 0, 1.0, 0), row(0.0, 1, 3.0, 0), row(1000.0, 0, 5.0, 2)];
        let c = curves(&rows);
        assert_eq!(c.len(), 1);
        let want = Stat {
            delay_ms: 0.0,
            mean: 2.0,
            min: 1.0,
            max: 3.0,
            lost_tracking: false,
            predicted: true,
            predicted_stable: true,
            predicted_rms: 1.0,
        };
        assert_eq!(c[0].1[0], want);
        assert!(c[0].1[1].lost_tracking && !c[0].1[1].predicted_stable);
        // a row of more than two joints saturated past its first two loses tracking too
        let seventh = Row { saturated_ticks_all: 3, ..row(0.0, 2, 1.0, 0) };
        assert!(seventh.lost_tracking() && !row(0.0, 2, 1.0, 0).lost_tracking());
        // a sweep without predictions predicts no onset
        let unpredicted: Vec<Row> =
            rows.iter().map(|r| Row { predicted_rho: f64::NAN, predicted_stable: None, ..r.clone() }).collect();
        assert!(onsets(&unpredicted).iter().all(|o| o.predicted_ms.is_none()));
        assert_eq!(onsets(&unpredicted)[0].prediction(), "no prediction");
        // the last delay unpredicted (the analysis's bound) and the rest stable: said so,
        // not "unstable from beyond the grid"
        let mut cut = rows.clone();
        cut.iter_mut().for_each(|r| r.predicted_stable = Some(true));
        cut[2] = Row { predicted_rho: f64::NAN, predicted_stable: None, ..cut[2].clone() };
        assert_eq!(onsets(&cut)[0].prediction(), "predicted stable to 0.0 ms (no prediction for the larger delays)");
        cut[2] = Row { predicted_rho: 0.9, predicted_stable: Some(true), ..cut[2].clone() };
        assert_eq!(onsets(&cut)[0].prediction(), "predicted stable over the grid");
        assert_eq!(onsets(&rows)[0].prediction(), "predicted unstable from 1.0 ms");
        // a run that did not complete measured nothing: said, with how it ended, never
        // "stable over the grid"
        assert_eq!(onsets(&rows)[0].measurement(), "measured stable over the grid");
        let mut aborted = rows.clone();
        aborted[0].outcome = hil_common::metrics::Outcome::Ended(hil_common::wire::EndReason::ControllerFault);
        let m = onsets(&aborted)[0].measurement();
        assert!(m.starts_with("runs did not complete from 0.0 ms (aborted"), "{m}");
        aborted[2].l2_true_rad_s = 50.0;
        let m = onsets(&aborted)[0].measurement();
        assert!(m.starts_with("measured unstable from 1.0 ms; runs did not complete from 0.0 ms"), "{m}");
        // predicted = measured / 2 on every row: the ranks agree exactly
        let (rho, n) = rank_correlation(&rows).unwrap();
        assert!((rho - 1.0).abs() < 1e-12 && n == 3, "{rho}");
        let mut reversed = rows.clone();
        for r in &mut reversed {
            r.predicted_rms_rad_s = 1.0 / r.l2_true_rad_s;
        }
        assert!((rank_correlation(&reversed).unwrap().0 + 1.0).abs() < 1e-12);
    }
}
