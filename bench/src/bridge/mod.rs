//! `hilbench bridge`: the bench's controller role for a board that speaks no Zenoh, or
//! for a ROS 2 node. Each fresh sample's frame goes to the board as it is
//! (docs/protocol.md), and the board's command frame (and, if it sends one, its trace
//! frame) comes back:
//!
//! - UDP (`--udp ADDR`): one frame per datagram, answers to the bridge's address;
//! - serial (`--serial DEVICE --baud N`): frames COBS-encoded, each ended by a 0 byte;
//! - ROS 2 (`--ros2`): rmw_zenoh's wire, samples as `sensor_msgs/msg/JointState`,
//!   commands as JointState efforts or a Float64MultiArray ([`ros2`], docs/ros2.md).
//!
//! Inputs: the bench's samples; the board's frames. State: the newest sample
//! forwarded, the counters. Outputs: the commands (and traces) on the bench's keys, and
//! at the end a JSON report of what the board returned late, malformed or not at all,
//! and of the bridge's own added latency.

use hil_common::hist::LatencyHist;
use hil_common::session::RoleArgs;
use hil_common::wire::{Command, ControllerTrace, Sample, decode, decode_unvalidated, encode};
use hil_controller::{Step, StepError, StepOutput};
use std::io::{Read, Write};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

mod answer;
pub mod plant;
pub mod ros2;

/// How long the bridge waits for the board's answer to a sample by default (ms).
pub const DEFAULT_ANSWER_TIMEOUT_MS: u64 = 2000;
pub use answer::Answer;

#[derive(Debug, clap::Args)]
pub struct BridgeArgs {
    #[command(flatten)]
    pub role: RoleArgs,
    /// The board's UDP address (HOST:PORT).
    #[arg(long, value_name = "ADDR", conflicts_with_all = ["serial", "ros2"], required_unless_present_any = ["serial", "ros2"])]
    pub udp: Option<String>,
    /// The board's serial device (COBS-framed frames).
    #[arg(long, value_name = "DEVICE")]
    pub serial: Option<std::path::PathBuf>,
    /// Baud rate of the serial device.
    #[arg(long, default_value_t = 115_200)]
    pub baud: u32,
    /// A ROS 2 node is the controller: speak rmw_zenoh's wire (samples on /joint_states,
    /// commands from /joint_commands or /effort_controller/commands, the time on /clock).
    #[arg(long, conflicts_with = "serial")]
    pub ros2: bool,
    #[command(flatten)]
    pub ros2_flags: Ros2Flags,
    /// How long the bridge waits for the board's answer to a sample (ms).
    #[arg(long, value_name = "MS", default_value_t = DEFAULT_ANSWER_TIMEOUT_MS)]
    pub answer_timeout_ms: u64,
}

/// The ROS 2 side's flags, of `bridge --ros2` and `plant --ros2` alike.
#[derive(Debug, Clone, clap::Args)]
pub struct Ros2Flags {
    /// Where ROS 2 nodes connect: a Zenoh router the bridge runs (default: the
    /// scenario's `[ros2]` listen, else tcp/127.0.0.1:7447, rmw_zenoh's router address).
    #[arg(long, value_name = "ENDPOINT", requires = "ros2")]
    pub ros2_listen: Option<String>,
    /// The ROS 2 domain (default: the scenario's `[ros2]` domain, else ROS_DOMAIN_ID, else 0).
    #[arg(long, value_name = "N", requires = "ros2")]
    pub ros2_domain: Option<u32>,
    /// How long to wait for a ROS 2 controller to join before the trial (s).
    #[arg(long, value_name = "SECONDS", default_value = "30", value_parser = hil_common::time::parse_seconds, requires = "ros2")]
    pub ros2_wait_s: f64,
    /// Start this shell command as the ROS 2 node, with ROS_DOMAIN_ID,
    /// RMW_IMPLEMENTATION=rmw_zenoh_cpp and ZENOH_CONFIG_OVERRIDE pointing at
    /// --ros2-listen (and HILBENCH_ROS2_ENDPOINT); it ends with the trial.
    #[arg(long, value_name = "COMMAND", requires = "ros2")]
    pub ros2_node_cmd: Option<String>,
}

