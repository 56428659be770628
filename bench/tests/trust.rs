//! A run is what it says it is (issue: one owner per run folder and role, clean stops
//! on signals, bad input named). Each test reproduces what a careless or hostile user
//! did: two runs in one folder, signals to the launcher and its process group, an
//! impostor token, a second plant, a huge sweep, a full disk. And what a Zenoh session of
//! one's own on a run's network sees (the live metrics) and may ask (a stop). (The tests
//! that open Zenoh sessions of their own live in this file: each test file that does
//! compiles and links Zenoh's client code again.)

mod support;
use std::process::{Command, Stdio};
use std::sync::Mutex;
use std::time::{Duration, Instant};
use support::*;
use zenoh::Wait;

static ONE_AT_A_TIME: Mutex<()> = Mutex::new(());
const TIMEOUT: Duration = Duration::from_secs(60);

/// What a Zenoh subscriber heard: (key, payload).
type Heard = std::sync::Arc<Mutex<Vec<(String, Vec<u8>)>>>;

fn hilbench(args: &[&str]) -> std::process::Output {
    Command::new(HILBENCH).args(args).output().expect("hilbench runs")
}

/// Messages per topic that the standard MCAP reader of Python (`mcap`'s
/// `make_reader().iter_messages()`, which seeks to the summary) reads from `file`.
fn python_mcap_counts(file: &std::path::Path) -> serde_json::Value {
    let script = "import sys, json\n\
        from mcap.reader import make_reader\n\
        n = {}\n\
        with open(sys.argv[1], 'rb') as f:\n\
        \x20   for _, c, _ in make_reader(f).iter_messages():\n\
        \x20       n[c.topic] = n.get(c.topic, 0) + 1\n\
        print(json.dumps(n))\n";
    let out = Command::new(python()).args(["-c", script]).arg(file).output().expect("the tests' Python runs");
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "the standard MCAP reader failed on {}: {err}", file.display());
    serde_json::from_slice(&out.stdout).expect("counts as JSON")
}

fn summary_of(dir: &std::path::Path) -> serde_json::Value {
    let text = std::fs::read_to_string(dir.join("summary.json")).expect("summary.json written");
    serde_json::from_str(&text).expect("summary.json is JSON")
}

/// Sends `sig` to a run 1.5 s into a 20-s real-time trial (to the launcher, or to its
/// whole process group as Ctrl-C in a terminal does) and checks the run stopped cleanly:
/// every process gone, the summary says "aborted: stopped", the recording reads back
/// with the standard reader.
fn stop_by_signal(name: &str, sig: i32, group: bool) {
    let run = start_in_group(name, &["--clock", "realtime", "--duration", "20"], group);
    run.wait_ticking();
    let Started { dir, mut child, .. } = run;
    std::thread::sleep(Duration::from_millis(1500));
    let target = if group { -(child.id() as i32) } else { child.id() as i32 };
    // SAFETY: kill(2) on the launcher we started (or its own process group).
    assert_eq!(unsafe { libc::kill(target, sig) }, 0);
    let status = wait_bounded(&mut child, TIMEOUT).expect("the launcher ends after the signal");
    assert_none_left(name);
    if sig != libc::SIGKILL {
        assert_eq!(status.code(), Some(128 + sig), "a run stopped by a signal exits 128 + the signal");
    }
    let s = summary_of(&dir);
    assert_eq!(s["outcome"], "aborted: stopped", "{s}");
    let ticks = s["samples_true"].as_u64().unwrap();
    assert!((200..2000).contains(&ticks), "about 1.5 s of the trial: {ticks} statuses");
    let counts = python_mcap_counts(&dir.join("run.mcap"));
    assert_eq!(counts["/plant/status"].as_u64(), Some(ticks), "every status is in the recording: {counts}");
    assert_eq!(counts["/scenario"], 1);
}

#[test]
fn sigterm_to_the_launcher_stops_the_run_cleanly() {
    let _guard = ONE_AT_A_TIME.lock().unwrap_or_else(|e| e.into_inner());
    stop_by_signal("sig-term", libc::SIGTERM, false);
}

#[test]
fn sigint_to_the_launcher_stops_the_run_cleanly() {
    let _guard = ONE_AT_A_TIME.lock().unwrap_or_else(|e| e.into_inner());
    stop_by_signal("sig-int", libc::SIGINT, false);
}

/// SIGTERM to the plant alone (a service manager, an admin): the trial ends cleanly and
/// the run says it was stopped by that signal, exit 143 (it said 0, as for a trial run
/// to its end, to whoever scripted it); no role is called failed.
#[test]
fn a_signal_to_the_plant_alone_stops_the_run_by_that_signal() {
    let _guard = ONE_AT_A_TIME.lock().unwrap_or_else(|e| e.into_inner());
    let run = start("plant-term", &["--clock", "realtime", "--duration", "20"]);
    run.wait_ticking();
    std::thread::sleep(Duration::from_millis(1000));
    // SAFETY: kill(2) on the plant our run started.
    assert_eq!(unsafe { libc::kill(run.pids["plant"], libc::SIGTERM) }, 0);
    let out = run.finish(TIMEOUT);
    assert_eq!(out.status.and_then(|s| s.code()), Some(128 + libc::SIGTERM), "{}", out.stderr);
    let s = out.expect_summary();
    assert_eq!(s["outcome"], "aborted: stopped", "{s}");
    assert!(s["ticks"].as_u64().unwrap() < 8000, "the trial ended at the stop: {s}");
    assert!(!out.stderr.contains("hilbench: the "), "no role failed: {}", out.stderr);
}

