//! Faults of real processes, each stating what is lost: a controller killed and
//! restarted, the plant killed, the Zenoh path cut and restored, a controller that sends
//! NaN. (A controller or a monitor killed for good: bench/tests/realtime.rs.) Real-time tests
//! share the machine's two cores: they run one at a time.

mod support;
use std::process::{Command, Stdio};
use std::sync::Mutex;
use std::time::Duration;
use support::*;

static ONE_AT_A_TIME: Mutex<()> = Mutex::new(());
const TIMEOUT: Duration = Duration::from_secs(90);

fn log(dir: &std::path::Path, role: &str) -> String {
    std::fs::read_to_string(dir.join(format!("{role}.log"))).unwrap_or_default()
}

/// Controller killed at 2 s, a new one started by hand at 3 s (`--reconnect-ms 8000`:
/// a loaded machine can take seconds to start it and open its Zenoh session):
/// the arm goes safe at once when the controller's token vanishes, the new controller's
/// first command re-arms it (`rearm = "fresh-command"`), and the trial completes. Lost:
/// the commands of the gap; the new controller starts from z = 0.
#[test]
fn a_restarted_controller_rearms_the_arm() {
    let _guard = ONE_AT_A_TIME.lock().unwrap_or_else(|e| e.into_inner());
    let run = start("restart", &["--clock", "realtime", "--duration", "12", "--reconnect-ms", "8000"]);
    let eps = run.endpoints();
    run.wait_ticking();
    std::thread::sleep(Duration::from_secs(2));
    sigkill(run.pids["controller"]);
    std::thread::sleep(Duration::from_secs(1));
    let connect = format!("{},{}", eps["plant"].as_str().unwrap(), eps["monitor"].as_str().unwrap());
    let scenario = run.dir.join("scenario.toml");
    let mut second = Command::new(HILBENCH)
        .args(["controller", "--bench-id", "restart", "--connect", &connect, "--scenario"])
        .arg(&scenario)
        .stderr(Stdio::piped())
        .spawn()
        .expect("the second controller starts");
    let out = run.finish(TIMEOUT);
    let second = wait_bounded(&mut second, Duration::from_secs(20));
    assert!(second.is_some_and(|s| s.success()), "the second controller ends with the trial");
    let s = out.expect_summary();
    assert_eq!(s["outcome"], "complete", "{}\n{}", out.stderr, log(&out.dir, "plant"));
    assert!(out.stderr.contains("the controller was killed by signal 9"), "{}", out.stderr);
    let (trips, safe) = (s["watchdog_trips"].as_u64().unwrap(), s["safe_ticks"].as_u64().unwrap());
    assert!(trips >= 1, "the arm went safe: {s}");
    // about 1 s (400 ticks) of the gap, and not the rest of the trial (the second
    // controller's start took 2.4 s in a CI run)
    assert!((100..2800).contains(&safe), "{safe} safe ticks");
    // the first controller answered for 2 s (800 ticks) and the second from its start to
    // the end: at least as many again
    let measured = s["samples_measured"].as_u64().unwrap();
    assert!(measured > 2400, "both controllers answered: {measured} of 4800");
}

/// Plant killed at 1.5 s: the controller and the monitor see its token vanish and exit
/// with a clear message; the monitor writes the summary up to the kill. Lost: the rest
/// of the trial.
#[test]
fn a_killed_plant_ends_the_others_cleanly() {
    let _guard = ONE_AT_A_TIME.lock().unwrap_or_else(|e| e.into_inner());
    let run = start("kill-plant", &["--clock", "realtime", "--duration", "8"]);
    run.wait_ticking();
    std::thread::sleep(Duration::from_millis(1500));
    sigkill(run.pids["plant"]);
    let out = run.finish(TIMEOUT);
    assert!(out.status.is_some_and(|s| !s.success()), "a dead plant is a failed run");
    assert!(out.stderr.contains("the plant was killed by signal 9"), "{}", out.stderr);
    assert!(log(&out.dir, "controller").contains("the plant of bench kill-plant is gone"), "{}", out.stderr);
    assert!(log(&out.dir, "monitor").contains("the plant vanished"), "{}", log(&out.dir, "monitor"));
    assert!(!out.stderr.contains("; killed"), "the others stopped on their own: {}", out.stderr);
    let s = out.expect_summary();
    assert_eq!(s["outcome"], "aborted: plant lost");
    let n = s["samples_true"].as_u64().unwrap();
    assert!((300..800).contains(&n), "about 1.5 s of statuses: {n}");
}