/// What the bridge saw of the board.
#[derive(Debug, Default, Clone, serde::Serialize)]
pub struct BridgeReport {
    pub forwarded: u64,
    pub answered: u64,
    /// Answers to an older sample than the one waited for.
    pub late: u64,
    /// Frames from the board that are neither a command nor a trace.
    pub malformed: u64,
    /// Samples the board did not answer within the timeout.
    pub unanswered: u64,
    /// Commands of a board that sends traces whose trace did not come in time (in real
    /// time 2 ms after the command, in lockstep within the answer timeout): those ticks
    /// are missing from the summary's measured L2 (`samples_measured` says how many).
    pub traces_missing: u64,
    /// The bridge's own time per sample, the board's excluded (us).
    pub bridge_us: hil_common::hist::Percentiles,
    /// ROS 2 messages refused, by kind: `type hash` (another distribution's type), `cdr`
    /// (does not decode: truncated, a length that lies, over 64 KiB), `stamp` (the stamp
    /// of no sample sent), `joints` (other joint names, or more joints than the bench
    /// carries), `overflow` (over 256 held between two samples: dropped); none answers a
    /// sample. The first of each kind is on stderr.
    #[serde(skip_serializing_if = "std::collections::BTreeMap::is_empty")]
    pub rejected: std::collections::BTreeMap<&'static str, u64>,
}

/// COBS (consistent overhead byte stuffing): `data` without zero bytes, then the 0
/// delimiter.
pub fn cobs_encode(data: &[u8]) -> Vec<u8> {
    let mut out = Vec::with_capacity(data.len() + data.len() / 254 + 2);
    let mut code_at = out.len();
    out.push(0);
    let mut code = 1u8;
    for &b in data {
        if b == 0 {
            out[code_at] = code;
            code_at = out.len();
            out.push(0);
            code = 1;
        } else {
            out.push(b);
            code += 1;
            if code == 0xff {
                out[code_at] = code;
                code_at = out.len();
                out.push(0);
                code = 1;
            }
        }
    }
    out[code_at] = code;
    out.push(0);
    out
}

/// Decodes one COBS packet (without its 0 delimiter); None if it is malformed.
pub fn cobs_decode(packet: &[u8]) -> Option<Vec<u8>> {
    let mut out = Vec::with_capacity(packet.len());
    let mut i = 0;
    while i < packet.len() {
        let code = packet[i] as usize;
        if code == 0 || i + code > packet.len() {
            return None;
        }
        let end = i + code;
        out.extend_from_slice(&packet[i + 1..end]);
        i = end;
        if code < 0xff && i < packet.len() {
            out.push(0);
        }
    }
    Some(out)
}

/// The way to the board.
enum Link {
    Udp(std::net::UdpSocket),
    Serial { port: std::fs::File, pending: Vec<u8> },
    Ros2(Box<ros2::Ros2Link>),
}

fn raw_serial(path: &std::path::Path, baud: u32) -> anyhow::Result<std::fs::File> {
    use std::os::fd::AsRawFd;
    let file = std::fs::OpenOptions::new()
        .read(true)
        .write(true)
        .open(path)
        .map_err(|e| hil_common::exit::BadInput(format!("--serial {}: {e}", path.display())))?;
    // SAFETY: termios calls on a descriptor we own, into a zeroed struct of their own type.
    unsafe {
        let mut t: libc::termios = std::mem::zeroed();
        if libc::tcgetattr(file.as_raw_fd(), &mut t) != 0 {
            anyhow::bail!("--serial {}: not a terminal device: {}", path.display(), std::io::Error::last_os_error());
        }
        libc::cfmakeraw(&mut t);
        let speed = match baud {
            9600 => libc::B9600,
            57_600 => libc::B57600,
            115_200 => libc::B115200,
            230_400 => libc::B230400,
            460_800 => libc::B460800,
            921_600 => libc::B921600,
            other => return Err(hil_common::exit::BadInput(format!("--baud {other}: not a standard rate")).into()),
        };
        libc::cfsetspeed(&mut t, speed);
        t.c_cc[libc::VMIN] = 0;
        t.c_cc[libc::VTIME] = 1; // reads return within 0.1 s
        libc::tcsetattr(file.as_raw_fd(), libc::TCSANOW, &t);
    }
    Ok(file)
}

