//! The figure-8 study: which unmodelled effect of the real bench gives the paper's
//! ranking of the three controllers, and which never does.
//!
//! Each candidate effect changes the paper's scenario in one way (or several, for a
//! combination); the three controllers with the paper's gains run 10 times each under
//! it (the runs vary as `hilbench paper`'s do: start within one count, Coulomb level
//! +-10 %). The candidate values are fixed here, before any run, from what the real
//! board and arm could plausibly have had: the DSP's compute time over the period, the
//! model's parameters off by 10 and 20 %, the friction levels +-50 % and a static level,
//! the encoders 4x either way, a 12- or 16-bit DAC, single precision. Nothing is tuned
//! to the paper's numbers; the combinations are built from the single effects that moved
//! the ranking, by a fixed rule ([`combinations`]).

use super::{PAPER_MAX_ERROR_PCT, run_scenario};
use hil_common::metrics::Summary;
use hil_common::scenario::{Actuation, Arith, Law, Scenario};
use hil_monitor::plot::L2Stats;
use std::fmt::Write;
use std::sync::Mutex;

/// One change to the paper's scenario.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Change {
    /// Compute time c (us), applied on arrival (the DAC written when the result is ready).
    ComputeOnArrival(f64),
    /// Compute time c (us), the DAC written at the next interrupt (one tick).
    ComputeNextTick(f64),
    /// The controller's model off by a relative error in one parameter.
    ModelError(Param, f64),
    /// The Coulomb friction level scaled.
    Coulomb(f64),
    /// A static friction level of this multiple of the Coulomb level (Stribeck curve).
    Stiction(f64),
    /// The encoders' resolution scaled (0.25: 4x coarser).
    Encoder(f64),
    /// A DAC of this many bits.
    Dac(u32),
    /// Single-precision arithmetic in the controller.
    F32,
}

/// A model parameter of the controller.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Param {
    M2,
    I2,
    Lc2,
    Viscous,
    /// m2, I2, lc2 and the viscous coefficients together.
    All,
}

impl Change {
    pub fn apply(&self, s: &mut Scenario) {
        match *self {
            Change::ComputeOnArrival(c) => {
                s.timing.compute_time_us = c;
                s.timing.actuation = Actuation::OnArrival;
            }
            Change::ComputeNextTick(c) => {
                s.timing.compute_time_us = c;
                s.timing.actuation = Actuation::NextTick;
            }
            Change::ModelError(p, e) => {
                let me = &mut s.controller.model_error;
                if matches!(p, Param::M2 | Param::All) {
                    me.m2_kg = e;
                }
                if matches!(p, Param::I2 | Param::All) {
                    me.i2_kgm2 = e;
                }
                if matches!(p, Param::Lc2 | Param::All) {
                    me.lc2_m = e;
                }
                if matches!(p, Param::Viscous | Param::All) {
                    me.b1_nms = e;
                    me.b2_nms = e;
                }
            }
            Change::Coulomb(k) => s.friction.coulomb_nm = s.friction.coulomb_nm.map(|f| f * k),
            Change::Stiction(k) => s.friction.static_nm = Some(s.friction.coulomb_nm.map(|f| f * k)),
            Change::Encoder(k) => s.sensor.encoder_counts = s.sensor.encoder_counts.map(|n| (n as f64 * k) as i64),
            Change::Dac(b) => s.actuator.dac_bits = b,
            Change::F32 => s.controller.arith = Arith::F32,
        }
    }

