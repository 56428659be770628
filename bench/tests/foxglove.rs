//! Foxglove: run.mcap's channels are JSON Schema objects that validate every message
//! and that the shipped layout addresses; a live Foxglove WebSocket client (Python
//! `websockets`, speaking the protocol from its specification) gets every tick's status,
//! equal to what run.mcap holds, with the run's simulated time as its timestamp.

mod support;
use std::path::PathBuf;
use std::process::{Command, Stdio};
use std::time::Duration;
use support::*;

const TIMEOUT: Duration = Duration::from_secs(120);

fn repo() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("..")
}

/// `PYTHON bench/tests/python/foxglove_check.py ARGS`.
fn check(args: &[&str]) -> std::process::Output {
    let script = repo().join("bench/tests/python/foxglove_check.py");
    Command::new(python()).arg(script).args(args).output().expect("the tests' Python runs")
}

#[test]
fn every_recorded_message_validates_and_the_layout_addresses_the_schemas() {
    let r = run("fox-schemas", &["--clock", "lockstep", "--duration", "2"], TIMEOUT);
    r.expect_summary();
    let mcap = r.dir.join("run.mcap");
    let layout = repo().join("assets/foxglove/hilbench.json");
    let out = check(&["check", mcap.to_str().unwrap(), layout.to_str().unwrap()]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let counts: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(counts["messages"]["/plant/status"], 801, "{counts}");
    assert_eq!(counts["messages"]["/monitor/tracking"], 801, "{counts}");
    // the check fails where it should: a field no schema has, an index into a scalar
    for bad in ["/plant/status.no_such_field", "/plant/status.tick[0]", "/no/topic.x"] {
        let mut l: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&layout).unwrap()).unwrap();
        l["configById"]["Plot!errors"]["paths"][0]["value"] = bad.into();
        let broken = r.dir.join("broken-layout.json");
        std::fs::write(&broken, l.to_string()).unwrap();
        let out = check(&["check", mcap.to_str().unwrap(), broken.to_str().unwrap()]);
        assert!(!out.status.success(), "{bad} passed the layout check");
    }
}

#[test]
fn a_foxglove_client_gets_every_tick_live_as_recorded() {
    let id = "fox-live";
    let dir = run_dir(id);
    let scenario = dir.join("s.toml");
    std::fs::write(&scenario, "clock = \"lockstep\"\nduration_s = 2.0\n").unwrap();
    let ports: Vec<u16> = (0..4).map(|_| hilbench::launch::free_port().unwrap()).collect();
    let ep = |p: u16| format!("tcp/127.0.0.1:{p}");
    let out = dir.join("run");
    let fox = format!("127.0.0.1:{}", ports[3]);
    let mut roles = Vec::new();
    for (i, role) in ["plant", "controller", "monitor"].into_iter().enumerate() {
        let others: Vec<String> = (0..3).filter(|j| *j != i).map(|j| ep(ports[j])).collect();
        let mut c = Command::new(HILBENCH);
        c.args([role, "--bench-id", id, "--scenario", scenario.to_str().unwrap()])
            .args(["--listen", &ep(ports[i]), "--connect", &others.join(",")])
            .stderr(std::fs::File::create(dir.join(format!("{role}.log"))).unwrap());
        match role {
            "plant" => {
                c.arg("--wait-start");
            }
            "monitor" => {
                c.args(["--out", out.to_str().unwrap(), "--foxglove", &fox]);
            }
            _ => {}
        }
        roles.push(c.spawn().expect("a role starts"));
    }
    // the client subscribes before the trial starts, so it can get every tick
    let live = dir.join("live.json");
    let script = repo().join("bench/tests/python/foxglove_check.py");
    let mut client = Command::new(python())
        .arg(&script)
        .args(["client", &format!("ws://{fox}"), live.to_str().unwrap(), "/plant/status", "801"])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let mut line = String::new();
    let start = std::time::Instant::now();
    {
        use std::io::BufRead;
        let mut stdout = std::io::BufReader::new(client.stdout.take().unwrap());
        // the monitor may not listen yet: the client retries until it does
        while stdout.read_line(&mut line).unwrap_or(0) == 0 && start.elapsed() < Duration::from_secs(20) {
            std::thread::sleep(Duration::from_millis(100));
        }
    }
    if !line.contains("subscribed") {
        let o = client.wait_with_output().unwrap();
        roles.iter_mut().for_each(|r| {
            let _ = r.kill();
        });
        panic!("the client did not subscribe: {}", String::from_utf8_lossy(&o.stderr));
    }
    let coord = Command::new(HILBENCH)
        .args([
            "coordinate",
            "--json",
            "--bench-id",
            id,
            "--connect",
            &(0..3).map(|j| ep(ports[j])).collect::<Vec<_>>().join(","),
        ])
        .output()
        .expect("the coordinator runs");
    assert!(coord.status.success(), "{}", String::from_utf8_lossy(&coord.stderr));
    let st = wait_bounded(&mut client, TIMEOUT);
    for r in &mut roles {
        wait_bounded(r, TIMEOUT);
    }
    let mut err = String::new();
    use std::io::Read;
    client.stderr.take().map(|mut e| e.read_to_string(&mut err));
    assert!(st.is_some_and(|s| s.success()), "the client: {err}");
    let cmp = check(&["compare", live.to_str().unwrap(), out.join("run.mcap").to_str().unwrap(), "/plant/status"]);
    assert!(cmp.status.success(), "{}", String::from_utf8_lossy(&cmp.stderr));
    let v: serde_json::Value = serde_json::from_slice(&cmp.stdout).unwrap();
    assert_eq!(v["equal"], 801);
    // the timestamps are the run's simulated time: t_k = k h
    let got: Vec<(u64, String)> = serde_json::from_str(&std::fs::read_to_string(&live).unwrap()).unwrap();
    assert_eq!(got[400].0, 400 * 2_500_000);
}
