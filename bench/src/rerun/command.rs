//! `hilbench rerun RUN_DIR`: the command line, what it prints and its exit code.

use super::{Commands, Recorded, Reproduction, Rerun, counterfactual, reproduce_run};
use hil_common::exit::{BadInput, EXIT_ABORTED};
use hil_common::report;
use hil_common::run_folder::{RunFolder, write_atomic};
use hil_common::scenario::{Arith, Law, Scenario, VelocitySource};
use std::path::{Path, PathBuf};
use std::process::ExitCode;

/// `--controller`: one law, or each of the three.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LawChoice {
    One(Law),
    All,
}

fn law_choice(s: &str) -> Result<LawChoice, String> {
    if s == "all" {
        return Ok(LawChoice::All);
    }
    <Law as clap::ValueEnum>::from_str(s, false)
        .map(LawChoice::One)
        .map_err(|_| format!("expected inverse-dynamics, pd-compensation, pd-plus or all, got `{s}`"))
}

#[derive(Debug, clap::Args)]
pub struct RerunArgs {
    /// The run folder (or its run.mcap) of a `hilbench run`.
    #[arg(value_name = "RUN_DIR")]
    pub run: PathBuf,
    /// Another law under the run's recorded timing (the counterfactual); `all`: each of
    /// the three, in a table.
    #[arg(long, value_name = "LAW", value_parser = law_choice)]
    pub controller: Option<LawChoice>,
    /// A scenario file whose [controller] section (gains, model error, velocity,
    /// arithmetic, law) replaces the run's; nothing else of it is used (the rest is the
    /// run's: its timing is the point).
    #[arg(long, value_name = "FILE")]
    pub scenario: Option<PathBuf>,
    /// Velocity the controller uses.
    #[arg(long, value_enum)]
    pub velocity: Option<VelocitySource>,
    /// The controller's arithmetic.
    #[arg(long, value_enum)]
    pub arith: Option<Arith>,
    /// Print only the result object (JSON) on stdout.
    #[arg(long)]
    pub json: bool,
    /// Write the rerun as a run folder here (summary.json, run.mcap, figures); with
    /// `--controller all`, one folder per law under it.
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
    /// Replace another run's files in the --out folder.
    #[arg(long)]
    pub overwrite: bool,
}

impl RerunArgs {
    /// The controller sections to rerun with: none (reproduce), one, or three.
    fn scenarios(&self, run: &Scenario) -> anyhow::Result<Vec<Scenario>> {
        // only F's [controller] counts, so it is read against the run's arm (its per-joint
        // kv, ki one value per joint of the run's arm), not the arm F would give
        let from = match &self.scenario {
            Some(p) => Some(controller_of(p, run)?),
            None => None,
        };
        let mut base = super::with_controller(run, None, from.as_ref());
        if let Some(v) = self.velocity {
            base.controller.velocity = v;
        }
        if let Some(a) = self.arith {
            base.controller.arith = a;
        }
        let out: Vec<Scenario> = match self.controller {
            None => vec![base],
            Some(LawChoice::One(l)) => vec![super::with_controller(&base, Some(l), None)],
            Some(LawChoice::All) => Law::ALL.iter().map(|l| super::with_controller(&base, Some(*l), None)).collect(),
        };
        for s in &out {
            s.validate().map_err(|e| BadInput(format!("the rerun's controller: {e}")))?;
        }
        Ok(out)
    }
}

/// The run's scenario with the `[controller]` section of the scenario file at `path`.
fn controller_of(path: &Path, run: &Scenario) -> anyhow::Result<Scenario> {
    let bad = |why: String| BadInput(format!("--scenario {}: {why}", path.display()));
    let text = Scenario::read_text(path).map_err(|e| bad(e.to_string()))?;
    let mut s = run.clone();
    s.controller = Scenario::controller_from_toml(&text).map_err(|e| bad(e.to_string()))?;
    Ok(s)
}

/// The result of a rerun, as `--json` prints it.
#[derive(Debug, serde::Serialize)]
struct Report<'a> {
    run: String,
    mode: &'static str,
    /// The reproduction of the run itself (whatever else was asked).
    reproduced: bool,
    commands: Commands,
    ticks: u32,
    partial: Option<&'a str>,
    first_difference: Option<super::Difference>,
    missing_statuses: u64,
    recorded_summary: &'a serde_json::Value,
    /// The reproduction's summary, or the counterfactuals' (one per law).
    summary: Option<serde_json::Value>,
    laws: Vec<LawResult>,
}

#[derive(Debug, serde::Serialize)]
struct LawResult {
    controller: String,
    summary: serde_json::Value,
}