    pub fn describe(&self) -> String {
        let pct = |e: f64| format!("{:+.0} %", e * 100.0);
        match *self {
            Change::ComputeOnArrival(c) => format!("compute {c} us, on arrival"),
            Change::ComputeNextTick(c) => format!("compute {c} us, DAC at the next tick"),
            Change::ModelError(p, e) => format!(
                "model {} {}",
                match p {
                    Param::M2 => "m2",
                    Param::I2 => "I2",
                    Param::Lc2 => "lc2",
                    Param::Viscous => "b1, b2",
                    Param::All => "m2, I2, lc2, b",
                },
                pct(e)
            ),
            Change::Coulomb(k) => format!("Coulomb x {k}"),
            Change::Stiction(k) => format!("static friction {k} x Coulomb"),
            Change::Encoder(k) => format!("encoder x {k}"),
            Change::Dac(b) => format!("DAC {b} bits"),
            Change::F32 => "f32 arithmetic".into(),
        }
    }
}

/// The single effects, chosen before the runs (see the module's doc).
pub fn candidates() -> Vec<Vec<Change>> {
    let mut v: Vec<Vec<Change>> = vec![vec![]];
    for c in [50.0, 500.0, 1250.0, 2000.0, 2500.0] {
        v.push(vec![Change::ComputeOnArrival(c)]);
    }
    v.push(vec![Change::ComputeNextTick(50.0)]);
    for p in [Param::M2, Param::I2, Param::Lc2, Param::Viscous, Param::All] {
        for e in [-0.2, -0.1, 0.1, 0.2] {
            v.push(vec![Change::ModelError(p, e)]);
        }
    }
    v.extend([0.5, 1.5].map(|k| vec![Change::Coulomb(k)]));
    v.extend([1.5, 2.0].map(|k| vec![Change::Stiction(k)]));
    v.extend([0.25, 4.0].map(|k| vec![Change::Encoder(k)]));
    v.extend([12, 16].map(|b| vec![Change::Dac(b)]));
    v.push(vec![Change::F32]);
    v
}

/// What the paper says of figure 8, checked on one line's runs.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Verdict {
    /// "PD with compensation had the best performance": the smallest mean L2.
    pub pdc_best: bool,
    /// "PD+ ... average lightly larger than PD with compensation" (above it, within
    /// 25 %) "and better repeatability" (the smallest spread of the three).
    pub pdp_lightly_larger_and_repeatable: bool,
    /// "inverse dynamics ... presented the worst L2 average".
    pub id_worst: bool,
}

impl Verdict {
    /// The ranking: PD with compensation best and inverse dynamics worst.
    pub fn ranking(&self) -> bool {
        self.pdc_best && self.id_worst
    }

    pub fn all(&self) -> bool {
        self.ranking() && self.pdp_lightly_larger_and_repeatable
    }
}

/// One line of the study: an effect (set) and the three controllers' runs under it.
#[derive(Debug, Clone)]
pub struct Line {
    pub changes: Vec<Change>,
    /// Per law: L2 statistics and the mean max errors (% of max |qd'|, joints 1, 2).
    pub laws: Vec<(Law, L2Stats, [f64; 2])>,
    pub verdict: Verdict,
}

impl Line {
    pub fn name(&self) -> String {
        if self.changes.is_empty() {
            "none (the paper's scenario)".into()
        } else {
            self.changes.iter().map(Change::describe).collect::<Vec<_>>().join(" + ")
        }
    }

    pub fn get(&self, law: Law) -> (L2Stats, [f64; 2]) {
        self.laws.iter().find(|(l, _, _)| *l == law).map(|x| (x.1, x.2)).unwrap_or((L2Stats::of(&[f64::NAN]), [0.0; 2]))
    }

    /// The paper's max errors reached for `law` (within a factor 1.5 on each joint).
    pub fn reaches_paper_max_errors(&self, law: Law) -> Option<bool> {
        let (_, paper) = PAPER_MAX_ERROR_PCT.iter().find(|(l, _)| *l == law)?;
        Some(super::near_paper_max_errors(self.get(law).1, *paper))
    }
}

