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
    let out = dir.join("run");
    // each role listens where the system says and connects to the roles before it; the
    // monitor's Foxglove server too (port 0), and it says where
    let (plant, plant_ep) = spawn_role("plant", id, &scenario, &[], &["--wait-start"]);
    let (controller, ctl_ep) = spawn_role("controller", id, &scenario, std::slice::from_ref(&plant_ep), &[]);
    let connect = [plant_ep.clone(), ctl_ep.clone()];
    let (mut monitor, mon_ep) =
        spawn_role("monitor", id, &scenario, &connect, &["--out", out.to_str().unwrap(), "--foxglove", "127.0.0.1:0"]);
    // the monitor's stderr read on a thread of its own (its later lines kept, the pipe
    // drained), each wait for a line bounded
    let said = Lines::of(monitor.stderr.take().unwrap());
    let fox = loop {
        let Some(line) = said.next_within(Duration::from_secs(30)) else {
            let _ = monitor.kill();
            panic!("the monitor did not announce its Foxglove server within 30 s");
        };
        if let Some(rest) = line.split(hil_monitor::foxglove::ANNOUNCE).nth(1) {
            break rest.split_whitespace().next().unwrap().to_owned();
        }
    };
    let mut roles = vec![plant, controller, monitor];
    let eps = [plant_ep, ctl_ep, mon_ep];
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
    // the monitor may not listen yet: the client retries until it does
    let client_said = Lines::of(client.stdout.take().unwrap());
    let line = client_said.next_within(Duration::from_secs(30)).unwrap_or_default();
    if !line.contains("subscribed") {
        let o = client.wait_with_output().unwrap();
        roles.iter_mut().for_each(|r| {
            let _ = r.kill();
        });
        panic!("the client did not subscribe: {}", String::from_utf8_lossy(&o.stderr));
    }
    let coord = Command::new(HILBENCH)
        .args(["coordinate", "--json", "--bench-id", id, "--connect", &eps.join(",")])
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
    // the trial's end closed the connection with a close frame: "going away"
    let close = std::fs::read_to_string(dir.join("live.json.close")).expect("the client saw the connection close");
    let close: serde_json::Value = serde_json::from_str(&close).unwrap();
    assert_eq!((close["code"].as_u64(), close["reason"].as_str()), (Some(1001), Some("the trial ended")), "{close}");
}

/// The first line a connection that sent `request` is answered with (empty: none within
/// 5 s).
fn answer(port: u16, request: &str) -> String {
    use std::io::{BufRead, Write};
    let Ok(mut s) = std::net::TcpStream::connect(("127.0.0.1", port)) else { return String::new() };
    let _ = s.set_read_timeout(Some(Duration::from_secs(5)));
    let _ = s.write_all(request.as_bytes());
    let mut line = String::new();
    let _ = std::io::BufReader::new(s).read_line(&mut line);
    line
}

/// A hostile viewer cannot take the trial's cores or memory: past 8 at once, a
/// connection gets HTTP 503 at once (hundreds of idle connections once aborted a trial:
/// "plant lost"), a handshake without the protocol's subprotocol gets 400, a request
/// over 1 MiB or a text that is not UTF-8 ends its connection with the close code that
/// says so, and the trial completes as without them. A `--foxglove` port already in
/// use is refused before any role starts (exit 2 naming it).
#[test]
fn a_hostile_viewer_is_bounded_and_told_why() {
    let held = std::net::TcpListener::bind("127.0.0.1:0").unwrap();
    let busy = format!("127.0.0.1:{}", held.local_addr().unwrap().port());
    let r = run("fox-busy", &["--clock", "lockstep", "--duration", "1", "--foxglove", &busy], TIMEOUT);
    assert_eq!(r.status.and_then(|s| s.code()), Some(2), "{}", r.stderr);
    assert!(r.stderr.contains("cannot listen there") && !r.stderr.contains("started ("), "{}", r.stderr);
    drop(held);
    // the tests' Python set up before the trial starts, not inside it
    let py = python();
    let port = free_port();
    let addr = format!("127.0.0.1:{port}");
    let dir = run_dir("fox-hostile");
    let mut launcher = Command::new(HILBENCH)
        .args(["run", "--bench-id", "fox-hostile", "--clock", "realtime", "--duration", "10", "--foxglove", &addr])
        .arg("--out")
        .arg(&dir)
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .expect("hilbench starts");
    let deadline = std::time::Instant::now() + Duration::from_secs(20);
    while std::net::TcpStream::connect(("127.0.0.1", port)).is_err() && std::time::Instant::now() < deadline {
        std::thread::sleep(Duration::from_millis(50));
    }
    let handshake = |protocol: &str| {
        format!(
            "GET / HTTP/1.1\r\nHost: x\r\nUpgrade: websocket\r\nConnection: Upgrade\r\nSec-WebSocket-Key: \
             dGhlIHNhbXBsZSBub25jZQ==\r\nSec-WebSocket-Version: 13\r\n{protocol}\r\n"
        )
    };
    assert!(answer(port, &handshake("")).starts_with("HTTP/1.1 400"), "no subprotocol offered");
    // a request over 1 MiB, a text that is not UTF-8, a reserved bit set: closed with the
    // code that says why (RFC 6455 section 7.4.1); a client's close is answered
    let script = repo().join("bench/tests/python/foxglove_check.py");
    let violate = Command::new(&py).arg(&script).args(["violate", &format!("ws://{addr}")]).output().unwrap();
    assert!(violate.status.success(), "{}", String::from_utf8_lossy(&violate.stderr));
    let closes: serde_json::Value = serde_json::from_slice(&violate.stdout).unwrap();
    assert_eq!(closes["oversized"]["code"], 1009, "{closes}");
    assert_eq!(closes["not_utf8"]["code"], 1007, "{closes}");
    assert_eq!(closes["reserved_bits"]["code"], 1002, "{closes}");
    assert_eq!(closes["client_close"]["code"], 1000, "{closes}");
    // 8 viewers that finish their handshake and then never read nor write
    let idle: Vec<std::net::TcpStream> = (0..8)
        .map(|_| {
            use std::io::{Read, Write};
            let mut s = std::net::TcpStream::connect(("127.0.0.1", port)).unwrap();
            s.write_all(handshake("Sec-WebSocket-Protocol: foxglove.websocket.v1\r\n").as_bytes()).unwrap();
            let mut first = [0u8; 12];
            s.set_read_timeout(Some(Duration::from_secs(5))).unwrap();
            s.read_exact(&mut first).unwrap();
            assert_eq!(&first, b"HTTP/1.1 101");
            s
        })
        .collect();
    let ninth = answer(port, &handshake("Sec-WebSocket-Protocol: foxglove.websocket.v1\r\n"));
    assert!(ninth.starts_with("HTTP/1.1 503"), "{ninth:?}");
    let status = wait_bounded(&mut launcher, TIMEOUT);
    drop(idle);
    assert!(status.is_some_and(|s| s.success()), "{status:?}");
    let s: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).unwrap()).unwrap();
    assert_eq!(s["outcome"], "complete", "{s}");
}
