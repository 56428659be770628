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

/// A light first link under a heavy second (s, the coupling factor of the default PD
/// gains, small): at frozen points along the motion the PD laws' loops grow slowly at
/// zero delay, the growth C's symmetric part M' / 2 makes where the motion outpaces the
/// gains, while the trials track. `analyze` says it cannot tell (no margin, the reason
/// named), not "unstable at 0 ticks"; inverse dynamics, whose frozen loop is exact, keeps
/// its margin; and a PD+ loop that really is unstable at zero delay, slowly (the paper's
/// arm, Kv just past the sampling's limit), is still called so.
#[test]
fn a_frozen_growth_the_motion_explains_is_no_prediction() {
    let dir = run_dir("frozen-inconclusive");
    let urdf = dir.join("coupled.urdf");
    let link = |name: &str, x: f64, m: f64| {
        format!(
            "<link name=\"{name}\"><inertial><origin xyz=\"{x} 0 0\"/><mass value=\"{m}\"/><inertia ixx=\"1e-5\" \
             iyy=\"1e-5\" izz=\"1e-5\" ixy=\"0\" ixz=\"0\" iyz=\"0\"/></inertial></link>"
        )
    };
    let joint = |name: &str, parent: &str, child: &str, x: f64| {
        format!(
            "<joint name=\"{name}\" type=\"revolute\"><parent link=\"{parent}\"/><child link=\"{child}\"/><origin \
             xyz=\"{x} 0 0\"/><axis xyz=\"0 0 1\"/><limit lower=\"-3\" upper=\"3\" effort=\"50\" velocity=\"6\"/></joint>"
        )
    };
    let text = format!(
        "<robot name=\"coupled\"><link name=\"base\"/>{}{}{}{}</robot>",
        link("l1", 0.15, 0.01),
        link("l2", 0.3, 0.5),
        joint("j1", "base", "l1", 0.0),
        joint("j2", "l1", "l2", 0.3)
    );
    std::fs::write(&urdf, text).unwrap();
    let arm = urdf.to_str().unwrap();
    let a = analyze(&["--arm", arm, "--duration", "2"]);
    for l in a["laws"].as_array().expect("laws") {
        let law = l["law"].as_str().unwrap();
        if law == "inverse-dynamics" {
            assert!(l["delay_margin_ticks"].as_u64().is_some_and(|m| m >= 1) && l.get("unknown").is_none(), "{l}");
            continue;
        }
        let why = l["unknown"].as_str().unwrap_or_else(|| panic!("{law}: the frozen test cannot tell here: {l}"));
        assert!(why.contains("no faster than the motion changes the arm's inertia"), "{why}");
        assert!(l["delay_margin_ticks"].is_null() && l["unstable_ticks"].is_null(), "{l}");
        // and the trial at zero delay does track
        let s = sim(&["--arm", arm, "--duration", "2", "--controller", law]);
        assert_eq!(s["outcome"], "complete", "{law}: {s}");
        assert!(l2(&s) < 0.1 && !saturated(&s), "{law}: L2 {}", l2(&s));
    }
    // Kv just past the sampling's limit: a pole just outside the unit circle near -1,
    // growing slowly (radius 1.0045, 1.8/s) but turning at the sampling's rate
    let stiff = dir.join("stiff.toml");
    std::fs::write(&stiff, "[controller]\nlaw = \"pd-plus\"\nkv = [69.0, 69.0]\n").unwrap();
    let a = analyze(&["--scenario", stiff.to_str().unwrap()]);
    let pd_plus = &a["laws"].as_array().unwrap().iter().find(|l| l["law"] == "pd-plus").expect("pd-plus").clone();
    assert_eq!(pd_plus["unstable_ticks"], 0, "{pd_plus}");
    assert!(pd_plus.get("unknown").is_none(), "{pd_plus}");
}