/// The verdict of three laws' statistics.
pub fn verdict(laws: &[(Law, L2Stats, [f64; 2])]) -> Verdict {
    let get = |law: Law| laws.iter().find(|(l, _, _)| *l == law).map(|x| x.1).unwrap_or(L2Stats::of(&[f64::NAN]));
    let (id, pdc, pdp) = (get(Law::InverseDynamics), get(Law::PdCompensation), get(Law::PdPlus));
    Verdict {
        pdc_best: pdc.mean < pdp.mean && pdc.mean < id.mean,
        pdp_lightly_larger_and_repeatable: pdp.mean > pdc.mean
            && pdp.mean < 1.25 * pdc.mean
            && pdp.sd < pdc.sd
            && pdp.sd < id.sd,
        id_worst: id.mean > pdc.mean && id.mean > pdp.mean,
    }
}

/// The scenario of run `seed` of `law` under `changes`.
pub fn scenario(law: Law, seed: u64, changes: &[Change]) -> Scenario {
    let mut s = run_scenario(law, seed);
    for c in changes {
        c.apply(&mut s);
    }
    s
}

/// Runs the lines (each: 3 laws x `runs`), `jobs` at a time, `tick` after each trial.
pub fn run_lines(sets: &[Vec<Change>], runs: u64, first_seed: u64, jobs: usize, tick: &(dyn Fn() + Sync)) -> Vec<Line> {
    let work: Vec<(usize, Law, u64)> = sets
        .iter()
        .enumerate()
        .flat_map(|(i, _)| Law::ALL.into_iter().flat_map(move |l| (0..runs).map(move |r| (i, l, r))))
        .collect();
    let results: Mutex<Vec<(usize, Law, u64, Summary)>> = Mutex::new(Vec::with_capacity(work.len()));
    let next = Mutex::new(work.iter());
    std::thread::scope(|scope| {
        for _ in 0..jobs.max(1) {
            scope.spawn(|| {
                loop {
                    if hil_common::lifecycle::stop_requested() {
                        break;
                    }
                    let Some(&(i, law, r)) = next.lock().ok().and_then(|mut n| n.next()) else { break };
                    let s = crate::trial::run(&scenario(law, first_seed + r, &sets[i]));
                    if let Ok(mut v) = results.lock() {
                        v.push((i, law, r, s));
                    }
                    tick();
                }
            });
        }
    });
    let results = results.into_inner().unwrap_or_default();
    sets.iter()
        .enumerate()
        .map(|(i, changes)| {
            let laws: Vec<(Law, L2Stats, [f64; 2])> = Law::ALL
                .into_iter()
                .map(|law| {
                    let mut mine: Vec<&(usize, Law, u64, Summary)> =
                        results.iter().filter(|x| x.0 == i && x.1 == law).collect();
                    mine.sort_by_key(|x| x.2);
                    let l2: Vec<f64> = mine.iter().map(|x| x.3.tracking.l2_true_rad_s).collect();
                    let n = mine.len().max(1) as f64;
                    let pct = [0, 1].map(|j| mine.iter().map(|x| x.3.tracking.max_error_pct[j]).sum::<f64>() / n);
                    (law, L2Stats::of(&l2), pct)
                })
                .collect();
            Line { changes: changes.clone(), verdict: verdict(&laws), laws }
        })
        .collect()
}

/// The combinations tried after the single effects: every pair of the single effects
/// that moved the ranking towards the paper's (PD with compensation best, or inverse
/// dynamics worst, where the paper's scenario has neither), at most `MAX_PAIRS`, and all
/// of them together.
pub fn combinations(singles: &[Line]) -> Vec<Vec<Change>> {
    let movers: Vec<&Line> =
        singles.iter().filter(|l| !l.changes.is_empty() && (l.verdict.pdc_best || l.verdict.id_worst)).collect();
    let mut out = Vec::new();
    // one value per kind of change: two compute times (or two model errors) do not add
    let kind = |c: &Change| match c {
        Change::ComputeOnArrival(_) | Change::ComputeNextTick(_) => 0,
        Change::ModelError(..) => 1,
        Change::Coulomb(_) => 2,
        Change::Stiction(_) => 3,
        Change::Encoder(_) => 4,
        Change::Dac(_) => 5,
        Change::F32 => 6,
    };
    for (i, a) in movers.iter().enumerate() {
        for b in &movers[i + 1..] {
            let same_kind = a.changes.iter().any(|x| b.changes.iter().any(|y| kind(x) == kind(y)));
            if !same_kind && out.len() < MAX_PAIRS {
                out.push([a.changes.clone(), b.changes.clone()].concat());
            }
        }
    }
    out
}

