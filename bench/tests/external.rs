//! Controllers that are not the bench's own, in the loop (`run --controller-cmd`,
//! `run --external-controller`): the paper's PD+ written in Python from the wire
//! protocol (docs/protocol.md), a Rust law of one's own (controller/examples/pi_law.rs),
//! and faulty external controllers against which the plant's protections hold.

mod support;
use std::path::PathBuf;
use std::process::{Command, Stdio};
use std::sync::Mutex;
use std::time::Duration;
use support::*;

static ONE_AT_A_TIME: Mutex<()> = Mutex::new(());
const TIMEOUT: Duration = Duration::from_secs(120);

fn repo() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("..")
}

/// `PYTHON PATH ARGS` as a shell command, with the tests' own Python (support/python.rs).
fn python(script: &str, args: &str) -> String {
    format!("{} {} {args}", python_str(), repo().join(script).display())
}

const PD_PLUS: &str = "examples/python/pd_plus.py";

/// In lockstep, the Python PD+ gives the bench's `--controller pd-plus` summary: equal
/// to 1e-9 relative (here: bit for bit, the same operations in the same order).
#[test]
fn python_pd_plus_in_lockstep_gives_the_bench_summary() {
    let _guard = ONE_AT_A_TIME.lock().unwrap_or_else(|e| e.into_inner());
    let args = ["--controller", "pd-plus", "--duration", "4"];
    let cmd = python(PD_PLUS, "");
    let r = run("py-lockstep", &[&args[..], &["--clock", "lockstep", "--controller-cmd", &cmd]].concat(), TIMEOUT);
    let live = r.expect_summary();
    let bench = sim(&args);
    assert_eq!(live["outcome"], "complete", "{}", r.stderr);
    for k in ["l2_true_rad_s", "l2_measured_rad_s"] {
        let (a, b) = (live[k].as_f64().unwrap(), bench[k].as_f64().unwrap());
        assert!((a - b).abs() <= 1e-9 * b.abs(), "{k}: {a} vs {b}");
    }
    for i in 0..2 {
        let (a, b) = (
            live["max_abs_error_true_rad_s"][i].as_f64().unwrap(),
            bench["max_abs_error_true_rad_s"][i].as_f64().unwrap(),
        );
        assert!((a - b).abs() <= 1e-9 * b.abs(), "max error {i}: {a} vs {b}");
    }
    assert_eq!(live["saturated_ticks"], bench["saturated_ticks"]);
    assert_eq!(live["messages"]["rejected"], 0);
    println!(
        "python pd+ lockstep L2 {} (bench {}); bit for bit: {}",
        live["l2_true_rad_s"],
        bench["l2_true_rad_s"],
        live["l2_true_rad_s"] == bench["l2_true_rad_s"]
    );
}

/// In real time, the Python PD+ completes a 10-s trial; its round trip is printed beside
/// the bench's controller's (BENCHMARKS.md has the figures).
#[test]
fn python_pd_plus_in_real_time_completes() {
    let _guard = ONE_AT_A_TIME.lock().unwrap_or_else(|e| e.into_inner());
    let cmd = python(PD_PLUS, "");
    let r = run("py-realtime", &["--controller", "pd-plus", "--clock", "realtime", "--controller-cmd", &cmd], TIMEOUT);
    let s = r.expect_summary();
    assert_eq!(s["outcome"], "complete", "{}", r.stderr);
    // it tracks (0.051 rad/s in a quiet run, as the bench's PD+); a stall of the shared
    // machine under the interpreter (20 ms, seen once) trips the watchdog and gives 0.36
    let l2 = s["l2_true_rad_s"].as_f64().unwrap();
    match machine_was_busy(&s) {
        Some(why) => say_not_checked("the Python PD+ tracks in real time", &format!("L2 {l2:.4}: {why}")),
        None => assert!(l2 < 1.0, "it tracks: {s}"),
    }
    println!("python pd+ real time: rtt {} L2 {}", s["rtt_us"], s["l2_true_rad_s"]);
    // a controller of one's own: its run reruns exactly too (its commands recomputed if
    // they are the bench's law's bit for bit, else replayed as recorded)
    let j = assert_reruns_exactly(&r.dir, &s);
    println!("python pd+ rerun: commands {}", j["commands"]);
}

