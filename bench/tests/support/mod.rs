//! Helpers of the multi-process tests: each test gets its own bench id and run folder,
//! every wait is bounded, and what a test starts it kills by pid.
#![allow(dead_code)]

mod python;
#[allow(unused_imports)]
pub use python::{python, python_str};

use serde_json::Value;
use std::path::PathBuf;
use std::process::{Child, Command, ExitStatus, Stdio};
use std::time::{Duration, Instant};

pub const HILBENCH: &str = env!("CARGO_BIN_EXE_hilbench");

/// The tracking figures that lockstep must reproduce bit for bit.
pub const TRACKING_KEYS: [&str; 10] = [
    "l2_true_rad_s",
    "l2_measured_rad_s",
    "max_abs_error_true_rad_s",
    "max_abs_error_measured_rad_s",
    "max_error_pct",
    "max_qd_dot_rad_s",
    "saturated_ticks",
    "safe_ticks",
    "samples_true",
    "samples_measured",
];

/// A free loopback port for a server a test starts, below the range the system hands out
/// by itself (Linux's `ip_local_port_range`, 32768-60999 by default). A port in that range,
/// let go here, can be handed to another socket before the test's server binds it: a
/// listener on port 0 or an outgoing connection's own port (the ROS 2 node a test starts
/// first, in peer mode, listens on port 0 itself). The server then failed with "Address
/// already in use" (a CI failure). The next port of a walk from 20000 up to that range,
/// seeded by the process id, that binds now.
pub fn free_port() -> u16 {
    use std::sync::atomic::{AtomicU32, Ordering};
    static NEXT: AtomicU32 = AtomicU32::new(0);
    const LOWEST: u32 = 20_000;
    let ephemeral = std::fs::read_to_string("/proc/sys/net/ipv4/ip_local_port_range")
        .ok()
        .and_then(|s| s.split_whitespace().next().and_then(|n| n.parse::<u32>().ok()))
        .unwrap_or(32_768);
    let (lowest, highest) =
        if ephemeral > LOWEST + 1_000 { (LOWEST, ephemeral) } else { (1_024, ephemeral.max(2_048)) };
    let span = highest - lowest;
    let seed = std::process::id().wrapping_mul(7_919);
    for _ in 0..span {
        let port = lowest + seed.wrapping_add(NEXT.fetch_add(1, Ordering::Relaxed)) % span;
        if std::net::TcpListener::bind(("127.0.0.1", port as u16)).is_ok() {
            return port as u16;
        }
    }
    panic!("no free loopback port in {lowest}-{highest}")
}

/// A child's output read line by line on a thread of its own, so that every wait for a
/// line is bounded (a blocking read of a hung child would hang the test binary: libtest
/// has no timeout of its own).
pub struct Lines(std::sync::mpsc::Receiver<String>);

impl Lines {
    pub fn of(out: impl std::io::Read + Send + 'static) -> Lines {
        use std::io::BufRead;
        let (tx, rx) = std::sync::mpsc::channel();
        std::thread::spawn(move || {
            // to the output's end, heard or not, bytes that are not UTF-8 too: a child
            // never blocks on a full pipe
            let (mut out, mut line) = (std::io::BufReader::new(out), Vec::new());
            while out.read_until(b'\n', &mut line).is_ok_and(|n| n > 0) {
                let _ = tx.send(String::from_utf8_lossy(&line).trim_end_matches(['\n', '\r']).to_owned());
                line.clear();
            }
        });
        Lines(rx)
    }

    /// The next line within `timeout` (None: none came, or the output ended).
    pub fn next_within(&self, timeout: Duration) -> Option<String> {
        self.0.recv_timeout(timeout).ok()
    }
}

/// Waits (bounded) until no process of bench `id` runs.
pub fn assert_none_left(id: &str) {
    let needle = format!("--bench-id {id} ");
    let start = Instant::now();
    while !processes_with(&["hilbench", &needle]).is_empty() {
        if start.elapsed() > Duration::from_secs(20) {
            let left = processes_with(&["hilbench", &needle]);
            for (pid, _) in &left {
                // SAFETY: kill(2) on a leftover of this test's own bench id.
                unsafe { libc::kill(*pid, libc::SIGKILL) };
            }
            panic!("processes left behind: {left:?}");
        }
        std::thread::sleep(Duration::from_millis(50));
    }
}