/// Largest number of pairs tried.
pub const MAX_PAIRS: usize = 24;

/// The study's section of report.md.
pub fn report(singles: &[Line], combos: &[Line], runs: u64) -> String {
    let mut s = String::new();
    let _ = writeln!(s, "## Figure 8 under the real bench's unmodelled effects\n");
    let _ = writeln!(
        s,
        "Each line: the three controllers with the paper's gains, {runs} runs each (the runs vary as above), under one \
         candidate effect or a combination. The candidate values were fixed before any run from what the real board and \
         arm could plausibly have had (the DSP's compute time up to a whole period, the model's parameters off by 10 and \
         20 %, friction +-50 % and a static level of 1.5 and 2 times the Coulomb level, encoders 4x coarser or finer, a \
         12- or 16-bit DAC, single precision); the combinations are every pair of the single effects that moved the \
         ranking towards the paper's (at most {MAX_PAIRS}), a fixed rule. Nothing is tuned to the paper's numbers. L2_T \
         in rad/s, mean +- sd; max errors in % of max |qd'| (joint 1 / joint 2).\n"
    );
    let _ = writeln!(
        s,
        "| effect | inverse dynamics | PD with compensation | PD+ | max errors ID | max errors PDC | PDC best | PD+ lightly larger, smallest spread | ID worst |"
    );
    let _ = writeln!(s, "|---|---|---|---|---|---|---|---|---|");
    let yes = |b: bool| if b { "yes" } else { "no" };
    for l in singles.iter().chain(combos) {
        let cell = |law: Law| {
            let (st, _) = l.get(law);
            format!("{:.4} +- {:.4}", st.mean, st.sd)
        };
        let pct = |law: Law| {
            let (_, p) = l.get(law);
            format!("{:.1} / {:.1}", p[0], p[1])
        };
        let _ = writeln!(
            s,
            "| {} | {} | {} | {} | {} | {} | {} | {} | {} |",
            l.name(),
            cell(Law::InverseDynamics),
            cell(Law::PdCompensation),
            cell(Law::PdPlus),
            pct(Law::InverseDynamics),
            pct(Law::PdCompensation),
            yes(l.verdict.pdc_best),
            yes(l.verdict.pdp_lightly_larger_and_repeatable),
            yes(l.verdict.id_worst)
        );
    }
    findings(&mut s, singles, combos);
    s
}

