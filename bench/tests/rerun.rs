//! `hilbench rerun`: real runs of the real processes rerun in lockstep under their own
//! recorded timing, tick by tick against the recording (read with the standard Python
//! MCAP reader), and their counterfactuals; `analyze --timing`; bad recordings.

mod support;
use serde_json::Value;
use std::process::Command;
use std::sync::Mutex;
use std::time::Duration;
use support::*;

static ONE_AT_A_TIME: Mutex<()> = Mutex::new(());

fn rerun(args: &[&str]) -> (Option<i32>, Value, String) {
    let out = Command::new(HILBENCH).arg("rerun").args(args).output().expect("hilbench rerun runs");
    let json = serde_json::from_slice(&out.stdout).unwrap_or(Value::Null);
    (out.status.code(), json, String::from_utf8_lossy(&out.stderr).into_owned())
}

/// The /plant/status messages of a recording, by the standard reader, as JSON text.
fn statuses(mcap: &std::path::Path) -> Vec<Value> {
    let code = "import json, sys\nfrom mcap.reader import make_reader\n\
                with open(sys.argv[1], 'rb') as f:\n\
                \x20   print(json.dumps([json.loads(m.data) for _, c, m in make_reader(f).iter_messages(topics=['/plant/status'])]))";
    let out = Command::new(python()).args(["-c", code]).arg(mcap).output().expect("the tests' Python runs");
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    serde_json::from_slice(&out.stdout).expect("a list of statuses")
}

/// A run, its rerun with `--json --out`: reproduced, and the rerun's statuses equal the
/// recording's tick by tick (every field, as JSON prints each f64 exactly).
fn reproduces(name: &str, r: &RunOutput) -> Value {
    let out = r.dir.join("rerun");
    let (code, j, err) = rerun(&[r.dir.to_str().unwrap(), "--json", "--out", out.to_str().unwrap()]);
    assert_eq!(code, Some(0), "{name}: {j}\n{err}");
    assert_eq!(j["reproduced"], true, "{name}: {j}");
    assert_eq!(j["first_difference"], Value::Null, "{name}");
    let (a, b) = (statuses(&r.dir.join("run.mcap")), statuses(&out.join("run.mcap")));
    assert!(a.len() > 100, "{name}: {} statuses", a.len());
    assert_eq!(a.len(), b.len(), "{name}: as many statuses");
    for (x, y) in a.iter().zip(&b) {
        assert_eq!(x, y, "{name}: status of tick {}", x["tick"]);
    }
    let rerun_summary: Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    let live = r.expect_summary();
    for k in ["l2_true_rad_s", "l2_measured_rad_s", "max_abs_error_true_rad_s", "outcome", "link", "watchdog_trips"] {
        assert_eq!(live[k], rerun_summary[k], "{name}: {k}");
    }
    j
}

#[test]
fn a_real_time_run_reruns_exactly_and_its_counterfactual_is_its_lockstep_twin() {
    let _g = ONE_AT_A_TIME.lock().unwrap_or_else(|e| e.into_inner());
    let r = run("rerun-rt", &["--clock", "realtime", "--duration", "3"], Duration::from_secs(60));
    assert!(r.status.is_some_and(|s| s.success()), "{}", r.stderr);
    let j = reproduces("plain real time", &r);
    assert_eq!(j["commands"], "recomputed");
    // another law under the same timing; where every command acted at the next tick, that
    // is the lockstep twin of the run (compute time in (0, h])
    let live = r.expect_summary();
    let (code, cf, err) = rerun(&[r.dir.to_str().unwrap(), "--controller", "pd-plus", "--json"]);
    assert_eq!(code, Some(0), "{err}");
    assert_eq!(cf["mode"], "counterfactual");
    let s = &cf["summary"];
    assert_eq!(s["controller"], "pd-plus");
    let twin = sim(&["--controller", "pd-plus", "--compute-time-us", "1", "--duration", "3"]);
    let on_time = live["link"]["commands_late"] == 0 && live["watchdog_trips"] == 0;
    if on_time {
        assert_same_tracking(s, &twin, "the counterfactual and the lockstep twin");
    } else {
        assert_ne!(s["l2_true_rad_s"], live["l2_true_rad_s"], "another law, another result");
        say_not_checked(
            "the counterfactual's lockstep twin",
            &format!("{} commands acted late in this run: its timing is not the twin's", live["link"]["commands_late"]),
        );
    }
    // each law under the one timing, and the analysis of that timing
    let (code, all, _) = rerun(&[r.dir.to_str().unwrap(), "--controller", "all", "--json"]);
    assert_eq!(code, Some(0));
    let laws: Vec<&str> = all["laws"].as_array().unwrap().iter().map(|l| l["controller"].as_str().unwrap()).collect();
    assert_eq!(laws, ["inverse-dynamics", "pd-compensation", "pd-plus"]);
    assert_eq!(all["laws"][1]["summary"]["l2_true_rad_s"], live["l2_true_rad_s"], "the run's own law reproduces it");
    assert_eq!(all["laws"][2]["summary"]["l2_true_rad_s"], s["l2_true_rad_s"]);
    let out = Command::new(HILBENCH).args(["analyze", "--json", "--timing"]).arg(&r.dir).output().unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let t: Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(t["reproduced"], true);
    let p: f64 = t["delay_ticks_p"].as_array().unwrap().iter().map(|x| x.as_f64().unwrap()).sum();
    assert!(p > 0.95 && p <= 1.0 + 1e-9, "{t}");
    assert_eq!(t["laws"][1]["rerun_l2_true_rad_s"], live["l2_true_rad_s"]);
    assert!(t["laws"].as_array().unwrap().iter().all(|l| l["mean_square_stable"] == true), "{t}");
}