/// ROS 2's domain: the flag, else `ROS_DOMAIN_ID`, else 0 (any u32: rmw_zenoh's keys
/// carry it as a number; DDS's limit of 232 does not apply).
pub fn ros2_domain(flag: Option<u32>) -> anyhow::Result<u32> {
    const VAR: &str = "ROS_DOMAIN_ID";
    if let Some(d) = flag {
        return Ok(d);
    }
    match std::env::var(VAR) {
        Ok(v) if v.trim().is_empty() => Ok(0),
        Ok(v) => v
            .trim()
            .parse()
            .map_err(|_| hil_common::exit::BadInput(format!("{VAR}={v:?}: not a domain id (0, 1, ...)")).into()),
        Err(_) => Ok(0),
    }
}

/// The ROS 2 side of scenario `s`: its `[ros2]` section (the defaults without one), the
/// flags' `listen` over it, and the domain (the flag, the section's, `ROS_DOMAIN_ID`, 0).
pub fn ros2_settings(
    s: &hil_common::scenario::Scenario,
    listen: Option<&str>,
    domain: Option<u32>,
) -> anyhow::Result<(hil_common::ros2::Ros2Section, u32)> {
    let mut cfg = s.ros2.clone().unwrap_or_default();
    if let Some(l) = listen {
        hil_common::session::check_endpoint("--ros2-listen", l)?;
        cfg.listen = l.to_owned();
    }
    let domain = ros2_domain(domain.or(cfg.domain))?;
    cfg.domain = Some(domain);
    Ok((cfg, domain))
}

impl Link {
    /// The way to the board, and the ROS 2 node the bridge started for it (ended when
    /// dropped: the caller holds it to the end, past the step that owns the link).
    fn open(
        args: &BridgeArgs,
        s: &hil_common::scenario::Scenario,
    ) -> anyhow::Result<(Link, Option<ros2::NodeProcess>)> {
        if args.ros2 {
            let f = &args.ros2_flags;
            let wait = Duration::from_secs_f64(f.ros2_wait_s);
            let node_cmd = f.ros2_node_cmd.clone().or_else(|| std::env::var(ros2::NODE_CMD_ENV).ok());
            let (cfg, domain) = ros2_settings(s, f.ros2_listen.as_deref(), f.ros2_domain)?;
            let started = node_cmd.map(|cmd| ros2::NodeProcess::start_for(&cmd, &cfg, domain, &args.role.scenario));
            let mut node = started.transpose()?;
            let link = ros2::Ros2Link::open(&cfg, domain, s, wait, node.as_mut())?;
            return Ok((Link::Ros2(Box::new(link)), node));
        }
        if let Some(addr) = &args.udp {
            let sock = std::net::UdpSocket::bind("0.0.0.0:0")?;
            sock.connect(addr).map_err(|e| hil_common::exit::BadInput(format!("--udp {addr}: {e}")))?;
            return Ok((Link::Udp(sock), None));
        }
        let path = args.serial.as_ref().ok_or_else(|| hil_common::exit::BadInput("--udp or --serial".into()))?;
        Ok((Link::Serial { port: raw_serial(path, args.baud)?, pending: Vec::new() }, None))
    }

    fn send(&mut self, sample: &Sample) -> anyhow::Result<()> {
        match self {
            Link::Udp(s) => s.send(&encode(sample)).map(|_| ())?,
            Link::Serial { port, .. } => port.write_all(&cobs_encode(&encode(sample)))?,
            Link::Ros2(r) => r.send(sample)?,
        }
        Ok(())
    }

