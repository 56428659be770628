//! The in-process trial: convergence (section 3), timing equivalences, determinism.

use hil_common::scenario::{Actuation, Arith, Law, Scenario, VelocitySource};
use hilbench::trial::{TickRecord, run, run_traced};

fn trace(s: &Scenario) -> Vec<TickRecord> {
    let mut tr = Vec::new();
    run_traced(s, Some(&mut tr));
    tr
}

/// Section 3: with the exact model, exact velocity, no friction disturbance and a small
/// h, each law drives a non-zero initial velocity error to zero.
#[test]
fn each_law_drives_an_initial_velocity_error_to_zero() {
    for law in Law::ALL {
        let mut s = Scenario::default();
        s.controller.law = law;
        s.controller.velocity = VelocitySource::Exact;
        s.sensor.encoder_counts = [0, 0].into();
        s.friction.coulomb_nm = [0.0, 0.0].into();
        s.timing.tick_ns = 100_000;
        s.timing.substeps = 4;
        s.duration_s = 4.0;
        s.initial.dq_rad_s = [1.0, -1.5].into();
        let tr = trace(&s);
        let norm = |r: &TickRecord| r.error_true_rad_s[0].hypot(r.error_true_rad_s[1]);
        let e0 = norm(&tr[0]);
        let tail_max = tr[tr.len() - 5000..].iter().map(norm).fold(0.0, f64::max);
        println!("{law:?}: |e(0)| = {e0:.3}, max |e| over the last 0.5 s = {tail_max:.2e}");
        assert!(e0 > 1.0);
        assert!(tail_max < 1e-2 * e0, "{law:?}: {tail_max}");
    }
}

fn summary_json(s: &Scenario) -> String {
    serde_json::to_string(&run(s)).unwrap()
}

/// `--delay-ticks 1` = `--compute-time-us 2500 --actuation on-arrival`
///                   = `--compute-time-us 1 --actuation next-tick`, bit for bit.
#[test]
fn one_tick_of_delay_three_ways_is_bit_identical() {
    for law in Law::ALL {
        let base = Scenario {
            controller: hil_common::scenario::ControllerSection { law, ..Default::default() },
            ..Default::default()
        };
        let mut a = base.clone();
        a.timing.delay_ticks = 1;
        let mut b = base.clone();
        b.timing.compute_time_us = 2500.0;
        b.timing.actuation = Actuation::OnArrival;
        let mut c = base.clone();
        c.timing.compute_time_us = 1.0;
        c.timing.actuation = Actuation::NextTick;
        let (ja, jb, jc) = (summary_json(&a), summary_json(&b), summary_json(&c));
        assert_eq!(ja, jb, "{law:?}");
        assert_eq!(ja, jc, "{law:?}");
        assert_ne!(ja, summary_json(&base), "{law:?}: the delay must change the run");
    }
}

#[test]
fn same_scenario_and_seed_twice_is_bit_identical() {
    let mut s = Scenario::default();
    s.timing.compute_time_us = 300.0;
    s.timing.actuation = Actuation::OnArrival;
    assert_eq!(summary_json(&s), summary_json(&s));
}

#[test]
fn f32_and_f64_differ_but_stay_close() {
    for law in Law::ALL {
        let mut s = Scenario::default();
        s.controller.law = law;
        let l64 = run(&s).tracking.l2_true_rad_s;
        s.controller.arith = Arith::F32;
        let l32 = run(&s).tracking.l2_true_rad_s;
        assert_ne!(l64, l32, "{law:?}");
        assert!((l64 - l32).abs() < 0.02 * l64, "{law:?}: {l64} vs {l32}");
    }
}

/// Coulomb friction is a disturbance the laws do not model: removing it lowers the
/// error the controller sees.
#[test]
fn coulomb_friction_disturbs_tracking() {
    let s = Scenario::default();
    let mut no_friction = s.clone();
    no_friction.friction.coulomb_nm = [0.0, 0.0].into();
    assert!(run(&no_friction).tracking.l2_measured_rad_s < run(&s).tracking.l2_measured_rad_s);
}

/// A delay longer than the watchdog's W ticks trips it: the arm goes safe.
#[test]
fn delay_beyond_the_watchdog_trips_it() {
    let mut s = Scenario::default();
    s.timing.delay_ticks = s.timing.watchdog_ticks + 1;
    let r = run(&s);
    assert!(r.watchdog_trips >= 1 && r.tracking.safe_ticks > 0, "{r:?}");
    s.timing.delay_ticks = s.timing.watchdog_ticks;
    assert_eq!(run(&s).watchdog_trips, 0);
}

/// A sensor link of exactly one tick is `--delay-ticks 1`, bit for bit.
#[test]
fn one_tick_on_the_sensor_link_is_one_delay_tick() {
    let mut a = Scenario::default();
    a.timing.delay_ticks = 1;
    let mut b = Scenario::default();
    b.link.sensor.netem = "delay 2500us".into();
    let mut c = Scenario::default();
    c.link.command.netem = "delay 2500us".into();
    assert_eq!(summary_json(&a), summary_json(&b));
    assert_eq!(summary_json(&a), summary_json(&c));
}

const IMPAIRED_SENSOR: &str = "delay 1ms 0.5ms distribution normal loss 2% duplicate 1% reorder 2%";
const IMPAIRED_COMMAND: &str = "delay 1ms 0.2ms 25% distribution pareto loss gemodel 1% 30%";

#[test]
fn impaired_runs_repeat_by_seed_and_differ_across_seeds() {
    let mut s = Scenario::default();
    s.link.sensor.netem = IMPAIRED_SENSOR.into();
    s.link.command.netem = IMPAIRED_COMMAND.into();
    s.seed = 11;
    let a = run(&s);
    assert_eq!(serde_json::to_string(&a).unwrap(), summary_json(&s));
    assert!(a.link.samples_lost > 0 && a.link.samples_duplicated > 0 && a.link.samples_stale > 0, "{:?}", a.link);
    assert!(a.link.commands_lost > 0, "{:?}", a.link);
    s.seed = 12;
    let b = run(&s);
    assert_ne!(a.tracking.l2_true_rad_s, b.tracking.l2_true_rad_s);
    assert_ne!(a.link, b.link);
}

/// Delay hurts tracking: 10 ms on the sensor link is worse than none, for every law.
#[test]
fn delay_degrades_tracking_for_every_law() {
    for law in Law::ALL {
        let mut s = Scenario::default();
        s.controller.law = law;
        let l0 = run(&s).tracking.l2_true_rad_s;
        s.link.sensor.netem = "delay 10ms".into();
        s.timing.watchdog_ticks = 100; // a watchdog past the delay: the loop itself, not the safe state
        let l10 = run(&s).tracking.l2_true_rad_s;
        assert!(l10 > l0, "{law:?}: {l10} <= {l0}");
    }
}

/// A trial in which no command ever took effect (every sample lost on the sensor link)
/// did not control the arm: the in-process trial ends as the plant process does, "no
/// command received", not "complete".
#[test]
fn no_command_taking_effect_is_never_complete() {
    let mut s = Scenario { duration_s: 0.5, ..Default::default() };
    s.link.sensor.netem = "loss 100%".into();
    s.validate().unwrap();
    let summary = serde_json::to_value(hilbench::trial::run(&s)).unwrap();
    let outcome = summary["outcome"].as_str().unwrap();
    assert!(outcome.starts_with("aborted: no command received"), "{outcome}");
}