/// Where [`run_dir`] puts the folder of `name` (without clearing it).
pub fn run_dir_path(name: &str) -> PathBuf {
    std::env::temp_dir().join("hilbench-tests").join(format!("{name}-{}", std::process::id()))
}

/// A fresh, empty folder for one test.
pub fn run_dir(name: &str) -> PathBuf {
    let d = run_dir_path(name);
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).expect("temp dir");
    d
}

/// Waits for a child at most `timeout`; kills it if it overstays.
pub fn wait_bounded(child: &mut Child, timeout: Duration) -> Option<ExitStatus> {
    let start = Instant::now();
    loop {
        if let Ok(Some(st)) = child.try_wait() {
            return Some(st);
        }
        if start.elapsed() > timeout {
            let _ = child.kill();
            let _ = child.wait();
            return None;
        }
        std::thread::sleep(Duration::from_millis(20));
    }
}

pub struct RunOutput {
    pub status: Option<ExitStatus>,
    pub summary: Option<Value>,
    pub stderr: String,
    pub dir: PathBuf,
}

impl RunOutput {
    /// The summary, or a panic that shows the launcher's stderr and every role's log.
    pub fn expect_summary(&self) -> Value {
        self.summary.clone().unwrap_or_else(|| {
            let logs: Vec<String> = ["plant", "controller", "monitor"]
                .iter()
                .map(|r| {
                    format!(
                        "--- {r}.log\n{}",
                        std::fs::read_to_string(self.dir.join(format!("{r}.log"))).unwrap_or_default()
                    )
                })
                .collect();
            panic!("no summary (status {:?})\n{}\n{}", self.status, self.stderr, logs.join("\n"))
        })
    }
}

/// `hilbench run --json --bench-id <name> --out <dir> ARGS`, bounded by `timeout`.
pub fn run(name: &str, args: &[&str], timeout: Duration) -> RunOutput {
    let dir = run_dir(name);
    let mut child = Command::new(HILBENCH)
        .args(["run", "--json", "--bench-id", name, "--out"])
        .arg(&dir)
        .args(args)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("hilbench starts");
    let status = wait_bounded(&mut child, timeout);
    let mut stdout = String::new();
    let mut stderr = String::new();
    use std::io::Read;
    if let Some(mut o) = child.stdout.take() {
        let _ = o.read_to_string(&mut stdout);
    }
    if let Some(mut e) = child.stderr.take() {
        let _ = e.read_to_string(&mut stderr);
    }
    RunOutput { status, summary: serde_json::from_str(&stdout).ok(), stderr, dir }
}

/// A `hilbench run` that is going on.
pub struct Started {
    pub dir: PathBuf,
    pub child: Child,
    pub stderr: std::io::BufReader<std::process::ChildStderr>,
    /// Role name -> pid.
    pub pids: std::collections::HashMap<String, i32>,
}

/// Starts `hilbench run --bench-id <name> --out <dir> ARGS` and reads the role pids from
/// the launcher's first line, "hilbench: bench ID started (plant P, ...), run folder ...".
pub fn start(name: &str, args: &[&str]) -> Started {
    start_in_group(name, args, false)
}

/// [`start`], the launcher in a process group of its own when `group` (a terminal's
/// Ctrl-C reaches the whole group).
pub fn start_in_group(name: &str, args: &[&str], group: bool) -> Started {
    use std::io::BufRead;
    use std::os::unix::process::CommandExt;
    let dir = run_dir(name);
    let mut cmd = Command::new(HILBENCH);
    cmd.args(["run", "--bench-id", name, "--out"]).arg(&dir).args(args).stdout(Stdio::null()).stderr(Stdio::piped());
    if group {
        cmd.process_group(0);
    }
    let mut child = cmd.spawn().expect("hilbench starts");
    let mut stderr = std::io::BufReader::new(child.stderr.take().expect("stderr"));
    let mut first = String::new();
    stderr.read_line(&mut first).expect("the launcher reports its roles");
    let list = first.split("started (").nth(1).and_then(|s| s.split(')').next()).unwrap_or_else(|| panic!("{first}"));
    let pids = list
        .split(", ")
        .filter_map(|e| e.split_once(' ').and_then(|(role, pid)| Some((role.to_owned(), pid.parse().ok()?))))
        .collect();
    Started { dir, child, stderr, pids }
}