#[test]
fn an_impaired_real_time_run_reruns_exactly() {
    let _g = ONE_AT_A_TIME.lock().unwrap_or_else(|e| e.into_inner());
    let r = run(
        "rerun-impaired",
        &[
            "--clock",
            "realtime",
            "--duration",
            "3",
            "--command-link",
            "delay 1ms 1ms distribution uniform loss 2%",
            "--sensor-link",
            "delay 0.5ms 0.5ms reorder 5%",
        ],
        Duration::from_secs(60),
    );
    assert!(r.status.is_some_and(|s| s.success()), "{}", r.stderr);
    let live = r.expect_summary();
    assert!(live["link"]["commands_lost"].as_u64().unwrap() > 0, "the link lost commands: {live}");
    reproduces("impaired real time", &r);
}

#[test]
fn a_run_whose_controller_stalled_reruns_exactly() {
    let _g = ONE_AT_A_TIME.lock().unwrap_or_else(|e| e.into_inner());
    let mut started = start("rerun-stall", &["--clock", "realtime", "--duration", "3"]);
    started.wait_ticking();
    std::thread::sleep(Duration::from_millis(1500));
    let pid = started.pids["controller"];
    // SAFETY: signals to a pid this test started, read from the launcher's report.
    unsafe {
        libc::kill(pid, libc::SIGSTOP);
        std::thread::sleep(Duration::from_millis(80));
        libc::kill(pid, libc::SIGCONT);
    }
    let _ = &mut started;
    let r = started.finish(Duration::from_secs(60));
    let live = r.expect_summary();
    assert!(live["watchdog_trips"].as_u64().unwrap() >= 1, "an 80-ms stall trips the watchdog: {live}");
    reproduces("a stalled controller", &r);
}

#[test]
fn a_lockstep_run_reruns_exactly() {
    let r = run("rerun-ls", &["--clock", "lockstep", "--duration", "2", "--delay-ticks", "2"], Duration::from_secs(60));
    assert!(r.status.is_some_and(|s| s.success()), "{}", r.stderr);
    reproduces("lockstep", &r);
    // the run's own folder as --out, even with --overwrite: refused, the run untouched
    let before = std::fs::read_dir(&r.dir).unwrap().count();
    let (code, _, err) = rerun(&[r.dir.to_str().unwrap(), "--out", r.dir.to_str().unwrap(), "--overwrite"]);
    assert_eq!(code, Some(2), "{err}");
    assert!(err.contains("the run being rerun"), "{err}");
    assert_eq!(std::fs::read_dir(&r.dir).unwrap().count(), before);
    assert!(r.dir.join("run.mcap").exists() && r.dir.join("scenario.toml").exists());
    // its recording without its last bytes (index and footer) and without summary.json
    // (the monitor killed): never "reproduced", exit 3
    let cut = run_dir("rerun-ls-cut");
    let mcap = std::fs::read(r.dir.join("run.mcap")).unwrap();
    std::fs::write(cut.join("run.mcap"), &mcap[..mcap.len() - 64]).unwrap();
    let (code, j, err) = rerun(&[cut.to_str().unwrap(), "--json"]);
    assert_eq!(code, Some(3), "{j}\n{err}");
    assert_eq!(j["reproduced"], false, "{j}");
    assert!(j["partial"].as_str().is_some_and(|p| p.contains("cut short")), "{j}");
    let out = Command::new(HILBENCH).arg("rerun").arg(&cut).output().unwrap();
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(!text.contains("reproduced exactly:"), "{text}");
}

