//! `hilbench run`: starts the plant, controller and monitor processes of one bench,
//! watches them, stops them, and reads the monitor's summary.
//!
//! The roles are this same executable (`hilbench plant|controller|monitor`). Each
//! listens on its own loopback port and connects to the others' (no multicast
//! scouting), unless a Zenoh config file says otherwise.

use anyhow::Context;
use hil_common::metrics::Summary;
use hil_common::scenario::Scenario;
use hil_common::session::ZenohProfile;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

/// After a role dies, how long the others get to end the trial and write what they have.
pub const WIND_DOWN: Duration = Duration::from_secs(5);
/// Start-up allowance on top of the trial's own duration.
pub const STARTUP_ALLOWANCE: Duration = Duration::from_secs(60);

/// How to launch one bench.
#[derive(Debug, Clone)]
pub struct Launch {
    pub scenario: Scenario,
    pub bench_id: String,
    pub out: PathBuf,
    pub zenoh_config: Option<PathBuf>,
    pub profile: ZenohProfile,
    /// Extra environment of the three processes (e.g. ZENOH_RUNTIME).
    pub env: Vec<(String, String)>,
    /// Draw the terminal dashboard while the run goes.
    pub tui: bool,
    /// The monitor draws the run's figures (sweeps and perf do not need them).
    pub figures: bool,
    /// The secure profile: the roles are authenticated clients of a router that
    /// enforces access control ([`crate::secure`]).
    pub secure: bool,
}

/// File of the run folder that lists where the bench's Zenoh sessions listen (JSON,
/// role or "router" -> endpoint): a dashboard, a probe or `hilbench attack` joins there.
pub const ENDPOINTS_FILE: &str = "endpoints.json";

/// What became of a run.
#[derive(Debug)]
pub struct RunResult {
    pub summary: Option<Summary>,
    /// Roles that died (exit status not success) before the trial ended.
    pub failed: Vec<(String, String)>,
}

/// A fresh bench id: process id and time, unique on this host.
pub fn fresh_bench_id() -> String {
    let t = std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).map(|d| d.as_micros()).unwrap_or(0);
    format!("b{}-{}", std::process::id(), t % 1_000_000_000)
}

/// Listen ports are drawn below Linux's default ephemeral range (32768-60999): a port
/// the kernel hands out for outgoing connections (Zenoh opens many) can then never be
/// one a role is about to listen on.
pub const LISTEN_PORTS: std::ops::Range<u16> = 20_000..32_768;

/// A port handed out by [`free_port`] is not handed out again on this host for this
/// long: between the probe and the role's own bind another of our processes could
/// otherwise draw the same port (seen once in CI: "Address already in use").
pub const PORT_RESERVATION: Duration = Duration::from_secs(120);

/// Claims `port` for this process among hilbench's processes on this host: a file
/// created exclusively in the temp dir; a claim older than [`PORT_RESERVATION`] lapses.
fn reserve(port: u16) -> bool {
    let dir = std::env::temp_dir().join("hilbench-ports");
    if std::fs::create_dir_all(&dir).is_err() {
        return true; // no shared place to claim in: the bind probe alone decides
    }
    let file = dir.join(port.to_string());
    let create = || std::fs::OpenOptions::new().write(true).create_new(true).open(&file).is_ok();
    if create() {
        return true;
    }
    let lapsed = std::fs::metadata(&file)
        .and_then(|m| m.modified())
        .is_ok_and(|t| t.elapsed().is_ok_and(|age| age > PORT_RESERVATION));
    lapsed && std::fs::remove_file(&file).is_ok() && create()
}