/// SIGTERM then SIGINT to the plant alone: what a Ctrl-C to the process group becomes
/// when the plant handles the launcher's forwarded SIGTERM before the group's SIGINT.
/// That is one stop, not the "second Ctrl-C" that exits at once: the plant ends the
/// trial, its end event reaches the monitor, the run says "aborted: stopped".
#[test]
fn sigterm_then_sigint_is_one_stop_not_two() {
    let _guard = ONE_AT_A_TIME.lock().unwrap_or_else(|e| e.into_inner());
    let run = start("term-int", &["--clock", "realtime", "--duration", "20"]);
    run.wait_ticking();
    std::thread::sleep(Duration::from_millis(1500));
    let plant = run.pids["plant"];
    // SAFETY: kill(2) on the plant our run started.
    assert_eq!(unsafe { libc::kill(plant, libc::SIGTERM) }, 0);
    // the SIGINT right after the plant took the SIGTERM (two signals pending at once are
    // delivered lowest number first, SIGINT: that would be another case)
    let pending = |st: &str| {
        st.lines()
            .filter_map(|l| l.strip_prefix("ShdPnd:").or_else(|| l.strip_prefix("SigPnd:")))
            .any(|hex| u64::from_str_radix(hex.trim(), 16).is_ok_and(|m| m & (1 << (libc::SIGTERM - 1)) != 0))
    };
    let taken_by = Instant::now() + Duration::from_secs(5);
    while std::fs::read_to_string(format!("/proc/{plant}/status")).is_ok_and(|st| pending(&st))
        && Instant::now() < taken_by
    {
        std::thread::sleep(Duration::from_micros(200));
    }
    std::thread::sleep(Duration::from_millis(2));
    // SAFETY: as above.
    unsafe { libc::kill(plant, libc::SIGINT) };
    let out = run.finish(TIMEOUT);
    let s = out.expect_summary();
    assert_eq!(s["outcome"], "aborted: stopped", "{}\n{s}", out.stderr);
    assert!(s["messages"]["sent"].as_u64().unwrap() > 0, "the plant's end event, with its counters, arrived: {s}");
    // the stop's signal is the first, SIGTERM: 143 (an exit at once would be 130, and no
    // stop: its summary says "plant lost")
    assert_eq!(out.status.and_then(|s| s.code()), Some(128 + libc::SIGTERM), "{}", out.stderr);
}

#[test]
fn ctrl_c_to_the_process_group_stops_the_run_cleanly() {
    let _guard = ONE_AT_A_TIME.lock().unwrap_or_else(|e| e.into_inner());
    stop_by_signal("sig-group", libc::SIGINT, true);
}

/// SIGKILL cannot be caught: the roles see their launcher die (parent-death signal)
/// and stop as on SIGTERM.
#[test]
fn sigkill_of_the_launcher_leaves_no_role_running() {
    let _guard = ONE_AT_A_TIME.lock().unwrap_or_else(|e| e.into_inner());
    stop_by_signal("sig-kill", libc::SIGKILL, false);
}