    /// The next answer for the sample of `tick` before `deadline`.
    fn answer(&mut self, tick: u32, deadline: Instant) -> Option<Answer> {
        if let Link::Ros2(r) = self {
            return r.recv(tick, deadline);
        }
        let frame = self.recv(deadline)?;
        // a sound frame goes on even if its torque is not finite: the plant never
        // applies it, and ends the trial "controller fault" (the board is faulty)
        Some(if let Ok(c) = decode_unvalidated::<Command>(&frame) {
            if c.tick == tick { Answer::Command(c) } else { Answer::Late }
        } else if let Ok(t) = decode::<ControllerTrace>(&frame) {
            Answer::Trace(t)
        } else {
            Answer::Malformed
        })
    }

    /// The next frame from the board before `deadline`.
    fn recv(&mut self, deadline: Instant) -> Option<Vec<u8>> {
        loop {
            let left = deadline.checked_duration_since(Instant::now())?;
            match self {
                Link::Udp(s) => {
                    let _ = s.set_read_timeout(Some(left.max(Duration::from_micros(100))));
                    let mut buf = [0u8; 1024];
                    if let Ok(n) = s.recv(&mut buf) {
                        return Some(buf[..n].to_vec());
                    }
                }
                Link::Ros2(_) => return None,
                Link::Serial { port, pending } => {
                    if let Some(end) = pending.iter().position(|b| *b == 0) {
                        let packet: Vec<u8> = pending.drain(..=end).collect();
                        return Some(cobs_decode(&packet[..packet.len() - 1]).unwrap_or_default());
                    }
                    let mut buf = [0u8; 512];
                    match port.read(&mut buf) {
                        Ok(n) if n > 0 => pending.extend_from_slice(&buf[..n]),
                        _ => std::thread::sleep(Duration::from_micros(200)),
                    }
                }
            }
        }
    }
}

/// The board as the bench's controller.
struct BoardStep {
    link: Link,
    timeout: Duration,
    newest: Option<u32>,
    /// Whether the board sends traces (None: not known before its first answer). After
    /// a command, a board that does gets a little time for its trace; one that does not
    /// (traces are optional) is not waited for.
    sends_traces: Option<bool>,
    /// How long a command's trace may follow it: in lockstep the whole answer timeout
    /// (time stands still, and a trace that missed its tick would change the measured
    /// L2), in real time 2 ms (the loop must keep up).
    trace_grace: Duration,
    report: Arc<Mutex<(BridgeReport, LatencyHist)>>,
}

impl Step for BoardStep {
    fn join(&mut self, session: &zenoh::Session, keys: &hil_common::keys::BenchKeys) -> anyhow::Result<()> {
        match &mut self.link {
            Link::Ros2(link) => link.hear_efforts(session, keys),
            _ => Ok(()),
        }
    }