/// A Rust law of one's own (controller/examples/pi_law.rs, built by `cargo test` with the
/// workspace's examples) runs in the loop.
#[test]
fn the_rust_example_law_runs_in_the_loop() {
    let _guard = ONE_AT_A_TIME.lock().unwrap_or_else(|e| e.into_inner());
    let exe = std::env::current_exe().unwrap();
    let example = exe.parent().and_then(|d| d.parent()).unwrap().join("examples").join("pi_law");
    assert!(example.exists(), "{} not built: cargo build --release --examples", example.display());
    let r = run(
        "rust-law",
        &["--clock", "lockstep", "--duration", "2", "--controller-cmd", example.to_str().unwrap()],
        TIMEOUT,
    );
    let s = r.expect_summary();
    assert_eq!(s["outcome"], "complete", "{}", r.stderr);
    assert_eq!(s["samples_measured"], 801, "its traces reached the monitor: {s}");
    let l2 = s["l2_true_rad_s"].as_f64().unwrap();
    assert!(l2 > 0.0 && l2 < 2.0, "a PI law tracks, if less well than the paper's: {l2}");
}

/// `--external-controller` starts no controller and says where one joins; the bench's
/// own controller started by hand there closes the loop, as in `sim`.
#[test]
fn an_external_controller_joins_by_bench_id() {
    let _guard = ONE_AT_A_TIME.lock().unwrap_or_else(|e| e.into_inner());
    let args = ["--controller", "pd-plus", "--duration", "2"];
    let run = start("ext-join", &[&args[..], &["--clock", "lockstep", "--external-controller"]].concat());
    let mut stderr = run.stderr;
    // the launcher says where a controller joins as KEY=VALUE lines a shell can take
    let mut said = std::collections::HashMap::new();
    use std::io::BufRead;
    while said.len() < 3 {
        let mut line = String::new();
        assert!(stderr.read_line(&mut line).unwrap() > 0, "the launcher did not say where to join: {said:?}");
        if let Some((k, v)) = line.trim_end().split_once('=')
            && k.starts_with("HILBENCH_")
        {
            said.insert(k.to_owned(), v.to_owned());
        }
    }
    assert_eq!(said["HILBENCH_BENCH_ID"], "ext-join");
    let (connect, scenario) = (&said["HILBENCH_CONNECT"], &said["HILBENCH_SCENARIO"]);
    let mut controller = Command::new(HILBENCH)
        .args(["controller", "--bench-id", "ext-join", "--scenario", scenario, "--connect", connect])
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let started = Started { dir: run.dir, child: run.child, stderr, pids: run.pids };
    let out = started.finish(TIMEOUT);
    assert!(wait_bounded(&mut controller, TIMEOUT).is_some_and(|s| s.success()));
    let s = out.expect_summary();
    assert_eq!(s["outcome"], "complete", "{}", out.stderr);
    assert_same_tracking(&s, &sim(&args), "external controller vs sim");
}