/// Two runs in one folder: the second is refused while the first runs (exit 2, naming
/// the folder), and after it unless --overwrite; the first run is undisturbed.
#[test]
fn a_run_folder_has_one_owner() {
    let _guard = ONE_AT_A_TIME.lock().unwrap_or_else(|e| e.into_inner());
    let first = start("folder-a", &["--clock", "realtime", "--duration", "3"]);
    let dir = first.dir.clone();
    let out = hilbench(&[
        "run",
        "--clock",
        "lockstep",
        "--duration",
        "1",
        "--bench-id",
        "folder-b",
        "--out",
        dir.to_str().unwrap(),
    ]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(err.contains("in use by another run") && err.contains(dir.to_str().unwrap()), "{err}");
    let done = first.finish(TIMEOUT);
    assert!(done.status.is_some_and(|s| s.success()), "{}", done.stderr);
    let s = done.expect_summary();
    assert_eq!(s["outcome"], "complete");
    assert_eq!(s["duration_s"], 3.0, "the folder holds the first run's scenario");
    let again = hilbench(&[
        "run",
        "--clock",
        "lockstep",
        "--duration",
        "1",
        "--bench-id",
        "folder-b",
        "--out",
        dir.to_str().unwrap(),
    ]);
    let err = String::from_utf8_lossy(&again.stderr);
    assert_eq!(again.status.code(), Some(2), "{err}");
    assert!(err.contains("holds another run's files") && err.contains("--overwrite"), "{err}");
    let replaced = hilbench(&[
        "run",
        "--clock",
        "lockstep",
        "--duration",
        "1",
        "--bench-id",
        "folder-b",
        "--overwrite",
        "--json",
        "--out",
        dir.to_str().unwrap(),
    ]);
    assert!(replaced.status.success(), "{}", String::from_utf8_lossy(&replaced.stderr));
    assert_eq!(summary_of(&dir)["duration_s"], 1.0, "the folder now holds the second run");
    // no temporary of the atomic writes is left (each is named `.FILE.PID.N.tmp`)
    let temporaries: Vec<_> = std::fs::read_dir(&dir)
        .unwrap()
        .filter_map(|e| e.ok().map(|e| e.file_name().to_string_lossy().into_owned()))
        .filter(|n| n.starts_with('.') && n.ends_with(".tmp"))
        .collect();
    assert!(temporaries.is_empty(), "{temporaries:?}");
}

/// A second `hilbench run` with the same bench id (its own folder): its plant finds the
/// first one and refuses; the first trial is undisturbed.
#[test]
fn a_second_run_on_the_same_bench_id_is_refused() {
    let _guard = ONE_AT_A_TIME.lock().unwrap_or_else(|e| e.into_inner());
    let first = start("dup-run", &["--clock", "realtime", "--duration", "4"]);
    std::thread::sleep(Duration::from_millis(1000));
    // the second plant joins the first run's network, as a plant started by hand would
    let eps = first.endpoints();
    let connect: Vec<String> = eps.values().filter_map(|v| v.as_str().map(str::to_owned)).collect();
    let second_dir = run_dir("dup-run-second");
    let out = Command::new(HILBENCH)
        .args(["plant", "--bench-id", "dup-run", "--scenario"])
        .arg(first.dir.join("scenario.toml"))
        .args(["--connect", &connect.join(",")])
        .current_dir(&second_dir)
        .output()
        .expect("plant runs");
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(err.contains("another plant is already on bench dup-run"), "{err}");
    assert!(!err.contains("plant: plant:"), "one prefix: {err}");
    let done = first.finish(TIMEOUT);
    let s = done.expect_summary();
    assert_eq!(s["outcome"], "complete", "{s}");
    assert_eq!(s["samples_true"], 1601, "every tick of the first trial: {s}");
    assert_eq!(s["messages"]["rejected"], 0, "the second plant sent nothing into the trial: {s}");
    // a stall of a busy shared machine trips the watchdog (seen in CI: 94 ms, 3 trips,
    // L2 12.5): tracking says something about the second plant only on a quiet machine
    let l2 = s["l2_true_rad_s"].as_f64().unwrap();
    match machine_was_busy(&s) {
        Some(why) => say_not_checked("the first trial tracked", &format!("L2 {l2:.4}: {why}")),
        None => assert!(l2 < 0.1, "the first trial tracked: {s}"),
    }
}

/// A Zenoh session of the test on a run's network (peer, connecting to its endpoints).
fn join(endpoints: &[String]) -> zenoh::Session {
    let mut c = zenoh::Config::default();
    c.insert_json5("mode", "\"peer\"").unwrap();
    c.insert_json5("scouting/multicast/enabled", "false").unwrap();
    c.insert_json5("connect/endpoints", &serde_json::to_string(endpoints).unwrap()).unwrap();
    zenoh::open(c).wait().expect("zenoh session")
}

/// A token `alive/plant/...` declared during a trial: the plant ends the trial with an
/// outcome that says so, and the run exits 3.
#[test]
fn a_second_plant_during_a_trial_ends_it() {
    let _guard = ONE_AT_A_TIME.lock().unwrap_or_else(|e| e.into_inner());
    let run = start("dup-token", &["--clock", "realtime", "--duration", "6"]);
    run.wait_ticking();
    std::thread::sleep(Duration::from_millis(1500));
    let eps: Vec<String> = run.endpoints().values().filter_map(|v| v.as_str().map(str::to_owned)).collect();
    let session = join(&eps);
    let _token = session.liveliness().declare_token("hil/dup-token/alive/plant/impostor").wait().unwrap();
    let out = run.finish(TIMEOUT);
    assert_eq!(out.status.and_then(|s| s.code()), Some(3), "{}", out.stderr);
    let s = out.expect_summary();
    assert_eq!(s["outcome"], "aborted: a second plant joined the bench", "{s}");
    assert!(s["samples_true"].as_u64().unwrap() < 1400, "the trial ended early: {s}");
}

/// Roles started by hand on loopback, for the impostor tests.
fn stderr_of(child: &mut std::process::Child) -> String {
    use std::io::Read;
    let mut s = String::new();
    if let Some(mut e) = child.stderr.take() {
        let _ = e.read_to_string(&mut s);
    }
    s
}

/// A session that declares `alive/controller` and never answers: the real-time plant
/// runs its trial with the arm safe, and the outcome says no command came (exit 3).
#[test]
fn a_controller_token_that_never_answers_is_not_a_complete_trial() {
    let _guard = ONE_AT_A_TIME.lock().unwrap_or_else(|e| e.into_inner());
    let id = "mute-controller";
    let dir = run_dir(id);
    let scenario = dir.join("scenario.toml");
    std::fs::write(&scenario, "duration_s = 1.0\nclock = \"realtime\"\n").unwrap();
    let (mut plant, pp) = spawn_role("plant", id, &scenario, &[], &[]);
    let out = dir.join("run");
    let (mut monitor, mp) =
        spawn_role("monitor", id, &scenario, std::slice::from_ref(&pp), &["--out", out.to_str().unwrap()]);
    let session = join(&[pp, mp]);
    // it hears everything (so the plant's publishers match) and answers nothing
    let _sub = session.declare_subscriber(format!("hil/{id}/**")).callback(|_| {}).wait().unwrap();
    let _token = session.liveliness().declare_token(format!("hil/{id}/alive/controller")).wait().unwrap();
    let st = wait_bounded(&mut plant, TIMEOUT).expect("the plant ends");
    let err = stderr_of(&mut plant);
    assert_eq!(st.code(), Some(3), "{err}");
    assert!(err.contains("no command received"), "{err}");
    wait_bounded(&mut monitor, TIMEOUT).expect("the monitor ends");
    let s = summary_of(&out);
    let outcome = s["outcome"].as_str().unwrap();
    assert!(outcome.starts_with("aborted: no command received"), "{outcome}");
    // armed at tick 0, safe once the watchdog (W = 4 ticks) saw no command
    assert!(outcome.contains("(arm safe for 396 of 400 ticks)"), "{outcome}");
}

/// A token `alive/plant` with no plant behind it: the controller and the monitor wait
/// a bounded time for the trial to start, and say what they waited for.
#[test]
fn a_plant_token_without_a_plant_does_not_hold_the_others_forever() {
    let _guard = ONE_AT_A_TIME.lock().unwrap_or_else(|e| e.into_inner());
    let id = "ghost-plant";
    let dir = run_dir(id);
    let scenario = dir.join("scenario.toml");
    std::fs::write(&scenario, "duration_s = 1.0\nclock = \"lockstep\"\n").unwrap();
    let session = {
        let mut c = zenoh::Config::default();
        c.insert_json5("mode", "\"peer\"").unwrap();
        c.insert_json5("scouting/multicast/enabled", "false").unwrap();
        zenoh::open(c).wait().unwrap()
    };
    // a subscriber on every key, so that the roles' publishers find a match
    let _sub = session.declare_subscriber(format!("hil/{id}/**")).callback(|_| {}).wait().unwrap();
    let _token = session.liveliness().declare_token(format!("hil/{id}/alive/plant")).wait().unwrap();
    let started = Instant::now();
    let (mut controller, cp) = spawn_role("controller", id, &scenario, &[], &[]);
    let run = dir.join("run");
    let (mut monitor, mp) =
        spawn_role("monitor", id, &scenario, std::slice::from_ref(&cp), &["--out", run.to_str().unwrap()]);
    // the test's session joins both (it listens on nothing: it connects to them)
    let link = join(&[cp, mp]);
    let _sub2 = link.declare_subscriber(format!("hil/{id}/**")).callback(|_| {}).wait().unwrap();
    let _token2 = link.liveliness().declare_token(format!("hil/{id}/alive/plant")).wait().unwrap();
    for (name, child) in [("controller", &mut controller), ("monitor", &mut monitor)] {
        let st = wait_bounded(child, Duration::from_secs(40)).unwrap_or_else(|| panic!("the {name} waited forever"));
        let err = stderr_of(child);
        assert!(!st.success(), "{name}: {err}");
        assert!(err.contains("did not start the trial within"), "{name}: {err}");
    }
    assert!(started.elapsed() < Duration::from_secs(40));
}

/// Roles started apart with different scenarios (here the controller's law) do not run a
/// trial together: the controller sees the plant's scenario digest in its token and
/// stops (exit 2) naming both digests; the plant sees the controller's and stops too (or,
/// if the controller left before it looked, waits out its presence timeout): no tick.
#[test]
fn roles_of_different_scenarios_refuse_each_other() {
    let _guard = ONE_AT_A_TIME.lock().unwrap_or_else(|e| e.into_inner());
    let id = "other-scenario";
    let dir = run_dir(id);
    let scenario = dir.join("scenario.toml");
    std::fs::write(&scenario, "duration_s = 1.0\nclock = \"lockstep\"\n").unwrap();
    let other = dir.join("other.toml");
    std::fs::write(&other, "duration_s = 1.0\nclock = \"lockstep\"\n[controller]\nlaw = \"pd-plus\"\n").unwrap();
    let (mut plant, pp) = spawn_role("plant", id, &scenario, &[], &["--presence-timeout-s", "5"]);
    let out = dir.join("run");
    let (mut monitor, _) =
        spawn_role("monitor", id, &scenario, std::slice::from_ref(&pp), &["--out", out.to_str().unwrap()]);
    let (mut controller, _) = spawn_role("controller", id, &other, std::slice::from_ref(&pp), &[]);
    let st = wait_bounded(&mut controller, TIMEOUT).expect("the controller ends");
    let err = stderr_of(&mut controller);
    assert_eq!(st.code(), Some(2), "{err}");
    assert!(err.contains("the plant of bench other-scenario runs another scenario (digest"), "{err}");
    assert!(err.contains("give every role of a bench the same scenario file"), "{err}");
    let st = wait_bounded(&mut plant, TIMEOUT).expect("the plant ends");
    let perr = stderr_of(&mut plant);
    // the plant names the other digest too, exit 2; only a controller gone before the
    // plant looked leaves it its presence timeout (exit 1), naming the controller
    match st.code() {
        Some(1) => assert!(perr.contains("timed out after 5s waiting for the controller"), "{perr}"),
        _ => {
            assert_eq!(st.code(), Some(2), "{perr}");
            assert!(perr.contains("runs another scenario"), "{perr}");
        }
    }
    let _ = monitor.kill();
    let _ = monitor.wait();
    // the same file for all three still runs (the digest is the same in every process)
    let run = Command::new(HILBENCH)
        .args(["run", "--scenario", scenario.to_str().unwrap(), "--bench-id", "same-scenario", "--json"])
        .args(["--out", dir.join("same").to_str().unwrap()])
        .output()
        .unwrap();
    assert!(run.status.success(), "{}", String::from_utf8_lossy(&run.stderr));
}

/// A sweep of 9 x 10^7 runs is refused with its count before anything is allocated.
#[test]
fn a_huge_sweep_is_refused_with_its_count() {
    let dir = run_dir("huge-sweep");
    let start = Instant::now();
    let out = hilbench(&["sweep", "--delay", "0ms..10s:1us", "--out", dir.to_str().unwrap()]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(err.contains("90000009") && err.contains("--max-runs"), "{err}");
    assert!(start.elapsed() < Duration::from_secs(5), "refused at once");
    assert!(!dir.join("sweep.csv").exists(), "nothing ran");
}

/// Bad input of every command exits 2 and names the flag or path; exponent numbers
/// parse; role errors carry one prefix.
#[test]
fn bad_input_exits_2_and_names_what_was_wrong() {
    let dir = run_dir("bad-input");
    let file = dir.join("a-file");
    std::fs::write(&file, "not a folder").unwrap();
    let under_file = file.join("sub");
    let empty = dir.join("empty.mcap");
    std::fs::write(&empty, "").unwrap();
    let random = dir.join("random.mcap");
    std::fs::write(&random, [0x5a_u8; 300]).unwrap();
    let missing = dir.join("missing.mcap");
    let d = dir.to_str().unwrap();
    let cases: Vec<(Vec<&str>, &str)> = vec![
        (vec!["attack", "--bench-id", "a/b", "--connect", "tcp/127.0.0.1:1"], "--bench-id"),
        (vec!["coordinate", "--bench-id", "a b"], "--bench-id"),
        (vec!["sweep", "--delay", "0ms..1ms:0ms", "--out", d], "--delay"),
        (vec!["sweep", "--loss", "150%", "--out", d], "--loss"),
        (vec!["sweep", "--controllers", "lqr", "--out", d], "--controllers"),
        (vec!["sweep", "--seeds", "0", "--out", d], "--seeds"),
        (vec!["sweep", "--jobs", "0", "--out", d], "--jobs"),
        (vec!["paper", "--runs", "0", "--out", d], "--runs"),
        (vec!["run", "--out", file.to_str().unwrap()], file.to_str().unwrap()),
        (vec!["run", "--out", under_file.to_str().unwrap()], "a file stands where one of its parent folders should be"),
        (vec!["analyze", "--sensor-link", "delay 60s"], "more than the 1000 the analysis takes"),
        (vec!["sim", "--scenario", "/dev/zero"], "larger than 1 MiB"),
        (
            vec!["paper", "--runs", "1", "--no-study", "--out", under_file.to_str().unwrap()],
            "a file stands where one of its parent folders should be",
        ),
        (vec!["replay", missing.to_str().unwrap()], missing.to_str().unwrap()),
        (vec!["replay", d], "is a folder"),
        (vec!["replay", empty.to_str().unwrap()], "not an MCAP file"),
        (vec!["replay", random.to_str().unwrap()], "not an MCAP file"),
        (vec!["plant", "--bench-id", "x", "--scenario", "/nonexistent/s.toml"], "/nonexistent/s.toml"),
        (vec!["attack", "--bench-id", "x", "--connect", "garbage"], "`garbage` is not a Zenoh endpoint"),
        (vec!["sim", "--duration", "0.003"], "whole number of ticks"),
        (vec!["sim", "--duration", "0.001"], "at least one tick"),
    ];
    for (args, what) in cases {
        let out = hilbench(&args);
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{args:?}: {err}");
        assert!(err.contains(what), "{args:?}: `{what}` not in: {err}");
        assert!(!err.contains("src/") && !err.contains("Error {"), "{args:?}: no debug dump: {err}");
    }
    // the plant's bench id is a flag, not a scenario field, and the prefix is said once
    let scenario = dir.join("s.toml");
    std::fs::write(&scenario, "").unwrap();
    let out = hilbench(&["plant", "--bench-id", "a/b", "--scenario", scenario.to_str().unwrap()]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(err.contains("--bench-id") && !err.contains("scenario field") && !err.contains("plant: plant:"), "{err}");
    // exponent form is a number
    let ok = hilbench(&["sim", "--json", "--duration", "1", "--sensor-link", "delay 1e3us"]);
    assert!(ok.status.success(), "{}", String::from_utf8_lossy(&ok.stderr));
}

/// The run folder on a 64 KiB tmpfs (a mount namespace of the test's own, no root
/// needed where user namespaces are allowed): the monitor runs out of space; the run
/// exits 1 with a message naming the file and the cause; no panic.
#[test]
fn a_full_disk_is_named_not_a_panic() {
    let _guard = ONE_AT_A_TIME.lock().unwrap_or_else(|e| e.into_inner());
    let dir = run_dir("full-disk");
    let mnt = dir.join("small");
    std::fs::create_dir_all(&mnt).unwrap();
    let script = format!(
        "mount -t tmpfs -o size=64k tmpfs {m} && {h} run --clock lockstep --duration 4 --bench-id full-disk --out {m}/run; echo \"exit=$?\"",
        m = mnt.display(),
        h = HILBENCH
    );
    let unshare = if unsafe { libc::geteuid() } == 0 { vec!["-m"] } else { vec!["-r", "-m"] };
    let out = Command::new("unshare").args(&unshare).args(["sh", "-c", &script]).output();
    let out = out.expect("unshare(1) (util-linux) runs this test in a mount namespace of its own");
    let text = format!("{}{}", String::from_utf8_lossy(&out.stdout), String::from_utf8_lossy(&out.stderr));
    let no_mount = text.contains("mount:") || text.contains("unshare:");
    if no_mount && unsafe { libc::geteuid() } != 0 && std::env::var_os("HILBENCH_REQUIRE_ROOT_TESTS").is_none() {
        // written past the test harness's capture, so that a skip shows in every run
        use std::io::Write;
        let _ =
            writeln!(std::io::stderr(), "SKIPPED a_full_disk_is_named_not_a_panic: no mount namespace here: {text}");
        return;
    }
    assert!(!no_mount, "could not make the small tmpfs: {text}");
    assert!(text.contains("exit=1"), "a full disk is an error (exit 1): {text}");
    assert!(!text.contains("panicked") && !text.contains("exit=101"), "no panic: {text}");
    assert!(text.contains("No space left on device"), "the cause is named: {text}");
    assert!(text.contains("run.mcap") || text.contains(".log"), "the file is named: {text}");
    assert_none_left("full-disk");
}

/// An independent Zenoh client (this test's own session, not `hilbench attack`) floods
/// a lockstep bench's keys at more than 10 000 messages a second: exact replays of what
/// it overhears, bit-flipped and truncated copies, random bytes, empty and 4 KiB
/// payloads. The monitor loses no genuine message and the summary is bit for bit the
/// clean one.
#[test]
fn a_flood_pushes_out_no_genuine_message() {
    let _guard = ONE_AT_A_TIME.lock().unwrap_or_else(|e| e.into_inner());
    // long enough (a few seconds of wall time) for the flood to start while it runs
    let trial = ["--clock", "lockstep", "--duration", "120"];
    let clean = sim(&trial[2..]);
    let run = start("flooded", &trial);
    let eps: Vec<String> = run.endpoints().values().filter_map(|v| v.as_str().map(str::to_owned)).collect();
    let session = join(&eps);
    let heard: Heard = Default::default();
    let h = heard.clone();
    let _sub = session
        .declare_subscriber("hil/flooded/**")
        .allowed_origin(zenoh::sample::Locality::Remote)
        .callback(move |s| {
            if let Ok(mut v) = h.lock() {
                v.push((s.key_expr().as_str().to_owned(), s.payload().to_bytes().into_owned()));
                if v.len() > 4096 {
                    v.drain(..2048);
                }
            }
        })
        .wait()
        .unwrap();
    let keys = ["sample", "command", "status", "trace", "event", "control", "metrics"];
    let pubs: Vec<_> = keys
        .iter()
        .map(|k| {
            session
                .declare_publisher(format!("hil/flooded/{k}"))
                .congestion_control(zenoh::qos::CongestionControl::Block)
                .wait()
                .unwrap()
        })
        .collect();
    let stop = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false));
    let st = stop.clone();
    let flooder = std::thread::spawn(move || {
        let mut sent = 0u64;
        let mut x: u64 = 0x9e37_79b9_7f4a_7c15;
        let mut rnd = move || {
            x ^= x << 13;
            x ^= x >> 7;
            x ^= x << 17;
            x
        };
        let start = Instant::now();
        while !st.load(std::sync::atomic::Ordering::Relaxed) && start.elapsed() < Duration::from_secs(60) {
            let last = heard.lock().ok().and_then(|v| v.last().cloned());
            for (i, p) in pubs.iter().enumerate() {
                let mut payloads: Vec<Vec<u8>> = vec![vec![], vec![0xa5; 4096], (0..24).map(|_| rnd() as u8).collect()];
                if let Some((key, bytes)) = &last
                    && key.ends_with(keys[i])
                {
                    payloads.push(bytes.clone()); // an exact replay
                    let mut flipped = bytes.clone();
                    let bit = rnd() as usize % (flipped.len().max(1) * 8);
                    if let Some(b) = flipped.get_mut(bit / 8) {
                        *b ^= 1 << (bit % 8);
                    }
                    payloads.push(flipped);
                    payloads.push(bytes[..bytes.len() / 2].to_vec());
                }
                for b in payloads {
                    let _ = p.put(b).wait();
                    sent += 1;
                }
            }
            // about 20 000 messages a second
            std::thread::sleep(Duration::from_micros(800));
        }
        (sent, start.elapsed())
    });
    // 48 000 lockstep ticks with three roles decoding the flood on 2 cores
    let out = run.finish(Duration::from_secs(180));
    stop.store(true, std::sync::atomic::Ordering::Relaxed);
    let (sent, took) = flooder.join().unwrap();
    let rate = sent as f64 / took.as_secs_f64();
    let summary = out.expect_summary();
    println!("flood: {rate:.0} messages/s; summary {summary}; clean {clean}");
    // a flood of tens of thousands of messages (its rate is wall time: a starved
    // flooder's loop runs less often, not the roles more freely)
    assert!(sent > 10_000, "the flood was {sent} messages ({rate:.0}/s)");
    assert_eq!(summary["outcome"], "complete", "{}", out.stderr);
    assert_same_tracking(&summary, &clean, "flooded lockstep vs sim");
    assert_eq!(summary["messages"]["lost"], 0, "{summary}");
    assert!(summary["messages"]["rejected"].as_u64().unwrap() > 1000, "the flood reached the roles: {summary}");
}

/// Standard profile: a well-formed forged sample of a future tick makes the controller
/// skip the plant's own samples as stale. The lockstep plant sees an answer to a sample
/// it never sent and ends the trial within a second, saying why, instead of waiting out
/// its 10-s reply timeout.
#[test]
fn a_forged_future_sample_ends_a_lockstep_trial_at_once_saying_why() {
    let _guard = ONE_AT_A_TIME.lock().unwrap_or_else(|e| e.into_inner());
    let run = start("forged-sample", &["--clock", "lockstep", "--duration", "80"]);
    std::thread::sleep(Duration::from_millis(800));
    let eps: Vec<String> = run.endpoints().values().filter_map(|v| v.as_str().map(str::to_owned)).collect();
    let session = join(&eps);
    let forged = hil_common::wire::Sample { seq: 0, tick: 31_000, counts: [0, 0].into(), exact: None };
    let put_at = Instant::now();
    // again every 100 ms for 2 s: a put before the controller's subscription reached this
    // fresh session goes nowhere
    let forger = std::thread::spawn(move || {
        while put_at.elapsed() < Duration::from_secs(2) {
            let _ = session.put("hil/forged-sample/sample", hil_common::wire::encode(&forged)).wait();
            std::thread::sleep(Duration::from_millis(100));
        }
    });
    let out = run.finish(TIMEOUT);
    forger.join().unwrap();
    let s = out.expect_summary();
    assert!(
        s["outcome"].as_str().unwrap().starts_with("aborted: the controller answered a sample the plant never sent"),
        "{s}"
    );
    assert_eq!(out.status.and_then(|s| s.code()), Some(3), "{}", out.stderr);
    assert!(put_at.elapsed() < Duration::from_secs(8), "ended {:?} after the forgery", put_at.elapsed());
}

/// Any Zenoh client reads the live metrics: a separate session subscribes to
/// `hil/<id>/metrics` (postcard) and `hil/<id>/metrics/json` and decodes both.
#[test]
fn live_metrics_reach_a_separate_session() {
    let _guard = ONE_AT_A_TIME.lock().unwrap_or_else(|e| e.into_inner());
    let router = Router::start("metrics");
    let mut cfg = zenoh::Config::from_file(&router.client_config).unwrap();
    cfg.insert_json5("mode", "\"client\"").unwrap();
    let session = zenoh::open(cfg).wait().unwrap();
    let bin = session.declare_subscriber("hil/metrics-id/metrics").wait().unwrap();
    let json = session.declare_subscriber("hil/metrics-id/metrics/json").wait().unwrap();
    let r =
        run("metrics-id", &["--clock", "lockstep", "--zenoh-config", &router.config_arg()], Duration::from_secs(120));
    assert!(r.status.is_some_and(|s| s.success()), "{}", r.stderr);
    let summary = r.expect_summary();
    let decoded: Vec<hil_common::wire::LiveMetrics> = std::iter::from_fn(|| bin.try_recv().ok().flatten())
        .map(|s| hil_common::wire::decode(&s.payload().to_bytes()).expect("a valid metrics frame"))
        .collect();
    let as_json: Vec<serde_json::Value> = std::iter::from_fn(|| json.try_recv().ok().flatten())
        .map(|s| serde_json::from_slice(&s.payload().to_bytes()).expect("json"))
        .collect();
    assert!(decoded.len() >= 2, "{} metrics messages", decoded.len());
    assert_eq!(decoded.len(), as_json.len());
    let last = decoded.last().unwrap();
    assert_eq!(last.tick, 4000);
    assert_eq!(
        serde_json::json!(last.l2_true_rad_s),
        summary["l2_true_rad_s"],
        "the final metrics carry the summary's L2"
    );
    assert_eq!(as_json.last().unwrap()["l2_true_rad_s"], summary["l2_true_rad_s"]);
    assert!(decoded.windows(2).all(|w| w[0].tick <= w[1].tick));
}

/// What q / Ctrl-C on the dashboard does: a Stop on `hil/<id>/control`. The trial ends
/// at the next tick, the run exits cleanly, and the recording is complete.
#[test]
fn a_stop_request_ends_the_run_with_a_complete_recording() {
    let _guard = ONE_AT_A_TIME.lock().unwrap_or_else(|e| e.into_inner());
    let router = Router::start("rec-stop-net");
    let cfg = router.config_arg();
    let session = zenoh::open(zenoh::Config::from_file(&router.client_config).unwrap()).wait().unwrap();
    let control = session.declare_publisher("hil/rec-stop/control").wait().unwrap();
    let runner = std::thread::spawn(move || {
        run("rec-stop", &["--clock", "realtime", "--duration", "20", "--zenoh-config", &cfg], Duration::from_secs(60))
    });
    std::thread::sleep(Duration::from_millis(2500));
    // again until the run ends: a put before the roles' subscriptions reached this
    // session (a start-up slowed by load) goes nowhere
    while !runner.is_finished() {
        control.put(hil_common::wire::encode(&hil_common::wire::Control::Stop)).wait().unwrap();
        std::thread::sleep(Duration::from_millis(200));
    }
    let r = runner.join().unwrap();
    assert!(r.status.is_some_and(|s| s.success()), "a stop is a clean end: {}", r.stderr);
    let live = r.expect_summary();
    assert_eq!(live["outcome"], "aborted: stopped");
    assert!(live["ticks"].as_u64().unwrap() < 8000);
    let out = Command::new(HILBENCH)
        .args(["replay", "--json"])
        .arg(run_dir_path("rec-stop").join("run.mcap"))
        .output()
        .unwrap();
    assert!(out.status.success());
    assert!(!String::from_utf8_lossy(&out.stderr).contains("footer"), "the recording was finished");
    let replayed: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(replayed, live);
}

/// A sweep into a full disk (a 64-KiB tmpfs: its rows fit, its figure does not) fails,
/// exit 1, naming the figure and the cause, and leaves nothing torn: no PNG that is not
/// whole, no hidden part of one, every row of sweep.csv whole. Needs `mount` (root):
/// without it, said and not checked.
#[test]
fn a_sweep_on_a_full_disk_says_what_it_could_not_write_and_leaves_nothing_torn() {
    let dir = run_dir("sweep-full-disk");
    let mnt = dir.join("mnt");
    std::fs::create_dir_all(&mnt).unwrap();
    let mounted = Command::new("mount")
        .args(["-t", "tmpfs", "-o", "size=64k", "tmpfs"])
        .arg(&mnt)
        .stderr(Stdio::null())
        .status()
        .is_ok_and(|s| s.success());
    if !mounted {
        support::say_not_checked("a_sweep_on_a_full_disk...", "no tmpfs could be mounted here (needs root)");
        return;
    }
    struct Unmount(std::path::PathBuf);
    impl Drop for Unmount {
        fn drop(&mut self) {
            let _ = Command::new("umount").arg("-l").arg(&self.0).status();
        }
    }
    let _unmount = Unmount(mnt.clone());
    let out_dir = mnt.join("sw");
    let out = hilbench(&[
        "sweep",
        "--engine",
        "in-process",
        "--controllers",
        "pd-plus",
        "--delay",
        "0,2ms",
        "--seeds",
        "1",
        "--duration",
        "0.5",
        "--no-predictions",
        "--jobs",
        "1",
        "--out",
        out_dir.to_str().unwrap(),
    ]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{err}");
    assert!(err.contains("sweep.png") && err.contains("No space left on device"), "{err}");
    for entry in std::fs::read_dir(&out_dir).unwrap() {
        let path = entry.unwrap().path();
        let name = path.file_name().unwrap().to_string_lossy().into_owned();
        assert!(!name.contains("-part-"), "a figure's part left behind: {name}");
        if name.ends_with(".png") {
            let bytes = std::fs::read(&path).unwrap();
            assert!(bytes.ends_with(&[0x49, 0x45, 0x4e, 0x44, 0xae, 0x42, 0x60, 0x82]), "{name} is torn");
        }
    }
    let csv = std::fs::read_to_string(out_dir.join("sweep.csv")).expect("the rows fit");
    let lines: Vec<&str> = csv.lines().collect();
    assert_eq!(lines.len(), 3, "a header and the two points' rows: {csv}");
    // fields of a line, commas inside quotes not counted
    let fields = |l: &str| {
        let mut quoted = false;
        1 + l
            .chars()
            .filter(|&c| {
                quoted ^= c == '"';
                c == ',' && !quoted
            })
            .count()
    };
    assert!(lines.iter().all(|l| fields(l) == fields(lines[0])), "every row whole: {csv}");
}
