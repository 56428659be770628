//! The plant process: owns simulated time and drives the board by one of two clocks.
//!
//! - lockstep: publish sample k, wait for command k, deliver it at its virtual arrival
//!   t_k + K h + c, integrate [t_k, t_k+1]. Transport time never counts.
//! - realtime: ticks on absolute deadlines of the monotonic clock (sleep, then spin);
//!   commands take effect at their real arrival plus the injected delay.

use crate::board::{Board, BoardConfig};
use anyhow::Context;
use hil_common::keys::{BenchKeys, Role};
use hil_common::scenario::{ClockMode, Scenario};
use hil_common::session::{
    Presence, RoleArgs, declare_alive, loop_publisher, put, stream_publisher, subscribe, wait_matched,
};
use hil_common::time::{Nanos, Tick, sleep_until};
use hil_common::wire::{Command, EndReason, PlantCounters, RunEvent, decode, encode};
use std::sync::Arc;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::mpsc;
use std::time::{Duration, Instant};

/// How long the plant waits for the other roles before tick 0.
pub const PRESENCE_TIMEOUT: Duration = Duration::from_secs(30);
/// Lockstep: how long without a reply before the plant gives up on the controller.
pub const LOCKSTEP_REPLY_TIMEOUT: Duration = Duration::from_secs(10);
/// Real time: first deadline this long after start, so that tick 0 is on time.
pub const START_MARGIN: Duration = Duration::from_millis(20);
/// A tick whose sample leaves later than h / DEADLINE_SLACK_DIV after its deadline is
/// a deadline miss: the controller then has less than half a period.
pub const DEADLINE_SLACK_DIV: u64 = 2;
/// Real time: how long the plant waits after the last tick for the answers in flight.
pub const END_GRACE: Duration = Duration::from_millis(50);
/// How long the plant lingers after the trial for the monitor to drain its streams.
pub const DRAIN_TIMEOUT: Duration = Duration::from_secs(10);

#[derive(Debug, clap::Args)]
pub struct PlantArgs {
    #[command(flatten)]
    pub role: RoleArgs,
}

struct Io<'a> {
    sample: zenoh::pubsub::Publisher<'a>,
    status: zenoh::pubsub::Publisher<'a>,
    event: zenoh::pubsub::Publisher<'a>,
    commands: mpsc::Receiver<(Command, Instant)>,
    rejected: Arc<AtomicU64>,
    /// Largest loop payloads seen (bytes).
    sample_bytes: AtomicU64,
    command_bytes: Arc<AtomicU64>,
    presence: Presence,
    _commands_sub: zenoh::pubsub::Subscriber<()>,
}

/// Runs the plant role to the end of the trial.
pub fn run(args: &PlantArgs) -> anyhow::Result<EndReason> {
    let (s, keys) = args.role.load()?;
    let session = args.role.net.open()?;
    let io = Io::declare(&session, &keys)?;
    let _token = declare_alive(&session, &keys, Role::Plant)?;
    io.presence.wait_all(&[Role::Controller, Role::Monitor], PRESENCE_TIMEOUT)?;
    wait_matched(&io.sample, PRESENCE_TIMEOUT)?;
    wait_matched(&io.status, PRESENCE_TIMEOUT)?;
    put(&io.event, encode(&RunEvent::Started { ticks: s.ticks() }))?;
    let mut board = Board::new(BoardConfig::from_scenario(&s));
    let (reason, mut counters) = match s.clock {
        ClockMode::Lockstep => lockstep(&s, &mut board, &io)?,
        ClockMode::Realtime => realtime(&s, &mut board, &io)?,
    };
    counters.commands_stale = board.stale;
    counters.commands_rejected = board.rejected + io.rejected.load(Ordering::Relaxed);
    counters.commands_late = board.late;
    counters.watchdog_trips = board.trips;
    counters.sample_bytes = io.sample_bytes.load(Ordering::Relaxed);
    counters.command_bytes = io.command_bytes.load(Ordering::Relaxed);
    let done = RunEvent::Done { last_tick: board.tick().0, complete: reason == EndReason::Complete, reason, counters };
    put(&io.event, encode(&done))?;
    // the monitor leaves once it has everything; do not cut its streams short
    let start = Instant::now();
    while io.presence.is_alive(Role::Monitor) && start.elapsed() < DRAIN_TIMEOUT {
        std::thread::sleep(Duration::from_millis(5));
    }
    Ok(reason)
}

