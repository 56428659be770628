//! `hilbench paper`: section 4 of the paper on the emulator, with the paper's gains.
//!
//! N runs per controller (default 10, as in figure 8). What varies between runs is
//! what the paper's lab could not hold fixed: the arm's start within one encoder count
//! (the counter's phase) and the Coulomb friction level, drawn per run within +-10 % of
//! its identified value (the paper notes friction depends "in a complex manner" on
//! position and velocity). Both come from the run's seed through the counter-based
//! generator, so the reproduction is itself reproducible.

pub mod study;

use crate::trial::{TickRecord, run_traced};
use anyhow::Context;
use hil_common::impair::{LinkId, uniform};
use hil_common::metrics::Summary;
use hil_common::scenario::{Law, Scenario};
use std::fmt::Write;
use std::path::PathBuf;

/// Run-to-run spread of the Coulomb friction level (fraction of its identified value).
pub const FRICTION_SPREAD: f64 = 0.10;
/// Paper, section 4.2-4.3: the largest velocity errors as % of the largest requested
/// velocity, joints 1 and 2 (PD+ is only called "similar to PD with compensation").
pub const PAPER_MAX_ERROR_PCT: [(Law, [f64; 2]); 2] =
    [(Law::InverseDynamics, [20.0, 3.5]), (Law::PdCompensation, [7.0, 3.5])];

#[derive(Debug, clap::Args)]
pub struct PaperArgs {
    /// Runs per controller.
    #[arg(long, default_value_t = 10)]
    pub runs: u64,
    /// Output folder: figures 5-8 (PNG, SVG) and report.md.
    #[arg(long, value_name = "DIR", default_value = "runs/paper")]
    pub out: PathBuf,
    /// First seed.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Leave out the figure-8 study of unmodelled effects.
    #[arg(long)]
    pub no_study: bool,
    /// Trials at once in the study (default: one per core).
    #[arg(long)]
    pub jobs: Option<usize>,
}

/// The scenario of run `seed` of `law`: the paper's defaults plus what varies.
pub fn run_scenario(law: Law, seed: u64) -> Scenario {
    let mut s = Scenario::default();
    s.controller.law = law;
    s.seed = seed;
    // stream numbers of the draws below (any fixed, distinct values)
    let u = |stream: u32| uniform(seed, LinkId::Compute, u32::MAX, stream);
    for i in 0..2 {
        let counts = s.sensor.encoder_counts[i] as f64;
        s.initial.q_rad[i] = u(100 + i as u32) * std::f64::consts::TAU / counts;
        s.friction.coulomb_nm[i] *= 1.0 + FRICTION_SPREAD * (2.0 * u(200 + i as u32) - 1.0);
    }
    s
}

pub use hil_monitor::plot::L2Stats;

/// Everything the reproduction measured.
pub struct Reproduction {
    pub runs: Vec<(Law, Vec<Summary>)>,
    /// The first run of each law, tick by tick (figures 5-7).
    pub traces: Vec<(Law, Vec<TickRecord>)>,
}

pub fn reproduce(runs: u64, first_seed: u64) -> Reproduction {
    reproduce_under(runs, first_seed, &[])
}

/// [`reproduce`] with the study's `changes` ([`study::Change`]) applied to every run.
pub fn reproduce_under(runs: u64, first_seed: u64, changes: &[study::Change]) -> Reproduction {
    let mut out = Reproduction { runs: Vec::new(), traces: Vec::new() };
    for law in Law::ALL {
        let mut summaries = Vec::new();
        for i in 0..runs {
            let mut tr = Vec::new();
            summaries.push(run_traced(&study::scenario(law, first_seed + i, changes), (i == 0).then_some(&mut tr)));
            if i == 0 {
                out.traces.push((law, tr));
            }
        }
        out.runs.push((law, summaries));
    }
    out
}

fn verdict(ok: bool) -> &'static str {
    if ok { "agrees" } else { "does not agree" }
}

/// report.md: the emulator's numbers beside the paper's statements.
/// The table of report.md: each law's L2 statistics and max errors beside the paper's.
fn table(s: &mut String, stats: &[(Law, L2Stats, [f64; 2])]) {
    let _ = writeln!(
        s,
        "| controller | L2_T mean (rad/s) | sd | min | max | max error joint 1 (% of max qd') | joint 2 | paper's max errors |"
    );
    let _ = writeln!(s, "|---|---|---|---|---|---|---|---|");
    for (law, st, pct) in stats {
        let paper = PAPER_MAX_ERROR_PCT
            .iter()
            .find(|(l, _)| l == law)
            .map(|(_, p)| format!("{} %, {} %", p[0], p[1]))
            .unwrap_or_else(|| "\"similar to PD with compensation\"".into());
        let _ = writeln!(
            s,
            "| {} | {:.4} | {:.4} | {:.4} | {:.4} | {:.2} | {:.2} | {} |",
            law.name(),
            st.mean,
            st.sd,
            st.min,
            st.max,
            pct[0],
            pct[1],
            paper
        );
    }
    let _ = writeln!(
        s,
        "\nmax error % is of the computed max |qd'_i| over the trial (2.859 and 7.640 rad/s): eq. (21) as printed exceeds the printed bound (22) on joint 1.\n"
    );
}

