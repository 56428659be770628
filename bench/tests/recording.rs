//! run.mcap: the recording re-derives the live summary exactly.

mod support;
use std::process::Command;
use std::time::Duration;
use support::*;

#[test]
fn replay_of_the_recording_equals_the_live_summary() {
    let args = ["--clock", "lockstep", "--duration", "3", "--sensor-link", "delay 1ms 0.5ms loss 2%"];
    let r = run("rec-replay", &args, Duration::from_secs(120));
    assert!(r.status.is_some_and(|s| s.success()), "{}", r.stderr);
    let live = r.expect_summary();
    let mcap = run_dir_path("rec-replay").join("run.mcap");
    let out = Command::new(HILBENCH).args(["replay", "--json"]).arg(&mcap).output().unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let replayed: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(replayed, live, "the whole summary, timing included");
    assert!(live["link"]["samples_lost"].as_u64().unwrap() > 0);
}

/// What q / Ctrl-C on the dashboard does: a Stop on `hil/<id>/control`. The trial ends
/// at the next tick, the run exits cleanly, and the recording is complete.
#[test]
fn a_stop_request_ends_the_run_with_a_complete_recording() {
    use zenoh::Wait;
    let router = Router::start("rec-stop-net");
    let cfg = router.config_arg();
    let session = zenoh::open(zenoh::Config::from_file(&router.client_config).unwrap()).wait().unwrap();
    let control = session.declare_publisher("hil/rec-stop/control").wait().unwrap();
    let runner = std::thread::spawn(move || {
        run("rec-stop", &["--clock", "realtime", "--duration", "20", "--zenoh-config", &cfg], Duration::from_secs(60))
    });
    std::thread::sleep(Duration::from_millis(2500));
    control.put(hil_common::wire::encode(&hil_common::wire::Control::Stop)).wait().unwrap();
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