impl<'a> Io<'a> {
    fn declare(session: &'a zenoh::Session, keys: &BenchKeys) -> anyhow::Result<Io<'a>> {
        let (tx, commands) = mpsc::channel();
        let rejected = Arc::new(AtomicU64::new(0));
        let rej = rejected.clone();
        let command_bytes = Arc::new(AtomicU64::new(0));
        let cb = command_bytes.clone();
        let sub = subscribe(session, keys.command(), move |bytes| match decode::<Command>(bytes) {
            Ok(c) => {
                let _ = tx.send((c, Instant::now()));
                cb.fetch_max(bytes.len() as u64, Ordering::Relaxed);
            }
            Err(_) => {
                rej.fetch_add(1, Ordering::Relaxed);
            }
        })?;
        Ok(Io {
            sample: loop_publisher(session, keys.sample())?,
            status: stream_publisher(session, keys.status())?,
            event: stream_publisher(session, keys.event())?,
            commands,
            rejected,
            sample_bytes: AtomicU64::new(0),
            command_bytes,
            presence: Presence::watch(session, keys)?,
            _commands_sub: sub,
        })
    }

    fn publish_tick(&self, board: &Board, lateness_ns: u64, rtt_ns: u64) -> anyhow::Result<()> {
        // the sample first: it is on the loop's critical path, the status is not
        let sample = encode(&board.latch());
        self.sample_bytes.fetch_max(sample.len() as u64, Ordering::Relaxed);
        put(&self.sample, sample)?;
        let status = board.status(lateness_ns.min(u64::from(u32::MAX)) as u32, rtt_ns.min(u64::from(u32::MAX)) as u32);
        put(&self.status, encode(&status))?;
        Ok(())
    }
}

fn lockstep(s: &Scenario, board: &mut Board, io: &Io<'_>) -> anyhow::Result<(EndReason, PlantCounters)> {
    let n = s.ticks();
    let latency_ns = s.timing.command_latency_ns();
    let grid = board.grid();
    let mut c = PlantCounters::default();
    let mut rtt_ns = 0;
    for k in 0..=n {
        let published = Instant::now();
        io.publish_tick(board, 0, rtt_ns)?;
        c.samples_sent += 1;
        // the reply to sample k is all the next interval needs (a_j >= t_j for all j)
        let waited = Instant::now();
        loop {
            match io.commands.recv_timeout(Duration::from_millis(20)) {
                Ok((cmd, at)) => {
                    c.commands_received += 1;
                    let is_reply = cmd.tick == k;
                    board.deliver(cmd, grid.t_ns(Tick(cmd.tick)) + latency_ns);
                    if is_reply {
                        rtt_ns = at.duration_since(published).as_nanos() as u64;
                        break;
                    }
                }
                Err(mpsc::RecvTimeoutError::Timeout) => {
                    if io.presence.was_lost(Role::Controller) || !io.presence.is_alive(Role::Controller) {
                        board.force_safe();
                        return Ok((EndReason::ControllerLost, c));
                    }
                    if waited.elapsed() > LOCKSTEP_REPLY_TIMEOUT {
                        anyhow::bail!("no command for sample {k} within {LOCKSTEP_REPLY_TIMEOUT:?}");
                    }
                }
                Err(mpsc::RecvTimeoutError::Disconnected) => {
                    anyhow::bail!("command subscriber closed")
                }
            }
        }
        if k == n {
            break;
        }
        if board.advance().diverged {
            io.publish_tick(board, 0, rtt_ns)?;
            return Ok((EndReason::Diverged, c));
        }
    }
    Ok((EndReason::Complete, c))
}

fn realtime(s: &Scenario, board: &mut Board, io: &Io<'_>) -> anyhow::Result<(EndReason, PlantCounters)> {
    let n = s.ticks();
    let grid = board.grid();
    let injected_ns = s.timing.command_latency_ns();
    let slack_ns = grid.period_ns / DEADLINE_SLACK_DIV;
    let w = u64::from(s.timing.watchdog_ticks.max(1));
    let mut c = PlantCounters::default();
    let mut published_at: Vec<Option<Instant>> = vec![None; n as usize + 1];
    let t0 = Instant::now() + START_MARGIN;
    let mut lost_at: Option<u32> = None;
    for k in 0..=n {
        let deadline = t0 + Duration::from_nanos(grid.t_ns(Tick(k)));
        sleep_until(deadline);
        let mut rtt_ns = 0;
        if k > 0 {
            while let Ok((cmd, at)) = io.commands.try_recv() {
                c.commands_received += 1;
                let arrival_ns: Nanos = at.saturating_duration_since(t0).as_nanos() as Nanos + injected_ns;
                if let Some(Some(p)) = published_at.get(cmd.tick as usize) {
                    rtt_ns = at.saturating_duration_since(*p).as_nanos() as u64;
                }
                board.deliver(cmd, arrival_ns);
            }
            if board.advance().diverged {
                io.publish_tick(board, 0, rtt_ns)?;
                return Ok((EndReason::Diverged, c));
            }
        }
        let lateness_ns = Instant::now().saturating_duration_since(deadline).as_nanos() as u64;
        if lateness_ns > slack_ns {
            c.deadline_misses += 1;
        }
        io.publish_tick(board, lateness_ns, rtt_ns)?;
        published_at[k as usize] = Some(Instant::now());
        c.samples_sent += 1;
        // a dead controller: the watchdog takes the arm to the safe state, then we stop
        if lost_at.is_none() && io.presence.was_lost(Role::Controller) {
            lost_at = Some(k);
        }
        if let Some(l) = lost_at
            && (board.is_safe() || u64::from(k - l) > 2 * w)
        {
            board.force_safe();
            return Ok((EndReason::ControllerLost, c));
        }
    }
    // the answer to the last sample is still in flight: count it, it is not lost
    let grace = Instant::now();
    while c.commands_received < c.samples_sent && grace.elapsed() < END_GRACE {
        if io.commands.recv_timeout(Duration::from_millis(1)).is_ok() {
            c.commands_received += 1;
        }
    }
    Ok((EndReason::Complete, c))
}

/// `plant` binary and `hilbench plant`.
pub fn main_with(args: &PlantArgs) -> std::process::ExitCode {
    match run(args).context("plant") {
        Ok(EndReason::Complete) => std::process::ExitCode::SUCCESS,
        Ok(r) => {
            eprintln!("plant: {}", r.describe());
            std::process::ExitCode::from(3)
        }
        Err(e) => {
            eprintln!("plant: {e:#}");
            std::process::ExitCode::FAILURE
        }
    }
}
