//! `hilbench perf`: the bench's loop against raw Zenoh, measured in one run.
//!
//! The floor: raw TCP ping-pong over loopback with the same payloads and pacing (the
//! socket under Zenoh's TCP transport). Baseline: raw Zenoh ping-pong between this
//! process and a `hilbench pong` child,
//! payloads of the loop's sizes (sample out, command back), the loop's publisher
//! settings. Measured: the same round trips back to back and paced at 400 Hz, then the
//! bench's lockstep 10-s trial and its real-time loop. Each Zenoh set-up is a variant.

use crate::launch::affinity::{Affinity, CpuSet};
use crate::launch::{Launch, PriorityArgs, launch};
use anyhow::Context;
use hil_common::hist::{LatencyHist, Percentiles};
use hil_common::metrics::Summary;
use hil_common::scenario::{ClockMode, Scenario};
use hil_common::session::{LOOPBACK_ANY, NetworkArgs, ZenohProfile, loop_publisher, put, subscribe, wait_matched};
use hil_common::time::{PAPER_TICK_NS, sleep_until, tighten_timer_slack};
use serde::Serialize;
use std::path::PathBuf;
use std::sync::mpsc;
use std::time::{Duration, Instant};
use zenoh::Wait;

/// Round trips of the baseline: as many as the ticks of a 10-s trial.
pub const ROUND_TRIPS: usize = 4000;
/// Round trips discarded before measuring (connection warm-up).
pub const WARMUP: usize = 200;
/// Payload sizes of the loop (bytes): a sample out, a command back, checksums included
/// (README, wire).
pub const PING_BYTES: usize = 15;
pub const PONG_BYTES: usize = 24;

#[derive(Debug, clap::Args)]
pub struct PerfArgs {
    /// Run folder for the bench runs (default: runs/perf-<pid>).
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
    /// Only these variants (standard, lowlatency, standard-1rx, via-router, via-zenohd);
    /// default: all (via-zenohd only where zenohd is installed).
    #[arg(long, value_delimiter = ',')]
    pub variants: Vec<String>,
    /// Print the report as JSON.
    #[arg(long)]
    pub json: bool,
    /// The CPUs of the bench's roles (as `run --affinity`); the TCP floor and the raw
    /// Zenoh ping-pong run both their ends where the plant runs, so that every figure
    /// of a run has the same placement.
    #[arg(long, value_name = "SPEC", default_value = "auto", value_parser = Affinity::parse)]
    pub affinity: Affinity,
    /// The rate ladder instead of the variants: at each rate (Hz) the TCP floor, raw
    /// Zenoh and the bench's real-time loop (default law, `tick_ns` = 1/rate), a table,
    /// `--json` and a figure (ladder.png/svg in --out). Without a list:
    /// 400,1000,2000,4000.
    #[arg(long, value_name = "HZ,..", num_args = 0..=1, default_missing_value = DEFAULT_RATES,
          value_parser = parse_rates)]
    pub rates: Option<Rates>,
    /// With --rates: seconds of round trips, and of the trial, at each rate.
    #[arg(long, value_name = "S", default_value_t = 3.0)]
    pub rate_seconds: f64,
}

#[derive(Debug, clap::Args)]
pub struct PongArgs {
    #[arg(long, default_value = "")]
    pub bench_id: String,
    /// The TCP floor's echo: connect to this address and answer each ping.
    #[arg(long, value_name = "ADDR")]
    pub tcp: Option<String>,
    #[command(flatten)]
    pub net: NetworkArgs,
}

/// A Zenoh router every session of a variant joins as a client.
#[derive(Debug, Clone, Serialize)]
pub enum Hub {
    /// `hilbench router`: a session in router mode.
    Hilbench,
    /// zenohd, the Zenoh project's router.
    Zenohd(PathBuf),
}

/// One Zenoh set-up to measure.
#[derive(Debug, Clone, Serialize)]
pub struct Variant {
    pub name: &'static str,
    #[serde(skip)]
    pub profile: ZenohProfile,
    pub env: Vec<(String, String)>,
    /// None: peer to peer over loopback.
    pub hub: Option<Hub>,
}