/// The only Zenoh router between the roles stopped at 2 s and restarted on the same
/// endpoint at 3 s (`--reconnect-ms 5000`): every role loses the others; the plant
/// holds the arm safe until the controller is back, and the trial completes. Lost:
/// the samples, commands and statuses of the outage (counted as lost).
#[test]
fn a_cut_zenoh_path_is_survived_when_restored() {
    let _guard = ONE_AT_A_TIME.lock().unwrap_or_else(|e| e.into_inner());
    let mut router = Router::start("cut-router");
    let args = ["--clock", "realtime", "--duration", "8", "--reconnect-ms", "5000", "--zenoh-config"];
    let run = start("cut", &[&args[..], &[&router.config_arg()]].concat());
    std::thread::sleep(Duration::from_secs(2));
    router.stop();
    std::thread::sleep(Duration::from_secs(1));
    router.restart();
    let out = run.finish(TIMEOUT);
    assert!(out.status.is_some_and(|s| s.success()), "{}", out.stderr);
    let s = out.expect_summary();
    assert_eq!(s["outcome"], "complete");
    assert!(s["watchdog_trips"].as_u64().unwrap() >= 1, "the arm went safe in the outage: {s}");
    let lost = s["messages"]["lost"].as_u64().unwrap();
    assert!(lost >= 400, "at least the second of the outage is lost: {lost}");
    let received = s["messages"]["received"].as_u64().unwrap();
    assert!(received > 1600, "commands flowed again after the restart: {received}");
}

/// From tick 1000 on the controller sends NaN torques (fault injection): the plant never
/// applies one, puts the arm in the safe state at once and ends the run saying why.
#[test]
fn a_non_finite_torque_puts_the_arm_safe_and_ends_the_run() {
    let dir = run_dir("nan");
    let out = Command::new(HILBENCH)
        .args(["run", "--clock", "lockstep", "--json", "--bench-id", "nan", "--out"])
        .arg(&dir)
        .env("HILBENCH_FAULT_NAN_AT_TICK", "1000")
        .output()
        .expect("hilbench runs");
    assert!(!out.status.success(), "a faulty controller is a failed run");
    let s: serde_json::Value = serde_json::from_slice(&out.stdout).expect("a summary");
    assert_eq!(s["outcome"], "aborted: the controller sent a non-finite or out-of-range torque");
    assert_eq!(s["ticks"], 1001, "the arm went safe in the interval after tick 1000: {s}");
    assert!(s["safe_ticks"].as_u64().unwrap() >= 1 && s["watchdog_trips"] == 1, "{s}");
    assert!(s["l2_true_rad_s"].as_f64().unwrap().is_finite());
    assert!(s["messages"]["rejected"].as_u64().unwrap() >= 1);
}

/// A controller still present but silent (stopped by SIGSTOP at 1.5 s, its Zenoh token
/// alive): without commands the watchdog takes the arm safe, and once samples have gone
/// out 2 s without an answer the plant ends the trial "the controller stopped
/// answering", exit 3, not "complete" with the arm safe for most of it. With a delay on
/// the sensor link, whose samples go out when due.
#[test]
fn a_hung_controller_ends_the_trial_not_completes_it() {
    let _guard = ONE_AT_A_TIME.lock().unwrap_or_else(|e| e.into_inner());
    // the samples delayed on the sensor link (they go out when due, not at their tick)
    let run = start("hung", &["--clock", "realtime", "--duration", "8", "--sensor-link", "delay 5ms"]);
    let controller = run.pids["controller"];
    run.wait_ticking();
    std::thread::sleep(Duration::from_millis(1500));
    // SAFETY: a signal to a process this test started
    unsafe { libc::kill(controller, libc::SIGSTOP) };
    let out = run.finish(TIMEOUT);
    // the launcher has killed it already unless it failed to: still stopped, it is ours
    let state = std::fs::read_to_string(format!("/proc/{controller}/stat")).unwrap_or_default();
    if state.rsplit(')').next().is_some_and(|rest| rest.trim_start().starts_with('T')) {
        sigkill(controller);
    }
    let s = out.expect_summary();
    let outcome = s["outcome"].as_str().unwrap_or_default();
    assert!(outcome.starts_with("aborted: the controller stopped answering"), "{outcome}\n{}", out.stderr);
    assert_eq!(out.status.and_then(|c| c.code()), Some(3), "{}", out.stderr);
    assert!(log(&out.dir, "plant").contains("no command for 2s while samples went out"), "{}", log(&out.dir, "plant"));
    // the trial ended about 2 s after the stop, not at its 8 s (3200 ticks)
    let ticks = s["ticks"].as_u64().unwrap();
    assert!((800..2400).contains(&ticks), "{ticks} ticks");
}