/// Max errors within a factor 1.5 of the paper's on both joints.
pub fn near_paper_max_errors(pct: [f64; 2], paper: [f64; 2]) -> bool {
    (0..2).all(|j| pct[j] >= paper[j] / 1.5 && pct[j] <= paper[j] * 1.5)
}

/// The lines of report.md that set each law's max errors beside the paper's.
fn max_errors(s: &mut String, get: &dyn Fn(Law) -> (L2Stats, [f64; 2])) {
    for (law, paper) in PAPER_MAX_ERROR_PCT {
        let (_, pct) = get(law);
        let _ = writeln!(
            s,
            "- {} max errors {} % / {} % in the paper: the emulator gives {:.1} % / {:.1} %: {}.",
            law.name(),
            paper[0],
            paper[1],
            pct[0],
            pct[1],
            verdict(near_paper_max_errors(pct, paper))
        );
    }
}

pub fn report(r: &Reproduction) -> String {
    let stats: Vec<(Law, L2Stats, [f64; 2])> = r
        .runs
        .iter()
        .map(|(law, ss)| {
            let l2: Vec<f64> = ss.iter().map(|s| s.tracking.l2_true_rad_s).collect();
            let n = ss.len() as f64;
            let pct = [0, 1].map(|j| ss.iter().map(|s| s.tracking.max_error_pct[j]).sum::<f64>() / n);
            (*law, L2Stats::of(&l2), pct)
        })
        .collect();
    let get = |law: Law| {
        stats.iter().find(|(l, _, _)| *l == law).map(|x| (x.1, x.2)).unwrap_or((L2Stats::of(&[0.0]), [0.0; 2]))
    };
    let (id, pdc, pdp) = (get(Law::InverseDynamics), get(Law::PdCompensation), get(Law::PdPlus));
    let runs = r.runs.first().map(|(_, s)| s.len()).unwrap_or(0);
    let mut s = String::new();
    let _ = writeln!(s, "# Section 4 on the emulator\n");
    let _ = writeln!(
        s,
        "Made by `hilbench paper --runs {runs}`: the three controllers with the paper's gains, {runs} runs each, in-process \
         (virtual time; the same numbers as lockstep runs of the processes). What varies between runs: the start within \
         one encoder count, and the Coulomb friction level within +-{:.0} % of (7.17, 1.734) N m. Everything else is the \
         paper's set-up: h = 2.5 ms, eq. (21), T = 10 s, backward-difference velocity, torque limits 200 / 15 N m. The arm \
         was not tuned to match the paper.\n",
        FRICTION_SPREAD * 100.0
    );
    table(&mut s, &stats);
    let _ = writeln!(s, "## The paper's statements\n");
    // the same verdicts as every line of the study
    let v = study::verdict(&stats);
    let best = v.pdc_best;
    let _ = writeln!(
        s,
        "- \"PD with compensation had the best performance\" (smallest mean L2): {} (means {:.4}, {:.4} PD+, {:.4} inverse dynamics).",
        verdict(best),
        pdc.0.mean,
        pdp.0.mean,
        id.0.mean
    );
    let close = (pdp.0.mean - pdc.0.mean).abs() < 0.25 * pdc.0.mean;
    let _ = writeln!(
        s,
        "- \"PD+ ... average lightly larger than PD with compensation\": {} (PD+ {:.4} vs {:.4}).",
        verdict(close && pdp.0.mean > pdc.0.mean),
        pdp.0.mean,
        pdc.0.mean
    );
    let repeatable = pdp.0.sd < pdc.0.sd && pdp.0.sd < id.0.sd;
    let _ = writeln!(
        s,
        "- \"PD+ control had better repeatability\" (smallest spread): {} (sd {:.2e} PD+, {:.2e} PD with compensation, {:.2e} inverse dynamics).",
        verdict(repeatable),
        pdp.0.sd,
        pdc.0.sd,
        id.0.sd
    );
    let worst = v.id_worst;
    let _ = writeln!(
        s,
        "- \"inverse dynamics ... presented the worst L2 average\": {} ({:.4}).",
        verdict(worst),
        id.0.mean
    );
    max_errors(&mut s, &get);
    let _ = writeln!(
        s,
        "\n## What explains the differences\n\n\
         The emulator's controllers use the plant's exact model: inverse dynamics cancels the dynamics exactly, so the \
         paper's explanation of its poor result (\"less robust to parameter uncertainty ... imperfect cancellation\") has \
         nothing to act on here. Give the controller a model error (`[controller.model_error]` in a scenario) to study \
         that. The remaining error is the discrete implementation: the backward difference estimates the velocity at \
         t_k - h/2, a lag of h/2 = 1.25 ms on a trajectory accelerating up to 39.7 rad/s^2: h/2 qd'' has an RMS of 0.041 rad/s over the trial, most \
         of every L2 above; unmodelled Coulomb friction comes second (turning it off changes the true L2 by less than 1 %, \
         see `hilbench sim --coulomb 0,0`). The real arm had more: static friction that depends on position, sensor \
         noise, motor ripple, a DSP whose compute took part of the period. So the emulator's errors are smaller than the \
         paper's, and its spread between runs is only what the sub-count start and the friction level make of it.\n"
    );
    s
}