impl Started {
    /// Waits for the launcher (bounded) and reads the run's summary file.
    pub fn finish(mut self, timeout: Duration) -> RunOutput {
        use std::io::Read;
        let status = wait_bounded(&mut self.child, timeout);
        let mut stderr = String::new();
        let _ = self.stderr.read_to_string(&mut stderr);
        let summary =
            std::fs::read_to_string(self.dir.join("summary.json")).ok().and_then(|t| serde_json::from_str(&t).ok());
        RunOutput { status, summary, stderr, dir: self.dir }
    }

    /// Waits (30 s at most) until the real-time plant runs its trial: its canary thread
    /// starts 20 ms before tick 0. The launcher's "started" line comes before the roles
    /// found each other, so a fixed sleep from it lands at a time of the trial that
    /// depends on the machine's load; a sleep from here does not.
    pub fn wait_ticking(&self) {
        let pid = self.pids["plant"];
        let deadline = Instant::now() + Duration::from_secs(30);
        let canary =
            |t: std::fs::DirEntry| std::fs::read_to_string(t.path().join("comm")).is_ok_and(|c| c.trim() == "canary");
        while Instant::now() < deadline {
            if std::fs::read_dir(format!("/proc/{pid}/task")).is_ok_and(|mut ts| ts.any(|t| t.is_ok_and(canary))) {
                return;
            }
            std::thread::sleep(Duration::from_millis(5));
        }
        panic!("the plant (pid {pid}) did not start its trial within 30 s");
    }

    /// The run's endpoints.json (role or "router" -> endpoint).
    pub fn endpoints(&self) -> serde_json::Map<String, Value> {
        let text = std::fs::read_to_string(self.dir.join("endpoints.json")).expect("the launcher wrote endpoints.json");
        serde_json::from_str(&text).expect("endpoints.json is a JSON object")
    }
}

/// `hilbench sim --json ARGS`.
pub fn sim(args: &[&str]) -> Value {
    let out = Command::new(HILBENCH).args(["sim", "--json"]).args(args).output().expect("hilbench sim runs");
    assert!(out.status.success(), "sim {args:?}: {}", String::from_utf8_lossy(&out.stderr));
    serde_json::from_slice(&out.stdout).expect("sim prints JSON")
}

/// Asserts the tracking figures of two summaries are identical (bit for bit, as JSON
/// prints the shortest round-trip form of each f64).
pub fn assert_same_tracking(a: &Value, b: &Value, what: &str) {
    for k in TRACKING_KEYS {
        assert_eq!(a[k], b[k], "{what}: `{k}` differs");
        assert!(!a[k].is_null(), "{what}: `{k}` missing");
    }
}

/// Starts `cmd` (a role or a router, its other flags given) listening on a loopback
/// port the system gives it, and returns it with the endpoint it reports (bounded).
pub fn spawn_listening(cmd: Command, name: &str) -> (Child, String) {
    spawn_listening_on(cmd, name, "tcp/127.0.0.1:0")
}

/// [`spawn_listening`] on `listen`: its endpoint, once the process wrote it (its session
/// is open then; a port that accepts may belong to a process still starting).
pub fn spawn_listening_on(mut cmd: Command, name: &str, listen: &str) -> (Child, String) {
    let file = run_dir_path("endpoints").join(format!("{name}-{}", std::process::id()));
    std::fs::create_dir_all(file.parent().unwrap()).unwrap();
    let _ = std::fs::remove_file(&file);
    let mut child = cmd
        .args(["--listen", listen, "--endpoint-file"])
        .arg(&file)
        .spawn()
        .unwrap_or_else(|e| panic!("{name} starts: {e}"));
    let start = Instant::now();
    loop {
        if let Some(ep) = std::fs::read_to_string(&file).ok().and_then(|t| t.lines().next().map(str::to_owned)) {
            return (child, ep);
        }
        if let Ok(Some(st)) = child.try_wait() {
            panic!("{name} exited before it listened: {st}");
        }
        if start.elapsed() > Duration::from_secs(20) {
            let _ = child.kill();
            panic!("{name} did not listen within 20 s");
        }
        std::thread::sleep(Duration::from_millis(5));
    }
}