/// zenohd: HILBENCH_ZENOHD, else beside this executable (the workspace builds it from
/// tools/zenohd into the same `target/<profile>/`), else the PATH.
pub fn find_zenohd() -> Option<PathBuf> {
    let installed = std::env::current_exe().map(|e| e.with_file_name("zenohd")).unwrap_or_default();
    let on_path =
        std::env::var_os("PATH").and_then(|p| std::env::split_paths(&p).map(|d| d.join("zenohd")).find(|f| f.exists()));
    std::env::var_os("HILBENCH_ZENOHD").map(PathBuf::from).or(installed.is_file().then_some(installed)).or(on_path)
}

pub fn variants() -> Vec<Variant> {
    let plain = |name, profile| Variant { name, profile, env: vec![], hub: None };
    let mut v = vec![
        plain("standard", ZenohProfile::Standard),
        plain("lowlatency", ZenohProfile::Lowlatency),
        Variant {
            name: "standard-1rx",
            profile: ZenohProfile::Standard,
            env: vec![("ZENOH_RUNTIME".into(), "(rx: (worker_threads: 1), app: (worker_threads: 1))".into())],
            hub: None,
        },
        Variant { hub: Some(Hub::Hilbench), ..plain("via-router", ZenohProfile::Standard) },
    ];
    if let Some(z) = find_zenohd() {
        v.push(Variant { hub: Some(Hub::Zenohd(z)), ..plain("via-zenohd", ZenohProfile::Standard) });
    }
    v
}

/// A running router of a variant, killed on drop, and the client config that joins it.
pub struct RunningHub {
    child: std::process::Child,
    client_config: PathBuf,
}