/// A TCP port on loopback that was free a moment ago, outside the ephemeral range, and
/// not handed out to another hilbench process of this host lately.
pub fn free_port() -> anyhow::Result<u16> {
    use std::hash::{BuildHasher, Hasher};
    for attempt in 0..1000u64 {
        let mut h = std::collections::hash_map::RandomState::new().build_hasher();
        h.write_u64(attempt);
        let span = u64::from(LISTEN_PORTS.end - LISTEN_PORTS.start);
        let port = LISTEN_PORTS.start + (h.finish() % span) as u16;
        if std::net::TcpListener::bind(("127.0.0.1", port)).is_ok() && reserve(port) {
            return Ok(port);
        }
    }
    anyhow::bail!("no free TCP port in {LISTEN_PORTS:?} on 127.0.0.1")
}

/// How long a process we started gets to start listening.
pub const LISTEN_TIMEOUT: Duration = Duration::from_secs(10);

/// Waits until something listens on 127.0.0.1:`port`.
pub fn wait_listening(port: u16) -> anyhow::Result<()> {
    let start = Instant::now();
    while std::net::TcpStream::connect(("127.0.0.1", port)).is_err() {
        anyhow::ensure!(start.elapsed() < LISTEN_TIMEOUT, "nothing listened on port {port} within {LISTEN_TIMEOUT:?}");
        std::thread::sleep(Duration::from_millis(10));
    }
    Ok(())
}

struct Role {
    name: &'static str,
    child: Child,
    status: Option<std::process::ExitStatus>,
}

fn spawn(exe: &Path, name: &'static str, args: &[String], log: &Path) -> anyhow::Result<Role> {
    let stderr = std::fs::File::create(log).with_context(|| format!("creating {}", log.display()))?;
    let child = Command::new(exe)
        .arg(name)
        .args(args)
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .stderr(stderr)
        .spawn()
        .with_context(|| format!("starting the {name}"))?;
    Ok(Role { name, child, status: None })
}

fn describe(st: &std::process::ExitStatus) -> String {
    use std::os::unix::process::ExitStatusExt;
    match (st.code(), st.signal()) {
        (Some(c), _) => format!("exited with code {c}"),
        (None, Some(s)) => format!("killed by signal {s}"),
        _ => "ended".into(),
    }
}