pub fn rerun_command(args: &RerunArgs) -> anyhow::Result<ExitCode> {
    let Reproduction { rec, recorded_summary: recorded, base, first_difference: first, reproduced } =
        reproduce_run(&args.run)?;
    let scenarios = args.scenarios(&rec.scenario)?;
    let changed = scenarios.len() > 1 || scenarios[0].controller != rec.scenario.controller;
    let reruns: Vec<(Scenario, Rerun)> = if changed {
        scenarios.into_iter().map(|s| counterfactual(&rec, &base, &s).map(|r| (s, r))).collect::<anyhow::Result<_>>()?
    } else {
        vec![(rec.scenario.clone(), base.clone())]
    };
    let report = Report {
        run: args.run.display().to_string(),
        mode: if changed { "counterfactual" } else { "reproduce" },
        reproduced,
        commands: base.commands,
        ticks: base.last_tick + 1,
        partial: rec.partial.as_deref(),
        first_difference: first,
        missing_statuses: base.missing_statuses,
        recorded_summary: &recorded,
        summary: (reruns.len() == 1).then(|| serde_json::to_value(&reruns[0].1.summary)).transpose()?,
        laws: reruns
            .iter()
            .map(|(s, r)| {
                Ok(LawResult { controller: s.controller.law.name().into(), summary: serde_json::to_value(&r.summary)? })
            })
            .collect::<anyhow::Result<_>>()?,
    };
    if let Some(out) = &args.out {
        // the source folder is the evidence: never overwritten by its own rerun
        let source = if args.run.is_dir() {
            args.run.clone()
        } else {
            args.run.parent().map(Path::to_path_buf).unwrap_or_default()
        };
        let same = |a: &Path, b: &Path| matches!((a.canonicalize(), b.canonicalize()), (Ok(x), Ok(y)) if x == y);
        if same(out, &source) {
            return Err(hil_common::exit::BadInput(format!(
                "--out {}: that is the run being rerun ({}); give another folder",
                out.display(),
                source.display()
            ))
            .into());
        }
        match reruns.as_slice() {
            [(s, r)] => write_folder(out, args.overwrite, s, r)?,
            many => {
                for (s, r) in many {
                    write_folder(&out.join(s.controller.law.name()), args.overwrite, s, r)?;
                }
            }
        }
    }
    crate::stdout::print_result(args.json, &report, |_| text(&rec, &report, &reruns, &base))?;
    Ok(if reproduced { ExitCode::SUCCESS } else { ExitCode::from(EXIT_ABORTED) })
}

/// What a person reads.
fn text(rec: &Recorded, report: &Report, reruns: &[(Scenario, Rerun)], base: &Rerun) -> String {
    let s = &rec.scenario;
    let mut t = format!(
        "rerun of {} ({}, {}, {} ticks recorded), in lockstep under its recorded timing\n",
        report.run,
        base.summary.clock,
        s.controller.law.name(),
        rec.horizon + 1
    );
    if base.commands == Commands::Recorded {
        t += &match &rec.controller_command {
            Some(c) => format!("the run's controller was not the bench's own ({c}): its recorded commands replayed\n"),
            // no controller named: the bench's law, recomputed, differed from the first command
            None => format!(
                "the bench's {} does not give the recorded commands from the first: the run's controller was not \
                 the bench's own, or the recording's scenario (its arm, {}, as the recording holds it) is not the one \
                 it ran (edited?); its recorded commands replayed\n",
                s.controller.law.name(),
                s.arm.describe()
            ),
        };
    }
    match (&rec.partial, &report.first_difference, base.missing_statuses) {
        (Some(why), None, 0) => {
            t += &format!("reproduced exactly up to tick {} only: {why}\n", rec.horizon);
        }
        (_, Some(d), _) => t += &format!("NOT reproduced: first difference at {d}\n"),
        (_, None, m) if m > 0 => t += &format!("NOT reproduced: the recording lacks {m} statuses of the ticks rerun\n"),
        _ => {
            t += &format!(
                "reproduced exactly: {} ticks (every status bit for bit, {} commands {}, the summary identical)\n",
                report.ticks,
                rec.answered().len(),
                match base.commands {
                    Commands::Recomputed => "recomputed bit for bit",
                    Commands::Recorded => "replayed",
                }
            );
        }
    }
    if report.mode == "counterfactual" {
        t += "\nwhat each controller would have done under this run's timing:\n";
        t += &format!(
            "  {:<22} {:>12} {:>14} {:>22}  outcome\n",
            "controller", "L2_T true", "L2_T measured", "max |e| (rad/s)"
        );
        let row = |name: &str, sm: &hil_common::metrics::Summary| {
            let tr = &sm.tracking;
            // every joint's, however many (one, two or eight)
            let max_e: Vec<String> = tr.max_abs_error_true_rad_s.iter().map(|e| format!("{e:.4}")).collect();
            format!(
                "  {:<22} {:>12.6} {:>14} {:>22}  {}\n",
                name,
                tr.l2_true_rad_s,
                if tr.l2_measured_rad_s.is_nan() {
                    "not measured".into()
                } else {
                    format!("{:.6}", tr.l2_measured_rad_s)
                },
                max_e.join(", "),
                sm.outcome
            )
        };
        t += &row(&format!("{} (the run)", s.controller.law.name()), &base.summary);
        for (sc, r) in reruns {
            t += &row(sc.controller.law.name(), &r.summary);
        }
    } else {
        t += &base.summary.to_text();
    }
    t
}

/// A run folder of the rerun: summary.json, run.mcap, figures.
fn write_folder(out: &Path, overwrite: bool, s: &Scenario, r: &Rerun) -> anyhow::Result<()> {
    let _folder = RunFolder::claim(out, overwrite)?;
    let mut recorder = hil_monitor::recording::Recorder::create(&out.join(hil_monitor::recording::MCAP_FILE), s)?;
    let grid = s.timing.grid();
    for record in &r.records {
        let tick = match record {
            hil_monitor::collector::Record::Status(st) => st.tick,
            hil_monitor::collector::Record::Trace(tr) => tr.tick,
            hil_monitor::collector::Record::Input(i) => i.board_tick(),
            _ => r.last_tick,
        };
        recorder.record(record, grid.t_ns(tick))?;
    }
    recorder.finish(None, grid.t_ns(r.last_tick))?;
    let json = serde_json::to_string_pretty(&r.summary)?;
    write_atomic(&out.join(hil_monitor::process::SUMMARY_FILE), json.as_bytes())?;
    hil_monitor::process::write_figures(&r.collector, &r.summary, out)?;
    report!("hilbench rerun: wrote {}", out.display());
    Ok(())
}
