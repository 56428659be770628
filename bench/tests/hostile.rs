//! Hostile cases of the second round (issue "honest under every fault, part two") that
//! the bench now handles: signals to `router` and `sim`, `--tui` without a terminal, a
//! trial too long for its tick count, a controller command that names `hilbench` by
//! its bare name.

mod support;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};
use support::*;

fn signal(child: &std::process::Child, sig: i32) {
    // SAFETY: kill(2) on a child this test started and has not reaped
    assert_eq!(unsafe { libc::kill(child.id() as i32, sig) }, 0);
}

/// `hilbench router` ends on SIGTERM and on SIGINT, 128 + the signal, at once.
#[test]
fn the_router_stops_on_a_signal() {
    for (sig, code) in [(libc::SIGTERM, 143), (libc::SIGINT, 130)] {
        let mut cmd = Command::new(HILBENCH);
        cmd.arg("router").stderr(Stdio::null());
        let (mut router, _ep) = spawn_listening(cmd, &format!("router-signal-{sig}"));
        signal(&router, sig);
        let st =
            wait_bounded(&mut router, Duration::from_secs(5)).unwrap_or_else(|| panic!("router ignored signal {sig}"));
        assert_eq!(st.code(), Some(code), "signal {sig}");
    }
}

/// SIGTERM to `hilbench sim` ends the trial at the next tick: "aborted: stopped", with
/// the ticks it ran, exit 143; not a "complete" trial.
#[test]
fn sim_stops_on_sigterm_and_says_so() {
    // a day of ticks: far longer than the test waits
    let mut sim = Command::new(HILBENCH)
        .args(["sim", "--json", "--duration", "86400"])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    std::thread::sleep(Duration::from_millis(700));
    let sent = Instant::now();
    signal(&sim, libc::SIGTERM);
    let st = wait_bounded(&mut sim, Duration::from_secs(20)).expect("sim stops");
    assert!(sent.elapsed() < Duration::from_secs(10), "it stopped at the next tick, not at the end");
    let out = sim.wait_with_output().unwrap();
    assert_eq!(st.code(), Some(143), "{}", String::from_utf8_lossy(&out.stderr));
    let s: serde_json::Value = serde_json::from_slice(&out.stdout).expect("the summary of the cut trial");
    assert_eq!(s["outcome"], "aborted: stopped", "{s}");
    let ran = s["samples_true"].as_u64().unwrap();
    assert!(ran > 0 && ran < 34_560_001, "{ran} ticks");
    assert_eq!(s["ticks"].as_u64(), Some(ran - 1), "{s}");
}

/// `run --tui` with stdout not a terminal is refused before anything starts.
#[test]
fn the_dashboard_without_a_terminal_is_refused() {
    let dir = run_dir("tui-no-tty");
    let out = Command::new(HILBENCH).args(["run", "--tui", "--out"]).arg(&dir).output().unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(err.contains("--tui") && err.contains("terminal"), "{err}");
    assert!(out.stdout.is_empty(), "nothing drawn: {:?}", String::from_utf8_lossy(&out.stdout));
    assert!(!dir.join("plant.log").exists(), "nothing started");
}

/// More ticks than the bench counts (T / h past 10^8) is refused naming the field,
/// not run with a tick count that wraps.
#[test]
fn a_trial_too_long_for_its_tick_count_is_refused() {
    let dir = run_dir("too-many-ticks");
    let scenario = dir.join("s.toml");
    std::fs::write(&scenario, "duration_s = 50000.0\n[timing]\ntick_ns = 10000\nsubsteps = 10\n").unwrap();
    let out = Command::new(HILBENCH).args(["sim", "--scenario"]).arg(&scenario).output().unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(err.contains("duration_s") && err.contains("ticks"), "{err}");
}

/// A controller command that names `hilbench` without a path gets this launcher's own
/// (its directory is first on the command's PATH), and closes the loop as in `sim`.
#[test]
fn a_controller_command_finds_this_hilbench_by_name() {
    let args = ["--duration", "1"];
    let cmd = "exec hilbench controller --bench-id $HILBENCH_BENCH_ID --scenario $HILBENCH_SCENARIO --connect $HILBENCH_CONNECT";
    let r = run(
        "bare-hilbench",
        &[&args[..], &["--clock", "lockstep", "--controller-cmd", cmd]].concat(),
        Duration::from_secs(60),
    );
    let s = r.expect_summary();
    assert_eq!(s["outcome"], "complete", "{}", r.stderr);
    assert_same_tracking(&s, &sim(&args), "a controller found on PATH vs sim");
}