/// `hilbench ROLE --bench-id ID --scenario FILE EXTRA`, listening on a port of its own
/// (reported), connected to `connect`, its stderr piped.
pub fn spawn_role(
    role: &str,
    id: &str,
    scenario: &std::path::Path,
    connect: &[String],
    extra: &[&str],
) -> (Child, String) {
    let mut c = Command::new(HILBENCH);
    c.args([role, "--bench-id", id, "--scenario"])
        .arg(scenario)
        .args(extra)
        .stdout(Stdio::null())
        .stderr(Stdio::piped());
    if !connect.is_empty() {
        c.args(["--connect", &connect.join(",")]);
    }
    spawn_listening(c, &format!("{id}-{role}"))
}

/// A Zenoh router (`hilbench router`) on a loopback port the system gives it, killed on
/// drop, and a client config that joins it: one Zenoh network for several benches and
/// the test.
pub struct Router {
    child: Child,
    pub endpoint: String,
    pub client_config: PathBuf,
}

/// Waits (bounded) until something listens on a `tcp/127.0.0.1:PORT` endpoint.
fn wait_listening(endpoint: &str) {
    let addr = endpoint.trim_start_matches("tcp/");
    let start = Instant::now();
    while std::net::TcpStream::connect(addr).is_err() {
        assert!(start.elapsed() < Duration::from_secs(10), "nothing listens on {endpoint}");
        std::thread::sleep(Duration::from_millis(10));
    }
}

impl Router {
    pub fn start(name: &str) -> Router {
        let dir = run_dir(name);
        // a port outside the system's own range, so that none of its sockets takes it
        // while a test has the router stopped ([`Router::restart`] listens there again)
        let mut cmd = Command::new(HILBENCH);
        cmd.arg("router").stderr(Stdio::null());
        let (child, endpoint) = spawn_listening_on(cmd, name, &format!("tcp/127.0.0.1:{}", free_port()));
        let client_config = dir.join("client.json5");
        std::fs::write(
            &client_config,
            format!("{{ mode: \"client\", connect: {{ endpoints: [\"{endpoint}\"] }}, scouting: {{ multicast: {{ enabled: false }} }} }}"),
        )
        .unwrap();
        Router { child, endpoint, client_config }
    }

    pub fn config_arg(&self) -> String {
        self.client_config.to_str().unwrap().to_owned()
    }

    /// Kills the router: every path through it is cut.
    pub fn stop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }

    /// A new router on the same endpoint (the port it had: the clients know no other).
    pub fn restart(&mut self) {
        self.child = Command::new(HILBENCH)
            .args(["router", "--listen", &self.endpoint])
            .stderr(Stdio::null())
            .spawn()
            .expect("router starts");
        wait_listening(&self.endpoint);
    }
}

