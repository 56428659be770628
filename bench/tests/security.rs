//! Hostile sessions on a bench's keys (`hilbench attack`) during lockstep runs: what
//! they publish never changes the trial.

mod support;
use std::process::{Command, Stdio};
use std::time::Duration;
use support::*;

const TIMEOUT: Duration = Duration::from_secs(180);
/// Long enough (about 2-4 s of wall time) for the attackers to join while it runs.
const TRIAL: [&str; 4] = ["--clock", "lockstep", "--duration", "40"];

/// Starts `hilbench attack ARGS`: it ends with the bench's end event, or after `seconds`.
fn attack(args: &[&str], seconds: u32) -> std::process::Child {
    Command::new(HILBENCH)
        .arg("attack")
        .args(args)
        .args(["--seconds", &seconds.to_string()])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("the attacker starts")
}

fn report(mut child: std::process::Child) -> serde_json::Value {
    use std::io::Read;
    let status = wait_bounded(&mut child, TIMEOUT);
    let (mut out, mut err) = (String::new(), String::new());
    child.stdout.take().map(|mut o| o.read_to_string(&mut out));
    child.stderr.take().map(|mut e| e.read_to_string(&mut err));
    assert!(status.is_some_and(|s| s.success()), "attack: {err}");
    serde_json::from_str(&out).unwrap_or_else(|e| panic!("attack report: {e}: {out}"))
}

/// Garbage, replays, bit-flipped, truncated and misaddressed copies of everything the
/// bench says, from a session joined to all three roles: every one is counted and
/// dropped, and the trial is bit for bit the undisturbed one.
#[test]
fn a_flood_of_garbage_replays_and_flips_changes_nothing() {
    let clean = sim(&TRIAL[2..]);
    let run = start("attacked", &TRIAL);
    let eps: Vec<String> = run.endpoints().values().filter_map(|v| v.as_str().map(str::to_owned)).collect();
    assert_eq!(eps.len(), 3, "one endpoint per role");
    let attacker = attack(&["--bench-id", "attacked", "--connect", &eps.join(",")], 120);
    let out = run.finish(TIMEOUT);
    let summary = out.expect_summary();
    let r = report(attacker);
    assert!(r["overheard_samples"].as_u64().unwrap() > 1000, "the attack overlapped the trial: {r}");
    assert_eq!(summary["outcome"], "complete", "{}", out.stderr);
    assert_same_tracking(&summary, &clean, "attacked lockstep vs sim");
    assert_eq!(summary["ticks"], clean["ticks"]);
    let rejected = summary["messages"]["rejected"].as_u64().unwrap();
    assert!(rejected > r["overheard"].as_u64().unwrap(), "rejected {rejected} of the attack {r}");
    assert_eq!(summary["messages"]["lost"], 0);
    assert_eq!(summary["watchdog_trips"], 0);
}

/// The secure profile against well-formed forgeries (full-scale and NaN torques, future
/// samples, statuses, stop requests, end events) from an authenticated read-only user,
/// and against a session without credentials: nothing reaches the roles, and the trial
/// is the undisturbed one.
#[test]
fn the_secure_profile_keeps_forgers_out() {
    let clean = sim(&TRIAL[2..]);
    let run = start("secure", &[&TRIAL[..], &["--secure"]].concat());
    let router = run.endpoints()["router"].as_str().expect("a router endpoint").to_owned();
    let secure = run.dir.join("secure");
    let (client, creds) = (secure.join("client.json5"), secure.join("credentials.txt"));
    let (client, creds) = (client.to_str().unwrap(), creds.to_str().unwrap());
    let base = ["--bench-id", "secure", "--zenoh-config", client, "--connect", &router, "--forge"];
    let observer = attack(&[&base[..], &["--zenoh-user", "observer", "--zenoh-credentials", creds]].concat(), 120);
    let outsider = attack(&base, 8);
    let out = run.finish(TIMEOUT);
    let summary = out.expect_summary();
    let r = report(observer);
    let o = outsider.wait_with_output().expect("the outsider ends");
    assert!(r["overheard_samples"].as_u64().unwrap() > 1000, "the observer heard the trial: {r}");
    assert!(r["forged"].as_u64().unwrap() > 1000, "{r}");
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success() && err.contains("Unable to connect"), "no credentials, no session: {err}");
    assert_eq!(summary["outcome"], "complete", "{}", out.stderr);
    assert_same_tracking(&summary, &clean, "secure lockstep under forgery vs sim");
    assert_eq!(summary["messages"]["rejected"], 0, "the router dropped every forgery before the roles");
    assert_eq!(summary["watchdog_trips"], 0);
}