/// Faulty external controllers: the plant's protections hold as for the bench's own.
#[test]
fn the_plants_protections_hold_against_faulty_external_controllers() {
    let _guard = ONE_AT_A_TIME.lock().unwrap_or_else(|e| e.into_inner());
    let faulty = |mode: &str| python("bench/tests/python/faulty.py", mode);
    let rt = ["--controller", "pd-plus", "--clock", "realtime", "--duration", "2", "--controller-cmd"];
    // NaN torques: never applied; the arm goes safe at once and the run ends
    let r = run("ext-nan", &[&rt[..], &[&faulty("nan")]].concat(), TIMEOUT);
    let s = r.expect_summary();
    assert_eq!(s["outcome"], "aborted: the controller sent a non-finite or out-of-range torque", "{}", r.stderr);
    assert_eq!(r.status.and_then(|s| s.code()), Some(3));
    // random bytes instead of commands: every one rejected, none applied, arm safe
    let r = run("ext-garbage", &[&rt[..], &[&faulty("garbage")]].concat(), TIMEOUT);
    let s = r.expect_summary();
    assert!(s["outcome"].as_str().unwrap().starts_with("aborted: no command received"), "{s}");
    assert!(s["messages"]["rejected"].as_u64().unwrap() > 700, "{s}");
    // well-formed answers to samples never taken: every one rejected, nothing applied
    // (a trial in which no command took effect is not complete)
    let r = run("ext-future", &[&rt[..], &[&faulty("future")]].concat(), TIMEOUT);
    let s = r.expect_summary();
    assert!(s["outcome"].as_str().unwrap().starts_with("aborted: no command received"), "{s}");
    assert_eq!(r.status.and_then(|s| s.code()), Some(3), "{}", r.stderr);
    assert!(s["messages"]["rejected"].as_u64().unwrap() > 700, "{s}");
    // a controller of wire protocol 1 (two joints, no count): every command refused, the
    // plant says why (its log), none applied
    let r = run("ext-v1", &[&rt[..], &[&faulty("v1")]].concat(), TIMEOUT);
    let s = r.expect_summary();
    assert!(s["outcome"].as_str().unwrap().starts_with("aborted: no command received"), "{s}");
    assert!(s["messages"]["rejected"].as_u64().unwrap() > 700, "{s}");
    let plant_log = std::fs::read_to_string(r.dir.join("plant.log")).unwrap();
    assert!(plant_log.contains("a frame of wire protocol 1"), "{plant_log}");
    // nothing at all
    let r = run("ext-silent", &[&rt[..], &[&faulty("silent")]].concat(), TIMEOUT);
    let s = r.expect_summary();
    assert!(s["outcome"].as_str().unwrap().starts_with("aborted: no command received"), "{s}");
    // silent in lockstep: the plant's own decision after its 10-s wait, with its end
    // event (the monitor does not read it as a plant lost)
    let ls = ["--controller", "pd-plus", "--clock", "lockstep", "--duration", "1", "--controller-cmd"];
    let r = run("ext-silent-ls", &[&ls[..], &[&faulty("silent")]].concat(), TIMEOUT);
    let s = r.expect_summary();
    assert_eq!(
        s["outcome"],
        "aborted: the controller stopped answering (10 s for an answer in lockstep; in real time 2 s, or the reconnect window, without a command)",
        "{s}"
    );
    assert_eq!(r.status.and_then(|s| s.code()), Some(3), "{}", r.stderr);
    let plant_log = std::fs::read_to_string(r.dir.join("plant.log")).unwrap();
    assert!(plant_log.contains("no command for samples [0]"), "{plant_log}");
    // every answer 8 ms late (more than three ticks): each counted late and applied by
    // the actuation rule, the round trip shows the lag (the watchdog trips only where a
    // gap between fresh commands exceeds W ticks, which the lag may or may not make)
    let r = run("ext-late", &[&rt[..], &[&faulty("late")]].concat(), TIMEOUT);
    let s = r.expect_summary();
    assert!(s["link"]["commands_late"].as_u64().unwrap() > 100, "{s}");
    assert!(s["rtt_us"]["p50"].as_f64().unwrap() > 8000.0, "{s}");
}

/// A board without Zenoh, in Python, running the paper's PD+ behind `hilbench bridge`:
/// over UDP and over a pseudo-terminal (COBS-framed), each gives the bench's PD+
/// summary in lockstep, and the bridge reports what it forwarded and its own latency.
#[test]
fn boards_over_udp_and_serial_run_pd_plus_through_the_bridge() {
    let _guard = ONE_AT_A_TIME.lock().unwrap_or_else(|e| e.into_inner());
    let args = ["--controller", "pd-plus", "--duration", "2"];
    let bench = sim(&args);
    let board_py = repo().join("bench/tests/python/board.py");
    for link in ["udp", "serial"] {
        let name = format!("bridge-{link}");
        let dir = run_dir(&format!("{name}-board"));
        // the board reads the same scenario the run will use
        let scenario = dir.join("scenario.toml");
        std::fs::write(&scenario, "duration_s = 2.0\nclock = \"lockstep\"\n[controller]\nlaw = \"pd-plus\"\n").unwrap();
        let mut board = Command::new(support::python());
        board.arg(&board_py);
        match link {
            "udp" => board.args(["udp", "0"]),
            _ => board.arg("serial"),
        };
        let mut board = board.arg(&scenario).stdout(Stdio::piped()).stderr(Stdio::piped()).spawn().unwrap();
        let mut first = String::new();
        {
            use std::io::BufRead;
            std::io::BufReader::new(board.stdout.as_mut().unwrap()).read_line(&mut first).unwrap();
        }
        let target = match link {
            "udp" => format!("--udp 127.0.0.1:{}", first.trim()),
            _ => format!("--serial {}", first.trim()),
        };
        let bridge = format!(
            "{HILBENCH} bridge --bench-id $HILBENCH_BENCH_ID --scenario $HILBENCH_SCENARIO --connect $HILBENCH_CONNECT {target}"
        );
        let r = run(&name, &[&args[..], &["--clock", "lockstep", "--controller-cmd", &bridge]].concat(), TIMEOUT);
        let _ = board.kill();
        let _ = board.wait();
        let live = r.expect_summary();
        assert_eq!(live["outcome"], "complete", "{link}: {}", r.stderr);
        assert_same_tracking(&live, &bench, &format!("PD+ on a board over {link} vs the bench's"));
        let log = std::fs::read_to_string(r.dir.join("controller.log")).unwrap();
        let report: serde_json::Value = serde_json::from_str(
            log.lines().find_map(|l| l.strip_prefix("hilbench bridge: ")).unwrap_or_else(|| panic!("{log}")),
        )
        .unwrap();
        assert_eq!(report["forwarded"], 801, "{report}");
        assert_eq!(report["answered"], 801, "{report}");
        assert_eq!(report["malformed"], 0, "{report}");
        // in lockstep every trace is waited for, however slow the board: all measured
        assert_eq!(report["traces_missing"], 0, "{report}");
        assert_eq!(live["samples_measured"], 801, "{live}");
        assert!(report["bridge_us"]["p50"].as_f64().unwrap() > 0.0, "{report}");
        println!("bridge over {link}: {report}");
    }
}

