//! `hilbench analyze --timing RUN_DIR`: a run's recorded timing as an analysable
//! artefact. The ages of its commands (in whole ticks, from each sample's instant to the
//! first arrival of its answer) make the delay distribution that the analysis's
//! jump-linear model takes from the link models otherwise; beside each law's predicted
//! cost, its measured L2 under that same timing (its rerun).

use super::{Recorded, Reproduction, counterfactual, reproduce_run, with_controller};
use hil_analysis::cost::TickDelays;
use hil_common::scenario::Law;
use hil_common::wire::BoardInput;

/// The command delays of a run in whole ticks: p[j] = the share of its samples whose
/// answer first arrived j ticks after the sample (rounded up, as a `next-tick` board
/// applies it); samples never answered, or whose answers the links lost, are the rest.
pub fn recorded_delays(rec: &Recorded, max_ticks: usize) -> TickDelays {
    let grid = rec.scenario.timing.grid();
    let h = grid.period_ns;
    let samples = f64::from(rec.horizon + 1);
    let mut p = vec![0.0; max_ticks + 1];
    let mut seen = std::collections::BTreeSet::new();
    for i in &rec.inputs {
        if let BoardInput::Command { command, copies, arrival_ns, .. } = i {
            let Some(first) = arrival_ns.iter().take(usize::from(*copies)).min() else { continue };
            if command.tick > rec.horizon || !seen.insert(command.tick) {
                continue;
            }
            let ticks = first.saturating_sub(grid.t_ns(command.tick)).div_ceil(h) as usize;
            if ticks <= max_ticks {
                p[ticks] += 1.0 / samples;
            }
        }
    }
    TickDelays { p }
}

#[derive(Debug, serde::Serialize)]
pub struct LawTiming {
    pub law: String,
    /// sqrt(J) of the jump-linear model under the recorded delays (rad/s); None: not
    /// mean-square stable.
    pub expected_rms_rad_s: Option<f64>,
    pub mean_square_stable: bool,
    /// The stationary probability that the command in force is older than one tick.
    pub p_age_over_1: f64,
    /// L2_T of this law rerun under the run's timing (rad/s).
    pub rerun_l2_true_rad_s: f64,
    pub rerun_outcome: String,
}

#[derive(Debug, serde::Serialize)]
pub struct TimingAnalysis {
    pub run: String,
    pub law_of_the_run: String,
    /// P(delay = j ticks), j = 0, 1, ...
    pub delay_ticks_p: Vec<f64>,
    /// The share of samples with no answer in time (lost, stale, or older than the cap).
    pub p_never: f64,
    pub measured_l2_true_rad_s: f64,
    pub reproduced: bool,
    pub laws: Vec<LawTiming>,
}

/// The timing of the run at `dir`, each law's predicted cost under it and its rerun.
pub fn analyze_timing(dir: &std::path::Path) -> anyhow::Result<TimingAnalysis> {
    let Reproduction { rec, base, reproduced, .. } = reproduce_run(dir)?;
    let rec = &rec;
    let s = &rec.scenario;
    // a run that answered no sample has no timing: "MS-stable NO" from one unanswered
    // sample would be a verdict of nothing
    let delivered =
        rec.inputs.iter().any(|i| matches!(i, hil_common::wire::BoardInput::Command { copies, .. } if *copies > 0));
    if !delivered {
        return Err(hil_common::exit::BadInput(format!(
            "{}: nothing to analyse: the run ended at tick {} before any command reached the plant",
            dir.display(),
            base.last_tick
        ))
        .into());
    }
    let cap = hil_analysis::report::age_cap(s);
    let d = recorded_delays(rec, cap + 4);
    let laws = Law::ALL
        .iter()
        .enumerate()
        .map(|(k, law)| {
            if s.joints() > 2 {
                eprintln!(
                    "analyze --timing: law {} of {} ({}), the {}-joint loop",
                    k + 1,
                    Law::ALL.len(),
                    law.name(),
                    s.joints()
                );
            }
            let sl = with_controller(s, Some(*law), None);
            let jc = hil_analysis::report::measured_delay_cost(&sl, *law, &d)?;
            let r = if *law == s.controller.law { base.clone() } else { counterfactual(rec, &base, &sl)? };
            Ok(LawTiming {
                law: law.name().into(),
                expected_rms_rad_s: jc.j.map(f64::sqrt),
                mean_square_stable: jc.j.is_some(),
                p_age_over_1: jc.p_older,
                rerun_l2_true_rad_s: r.summary.tracking.l2_true_rad_s,
                rerun_outcome: r.summary.outcome.to_string(),
            })
        })
        .collect::<anyhow::Result<_>>()?;
    Ok(TimingAnalysis {
        run: dir.display().to_string(),
        law_of_the_run: s.controller.law.name().into(),
        p_never: (1.0 - d.p.iter().sum::<f64>()).max(0.0),
        delay_ticks_p: d.p,
        measured_l2_true_rad_s: base.summary.tracking.l2_true_rad_s,
        reproduced,
        laws,
    })
}

impl TimingAnalysis {
    pub fn to_text(&self) -> String {
        let mut t = format!(
            "timing of {} (run with {}): command delay in ticks (sample to first arrival)\n",
            self.run, self.law_of_the_run
        );
        for (j, p) in self.delay_ticks_p.iter().enumerate() {
            if *p > 0.0 {
                t += &format!("  {j} ticks: {:6.2} %\n", 100.0 * p);
            }
        }
        t += &format!("  never (lost, stale or later): {:.2} %\n", 100.0 * self.p_never);
        t += &format!(
            "measured L2_T of the run: {:.6} rad/s{}\n\n",
            self.measured_l2_true_rad_s,
            if self.reproduced { " (its rerun reproduces it exactly)" } else { " (its rerun does NOT reproduce it)" }
        );
        t += &format!(
            "  {:<18} {:>20} {:>10} {:>12} {:>16}\n",
            "law", "expected RMS (rad/s)", "MS-stable", "P(age > 1)", "rerun L2_T"
        );
        for l in &self.laws {
            t += &format!(
                "  {:<18} {:>20} {:>10} {:>12.4} {:>16.6}{}\n",
                l.law,
                l.expected_rms_rad_s.map_or("-".into(), |x| format!("{x:.6}")),
                if l.mean_square_stable { "yes" } else { "NO" },
                l.p_age_over_1,
                l.rerun_l2_true_rad_s,
                if l.rerun_outcome == "complete" { String::new() } else { format!("  ({})", l.rerun_outcome) }
            );
        }
        t
    }
}