impl Drop for RunningHub {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

fn start_hub(hub: &Hub, dir: &std::path::Path) -> anyhow::Result<RunningHub> {
    hil_common::run_folder::create_folder(dir)?;
    // a Zenoh JSON5 config: one mode, one endpoint, no multicast scouting
    let config = |mode: &str, endpoints: &str, ep: &str| {
        format!(
            "{{ mode: \"{mode}\", {endpoints}: {{ endpoints: [\"{ep}\"] }}, scouting: {{ multicast: {{ enabled: false }} }} }}"
        )
    };
    let router_cfg = dir.join("router.json5");
    // a port the system gives: the router says which
    std::fs::write(&router_cfg, config("router", "listen", LOOPBACK_ANY))?;
    let endpoint_file = dir.join("router.endpoint");
    let _ = std::fs::remove_file(&endpoint_file);
    let (mut child, ep) = match hub {
        Hub::Hilbench => {
            let mut child = std::process::Command::new(std::env::current_exe()?)
                .arg("router")
                .arg("--zenoh-config")
                .arg(&router_cfg)
                .arg("--endpoint-file")
                .arg(&endpoint_file)
                .stdout(std::process::Stdio::null())
                .stderr(std::process::Stdio::null())
                .spawn()?;
            let ep = endpoint_from(&mut child, || crate::launch::ports::endpoint_in(&endpoint_file));
            (child, ep)
        }
        Hub::Zenohd(z) => {
            // zenohd says where it listens in its log: "Zenoh can be reached at: tcp/..."
            let mut child = std::process::Command::new(z)
                .arg("--config")
                .arg(&router_cfg)
                .stdout(std::process::Stdio::piped())
                .stderr(std::process::Stdio::null())
                .spawn()?;
            let (tx, rx) = mpsc::channel();
            let out = child.stdout.take();
            std::thread::spawn(move || {
                use std::io::BufRead;
                for line in out.into_iter().flat_map(|o| std::io::BufReader::new(o).lines()).map_while(Result::ok) {
                    // not the echo of its config, which names port 0
                    if !line.contains("can be reached at") {
                        continue;
                    }
                    if let Some(at) = line.find("tcp/127.0.0.1:") {
                        let digits: String = line[at + 14..].chars().take_while(char::is_ascii_digit).collect();
                        let _ = tx.send(format!("tcp/127.0.0.1:{digits}"));
                    }
                }
            });
            let ep = endpoint_from(&mut child, || rx.try_recv().ok());
            (child, ep)
        }
    };
    let ep = match ep {
        Ok(ep) => ep,
        Err(e) => {
            let _ = child.kill();
            let _ = child.wait();
            return Err(e);
        }
    };
    let client_config = dir.join("client.json5");
    std::fs::write(&client_config, config("client", "connect", &ep))?;
    Ok(RunningHub { child, client_config })
}

/// Waits (bounded) for a router we started to say where it listens.
fn endpoint_from(child: &mut std::process::Child, said: impl FnMut() -> Option<String>) -> anyhow::Result<String> {
    crate::launch::ports::await_said("the router", child, said)?
        .map_err(|st| anyhow::anyhow!("the router exited ({st}) before it listened"))
}

#[derive(Debug, Clone, Serialize)]
pub struct VariantReport {
    pub variant: Variant,
    /// Raw Zenoh, back to back: total time of ROUND_TRIPS round trips (s) and percentiles.
    pub raw_back_to_back_s: f64,
    pub raw_back_to_back_us: Percentiles,
    /// Raw Zenoh at 400 Hz on absolute deadlines.
    pub raw_400hz_us: Percentiles,
    /// The bench's lockstep 10-s trial: monitor-measured wall time (s).
    pub lockstep_wall_s: f64,
    /// lockstep_wall_s / raw_back_to_back_s (target: < 1.5).
    pub lockstep_ratio: f64,
    /// The real-time loop's round trip and tick jitter.
    pub realtime_rtt_us: Percentiles,
    pub realtime_jitter_us: Percentiles,
    pub realtime_deadline_misses: u64,
    /// realtime rtt p50 and p99 over raw 400 Hz p50 and p99 (target: <= 1).
    pub realtime_rtt_ratio: [f64; 2],
    /// realtime rtt p50 and p99, and raw Zenoh at 400 Hz p50 and p99, over the TCP
    /// floor's 400-Hz p50 and p99 (the same run).
    pub realtime_over_tcp: [f64; 2],
    pub raw_over_tcp: [f64; 2],
}

/// What `perf` measured: the floor, then each variant.
#[derive(Debug, Clone, Serialize)]
pub struct PerfReport {
    /// The CPUs of plant, controller and monitor (empty: the scheduler's choice); the
    /// floor's and the raw ping-pong's two ends ran on the plant's.
    pub cpus: [String; 3],
    pub tcp_floor: TcpFloor,
    /// Raw Zenoh ping-pong (standard profile, peer to peer) over unix sockets in place
    /// of loopback TCP, at 400 Hz: does the transport under Zenoh matter?
    pub raw_unixsock_400hz_us: Percentiles,
    pub variants: Vec<VariantReport>,
}

/// The floor under every loop figure: raw TCP ping-pong between this process and a
/// `hilbench pong --tcp` child over loopback (Nagle off), the loop's payload sizes,
/// back to back and at 400 Hz on absolute deadlines.
#[derive(Debug, Clone, Serialize)]
pub struct TcpFloor {
    pub back_to_back_s: f64,
    pub back_to_back_us: Percentiles,
    pub at_400hz_us: Percentiles,
}

/// The pong side of the TCP floor: answer each ping of PING_BYTES with PONG_BYTES.
fn tcp_pong(addr: &str) -> anyhow::Result<()> {
    use std::io::{Read, Write};
    let mut s = std::net::TcpStream::connect(addr).with_context(|| format!("connecting to {addr}"))?;
    s.set_nodelay(true)?;
    let (mut ping, reply) = ([0u8; PING_BYTES], [0u8; PONG_BYTES]);
    while s.read_exact(&mut ping).is_ok() {
        s.write_all(&reply)?;
    }
    Ok(())
}

/// ROUND_TRIPS round trips of `one` back to back, then ROUND_TRIPS at 400 Hz on
/// absolute deadlines: (total back-to-back time s, its percentiles, the paced ones).
fn round_trips(one: OneRoundTrip) -> anyhow::Result<(f64, Percentiles, Percentiles)> {
    let mut b2b = LatencyHist::new();
    let start = Instant::now();
    for _ in 0..ROUND_TRIPS {
        b2b.record_ns(one()?);
    }
    let total = start.elapsed().as_secs_f64();
    let mut paced = LatencyHist::new();
    // paced as the plant paces its ticks
    tighten_timer_slack()?;
    let t0 = Instant::now() + Duration::from_millis(10);
    for k in 0..ROUND_TRIPS {
        sleep_until(t0 + Duration::from_nanos(k as u64 * PAPER_TICK_NS));
        paced.record_ns(one()?);
    }
    Ok((total, b2b.percentiles_us(), paced.percentiles_us()))
}

/// Measures the TCP floor ([`TcpFloor`]).
pub fn tcp_floor() -> anyhow::Result<TcpFloor> {
    with_tcp_pong(|one| {
        let (total, b2b, paced) = round_trips(one)?;
        Ok(TcpFloor { back_to_back_s: total, back_to_back_us: b2b, at_400hz_us: paced })
    })
}

/// One raw round trip (ns), as `measure` gets it.
pub type OneRoundTrip<'a> = &'a mut dyn FnMut() -> anyhow::Result<u64>;

/// Raw TCP ping-pong with a `hilbench pong --tcp` child over loopback (Nagle off), warmed
/// up: `measure` gets one round trip per call.
pub fn with_tcp_pong<R>(measure: impl FnOnce(OneRoundTrip) -> anyhow::Result<R>) -> anyhow::Result<R> {
    use std::io::{Read, Write};
    let listener = std::net::TcpListener::bind("127.0.0.1:0")?;
    let addr = listener.local_addr()?.to_string();
    let mut child = std::process::Command::new(std::env::current_exe()?)
        .args(["pong", "--tcp", &addr])
        .stderr(std::process::Stdio::null())
        .spawn()
        .context("starting the TCP pong")?;
    let result = (|| {
        listener.set_nonblocking(false)?;
        let (mut s, _) = listener.accept()?;
        s.set_nodelay(true)?;
        s.set_read_timeout(Some(Duration::from_secs(5)))?;
        let (ping, mut back) = ([0u8; PING_BYTES], [0u8; PONG_BYTES]);
        let mut one = || -> anyhow::Result<u64> {
            let t = Instant::now();
            s.write_all(&ping)?;
            s.read_exact(&mut back).context("no TCP pong within 5 s")?;
            Ok(t.elapsed().as_nanos() as u64)
        };
        for _ in 0..WARMUP {
            one()?;
        }
        measure(&mut one)
    })();
    let _ = child.kill();
    let _ = child.wait();
    result
}

/// The pong side of the baseline: every ping is answered at once.
pub fn pong(args: &PongArgs) -> anyhow::Result<()> {
    if let Some(addr) = &args.tcp {
        return tcp_pong(addr);
    }
    let session = args.net.open()?;
    let key = format!("hil/{}/perf/pong", args.bench_id);
    let publisher = loop_publisher(&session, key)?;
    let (tx, rx) = mpsc::channel::<()>();
    let _sub = subscribe(&session, format!("hil/{}/perf/ping", args.bench_id), move |_| {
        let _ = tx.send(());
    })?;
    let reply = vec![0u8; PONG_BYTES];
    while rx.recv().is_ok() {
        put(&publisher, reply.clone())?;
    }
    Ok(())
}

/// Where the ping side of a raw ping-pong listens: a port the system gives on
/// loopback, or a unix socket named by this process and a count (unique on the host).
fn ping_endpoint(unix: bool) -> String {
    static N: std::sync::atomic::AtomicU32 = std::sync::atomic::AtomicU32::new(0);
    if unix {
        let n = N.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
        let path = std::env::temp_dir().join(format!("hilbench-{}-{n}.sock", std::process::id()));
        let _ = std::fs::remove_file(&path);
        format!("unixsock-stream/{}", path.display())
    } else {
        LOOPBACK_ANY.to_owned()
    }
}

fn raw_ping_pong(
    v: &Variant,
    id: &str,
    hub: Option<&RunningHub>,
    unix: bool,
) -> anyhow::Result<(f64, Percentiles, Percentiles)> {
    with_raw_pong(v, id, hub, unix, round_trips)
}

/// Raw Zenoh ping-pong between this process and a `hilbench pong` child (variant `v`,
/// keys under `hil/<id>/perf/`), warmed up: `measure` gets one round trip per call.
pub fn with_raw_pong<R>(
    v: &Variant,
    id: &str,
    hub: Option<&RunningHub>,
    unix: bool,
    measure: impl FnOnce(OneRoundTrip) -> anyhow::Result<R>,
) -> anyhow::Result<R> {
    // the ping side listens (on a port the system gives, or a fresh socket), the pong
    // process connects to where it got
    let ep_ping = ping_endpoint(unix);
    let net = match hub {
        Some(h) => {
            NetworkArgs { zenoh_config: Some(h.client_config.clone()), profile: v.profile, ..Default::default() }
        }
        None => NetworkArgs { listen: vec![ep_ping.clone()], profile: v.profile, ..Default::default() },
    };
    let session = net.open()?;
    let pong_net = match hub {
        Some(_) => NetworkArgs { listen: Vec::new(), ..net.clone() },
        None => {
            let got = session.info().locators().wait();
            let at = got.first().context("the ping session listens nowhere")?.to_string();
            NetworkArgs { connect: vec![at], profile: v.profile, ..Default::default() }
        }
    };
    let mut child = std::process::Command::new(std::env::current_exe()?)
        .args(["pong", "--bench-id", id])
        .args(pong_net.to_args())
        .envs(v.env.iter().map(|(k, x)| (k, x)))
        .stderr(std::process::Stdio::null())
        .spawn()
        .context("starting pong")?;
    let result = (|| {
        let ping = loop_publisher(&session, format!("hil/{id}/perf/ping"))?;
        let (tx, rx) = mpsc::channel::<Instant>();
        let _sub = subscribe(&session, format!("hil/{id}/perf/pong"), move |_| {
            let _ = tx.send(Instant::now());
        })?;
        wait_matched(&ping, Duration::from_secs(20))?;
        let payload = vec![0u8; PING_BYTES];
        let mut one = || -> anyhow::Result<u64> {
            let t = Instant::now();
            put(&ping, payload.clone())?;
            let back = rx.recv_timeout(Duration::from_secs(5)).context("no pong within 5 s")?;
            Ok(back.duration_since(t).as_nanos() as u64)
        };
        // the pong's subscriber may appear a moment after the match: retry the first
        let mut warm = 0;
        while warm < WARMUP {
            if one().is_ok() {
                warm += 1;
            }
        }
        measure(&mut one)
    })();
    let _ = child.kill();
    let _ = child.wait();
    drop(session);
    // the socket (and Zenoh's lock file beside it)
    if let Some(path) = ep_ping.strip_prefix("unixsock-stream/") {
        let _ = std::fs::remove_file(path);
        let _ = std::fs::remove_file(format!("{path}.lock"));
    }
    result
}

fn bench_run(
    v: &Variant,
    affinity: Affinity,
    clock: ClockMode,
    out: &std::path::Path,
    id: &str,
    hub: Option<&RunningHub>,
) -> anyhow::Result<Summary> {
    let scenario = Scenario { clock, ..Scenario::default() };
    let l = Launch {
        zenoh_config: hub.map(|h| h.client_config.clone()),
        profile: v.profile,
        env: v.env.clone(),
        figures: false,
        overwrite: true,
        priority: PriorityArgs { affinity, ..PriorityArgs::default() },
        ..Launch::new(scenario, id, out.join(id))
    };
    let r = launch(&l, |_| {})?;
    r.summary.with_context(|| format!("{id}: no summary ({:?})", r.failed))
}

pub fn measure(
    v: &Variant,
    affinity: Affinity,
    out: &std::path::Path,
    floor: &TcpFloor,
) -> anyhow::Result<VariantReport> {
    let tag = format!("perf-{}-{}", v.name, std::process::id());
    let hub = v.hub.as_ref().map(|h| start_hub(h, &out.join(format!("{tag}-hub")))).transpose()?;
    eprintln!("perf [{}]: raw Zenoh ping-pong, {ROUND_TRIPS} round trips back to back and at 400 Hz", v.name);
    let (raw_total, raw_b2b, raw_paced) = raw_ping_pong(v, &tag, hub.as_ref(), false)?;
    eprintln!("perf [{}]: lockstep 10-s trial", v.name);
    let ls = bench_run(v, affinity, ClockMode::Lockstep, out, &format!("{tag}-ls"), hub.as_ref())?;
    eprintln!("perf [{}]: real-time 10-s trial", v.name);
    let rt = bench_run(v, affinity, ClockMode::Realtime, out, &format!("{tag}-rt"), hub.as_ref())?;
    let (ls_t, rt_t) = (ls.timing.context("lockstep timing")?, rt.timing.context("realtime timing")?);
    Ok(VariantReport {
        variant: v.clone(),
        raw_back_to_back_s: raw_total,
        raw_back_to_back_us: raw_b2b,
        raw_400hz_us: raw_paced,
        lockstep_wall_s: ls_t.wall_s,
        lockstep_ratio: ls_t.wall_s / raw_total,
        realtime_rtt_us: rt_t.rtt_us,
        realtime_jitter_us: rt_t.tick_jitter_us,
        realtime_deadline_misses: rt_t.deadline_misses,
        realtime_rtt_ratio: [rt_t.rtt_us.p50 / raw_paced.p50, rt_t.rtt_us.p99 / raw_paced.p99],
        realtime_over_tcp: [rt_t.rtt_us.p50 / floor.at_400hz_us.p50, rt_t.rtt_us.p99 / floor.at_400hz_us.p99],
        raw_over_tcp: [raw_paced.p50 / floor.at_400hz_us.p50, raw_paced.p99 / floor.at_400hz_us.p99],
    })
}

pub fn render(report: &PerfReport) -> String {
    let f = &report.tcp_floor;
    let cpu = |c: &String| if c.is_empty() { "any".to_owned() } else { c.clone() };
    let mut s = format!(
        "CPUs: plant {}, controller {}, monitor {}; the floor's and the raw ping-pong's both ends: {}\n",
        cpu(&report.cpus[0]),
        cpu(&report.cpus[1]),
        cpu(&report.cpus[2]),
        cpu(&report.cpus[0])
    );
    s += &format!(
        "TCP floor (raw TCP ping-pong, loopback, {PING_BYTES} B out, {PONG_BYTES} B back): back to back {:.3} s for {ROUND_TRIPS} \
         (p50 {:.0} us, p99 {:.0} us); at 400 Hz p50 {:.0} us, p99 {:.0} us, max {:.0} us\n\n",
        f.back_to_back_s,
        f.back_to_back_us.p50,
        f.back_to_back_us.p99,
        f.at_400hz_us.p50,
        f.at_400hz_us.p99,
        f.at_400hz_us.max
    );
    let u = &report.raw_unixsock_400hz_us;
    s += &format!(
        "Raw Zenoh over unix sockets (standard, peer to peer) at 400 Hz: p50 {:.0} us, p99 {:.0} us, max {:.0} us ({:.1}x, {:.1}x the TCP floor)\n\n",
        u.p50,
        u.p99,
        u.max,
        u.p50 / f.at_400hz_us.p50,
        u.p99 / f.at_400hz_us.p99
    );
    s += "| variant | raw b2b 4000 RTT (s) | raw b2b p50/p99 (us) | raw 400 Hz p50/p99/max (us) | raw 400 Hz / TCP p50, p99 | lockstep 10-s wall (s) | lockstep / raw b2b | realtime rtt p50/p99/max (us) | rtt / raw p50, p99 | rtt / TCP p50, p99 | tick jitter p50/p99/max (us) | misses |\n|---|---|---|---|---|---|---|---|---|---|---|---|\n";
    for r in &report.variants {
        s += &format!(
            "| {} | {:.3} | {:.0}/{:.0} | {:.0}/{:.0}/{:.0} | {:.1}, {:.1} | {:.3} | {:.2} | {:.0}/{:.0}/{:.0} | {:.2}, {:.2} | {:.1}, {:.1} | {:.1}/{:.1}/{:.0} | {} |\n",
            r.variant.name,
            r.raw_back_to_back_s,
            r.raw_back_to_back_us.p50,
            r.raw_back_to_back_us.p99,
            r.raw_400hz_us.p50,
            r.raw_400hz_us.p99,
            r.raw_400hz_us.max,
            r.raw_over_tcp[0],
            r.raw_over_tcp[1],
            r.lockstep_wall_s,
            r.lockstep_ratio,
            r.realtime_rtt_us.p50,
            r.realtime_rtt_us.p99,
            r.realtime_rtt_us.max,
            r.realtime_rtt_ratio[0],
            r.realtime_rtt_ratio[1],
            r.realtime_over_tcp[0],
            r.realtime_over_tcp[1],
            r.realtime_jitter_us.p50,
            r.realtime_jitter_us.p99,
            r.realtime_jitter_us.max,
            r.realtime_deadline_misses,
        );
    }
    s
}

/// The CPUs of each role by `--affinity`; this thread (the ping side) confined to the
/// plant's, before any thread or child exists: the floor's pong, the raw pong and Zenoh's
/// runtime threads of this process inherit them.
pub fn pin_ping_side(args: &PerfArgs) -> anyhow::Result<[CpuSet; 3]> {
    let sets = args.affinity.sets(CpuSet::allowed());
    if !sets[0].is_empty() {
        sets[0].pin_this_thread().context("--affinity: confining the ping side to the plant's CPUs")?;
    }
    Ok(sets)
}

/// The rates of `--rates` (Hz).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Rates(pub Vec<u32>);

/// The ladder: the paper's 400 Hz, then the rates of today's arms' joint loops.
pub const DEFAULT_RATES: &str = "400,1000,2000,4000";
/// Highest rate the ladder takes: a period under 100 us is below what the plant's board
/// integrates (substeps) on this kind of machine.
pub const MAX_RATE_HZ: u32 = 10_000;

/// Parses `--rates`: comma-separated rates in Hz, each in 1..=MAX_RATE_HZ and a whole
/// number of nanoseconds per period.
pub fn parse_rates(s: &str) -> Result<Rates, String> {
    let rates: Result<Vec<u32>, String> = s
        .split(',')
        .map(str::trim)
        .map(|w| match w.parse::<u32>() {
            Ok(r) if (1..=MAX_RATE_HZ).contains(&r) && 1_000_000_000 % r == 0 => Ok(r),
            Ok(r) if (1..=MAX_RATE_HZ).contains(&r) => Err(format!("{r} Hz is not a whole number of ns per tick")),
            _ => Err(format!("`{w}`: a rate in Hz, 1 to {MAX_RATE_HZ}")),
        })
        .collect();
    let rates = rates?;
    if rates.is_empty() {
        return Err("no rate".into());
    }
    Ok(Rates(rates))
}

/// `hilbench perf`: the variants (without `--rates`).
pub fn perf(args: &PerfArgs) -> anyhow::Result<()> {
    let out = args.out.clone().unwrap_or_else(|| PathBuf::from("runs").join(format!("perf-{}", std::process::id())));
    let chosen: Vec<Variant> = variants()
        .into_iter()
        .filter(|v| args.variants.is_empty() || args.variants.iter().any(|n| n == v.name))
        .collect();
    anyhow::ensure!(!chosen.is_empty(), "--variants: none of {:?} is known", args.variants);
    let sets = pin_ping_side(args)?;
    eprintln!("perf: the TCP floor, {ROUND_TRIPS} round trips back to back and at 400 Hz");
    let tcp_floor = tcp_floor()?;
    eprintln!("perf: raw Zenoh ping-pong over unix sockets");
    let standard = Variant { name: "unixsock", profile: ZenohProfile::Standard, env: vec![], hub: None };
    let (_, _, raw_unixsock_400hz_us) =
        raw_ping_pong(&standard, &format!("perf-unix-{}", std::process::id()), None, true)?;
    let mut variants = Vec::new();
    for v in &chosen {
        variants.push(measure(v, Affinity::Explicit(sets), &out, &tcp_floor)?);
    }
    let report = PerfReport { cpus: sets.map(|c| c.to_string()), tcp_floor, raw_unixsock_400hz_us, variants };
    crate::stdout::print_result(args.json, &report, render)?;
    Ok(())
}
