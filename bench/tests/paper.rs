//! `hilbench paper`: what varies between runs, the data behind the figures, the report.

use hil_common::scenario::{Law, Scenario};
use hilbench::experiments::paper::{FRICTION_SPREAD, report, reproduce, run_scenario};

#[test]
fn runs_vary_only_in_start_phase_and_friction_within_bounds() {
    let base = Scenario::default();
    for seed in 0..20 {
        let s = run_scenario(Law::PdPlus, seed);
        for i in 0..2 {
            let rel = s.friction.coulomb_nm[i] / base.friction.coulomb_nm[i] - 1.0;
            assert!(rel.abs() <= FRICTION_SPREAD, "{rel}");
            let lsb = std::f64::consts::TAU / base.sensor.encoder_counts[i] as f64;
            assert!((0.0..lsb).contains(&s.initial.q_rad[i]));
        }
        assert_eq!(s.gains(), Law::PdPlus.paper_gains());
        assert_eq!((s.timing.clone(), s.arm.clone()), (base.timing.clone(), base.arm.clone()));
    }
    assert_ne!(run_scenario(Law::PdPlus, 0).friction.coulomb_nm, run_scenario(Law::PdPlus, 1).friction.coulomb_nm);
}

#[test]
fn reproduction_series_and_report() {
    let r = reproduce(3, 0);
    assert_eq!(r.runs.len(), 3);
    for (law, ss) in &r.runs {
        assert_eq!(ss.len(), 3);
        let l2: Vec<f64> = ss.iter().map(|s| s.tracking.l2_true_rad_s).collect();
        assert!(l2[0] != l2[1] || l2[1] != l2[2], "{law:?}: runs do not vary");
    }
    for (law, tr) in &r.traces {
        assert_eq!(tr.len(), 4001, "{law:?}");
        // the series of figures 5-7 is the error whose RMS is the run's L2 (eq. 24)
        let sum: f64 = tr.iter().map(|t| t.error_true_rad_s[0].powi(2) + t.error_true_rad_s[1].powi(2)).sum();
        let l2 = (sum * 0.0025 / 10.0).sqrt();
        let first = &r.runs.iter().find(|(l, _)| l == law).unwrap().1[0];
        assert!((l2 - first.tracking.l2_true_rad_s).abs() < 1e-12, "{law:?}: {l2}");
    }
    let md = report(&r);
    for law in Law::ALL {
        assert!(md.contains(&format!("| {} |", law.name())), "{md}");
    }
    // each statement's verdict follows from the numbers of the runs, not from the text
    let mean = |law: Law| {
        let ss = &r.runs.iter().find(|(l, _)| *l == law).unwrap().1;
        ss.iter().map(|s| s.tracking.l2_true_rad_s).sum::<f64>() / ss.len() as f64
    };
    let (id, pdc, pdp) = (mean(Law::InverseDynamics), mean(Law::PdCompensation), mean(Law::PdPlus));
    let line = |start: &str| md.lines().find(|l| l.starts_with(start)).unwrap_or_else(|| panic!("no `{start}`: {md}"));
    let said = |start: &str| line(start).contains(": agrees");
    assert_eq!(said("- \"PD with compensation had the best performance\""), pdc < id && pdc < pdp, "{md}");
    assert_eq!(said("- \"inverse dynamics ... presented the worst"), id > pdc && id > pdp, "{md}");
    assert!(line("- \"PD with compensation had the best").contains(&format!("{pdc:.4}")), "{md}");
}

#[test]
fn paper_command_writes_figures_and_report() {
    let dir = std::env::temp_dir().join(format!("hilbench-paper-{}", std::process::id()));
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_hilbench"))
        .args(["paper", "--runs", "2", "--out"])
        .arg(&dir)
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    for f in [
        "figure5_inverse-dynamics.png",
        "figure6_pd-compensation.svg",
        "figure7_pd-plus.png",
        "figure8_l2.png",
        "report.md",
    ] {
        assert!(dir.join(f).metadata().map(|m| m.len() > 1000).unwrap_or(false), "{f}");
    }
    std::fs::remove_dir_all(&dir).ok();
}

/// The figure-8 study: its lines, its verdicts computed from the numbers, and one finding
/// that can fail: with one tick of delay (the DAC written at the next interrupt) PD with
/// compensation tracks better than inverse dynamics (measured: 0.046 against 0.052).
#[test]
fn the_study_lines_and_the_one_tick_finding() {
    use hilbench::experiments::paper::study::{Change, candidates, combinations, report, run_lines};
    let one_tick = vec![Change::ComputeNextTick(50.0)];
    assert!(candidates().contains(&one_tick));
    let lines = run_lines(&[vec![], one_tick.clone()], 3, 0, 2, &|| {});
    assert_eq!(lines.len(), 2);
    let (base, tick) = (&lines[0], &lines[1]);
    let mean = |l: &hilbench::experiments::paper::study::Line, law: Law| l.get(law).0.mean;
    assert!(
        mean(tick, Law::PdCompensation) < mean(tick, Law::InverseDynamics),
        "one tick: PDC {} vs ID {}",
        mean(tick, Law::PdCompensation),
        mean(tick, Law::InverseDynamics)
    );
    // the paper's scenario: inverse dynamics is best here, so neither statement holds
    assert!(mean(base, Law::InverseDynamics) < mean(base, Law::PdCompensation));
    for l in &lines {
        let (id, pdc, pdp) = (mean(l, Law::InverseDynamics), mean(l, Law::PdCompensation), mean(l, Law::PdPlus));
        assert_eq!(l.verdict.pdc_best, pdc < id && pdc < pdp);
        assert_eq!(l.verdict.id_worst, id > pdc && id > pdp);
    }
    let md = report(&lines, &[], 3);
    let row = md.lines().find(|r| r.starts_with("| compute 50 us, DAC at the next tick |")).expect("the one-tick row");
    assert!(row.ends_with(if tick.verdict.id_worst { "| yes |" } else { "| no |" }), "{row}");
    // the findings name the one-tick line as the smallest set giving the ranking exactly
    // when its verdict says so, and say no single effect does otherwise
    let finding =
        md.lines().find(|l| l.starts_with("- The smallest set") || l.starts_with("- No ")).expect("a finding");
    assert_eq!(finding.contains("\"compute 50 us, DAC at the next tick\""), tick.verdict.ranking(), "{md}");
    // pairs: movers of different kinds pair up, two of one kind (two compute times) do
    // not, and a line that moves nothing is never paired
    let mover = |changes: Vec<Change>| hilbench::experiments::paper::study::Line {
        changes,
        laws: tick.laws.clone(),
        verdict: tick.verdict,
    };
    let still = hilbench::experiments::paper::study::Line { verdict: base.verdict, ..mover(vec![Change::F32]) };
    assert!(tick.verdict.pdc_best || tick.verdict.id_worst, "the one-tick line moves the ranking");
    assert!(!still.verdict.pdc_best && !still.verdict.id_worst, "the paper's scenario does not");
    let pairs = combinations(&[mover(one_tick.clone()), mover(vec![Change::Coulomb(1.5)]), still]);
    assert_eq!(pairs, vec![[one_tick.clone(), vec![Change::Coulomb(1.5)]].concat()]);
    assert!(combinations(&[mover(one_tick.clone()), mover(vec![Change::ComputeOnArrival(2000.0)])]).is_empty());
}
