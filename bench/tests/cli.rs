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

/// `run` and the role commands check their input before starting anything: exit code 2,
/// the field and its range named, no run folder, no process.
#[test]
fn bad_run_and_role_input_exits_2_before_starting_anything() {
    let dir = std::env::temp_dir().join(format!("hilbench-cli-run-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let out_dir = dir.join("never");
    let out = out_dir.to_str().unwrap();
    for (args, field) in [
        (vec!["--duration", "nan"], "duration_s"),
        (vec!["--reconnect-ms", "9999999"], "timing.reconnect_ms"),
        (vec!["--bench-id", "a/b"], "--bench-id"),
        (vec!["--secure", "--zenoh-config", "x.json5"], "--zenoh-config"),
    ] {
        let mut full = vec!["run", "--out", out];
        full.extend(&args);
        let o = hilbench(&full);
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{args:?}: {err}");
        assert!(err.contains(field), "{args:?}: `{field}` not in: {err}");
        assert!(!out_dir.exists(), "{args:?} created the run folder");
    }
    std::fs::create_dir_all(&dir).unwrap();
    let bad = dir.join("bad.toml");
    std::fs::write(&bad, "[timing]\nreconnect_ms = 700000\n").unwrap();
    for role in ["plant", "controller", "monitor"] {
        let mut args = vec![role, "--bench-id", "cli-bad", "--scenario", bad.to_str().unwrap()];
        if role == "monitor" {
            args.extend(["--out", out]);
        }
        let o = hilbench(&args);
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{role}: {err}");
        assert!(err.contains("timing.reconnect_ms") && err.contains("600000"), "{role}: {err}");
    }
    std::fs::remove_dir_all(&dir).ok();
}

/// `--affinity` names roles and CPUs; an unknown role, a malformed list or a CPU this
/// process may not use is refused before anything starts (exit 2, the value named).
#[test]
fn bad_affinity_exits_2_and_names_what_is_wrong() {
    // SAFETY: sched_getaffinity fills the zeroed set we own.
    let cpu63_allowed = unsafe {
        let mut set: libc::cpu_set_t = std::mem::zeroed();
        libc::sched_getaffinity(0, std::mem::size_of::<libc::cpu_set_t>(), &mut set) == 0 && libc::CPU_ISSET(63, &set)
    };
    let mut cases = vec![("robot=1", "`robot` is not a role"), ("plant=3-1", "runs backwards"), ("1,2", "expected")];
    if !cpu63_allowed {
        cases.push(("plant=63", "CPU 63 is not one this process may use"));
    }
    for cmd in ["run", "soak"] {
        for (spec, says) in &cases {
            let out = hilbench(&[cmd, "--affinity", spec, "--duration", "1"]);
            let err = String::from_utf8_lossy(&out.stderr);
            assert_eq!(out.status.code(), Some(2), "{cmd} --affinity {spec}: {err}");
            assert!(err.contains(says), "{cmd} --affinity {spec}: {err}");
        }
    }
}

/// A reader that is gone (`hilbench sim | head -c0`, `hilbench dynamics | true`) ends the
/// command as it ends Unix tools, by SIGPIPE: no panic, no error message.
#[test]
fn a_reader_that_is_gone_ends_the_command_quietly() {
    use std::os::unix::process::ExitStatusExt;
    use std::process::Stdio;
    for args in [&["sim", "--duration", "10", "--json"][..], &["dynamics", "--arm", "paper"][..]] {
        // the reader is gone before the process starts: a pipe whose read end is closed
        let (reader, writer) = std::io::pipe().unwrap();
        drop(reader);
        let child = Command::new(env!("CARGO_BIN_EXE_hilbench"))
            .args(args)
            .stdout(writer)
            .stderr(Stdio::piped())
            .spawn()
            .expect("hilbench starts");
        let out = child.wait_with_output().unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(!err.contains("panicked"), "{args:?}: {err}");
        assert_eq!(out.status.signal(), Some(libc::SIGPIPE), "{args:?}: {:?} {err}", out.status);
    }
}

/// Every duration flag refuses what no duration is (NaN, infinities, negatives, 1e30 s):
/// exit 2 naming the flag, never a panic converting it (issue: `coordinate --wait-s nan`).
#[test]
fn duration_flags_refuse_what_no_duration_is() {
    for (cmd, flag) in [
        (&["coordinate", "--bench-id", "dur"][..], "--wait-s"),
        (&["coordinate", "--bench-id", "dur"][..], "--trial-s"),
        (&["soak"][..], "--minutes"),
        (&["soak"][..], "--every-s"),
        (&["attack", "--bench-id", "dur"][..], "--seconds"),
    ] {
        for bad in ["nan", "inf", "-inf", "1e30", "-1", "0", "x"] {
            let mut args: Vec<String> = cmd.iter().map(|a| a.to_string()).collect();
            args.push(format!("{flag}={bad}"));
            let args: Vec<&str> = args.iter().map(String::as_str).collect();
            let out = hilbench(&args);
            let err = String::from_utf8_lossy(&out.stderr);
            assert_eq!(out.status.code(), Some(2), "{args:?}: {err}");
            assert!(err.contains(flag) && !err.contains("panicked"), "{args:?}: {err}");
        }
    }
}
