//! Predict, then measure: `hilbench analyze` against the in-process engine (`sim`).

mod support;
use serde_json::Value;
use std::process::Command;
use support::*;

/// `hilbench analyze --json ARGS`.
fn analyze(args: &[&str]) -> Value {
    let out = Command::new(HILBENCH).args(["analyze", "--json"]).args(args).output().expect("hilbench analyze runs");
    assert!(out.status.success(), "analyze {args:?}: {}", String::from_utf8_lossy(&out.stderr));
    serde_json::from_slice(&out.stdout).expect("analyze prints JSON")
}

fn l2(v: &Value) -> f64 {
    v["l2_true_rad_s"].as_f64().expect("L2 in the summary")
}

fn saturated(v: &Value) -> bool {
    v["saturated_ticks"].as_array().expect("saturated_ticks").iter().any(|x| x.as_u64() != Some(0))
}

/// Tracking is lost: a motor saturates or L2 reaches `factor` times that of no delay.
fn lost(v: &Value, base_l2: f64, factor: f64) -> bool {
    saturated(v) || l2(v) >= factor * base_l2
}

fn strs(v: &[String]) -> Vec<&str> {
    v.iter().map(String::as_str).collect()
}

const LAWS: [&str; 3] = ["inverse-dynamics", "pd-compensation", "pd-plus"];

/// With `next-tick` actuation the predicted whole-tick margin of each law is the
/// measured onset: tracking holds with that many ticks of delay and is lost (saturation
/// or L2 >= 5x that of no delay) one tick later; at the paper's h and at h = 1 ms (a
/// 1-kHz loop: the margins in ticks are others, the rule the same).
#[test]
fn the_whole_tick_margin_is_the_measured_onset() {
    let dir = run_dir("margins-1khz");
    let khz = dir.join("h1ms.toml");
    std::fs::write(&khz, "[timing]\ntick_ns = 1000000\n").unwrap();
    for scenario in [None, Some(khz.to_str().unwrap())] {
        let with = |args: &[&str]| -> Vec<String> {
            let file = scenario.map(|f| ["--scenario", f]).into_iter().flatten();
            args.iter().copied().chain(file).map(str::to_owned).collect()
        };
        for law in LAWS {
            let a = analyze(&strs(&with(&["--controller", law])));
            assert_eq!(a["law"], law);
            let m = a["delay_margin_ticks"].as_u64().expect("a whole-tick margin");
            assert!(
                a["delay_margin_ms"].is_number() && a["worst_q2_rad"].is_number() && a["jitter_margin_ms"].is_number()
            );
            let base = l2(&sim(&strs(&with(&["--controller", law]))));
            let (ms, ps) = (m.to_string(), (m + 1).to_string());
            let at = sim(&strs(&with(&["--controller", law, "--delay-ticks", &ms])));
            let past = sim(&strs(&with(&["--controller", law, "--delay-ticks", &ps])));
            let h = scenario.map_or("2.5 ms", |_| "1 ms");
            assert!(!lost(&at, base, 5.0), "{law}, h {h}: {m} ticks predicted stable, L2 {} (base {base})", l2(&at));
            assert!(lost(&past, base, 5.0), "{law}, h {h}: {} ticks predicted unstable, L2 {}", m + 1, l2(&past));
            println!("{law}, h {h}: margin {m} ticks; L2 {base:.4} -> {:.4} -> {:.4}", l2(&at), l2(&past));
        }
    }
}

/// With `on-arrival` actuation the predicted fractional boundary agrees within h/5 with
/// the measured onset: the first compute time on a grid of h/10 at which a motor
/// saturates or L2 reaches 3x its zero-delay value.
#[test]
fn the_fractional_boundary_is_the_measured_onset_within_a_fifth_of_a_tick() {
    let h_us = 2500.0;
    for law in LAWS {
        let a = analyze(&["--controller", law, "--actuation", "on-arrival"]);
        let own = &a["laws"][0];
        assert_eq!(own["law"], law);
        let predicted_us = own["boundary_ms"].as_f64().expect("a boundary within 10 ms") * 1e3;
        let args = |c: &str| -> Vec<String> {
            ["--controller", law, "--actuation", "on-arrival", "--compute-time-us", c].map(str::to_owned).to_vec()
        };
        let run = |c_us: f64| {
            let a = args(&format!("{c_us}"));
            sim(&a.iter().map(String::as_str).collect::<Vec<_>>())
        };
        let base = l2(&run(0.0));
        let onset_us = (1..=40)
            .map(|i| f64::from(i) * h_us / 10.0)
            .find(|&c| lost(&run(c), base, 3.0))
            .expect("tracking is lost within 10 ms");
        println!("{law}: predicted boundary {predicted_us:.0} us, measured onset {onset_us:.0} us");
        assert!(
            (onset_us - predicted_us).abs() <= h_us / 5.0,
            "{law}: predicted {predicted_us} us, measured {onset_us} us"
        );
    }
}

/// The table a person reads names every law and says where the prediction can be wrong;
/// bad flags are bad input (exit 2).
#[test]
fn the_table_and_bad_input() {
    let out = Command::new(HILBENCH).args(["analyze"]).output().unwrap();
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(out.status.success());
    for law in LAWS {
        assert!(text.contains(law), "{text}");
    }
    assert!(text.contains("frozen-time"), "{text}");
    let bad = Command::new(HILBENCH).args(["analyze", "--delay-ticks", "x"]).output().unwrap();
    assert_eq!(bad.status.code(), Some(2));
}