/// A board that answers every sample but sends no trace (traces are optional): in real
/// time the bridge does not wait for the trace after each command, so the loop keeps
/// up; and with no trace the measured L2 is not measured (null), not a perfect 0.
#[test]
fn a_board_without_traces_keeps_up_and_its_measured_l2_is_null() {
    let _guard = ONE_AT_A_TIME.lock().unwrap_or_else(|e| e.into_inner());
    let dir = run_dir("bridge-no-trace-board");
    let scenario = dir.join("scenario.toml");
    std::fs::write(&scenario, "duration_s = 3.0\nclock = \"realtime\"\n[controller]\nlaw = \"pd-plus\"\n").unwrap();
    let mut board = Command::new(support::python())
        .arg(repo().join("bench/tests/python/board.py"))
        .args(["udp", "0"])
        .arg(&scenario)
        .env("HILBENCH_BOARD_NO_TRACE", "1")
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let mut port = String::new();
    {
        use std::io::BufRead;
        std::io::BufReader::new(board.stdout.as_mut().unwrap()).read_line(&mut port).unwrap();
    }
    let bridge = format!(
        "hilbench bridge --bench-id $HILBENCH_BENCH_ID --scenario $HILBENCH_SCENARIO --connect $HILBENCH_CONNECT --udp 127.0.0.1:{}",
        port.trim()
    );
    let args = ["--controller", "pd-plus", "--duration", "3", "--clock", "realtime", "--controller-cmd", &bridge];
    let r = run("bridge-no-trace", &args, TIMEOUT);
    let _ = board.kill();
    let _ = board.wait();
    let s = r.expect_summary();
    assert_eq!(s["outcome"], "complete", "{}", r.stderr);
    assert!(s["l2_measured_rad_s"].is_null(), "no trace, no measured L2: {s}");
    assert_eq!(s["samples_measured"], 0);
    // waiting 2 ms for a trace after every command put the loop seconds behind
    let p50 = s["rtt_us"]["p50"].as_f64().unwrap();
    assert!(p50 < 20_000.0, "round trip p50 {p50} us");
    // that regression made nearly every command late; a busy shared machine makes some
    // late (351 of 1201 seen under CI's load): the 10 % bound holds on a quiet one
    let (late, ticks) = (s["link"]["commands_late"].as_f64().unwrap(), s["ticks"].as_f64().unwrap());
    assert!(late < 0.9 * ticks, "{late} of {ticks} commands late: {}", s["link"]);
    if let Some(why) = machine_was_busy(&s) {
        say_not_checked("a board without traces keeps up", &format!("{late} of {ticks} commands late: {why}"));
    } else {
        assert!(late < 0.1 * ticks, "{late} of {ticks} commands late on a quiet machine: {}", s["link"]);
    }
}