/// Figures 5-7 (the first run's errors) and 8 (L2 bars) of a reproduction, named with
/// `suffix` ("" for the paper's scenario) and titled with `under`.
fn figures(r: &Reproduction, runs: u64, out: &std::path::Path, suffix: &str, under: &str) -> anyhow::Result<()> {
    for (fig, (law, tr)) in (5..).zip(&r.traces) {
        let name = format!("figure{fig}_{}{suffix}", law.name());
        hil_monitor::plot::error_figure(
            tr,
            &format!("Figure {fig}: joint velocity errors, {} (run 1){under}", law.name()),
            &out.join(format!("{name}.png")),
            &out.join(format!("{name}.svg")),
        )?;
    }
    let bars: Vec<(String, L2Stats)> = r
        .runs
        .iter()
        .map(|(law, ss)| {
            (law.name().to_owned(), L2Stats::of(&ss.iter().map(|s| s.tracking.l2_true_rad_s).collect::<Vec<_>>()))
        })
        .collect();
    hil_monitor::plot::l2_bars(
        &bars,
        runs,
        &out.join(format!("figure8_l2{suffix}.png")),
        &out.join(format!("figure8_l2{suffix}.svg")),
    )
}

/// Runs the reproduction and the study, and writes figures 5-8 and report.md into `out`.
pub fn paper(args: &PaperArgs) -> anyhow::Result<PathBuf> {
    if !(1..=1000).contains(&args.runs) {
        return Err(hil_common::exit::BadInput(format!("--runs: must be in 1..=1000, got {}", args.runs)).into());
    }
    if args.jobs == Some(0) {
        return Err(hil_common::exit::BadInput("--jobs: must be at least 1, got 0".into()).into());
    }
    hil_common::run_folder::create_folder(&args.out)?;
    let r = reproduce(args.runs, args.seed);
    figures(&r, args.runs, &args.out, "", "")?;
    let mut md = report(&r);
    if !args.no_study {
        md += &run_study(args)?;
    }
    let path = args.out.join("report.md");
    std::fs::write(&path, md).with_context(|| format!("writing {}", path.display()))?;
    Ok(path)
}

/// The study: the single effects, then their combinations, with a progress bar; the
/// figures of the first effect set that gives the paper's ranking.
fn run_study(args: &PaperArgs) -> anyhow::Result<String> {
    let jobs = args.jobs.unwrap_or_else(|| std::thread::available_parallelism().map(|n| n.get()).unwrap_or(1));
    let singles_sets = study::candidates();
    let per_line = 3 * args.runs;
    let bar = indicatif::ProgressBar::new(singles_sets.len() as u64 * per_line);
    bar.set_style(
        indicatif::ProgressStyle::with_template("study {bar:40} {pos}/{len} trials, {elapsed} elapsed, ETA {eta}")
            .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
    );
    let tick = || bar.inc(1);
    let singles = study::run_lines(&singles_sets, args.runs, args.seed, jobs, &tick);
    let combo_sets = study::combinations(&singles);
    bar.inc_length(combo_sets.len() as u64 * per_line);
    let combos = study::run_lines(&combo_sets, args.runs, args.seed, jobs, &tick);
    bar.finish_and_clear();
    if hil_common::lifecycle::stop_requested() {
        return Err(hil_common::session::SessionError::Interrupted).context("paper study stopped");
    }
    let mut md = study::report(&singles, &combos, args.runs);
    let first = singles.iter().filter(|l| !l.changes.is_empty()).chain(&combos).find(|l| l.verdict.ranking());
    if let Some(l) = first {
        let r = reproduce_under(args.runs, args.seed, &l.changes);
        figures(&r, args.runs, &args.out, "_study", &format!(", under {}", l.name()))?;
        let _ = writeln!(
            md,
            "\nFigures 5-8 under \"{}\" (the first effect set above that gives the ranking) are `figure5_inverse-dynamics_study.png` \
             to `figure8_l2_study.png`, beside the paper's scenario's.",
            l.name()
        );
    }
    Ok(md)
}