/// The findings of report.md, computed from the lines.
fn findings(s: &mut String, singles: &[Line], combos: &[Line]) {
    let _ = writeln!(s, "\n### Findings (computed from the runs above)\n");
    let all: Vec<&Line> = singles.iter().chain(combos).collect();
    let ranking_singles: Vec<&Line> = singles.iter().filter(|l| !l.changes.is_empty() && l.verdict.ranking()).collect();
    let ranking_combos: Vec<&Line> = combos.iter().filter(|l| l.verdict.ranking()).collect();
    let names = |v: &[&Line]| v.iter().map(|l| format!("\"{}\"", l.name())).collect::<Vec<_>>().join(", ");
    if !ranking_singles.is_empty() {
        let _ = writeln!(
            s,
            "- The smallest set of effects that gives the paper's ranking (PD with compensation best, inverse dynamics \
             worst) is one effect: {}.",
            names(&ranking_singles)
        );
    } else if !ranking_combos.is_empty() {
        let _ = writeln!(
            s,
            "- No single effect gives the paper's ranking; the smallest sets that do are pairs: {}.",
            names(&ranking_combos)
        );
    } else {
        let _ = writeln!(
            s,
            "- No effect tried, alone or in the pairs above, gives the paper's ranking (PD with compensation best and \
             inverse dynamics worst)."
        );
    }
    let full: Vec<&Line> = all.iter().copied().filter(|l| !l.changes.is_empty() && l.verdict.all()).collect();
    let _ = writeln!(
        s,
        "- All three of the paper's statements (also PD+ lightly larger with the smallest spread) hold under: {}.",
        if full.is_empty() { "none of the effects tried".to_owned() } else { names(&full) }
    );
    for law in [Law::InverseDynamics, Law::PdCompensation] {
        let paper = PAPER_MAX_ERROR_PCT.iter().find(|(l, _)| *l == law).map(|x| x.1).unwrap_or([0.0; 2]);
        let reach: Vec<&Line> = all.iter().copied().filter(|l| l.reaches_paper_max_errors(law) == Some(true)).collect();
        let top = all
            .iter()
            .map(|l| (l.get(law).1, l.name()))
            .max_by(|a, b| a.0[0].total_cmp(&b.0[0]))
            .map(|(p, n)| format!("{:.1} % / {:.1} % under \"{n}\"", p[0], p[1]))
            .unwrap_or_default();
        let _ = writeln!(
            s,
            "- {}'s max errors of {} % / {} % in the paper (within a factor 1.5 on both joints): {} (the largest joint-1 error here: {top}).",
            law.name(),
            paper[0],
            paper[1],
            if reach.is_empty() {
                "reached under none of the effects tried".to_owned()
            } else {
                format!("reached under {}", names(&reach))
            }
        );
    }
    let _ = writeln!(
        s,
        "\nWhere no effect reaches the paper's errors, the model still lacks what the real arm had and this emulator \
         does not: position-dependent friction and cogging, sensor noise beyond quantisation, motor torque ripple and \
         amplifier dynamics, flexibility in the links and the drives, and a trajectory that exceeded the joints' \
         capabilities more than the printed bounds say."
    );
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_candidates_are_the_issue_s_and_change_what_they_say() {
        let c = candidates();
        assert_eq!(c[0], vec![]);
        assert!(c.len() >= 30);
        let base = scenario(Law::PdPlus, 0, &[]);
        let s = scenario(Law::PdPlus, 0, &[Change::ModelError(Param::All, 0.2), Change::Dac(12), Change::F32]);
        assert_eq!(s.controller.model_error.m2_kg, 0.2);
        assert_eq!(s.controller.model_error.b2_nms, 0.2);
        assert_eq!((s.actuator.dac_bits, s.controller.arith), (12, Arith::F32));
        assert_eq!(s.arm, base.arm);
        let st = scenario(Law::PdPlus, 0, &[Change::Stiction(1.5)]);
        assert_eq!(st.friction.static_nm.unwrap()[0], base.friction.coulomb_nm[0] * 1.5);
        assert!(s.validate().is_ok() && st.validate().is_ok());
    }

    #[test]
    fn the_verdict_follows_the_numbers() {
        let st = |m: f64, sd: f64| L2Stats { mean: m, sd, min: m - sd, max: m + sd };
        let paperlike = [
            (Law::InverseDynamics, st(0.3, 0.02), [0.0; 2]),
            (Law::PdCompensation, st(0.1, 0.02), [0.0; 2]),
            (Law::PdPlus, st(0.11, 0.01), [0.0; 2]),
        ];
        let v = verdict(&paperlike);
        assert!(v.all(), "{v:?}");
        let inverted = [
            (Law::InverseDynamics, st(0.05, 0.02), [0.0; 2]),
            (Law::PdCompensation, st(0.1, 0.02), [0.0; 2]),
            (Law::PdPlus, st(0.2, 0.03), [0.0; 2]),
        ];
        let v = verdict(&inverted);
        assert!(!v.pdc_best && !v.id_worst && !v.pdp_lightly_larger_and_repeatable, "{v:?}");
    }
}