impl Drop for Router {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

/// The processes of this machine whose command line holds every one of `needles` (from
/// /proc; zombies have an empty command line).
pub fn processes_with(needles: &[&str]) -> Vec<(i32, String)> {
    let mut found = Vec::new();
    for e in std::fs::read_dir("/proc").into_iter().flatten().flatten() {
        let Ok(pid) = e.file_name().to_string_lossy().parse::<i32>() else { continue };
        let Ok(cmd) = std::fs::read(e.path().join("cmdline")) else { continue };
        let cmd = String::from_utf8_lossy(&cmd).replace('\0', " ");
        if needles.iter().all(|n| cmd.contains(n)) {
            found.push((pid, cmd));
        }
    }
    found
}

/// SIGKILL a process this test started (directly or through the launcher).
pub fn sigkill(pid: i32) {
    // SAFETY: kill(2) on a pid the test read from the launcher's own report.
    let rc = unsafe { libc::kill(pid, libc::SIGKILL) };
    assert_eq!(rc, 0, "kill -9 {pid}");
}

/// Says on the real stderr (past the harness's capture, so that it shows in every run)
/// that a test left a check out, and why.
pub fn say_not_checked(test: &str, why: &str) {
    use std::io::Write;
    let _ = writeln!(std::io::stderr(), "NOT CHECKED in {test}: {why}");
}

/// Why a real-time trial's timing says nothing about the bench: the canary (a thread that
/// only sleeps) woke late in more than 0.1 % of the ticks, or the plant's own tick was
/// stalled beyond the default watchdog's window (4 ticks: 10 ms at the paper's 2.5 ms; the
/// plant's work is microseconds a tick, so only the machine stalls it that long, and one
/// such stall trips the watchdog). `None` on a quiet machine.
pub fn machine_was_busy(summary: &Value) -> Option<String> {
    let ticks = summary["ticks"].as_f64().expect("ticks counted");
    let canary = summary["platform_late_wakeups"].as_f64().expect("canary counted");
    let period_us = 1e6 * summary["duration_s"].as_f64().expect("duration") / ticks;
    let stall_us = summary["tick_jitter_us"]["max"].as_f64().unwrap_or(0.0);
    (canary > 1e-3 * ticks || stall_us > 4.0 * period_us).then(|| {
        format!("the machine was busy (the canary woke late {canary} times in {ticks} ticks; the plant's tick up to {stall_us:.0} us late)")
    })
}

/// `hilbench rerun DIR --json`: the run reproduced bit for bit under its recorded timing,
/// its summary's tracking figures identical to the live one's. Returns the rerun's report.
pub fn assert_reruns_exactly(dir: &std::path::Path, live: &Value) -> Value {
    let out = Command::new(HILBENCH).args(["rerun", "--json"]).arg(dir).output().expect("hilbench rerun runs");
    let j: Value = serde_json::from_slice(&out.stdout).unwrap_or_default();
    assert_eq!(out.status.code(), Some(0), "{j}\n{}", String::from_utf8_lossy(&out.stderr));
    assert_eq!(j["reproduced"], true, "{j}");
    for k in TRACKING_KEYS {
        assert_eq!(j["summary"][k], live[k], "{k}");
    }
    j
}

/// A three-joint arm whose first and last joints are `continuous` (the last without a
/// `<limit>`, as the URDF specification allows), written into `dir`: its path.
pub fn continuous_arm(dir: &std::path::Path) -> PathBuf {
    let link = |name: &str, m: f64, z: f64| {
        format!(
            r#"<link name="{name}"><inertial><origin xyz="0.02 0.01 {z}" rpy="0.1 0 0.2"/><mass value="{m}"/><inertia ixx="{i}" ixy="0.001" ixz="0" iyy="{i}" iyz="0" izz="{j}"/></inertial></link>"#,
            i = m * 0.01,
            j = m * 0.004
        )
    };
    let urdf = format!(
        r#"<robot name="wrist">
  <link name="base"/>
  <joint name="yaw" type="continuous"><parent link="base"/><child link="l1"/><origin xyz="0 0 0.1"/><axis xyz="0 0 1"/><limit effort="30" velocity="2"/><dynamics damping="0.1"/></joint>
  {l1}
  <joint name="pitch" type="revolute"><parent link="l1"/><child link="l2"/><origin xyz="0 0 0.2" rpy="0 0.3 0"/><axis xyz="0 1 0"/><limit lower="-2" upper="2" effort="30" velocity="2"/></joint>
  {l2}
  <joint name="roll" type="continuous"><parent link="l2"/><child link="l3"/><origin xyz="0 0 0.25"/><axis xyz="0.6 0 0.8"/></joint>
  {l3}
</robot>"#,
        l1 = link("l1", 2.0, 0.1),
        l2 = link("l2", 1.5, 0.12),
        l3 = link("l3", 0.5, 0.05),
    );
    let path = dir.join("continuous-wrist.urdf");
    std::fs::write(&path, urdf).expect("write the URDF");
    path
}