/// Starts bench/tests/python/board.py over UDP with `env`, for `scenario`; returns it, its
/// port and its stdout (after the port line).
fn udp_board(
    scenario: &std::path::Path,
    env: &[(&str, &str)],
) -> (std::process::Child, String, std::io::BufReader<std::process::ChildStdout>) {
    use std::io::BufRead;
    let mut board = Command::new(support::python());
    board.arg(repo().join("bench/tests/python/board.py")).args(["udp", "0"]).arg(scenario);
    for (k, v) in env {
        board.env(k, v);
    }
    let mut board = board.stdout(Stdio::piped()).stderr(Stdio::piped()).spawn().unwrap();
    let mut out = std::io::BufReader::new(board.stdout.take().unwrap());
    let mut port = String::new();
    out.read_line(&mut port).unwrap();
    (board, port.trim().to_owned(), out)
}

fn bridge_cmd(port: &str) -> String {
    format!(
        "hilbench bridge --bench-id $HILBENCH_BENCH_ID --scenario $HILBENCH_SCENARIO --connect $HILBENCH_CONNECT --udp 127.0.0.1:{port}"
    )
}

/// A board that never answers: the trial ends "no command received", and the bridge
/// forwards nothing after the plant's end (its waits for the board no longer hold up
/// the end event), stops by itself, and its report reaches the log.
#[test]
fn the_bridge_stops_at_the_plants_end_whatever_the_board_does() {
    let _guard = ONE_AT_A_TIME.lock().unwrap_or_else(|e| e.into_inner());
    let dir = run_dir("bridge-silent-board");
    let scenario = dir.join("scenario.toml");
    std::fs::write(&scenario, "duration_s = 2.0\nclock = \"realtime\"\n").unwrap();
    let (mut board, port, out) = udp_board(&scenario, &[("HILBENCH_BOARD_SILENT", "1")]);
    let (tx, rx) = std::sync::mpsc::channel();
    std::thread::spawn(move || {
        use std::io::BufRead;
        for line in out.lines().map_while(Result::ok) {
            let _ = tx.send((std::time::Instant::now(), line));
        }
    });
    let bridge = bridge_cmd(&port);
    let r = run("bridge-silent", &["--duration", "2", "--clock", "realtime", "--controller-cmd", &bridge], TIMEOUT);
    let ended = std::time::Instant::now();
    std::thread::sleep(Duration::from_millis(1500));
    let _ = board.kill();
    let _ = board.wait();
    let s = r.expect_summary();
    assert!(s["outcome"].as_str().unwrap().starts_with("aborted: no command received"), "{s}");
    let got: Vec<(std::time::Instant, String)> = rx.try_iter().collect();
    assert!(!got.is_empty(), "the board got samples");
    let after = got.iter().filter(|(t, _)| *t > ended).count();
    assert_eq!(after, 0, "samples forwarded after the launcher ended: {after}");
    let log = std::fs::read_to_string(r.dir.join("controller.log")).unwrap();
    assert!(!r.stderr.contains("killed"), "the bridge stopped by itself: {}", r.stderr);
    let report = log.lines().find_map(|l| l.strip_prefix("hilbench bridge: ")).unwrap_or_else(|| panic!("{log}"));
    let report: serde_json::Value = serde_json::from_str(report).unwrap();
    assert_eq!(report["answered"], 0, "{report}");
    assert!(report["unanswered"].as_u64().unwrap() >= 1, "{report}");
}

/// A board that sends a NaN torque: the documented "non-finite torque" end, not a
/// silent drop at the bridge.
#[test]
fn a_nan_from_a_board_ends_the_trial_as_a_controller_fault() {
    let _guard = ONE_AT_A_TIME.lock().unwrap_or_else(|e| e.into_inner());
    let dir = run_dir("bridge-nan-board");
    let scenario = dir.join("scenario.toml");
    std::fs::write(&scenario, "duration_s = 2.0\nclock = \"lockstep\"\n").unwrap();
    let (mut board, port, _out) = udp_board(&scenario, &[("HILBENCH_BOARD_NAN_AT", "100")]);
    let bridge = bridge_cmd(&port);
    let r = run("bridge-nan", &["--duration", "2", "--clock", "lockstep", "--controller-cmd", &bridge], TIMEOUT);
    let _ = board.kill();
    let _ = board.wait();
    let s = r.expect_summary();
    assert_eq!(s["outcome"], "aborted: the controller sent a non-finite or out-of-range torque", "{s}");
    assert_eq!(r.status.and_then(|st| st.code()), Some(3));
    assert!(s["ticks"].as_u64().unwrap() <= 102, "{s}");
}