/// Runs one bench to the end and returns the monitor's summary.
pub fn launch(l: &Launch, on_start: impl FnOnce(&[(&'static str, u32)])) -> anyhow::Result<RunResult> {
    std::fs::create_dir_all(&l.out).with_context(|| format!("creating {}", l.out.display()))?;
    let scenario_path = l.out.join("scenario.toml");
    std::fs::write(&scenario_path, l.scenario.to_toml())?;
    let exe = std::env::current_exe().context("locating hilbench")?;
    let names = ["plant", "controller", "monitor"];
    let ports: Vec<u16> = names.iter().map(|_| free_port()).collect::<anyhow::Result<_>>()?;
    let ep = |p: u16| format!("tcp/127.0.0.1:{p}");
    // the secure profile: a router of our own in the middle, started first
    let secure = if l.secure { Some(crate::secure::prepare(&l.out.join(crate::secure::DIR))?) } else { None };
    let mut router = None;
    let mut router_ep = String::new();
    let endpoints: serde_json::Value = match &secure {
        Some(sec) => {
            let port = free_port()?;
            router_ep = ep(port);
            let args = ["--zenoh-config".into(), sec.router_config.display().to_string(), "--listen".into(), ep(port)];
            router = Some(spawn(&exe, "router", &args, &l.out.join("router.log"))?);
            wait_listening(port)?;
            serde_json::json!({ "router": router_ep })
        }
        None => names
            .iter()
            .zip(&ports)
            .map(|(n, p)| ((*n).to_owned(), serde_json::Value::from(ep(*p))))
            .collect::<serde_json::Map<_, _>>()
            .into(),
    };
    std::fs::write(l.out.join(ENDPOINTS_FILE), serde_json::to_string_pretty(&endpoints)?)?;
    let net_args = |i: usize| -> Vec<String> {
        match (&l.zenoh_config, &secure) {
            (Some(cfg), _) => vec!["--zenoh-config".into(), cfg.display().to_string()],
            (None, Some(sec)) => sec.client_args(names[i], &router_ep),
            (None, None) => {
                let others: Vec<String> =
                    ports.iter().enumerate().filter(|(j, _)| *j != i).map(|(_, p)| ep(*p)).collect();
                vec!["--listen".into(), ep(ports[i]), "--connect".into(), others.join(",")]
            }
        }
    };
    let mut roles = Vec::new();
    for (i, name) in names.iter().enumerate() {
        let mut args =
            vec!["--bench-id".into(), l.bench_id.clone(), "--scenario".into(), scenario_path.display().to_string()];
        args.extend(net_args(i));
        args.extend(["--profile".into(), l.profile.name().into()]);
        if *name == "monitor" {
            args.extend(["--out".into(), l.out.display().to_string()]);
            if !l.figures {
                args.push("--no-figures".into());
            }
        }
        roles.push(spawn(&exe, name, &args, &l.out.join(format!("{name}.log")))?);
    }
    let pids: Vec<(&'static str, u32)> = roles.iter().map(|r| (r.name, r.child.id())).collect();
    on_start(&pids);
    let finished = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false));
    let dashboard = l.tui.then(|| {
        let mut net = hil_common::session::NetworkArgs { profile: l.profile, ..Default::default() };
        match (&l.zenoh_config, &secure) {
            (Some(cfg), _) => net.zenoh_config = Some(cfg.clone()),
            (None, Some(sec)) => sec.client_net(&mut net, crate::secure::OPERATOR, &router_ep),
            (None, None) => net.connect = ports.iter().map(|p| ep(*p)).collect(),
        }
        let (s, id, done) = (l.scenario.clone(), l.bench_id.clone(), finished.clone());
        std::thread::spawn(move || crate::tui::run(&s, &id, net, done))
    });
    let deadline = Instant::now() + Duration::from_secs_f64(l.scenario.duration_s * 3.0) + STARTUP_ALLOWANCE;
    let mut failed = Vec::new();
    let mut wind_down_from: Option<Instant> = None;
    loop {
        for r in roles.iter_mut().filter(|r| r.status.is_none()) {
            if let Some(st) = r.child.try_wait()? {
                // with a reconnect window the plant decides whether the trial goes on
                // without the role that died (it may be restarted by hand)
                let waits = l.scenario.timing.reconnect_ms > 0 && r.name != "plant";
                if !st.success() {
                    failed.push((r.name.to_owned(), describe(&st)));
                }
                if !st.success() && !waits {
                    wind_down_from.get_or_insert_with(Instant::now);
                }
                r.status = Some(st);
            }
        }
        if roles.iter().all(|r| r.status.is_some()) {
            break;
        }
        let plant_done = roles[0].status.is_some();
        if plant_done {
            wind_down_from.get_or_insert_with(Instant::now);
        }
        let overdue = Instant::now() > deadline || wind_down_from.is_some_and(|t| t.elapsed() > WIND_DOWN);
        if overdue {
            for r in roles.iter_mut().filter(|r| r.status.is_none()) {
                let _ = r.child.kill();
                let st = r.child.wait()?;
                failed.push((r.name.to_owned(), "did not stop in time; killed".into()));
                r.status = Some(st);
            }
            break;
        }
        std::thread::sleep(Duration::from_millis(10));
    }
    finished.store(true, std::sync::atomic::Ordering::Relaxed);
    if let Some(mut r) = router {
        let _ = r.child.kill();
        let _ = r.child.wait();
    }
    if let Some(h) = dashboard {
        match h.join() {
            Ok(Err(e)) => eprintln!("hilbench: dashboard: {e:#}"),
            Err(_) => eprintln!("hilbench: dashboard thread panicked"),
            Ok(Ok(())) => {}
        }
    }
    let path = l.out.join(hil_monitor::process::SUMMARY_FILE);
    let summary = std::fs::read_to_string(&path).ok().and_then(|t| serde_json::from_str(&t).ok());
    Ok(RunResult { summary, failed })
}
