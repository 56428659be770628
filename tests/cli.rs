//! The `hilbench` binary's command line: output forms and bad input (exit code 2).

use std::process::Command;

fn hilbench(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_hilbench")).args(args).output().expect("hilbench runs")
}

#[test]
fn sim_json_prints_only_the_summary_object() {
    let out = hilbench(&["sim", "--duration", "1", "--controller", "pd-plus", "--json"]);
    assert!(out.status.success());
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).expect("stdout is one JSON object");
    assert_eq!(v["controller"], "pd-plus");
    assert_eq!(v["ticks"], 400);
    for key in [
        "l2_true_rad_s",
        "l2_measured_rad_s",
        "max_abs_error_true_rad_s",
        "max_error_pct",
        "saturated_ticks",
        "seed",
        "clock",
        "duration_s",
    ] {
        assert!(!v[key].is_null(), "missing {key}");
    }
}

#[test]
fn bad_values_exit_2_and_name_the_field() {
    let dir = std::env::temp_dir().join(format!("hilbench-cli-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let unknown = dir.join("unknown.toml");
    std::fs::write(&unknown, "[timing]\nwatchdog = 3\n").unwrap();
    let bad_gain = dir.join("gain.toml");
    std::fs::write(&bad_gain, "[controller]\nkv = [63.25, -15.0]\n").unwrap();
    let cases: Vec<(Vec<&str>, &str)> = vec![
        (vec!["--controller", "lqr"], "--controller"),
        (vec!["--duration", "-1"], "duration_s"),
        (vec!["--encoder-counts", "0,4096"], "sensor.encoder_counts[0]"),
        (vec!["--encoder-counts", "-5,4096"], "sensor.encoder_counts[0]"),
        (vec!["--compute-time-us", "-3"], "timing.compute_time_us"),
        (vec!["--coulomb", "nan,1"], "friction.coulomb_nm[0]"),
        (vec!["--scenario", bad_gain.to_str().unwrap()], "controller.kv[1]"),
        (vec!["--scenario", unknown.to_str().unwrap()], "watchdog"),
        (vec!["--sensor-link", "delay 1ms jiter 2ms"], "`jiter`"),
        (vec!["--command-link", "loss 150%"], "`150%`"),
    ];
    for (args, field) in cases {
        let mut full = vec!["sim"];
        full.extend(&args);
        let out = hilbench(&full);
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{args:?}: {err}");
        assert!(err.contains(field), "{args:?}: `{field}` not in: {err}");
        assert!(out.stdout.is_empty(), "{args:?} printed a result");
    }
    std::fs::remove_dir_all(&dir).ok();
}