    fn step(&mut self, sample: &Sample) -> Result<StepOutput, StepError> {
        hil_controller::step::check_fresh(self.newest, sample.tick)?;
        self.newest = Some(sample.tick);
        let start = Instant::now();
        let mut guard = self.report.lock().unwrap_or_else(std::sync::PoisonError::into_inner);
        let (r, hist) = &mut *guard;
        if let Link::Ros2(link) = &mut self.link {
            r.late += link.drain();
            let dropped = link.overflowed();
            if dropped > 0 {
                *r.rejected.entry("overflow").or_insert(0) += dropped;
            }
        }
        if let Err(e) = self.link.send(sample) {
            if r.unanswered == 0 {
                hil_common::report!("hilbench bridge: tick {}: {e:#}", sample.tick);
            }
            r.unanswered += 1;
            return Err(StepError::Unanswered(sample.tick));
        }
        r.forwarded += 1;
        let sent = Instant::now();
        let deadline = sent + self.timeout;
        let (mut command, mut trace) = (None, None);
        while command.is_none() || trace.is_none() {
            // once the command is in, a trace gets a short grace (from a board that sends
            // traces), not the whole timeout
            let until = match (command.is_some(), self.sends_traces) {
                (false, _) => deadline,
                (true, Some(false)) => break,
                (true, _) => deadline.min(Instant::now() + self.trace_grace),
            };
            let Some(answer) = self.link.answer(sample.tick, until) else { break };
            match answer {
                // the first answer counts; later ones for the same sample are late
                Answer::Command(c) if command.is_none() => command = Some(c),
                Answer::Command(_) => r.late += 1,
                Answer::Late => r.late += 1,
                Answer::Trace(t) => {
                    self.sends_traces = Some(true);
                    if t.tick == sample.tick {
                        trace = Some(t);
                    }
                }
                Answer::Malformed => r.malformed += 1,
                Answer::Rejected(kind, why) => {
                    let seen = r.rejected.entry(kind).or_insert(0);
                    if *seen == 0 {
                        hil_common::report!("hilbench bridge: refused {why}");
                    }
                    *seen += 1;
                }
            }
        }
        let answered = Instant::now();
        self.sends_traces.get_or_insert(trace.is_some());
        let Some(command) = command else {
            r.unanswered += 1;
            return Err(StepError::Unanswered(sample.tick));
        };
        if trace.is_none() && self.sends_traces == Some(true) {
            r.traces_missing += 1;
        }
        r.answered += 1;
        hist.record_ns((sent - start).as_nanos() as u64 + answered.elapsed().as_nanos() as u64);
        Ok(StepOutput { command, trace })
    }
}

/// Runs the bridge until the plant ends the trial; returns its report.
pub fn bridge(args: &BridgeArgs) -> anyhow::Result<BridgeReport> {
    let report = Arc::new(Mutex::new((BridgeReport::default(), LatencyHist::new())));
    let (scenario, _) = args.role.load()?;
    let timeout = Duration::from_millis(args.answer_timeout_ms);
    let trace_grace = match scenario.clock {
        hil_common::scenario::ClockMode::Lockstep => timeout,
        _ => Duration::from_millis(2),
    };
    let (link, node) = Link::open(args, &scenario)?;
    let step = BoardStep {
        // a ROS 2 node sends no trace: none is waited for after its command
        sends_traces: matches!(link, Link::Ros2(_)).then_some(false),
        link,
        timeout,
        newest: None,
        trace_grace,
        report: report.clone(),
    };
    // the board's waits block: off Zenoh's receive thread, so that the plant's end is
    // heard at once and nothing is forwarded after it
    let served = hil_controller::serve_blocking(step, &args.role);
    // the node ends with the trial, here: the step (and the link) may still be held by
    // the controller's worker thread, which the process does not wait for
    drop(node);
    let (mut r, hist) = report.lock().map(|g| g.clone()).unwrap_or_default();
    r.bridge_us = hist.percentiles_us();
    if let Err(e) = served {
        // what the board did reaches the log whatever ended the bridge
        hil_common::report!("hilbench bridge: {}", serde_json::to_string(&r).unwrap_or_default());
        return Err(e);
    }
    Ok(r)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cobs_round_trips_and_has_no_zero_inside() {
        for data in [
            vec![],
            vec![0],
            vec![1, 0, 2, 0, 0, 3],
            (0..600).map(|i| (i % 7) as u8).collect::<Vec<u8>>(),
            vec![5; 300],
        ] {
            let enc = cobs_encode(&data);
            assert_eq!(enc.last(), Some(&0));
            assert!(!enc[..enc.len() - 1].contains(&0), "{data:?}");
            assert_eq!(cobs_decode(&enc[..enc.len() - 1]), Some(data.clone()), "{data:?}");
        }
        // the example of the COBS paper's family: 11 22 00 33 -> 03 11 22 02 33 00
        assert_eq!(cobs_encode(&[0x11, 0x22, 0x00, 0x33]), vec![0x03, 0x11, 0x22, 0x02, 0x33, 0x00]);
        assert_eq!(cobs_decode(&[0x05, 1]), None, "a code past the end is malformed");
    }
}