/// A run whose plant was killed: its timing is whole up to the last status; the rerun
/// reproduces that prefix and says it is one (exit 3, never "reproduced").
#[test]
fn a_cut_recording_reruns_its_prefix_and_says_so() {
    let _g = ONE_AT_A_TIME.lock().unwrap_or_else(|e| e.into_inner());
    let started = start("rerun-killed", &["--clock", "realtime", "--duration", "5"]);
    started.wait_ticking();
    std::thread::sleep(Duration::from_millis(1500));
    sigkill(started.pids["plant"]);
    let r = started.finish(Duration::from_secs(60));
    let (code, j, err) = rerun(&[r.dir.to_str().unwrap(), "--json"]);
    assert_eq!(code, Some(3), "{j}\n{err}");
    assert_eq!(j["reproduced"], false);
    assert!(j["partial"].as_str().is_some_and(|p| p.contains("whole up to tick")), "{j}");
    assert_eq!(j["first_difference"], Value::Null, "the prefix itself reproduces: {j}");
    let out = Command::new(HILBENCH).arg("rerun").arg(&r.dir).output().unwrap();
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(text.contains("reproduced exactly up to tick") && !text.contains("reproduced exactly:"), "{text}");
}

/// Copies the MCAP file `src` to `dst` without the messages for which the Python
/// expression `skip` (of the channel `c` and the message `m`) holds, with the tests' own
/// Python and its pinned mcap package.
fn without(src: &std::path::Path, dst: &std::path::Path, skip: &str) {
    let code = format!(
        "import json, sys\nfrom mcap.reader import make_reader\nfrom mcap.writer import Writer\n\
                src, dst = sys.argv[1], sys.argv[2]\n\
                with open(src, 'rb') as f, open(dst, 'wb') as o:\n\
                \x20   w = Writer(o); w.start(profile='hilbench'); ids = {{}}; sch = {{}}\n\
                \x20   for s, c, m in make_reader(f).iter_messages():\n\
                \x20       if {skip}: continue\n\
                \x20       if s.id not in sch: sch[s.id] = w.register_schema(s.name, s.encoding, s.data)\n\
                \x20       if c.id not in ids: ids[c.id] = w.register_channel(c.topic, c.message_encoding, sch[s.id])\n\
                \x20       w.add_message(ids[c.id], m.log_time, m.data, m.publish_time)\n\
                \x20   w.finish()"
    );
    let out = Command::new(python()).args(["-c", &code]).arg(src).arg(dst).output().unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
}

/// A trace that never reached the recording (the controller killed between its command
/// and its trace: seen once in CI) is not measured in the reproduction either: with the
/// trace of tick 200 taken out of a recording, the rerun still reproduces it exactly, its
/// measured L2 over the 400 traces left (it counted a recomputed 401st).
#[test]
fn a_trace_missing_from_the_recording_is_missing_from_its_rerun() {
    let _g = ONE_AT_A_TIME.lock().unwrap_or_else(|e| e.into_inner());
    let r = run("rerun-no-trace", &["--clock", "lockstep", "--duration", "1"], Duration::from_secs(60));
    let live = r.expect_summary();
    assert_eq!(live["samples_measured"], 401, "{live}");
    let cut = r.dir.join("one-trace-less.mcap");
    without(&r.dir.join("run.mcap"), &cut, "c.topic == '/controller/trace' and json.loads(m.data)['tick'] == 200");
    let (code, j, err) = rerun(&[cut.to_str().unwrap(), "--json"]);
    assert_eq!(code, Some(0), "{j}\n{err}");
    assert_eq!(j["reproduced"], true, "{j}");
    let s = &j["laws"][0]["summary"];
    assert_eq!(s["samples_measured"], 400, "{j}");
    assert_ne!(s["l2_measured_rad_s"], live["l2_measured_rad_s"], "the L2 of 400 traces, not of 401");
}

