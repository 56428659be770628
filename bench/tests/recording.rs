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