#[test]
fn bad_recordings_are_refused_naming_what_is_missing() {
    let dir = run_dir("rerun-bad");
    // a folder without a recording
    let (code, _, err) = rerun(&[dir.to_str().unwrap()]);
    assert_eq!(code, Some(2), "{err}");
    assert!(err.contains("no recording"), "{err}");
    // a foreign file
    let foreign = dir.join("run.mcap");
    std::fs::write(&foreign, b"not an mcap at all").unwrap();
    let (code, _, err) = rerun(&[foreign.to_str().unwrap()]);
    assert_eq!(code, Some(2), "{err}");
    assert!(err.contains("not an MCAP file"), "{err}");
    // /dev/zero (no end) and a FIFO (no writer): refused at once, not read forever
    for endless in ["/dev/zero"] {
        let (code, _, err) = rerun(&[endless]);
        assert_eq!(code, Some(2), "{err}");
        assert!(err.contains("not a regular file"), "{err}");
    }
    let fifo = dir.join("fifo.mcap");
    let made = Command::new("mkfifo").arg(&fifo).status().is_ok_and(|s| s.success());
    if made {
        let (code, _, err) = rerun(&[fifo.to_str().unwrap()]);
        assert_eq!(code, Some(2), "{err}");
        assert!(err.contains("not a regular file"), "{err}");
    } else {
        eprintln!("NOT CHECKED: a FIFO as the recording (mkfifo is not on this machine)");
    }
    // a huge sparse file: refused by its size, not read
    let huge = dir.join("huge.mcap");
    let f = std::fs::File::create(&huge).unwrap();
    f.set_len(5 << 30).unwrap();
    let (code, _, err) = rerun(&[huge.to_str().unwrap()]);
    assert_eq!(code, Some(2), "{err}");
    assert!(err.contains("larger than"), "{err}");
    let _ = std::fs::remove_file(&huge);
    // a folder this user cannot read: "permission denied", not "no recording here" (as
    // root, whom no permission stops, the check runs as the user nobody)
    let locked = dir.join("locked");
    std::fs::create_dir_all(&locked).unwrap();
    std::fs::write(locked.join("run.mcap"), b"x").unwrap();
    use std::os::unix::fs::PermissionsExt;
    std::fs::set_permissions(&locked, std::fs::Permissions::from_mode(0o000)).unwrap();
    let root = unsafe { libc::geteuid() } == 0;
    let mut cmd = if root {
        let mut c = Command::new("setpriv");
        c.args(["--reuid=65534", "--regid=65534", "--clear-groups", HILBENCH]);
        c
    } else {
        Command::new(HILBENCH)
    };
    match cmd.arg("rerun").arg(&locked).output() {
        Ok(out) if !root || out.status.code() != Some(127) => {
            let err = String::from_utf8_lossy(&out.stderr);
            assert_eq!(out.status.code(), Some(2), "{err}");
            assert!(err.contains("ermission denied") && !err.contains("no recording"), "{err}");
        }
        _ => eprintln!("NOT CHECKED: an unreadable run folder (setpriv could not run hilbench as nobody)"),
    }
    std::fs::set_permissions(&locked, std::fs::Permissions::from_mode(0o755)).unwrap();
    // a recording without the board's inputs (as older benches wrote them): the
    // documented example run folders of docs/ predate it
    let r = run("rerun-src", &["--clock", "lockstep", "--duration", "1"], Duration::from_secs(60));
    r.expect_summary();
    let stripped = dir.join("stripped.mcap");
    without(&r.dir.join("run.mcap"), &stripped, "c.topic == '/plant/input'");
    let (code, _, err) = rerun(&[stripped.to_str().unwrap()]);
    assert_eq!(code, Some(2), "{err}");
    assert!(err.contains("no board inputs (/plant/input)"), "{err}");
    // a truncated recording: cut in its first chunk, nothing to rerun
    let bytes = std::fs::read(r.dir.join("run.mcap")).unwrap();
    let cut = dir.join("cut.mcap");
    std::fs::write(&cut, &bytes[..bytes.len().min(600)]).unwrap();
    let (code, _, err) = rerun(&[cut.to_str().unwrap()]);
    assert_eq!(code, Some(2), "{err}");
}

/// A run in which no command ever reached the plant (every sample lost) has no timing to
/// analyse: `analyze --timing` says so, exit 2 (was: every law "MS-stable NO", exit 0).
#[test]
fn analyze_timing_of_a_run_without_commands_has_nothing_to_analyse() {
    let _one = ONE_AT_A_TIME.lock().unwrap_or_else(|e| e.into_inner());
    let r = run(
        "rerun-no-cmd",
        &["--clock", "lockstep", "--duration", "0.5", "--sensor-link", "loss 100%"],
        Duration::from_secs(60),
    );
    assert!(r.dir.join("run.mcap").exists(), "{}", r.stderr);
    // the run and `sim` of the same trial end alike (one end-of-trial rule)
    let live = r.expect_summary();
    let sim = Command::new(HILBENCH)
        .args(["sim", "--json", "--duration", "0.5", "--sensor-link", "loss 100%"])
        .output()
        .unwrap();
    assert_eq!(sim.status.code(), Some(3), "{}", String::from_utf8_lossy(&sim.stderr));
    let sim: serde_json::Value = serde_json::from_slice(&sim.stdout).unwrap();
    assert_eq!(sim["outcome"], live["outcome"], "sim against run");
    assert!(live["outcome"].as_str().unwrap().starts_with("aborted: no command received"), "{live}");
    let out = Command::new(HILBENCH).args(["analyze", "--timing"]).arg(&r.dir).output().unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(err.contains("nothing to analyse"), "{err}");
}
