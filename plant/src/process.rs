//! The plant process: owns simulated time and drives the board by one of two clocks.
//!
//! - lockstep: the plant plays the network in virtual time ([`crate::network`]): it
//!   hands the controller each sample at its delivery time, waits for the answers, gives
//!   each command its virtual arrival, and integrates. Transport time never counts.
//! - realtime: ticks on absolute deadlines of the monotonic clock (sleep, then spin);
//!   samples leave after their injected sensor delay, commands take effect at their
//!   real arrival plus the injected compute time and command-link delay.

use crate::board::{Board, BoardConfig};
use crate::network::{Impairments, SensorQueue};
use hil_common::canary::Canary;
use hil_common::exit::EXIT_ABORTED;
use hil_common::joints::Joints;
use hil_common::keys::{BenchKeys, Role};
use hil_common::lifecycle::stop_requested;
use hil_common::report;
use hil_common::role::{self, role_main};
use hil_common::scenario::{ClockMode, Scenario};
use hil_common::session::{
    Presence, RoleArgs, SessionError, declare_starting, loop_publisher, put, stream_publisher, subscribe, wait_matched,
};
use hil_common::time::{Nanos, sleep_until, tighten_timer_slack};
use hil_common::waits::{
    DRAIN_TIMEOUT, END_GRACE, FORGED_SAMPLE_WAIT, LOCKSTEP_REPLY_TIMEOUT, PEER_TIMEOUT, REALTIME_SILENCE, START_MARGIN,
    START_REQUEST_TIMEOUT,
};
use hil_common::wire::LinkCounts;
use hil_common::wire::{
    Command, Control, Effort, EndReason, PlantCounters, RunEvent, Sample, decode, decode_unvalidated, encode,
};
use std::sync::Arc;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::mpsc;
use std::time::{Duration, Instant};

/// A tick whose sample is handed to the sensor link (to the transport, without an
/// injected delay) later than h / DEADLINE_SLACK_DIV after its deadline is a deadline
/// miss (the canary's threshold for a late wake-up, [`hil_common::canary::LATE_DIV`]).
/// The put's own time is the round trip's, which runs from the deadline to the command's
/// arrival: a put held up shows in `rtt_ns` and in the commands late for their tick.
pub const DEADLINE_SLACK_DIV: u64 = hil_common::canary::LATE_DIV as u64;
/// Real time: a tick's status leaves h / STATUS_PHASE_DIV after its deadline, out of the
/// loop's way (the sample is out and the command usually back by then): published at
/// the deadline, right behind the sample, it delayed the round trip (BENCHMARKS.md,
/// "Affinity per role").
pub const STATUS_PHASE_DIV: u64 = 2;
/// Real time: the canary sleeps to deadlines h / CANARY_PHASE_DIV after the loop's, so
/// that its wake-ups do not land in the loop's round trip on a shared core; the
/// platform's lateness does not depend on the phase. (At 4 kHz h / 4 is inside the round
/// trip's tail; 3 h / 4, tried, woke the canary just before the tick thread's own wake-up
/// and made the ticks later: BENCHMARKS.md, "Holding faster loops".)
pub const CANARY_PHASE_DIV: u32 = 4;
/// Ticks of sensor delays the real-time loop remembers: answers older than this many
/// ticks (10 s at h = 2.5 ms) report no injected part.
const SENSOR_DELAY_RING: usize = 4096;

#[derive(Debug, Clone, clap::Args)]
pub struct PlantArgs {
    #[command(flatten)]
    pub role: RoleArgs,
    /// Once the controller and the monitor are present, wait for a start request on
    /// hil/<id>/control (`hilbench coordinate`) before tick 0.
    #[arg(long)]
    pub wait_start: bool,
    /// How long to wait for the controller and the monitor to be present (s).
    #[arg(long, value_name = "S", default_value_t = PEER_TIMEOUT.as_secs())]
    pub presence_timeout_s: u64,
    /// Real time: run the tick thread under SCHED_FIFO at this priority (1..=99; needs
    /// root or an RLIMIT_RTPRIO; 0: the ordinary scheduler). Where it is refused the
    /// plant says so and ticks as before.
    #[arg(long, value_name = "P", default_value_t = 0, value_parser = clap::value_parser!(i32).range(0..=99))]
    pub fifo_priority: i32,
    /// Each sample goes with the torque in force at its tick (hil/<id>/effort), as in a
    /// scenario with a `[ros2]` section: `hilbench plant --ros2` sets it for its bridge.
    #[arg(skip)]
    pub efforts: bool,
}

impl PlantArgs {
    /// The command line that gives a child process (the launcher's plant) these arguments.
    pub fn to_args(&self) -> Vec<String> {
        let mut a = self.role.to_args();
        if self.wait_start {
            a.push("--wait-start".into());
        }
        a.extend(["--presence-timeout-s".into(), self.presence_timeout_s.to_string()]);
        a.extend(["--fifo-priority".into(), self.fifo_priority.to_string()]);
        a
    }
}

struct Io {
    sample: zenoh::pubsub::Publisher<'static>,
    /// A ROS 2 trial's efforts, beside the samples (None in every other trial).
    effort: Option<zenoh::pubsub::Publisher<'static>>,
    status: zenoh::pubsub::Publisher<'static>,
    input: zenoh::pubsub::Publisher<'static>,
    event: zenoh::pubsub::Publisher<'static>,
    commands: mpsc::Receiver<(Command, Instant)>,
    rejected: Arc<AtomicU64>,
    /// Largest loop payloads seen (bytes).
    sample_bytes: AtomicU64,
    command_bytes: Arc<AtomicU64>,
    presence: Presence,
    /// The monitor's stream messages held for the next burst, in order: (is a status, bytes).
    held: std::cell::RefCell<Vec<(bool, Vec<u8>)>>,
    /// A stop was requested on the control key.
    stop: Arc<std::sync::atomic::AtomicBool>,
    /// A start was requested on the control key.
    start: Arc<std::sync::atomic::AtomicBool>,
    _commands_sub: zenoh::pubsub::Subscriber<()>,
    _control_sub: zenoh::pubsub::Subscriber<()>,
}

/// What the loop measured for the status of one tick.
#[derive(Debug, Clone, Copy, Default)]
struct TickTiming {
    lateness_ns: u64,
    rtt_ns: u64,
    injected_ns: u64,
}

fn clamp32(x: u64) -> u32 {
    x.min(u64::from(u32::MAX)) as u32
}

/// Runs the plant role to the end of the trial.
pub fn run(args: &PlantArgs) -> anyhow::Result<EndReason> {
    let (s, keys) = args.role.load()?;
    let mut net = Impairments::from_scenario(&s)?;
    let session = args.role.net.open()?;
    let efforts = s.ros2.is_some() || args.efforts;
    let io = Io::declare(&session, &keys, efforts)?;
    let presence_timeout = Duration::from_secs(args.presence_timeout_s);
    // `starting` is held until the trial starts: the others wait for the start while
    // it is there
    let digest = s.digest();
    let joining = role::Joining {
        role: Role::Plant,
        needs: &[Role::Controller, Role::Monitor],
        timeout: presence_timeout,
        scenario_digest: &digest,
    };
    let (alive, starting) = role::join(&io.presence, &session, &keys, joining, || declare_starting(&session, &keys))?;
    // a plant that joined as we did: the network knows of it by now
    io.presence.refuse_duplicate(&session, &keys, Role::Plant, Some(&alive.instance))?;
    for publisher in [&io.sample, &io.status, &io.input, &io.event] {
        wait_matched(publisher, PEER_TIMEOUT)?;
    }
    if args.wait_start {
        let waited = Instant::now();
        while !io.start.load(Ordering::Relaxed) {
            anyhow::ensure!(
                waited.elapsed() < START_REQUEST_TIMEOUT,
                "no start request within {START_REQUEST_TIMEOUT:?}"
            );
            anyhow::ensure!(!io.controller_gone(), "the controller left before the start");
            if stop_requested() {
                return Err(SessionError::Interrupted.into());
            }
            std::thread::sleep(Duration::from_millis(5));
        }
    }
    put(&io.event, encode(&RunEvent::Started { ticks: s.ticks() }))?;
    drop(starting);
    let mut board = Board::new(BoardConfig::from_scenario(&s)?);
    board.record_inputs();
    if efforts {
        board.keep_efforts();
    }
    let mut c = PlantCounters::default();
    let mut reason = match s.clock {
        ClockMode::Lockstep => lockstep(&s, &mut board, &mut net, &io, &mut c)?,
        ClockMode::Realtime => realtime(&s, &mut board, &mut net, &io, &mut c, args.fifo_priority)?,
    };
    // a controller whose token was there but none of whose commands ever took effect
    // (it never answered, or every answer was rejected or stale) did not control the arm
    reason = board.end_trial(reason, s.ticks());
    // a real-time trial ends with its last burst still held
    io.flush_streams()?;
    board.settle_counters(&mut c);
    c.commands_rejected += io.rejected.load(Ordering::Relaxed);
    c.sample_bytes = io.sample_bytes.load(Ordering::Relaxed);
    c.command_bytes = io.command_bytes.load(Ordering::Relaxed);
    board.end_inputs();
    io.publish_inputs(&mut board)?;
    let done = RunEvent::Done { last_tick: board.tick(), complete: reason == EndReason::Complete, reason, counters: c };
    put(&io.event, encode(&done))?;
    // the monitor leaves once it has everything; do not cut its streams short
    let start = Instant::now();
    while io.presence.is_alive(Role::Monitor) && start.elapsed() < DRAIN_TIMEOUT {
        std::thread::sleep(Duration::from_millis(5));
    }
    Ok(reason)
}

impl Io {
    fn declare(session: &zenoh::Session, keys: &BenchKeys, ros2: bool) -> anyhow::Result<Io> {
        let (tx, commands) = mpsc::channel();
        let rejected = Arc::new(AtomicU64::new(0));
        let rej = rejected.clone();
        let command_bytes = Arc::new(AtomicU64::new(0));
        let cb = command_bytes.clone();
        // a sound frame goes to the board even if its torque is not finite: the board
        // never applies it, and puts the arm in the safe state at once
        let sub = subscribe(session, keys.command(), move |bytes| match decode_unvalidated::<Command>(bytes) {
            Ok(c) => {
                let _ = tx.send((c, Instant::now()));
                cb.fetch_max(bytes.len() as u64, Ordering::Relaxed);
            }
            Err(e) => {
                // counted; a controller of the old protocol is said once, by name
                rej.fetch_add(1, Ordering::Relaxed);
                if e == hil_common::wire::WireError::OldProtocol {
                    static SAID: std::sync::Once = std::sync::Once::new();
                    SAID.call_once(|| eprintln!("plant: refused a command: {e}"));
                }
            }
        })?;
        let stop = Arc::new(std::sync::atomic::AtomicBool::new(false));
        let start = Arc::new(std::sync::atomic::AtomicBool::new(false));
        let (st, go, rej) = (stop.clone(), start.clone(), rejected.clone());
        // a frame that is no control is counted with the commands refused (the summary's
        // messages rejected), as garbage on any of the bench's keys
        let control = subscribe(session, keys.control(), move |bytes| match decode::<Control>(bytes) {
            Ok(Control::Stop) => st.store(true, Ordering::Relaxed),
            Ok(Control::Start) => go.store(true, Ordering::Relaxed),
            Err(_) => {
                rej.fetch_add(1, Ordering::Relaxed);
            }
        })?;
        Ok(Io {
            sample: loop_publisher(session, keys.sample())?,
            effort: if ros2 { Some(loop_publisher(session, keys.effort())?) } else { None },
            status: stream_publisher(session, keys.status())?,
            input: stream_publisher(session, keys.input())?,
            event: stream_publisher(session, keys.event())?,
            commands,
            rejected,
            sample_bytes: AtomicU64::new(0),
            command_bytes,
            presence: Presence::watch(session, keys)?,
            held: std::cell::RefCell::new(Vec::new()),
            stop,
            start,
            _commands_sub: sub,
            _control_sub: control,
        })
    }

    /// The sample on the loop's key; in a ROS 2 trial its effort first, on the same
    /// session and lane, so that the ROS 2 link has it when the sample comes.
    fn publish_sample(&self, sample: &Sample, effort: Option<Joints<f64>>) -> anyhow::Result<()> {
        if let (Some(publisher), Some(tau_nm)) = (&self.effort, effort) {
            put(publisher, encode(&Effort { tick: sample.tick, tau_nm }))?;
        }
        let bytes = encode(sample);
        self.sample_bytes.fetch_max(bytes.len() as u64, Ordering::Relaxed);
        put(&self.sample, bytes)?;
        Ok(())
    }

    /// The board's inputs since the last call: the run's timing, for the recording.
    fn publish_inputs(&self, board: &mut Board) -> anyhow::Result<()> {
        self.hold_inputs(board);
        self.flush_streams()
    }

    fn hold_inputs(&self, board: &mut Board) {
        let mut held = self.held.borrow_mut();
        held.extend(board.drain_inputs().map(|input| (false, encode(&input))));
    }

    /// The tick's status, behind the inputs the board took before it.
    fn publish_status(&self, board: &mut Board, t: TickTiming) -> anyhow::Result<()> {
        self.hold_status(board, t);
        self.flush_streams()
    }

    /// The tick's status and the inputs before it, held for the next burst.
    fn hold_status(&self, board: &mut Board, t: TickTiming) {
        self.hold_inputs(board);
        let status = board.status(clamp32(t.lateness_ns), clamp32(t.rtt_ns), clamp32(t.injected_ns));
        self.held.borrow_mut().push((true, encode(&status)));
    }

    /// Publishes what is held, in order.
    fn flush_streams(&self) -> anyhow::Result<()> {
        for (is_status, bytes) in self.held.borrow_mut().drain(..) {
            put(if is_status { &self.status } else { &self.input }, bytes)?;
        }
        Ok(())
    }

    /// Why the trial must end now, if it must: a stop request (control key or signal),
    /// or a second instance of a role on the bench.
    fn interruption(&self) -> Option<EndReason> {
        if self.stop.load(Ordering::Relaxed) || stop_requested() {
            return Some(EndReason::Stopped);
        }
        self.presence.duplicate().map(|r| match r {
            Role::Plant => EndReason::SecondPlant,
            Role::Controller => EndReason::SecondController,
            Role::Monitor => EndReason::SecondMonitor,
        })
    }

    fn controller_gone(&self) -> bool {
        self.presence.was_lost(Role::Controller) || !self.presence.is_alive(Role::Controller)
    }
}

/// The lockstep schedule's port over Zenoh: samples published, answers from the
/// command subscriber, statuses to the monitor.
struct ZenohPort<'a> {
    io: &'a Io,
}

impl crate::schedule::Port for ZenohPort<'_> {
    fn hand(&mut self, sample: &Sample, effort: Option<Joints<f64>>) -> anyhow::Result<()> {
        self.io.publish_sample(sample, effort)
    }

    fn answer(&mut self, wait: Duration) -> anyhow::Result<Option<(Command, Instant)>> {
        match self.io.commands.recv_timeout(wait) {
            Ok(a) => Ok(Some(a)),
            Err(mpsc::RecvTimeoutError::Timeout) => Ok(None),
            Err(mpsc::RecvTimeoutError::Disconnected) => anyhow::bail!("command subscriber closed"),
        }
    }

    fn idle(&mut self, waited: Duration, missing: &[u32], answered_unsent: bool) -> anyhow::Result<Option<EndReason>> {
        if let Some(r) = self.io.interruption() {
            return Ok(Some(r));
        }
        if self.io.controller_gone() {
            return Ok(Some(EndReason::ControllerLost));
        }
        if answered_unsent && waited > FORGED_SAMPLE_WAIT {
            return Ok(Some(EndReason::ForgedSample));
        }
        if waited > LOCKSTEP_REPLY_TIMEOUT {
            // the plant's own decision, not a failure of the plant: it ends the trial
            // with its end event, and says which samples went unanswered
            report!("plant: no command for samples {missing:?} within {LOCKSTEP_REPLY_TIMEOUT:?}");
            return Ok(Some(EndReason::NoAnswer));
        }
        Ok(None)
    }

    fn interruption(&self) -> Option<EndReason> {
        self.io.interruption()
    }

    fn status(&mut self, board: &mut Board, rtt_ns: u64) -> anyhow::Result<()> {
        self.io.publish_status(board, TickTiming { rtt_ns, ..TickTiming::default() })
    }
}

fn lockstep(
    s: &Scenario,
    board: &mut Board,
    net: &mut Impairments,
    io: &Io,
    c: &mut PlantCounters,
) -> anyhow::Result<EndReason> {
    crate::schedule::lockstep(s.ticks(), s.timing.lockstep_pipeline, board, net, &mut ZenohPort { io }, c)
}

/// Real time: the commands that arrived since the last tick, each given its injected
/// compute and command-link delay (`up_ns`: the injected sensor delay of a tick's
/// sample), delivered to the board. Returns the tick's round-trip timing.
fn take_commands(
    io: &Io,
    board: &mut Board,
    net: &mut Impairments,
    c: &mut PlantCounters,
    t0: Instant,
    up_ns: &dyn Fn(u32) -> Nanos,
) -> TickTiming {
    let grid = board.grid();
    let mut timing = TickTiming::default();
    while let Ok((cmd, arrived)) = io.commands.try_recv() {
        c.commands_received += 1;
        let real_ns = arrived.saturating_duration_since(t0).as_nanos() as Nanos;
        let injected = net.injected_command_ns(cmd.tick);
        LinkCounts::count(&mut c.link.commands_lost, &mut c.link.commands_duplicated, injected.len());
        let arrivals: Vec<Nanos> = injected.iter().map(|inj| real_ns + inj).collect();
        if let (Some(arrival), Some(inj)) = (arrivals.last(), injected.last()) {
            timing.rtt_ns = arrival.saturating_sub(grid.t_ns(cmd.tick));
            timing.injected_ns = up_ns(cmd.tick) + inj;
        }
        board.receive(cmd, &arrivals);
    }
    timing
}

/// Real time, a dead controller: without a reconnect window, the watchdog takes the arm
/// to the safe state, then the trial ends; with one, the arm goes safe at once and the
/// plant waits for a controller to come back (a fresh command re-arms by the policy).
/// `lost`: the controller's token is gone. True: the trial ends.
fn controller_gone_for_good(
    lost: bool,
    board: &mut Board,
    lost_at: &mut Option<u32>,
    k: u32,
    reconnect_ticks: u64,
    w: u64,
) -> bool {
    if !lost {
        *lost_at = None;
        return false;
    }
    let gone = u64::from(k) - u64::from(*lost_at.get_or_insert(k));
    if reconnect_ticks > 0 {
        board.force_safe();
        return gone > reconnect_ticks;
    }
    if board.is_safe() || gone > 2 * w {
        board.force_safe();
        return true;
    }
    false
}

/// Real time, with the canary ([`hil_common::canary`]) sleeping to the same deadlines:
/// its late wake-ups go in the counters beside the plant's misses.
fn realtime(
    s: &Scenario,
    board: &mut Board,
    net: &mut Impairments,
    io: &Io,
    c: &mut PlantCounters,
    fifo_priority: i32,
) -> anyhow::Result<EndReason> {
    let t0 = Instant::now() + START_MARGIN;
    let period = Duration::from_nanos(board.grid().period_ns);
    // the tick thread wakes from its sleeps on time (the kernel's default slack would
    // defer each wake-up by up to 50 us), and the canary, which it starts, as well
    if let Err(e) = tighten_timer_slack() {
        report!("plant: the kernel's timer slack stays ({e}): wake-ups may come up to 50 us late");
    }
    let canary = Canary::start(period, t0 + period / CANARY_PHASE_DIV)
        .inspect_err(|e| report!("plant: no canary thread ({e}): the platform's lateness is not measured"))
        .ok();
    // after the canary is started: a thread inherits its creator's policy, and the
    // canary must stay an ordinary thread to measure the platform
    if fifo_priority > 0
        && let Err(e) = raise_this_thread(fifo_priority)
    {
        report!("plant: the tick thread stays on the ordinary scheduler: SCHED_FIFO {fifo_priority} refused ({e})");
    }
    let r = realtime_ticks(s, board, net, io, c, t0);
    if let Some(canary) = canary {
        c.platform_late_wakeups = canary.finish().late();
    }
    r
}

/// Puts the calling thread under SCHED_FIFO at `priority`.
fn raise_this_thread(priority: i32) -> std::io::Result<()> {
    let param = libc::sched_param { sched_priority: priority };
    // SAFETY: pthread_self is always valid for the calling thread; param outlives the call.
    let rc = unsafe { libc::pthread_setschedparam(libc::pthread_self(), libc::SCHED_FIFO, &param) };
    if rc == 0 { Ok(()) } else { Err(std::io::Error::from_raw_os_error(rc)) }
}

/// Publishes the samples of the sensor link due strictly before `before_ns`, each when
/// its time comes.
fn send_due(
    queue: &mut SensorQueue,
    io: &Io,
    c: &mut PlantCounters,
    silence: &mut Silence,
    before_ns: Nanos,
    at: &impl Fn(Nanos) -> Instant,
) -> anyhow::Result<()> {
    while let Some(d) = queue.pop_due(Some(before_ns)) {
        sleep_until(at(d.at_ns));
        send_sample(io, c, silence, &d.sample, d.effort)?;
    }
    Ok(())
}

/// A sample out to the controller: published, counted, and the controller's silence
/// timed from it.
fn send_sample(
    io: &Io,
    c: &mut PlantCounters,
    silence: &mut Silence,
    sample: &Sample,
    effort: Option<Joints<f64>>,
) -> anyhow::Result<()> {
    io.publish_sample(sample, effort)?;
    c.samples_sent += 1;
    silence.sent();
    Ok(())
}

/// Real time: a controller that answered before and has sent nothing since a sample went
/// out [`REALTIME_SILENCE`] ago (or the reconnect window, when longer) has stopped
/// answering (hung, stopped by a signal) though still present.
struct Silence {
    bound: Duration,
    answered: bool,
    /// The first sample out since the last command heard.
    unanswered_since: Option<Instant>,
}

impl Silence {
    fn new(s: &Scenario) -> Silence {
        Silence { bound: REALTIME_SILENCE.max(s.timing.reconnect()), answered: false, unanswered_since: None }
    }

    fn heard(&mut self) {
        self.answered = true;
        self.unanswered_since = None;
    }

    /// A sample went out now (the clock read only when it starts the silence).
    fn sent(&mut self) {
        if self.answered && self.unanswered_since.is_none() {
            self.unanswered_since = Some(Instant::now());
        }
    }

    /// The controller's token is gone: its loss is the reconnect window's to judge, and
    /// the silence of the one that comes back counts from its first sample.
    fn absent(&mut self) {
        self.unanswered_since = None;
    }

    fn too_long(&self) -> bool {
        self.unanswered_since.is_some_and(|t| t.elapsed() > self.bound)
    }
}

fn realtime_ticks(
    s: &Scenario,
    board: &mut Board,
    net: &mut Impairments,
    io: &Io,
    c: &mut PlantCounters,
    t0: Instant,
) -> anyhow::Result<EndReason> {
    let n = s.ticks();
    let grid = board.grid();
    let slack_ns = grid.period_ns / DEADLINE_SLACK_DIV;
    let burst_ticks = hil_common::time::stream_burst_ticks(grid.period_ns);
    let w = u64::from(s.timing.watchdog_ticks.max(1));
    let reconnect_ticks = s.timing.reconnect_ticks();
    let at = |ns: Nanos| t0 + Duration::from_nanos(ns);
    let mut queue = SensorQueue::default();
    // injected sensor delay of the recent ticks' samples, for the round trip's injected
    // part: a ring, so that a run of any length holds the same memory
    let mut sensor_delay_ns: Vec<(u32, Nanos)> = vec![(u32::MAX, 0); SENSOR_DELAY_RING];
    let ring = |tick: u32| tick as usize % SENSOR_DELAY_RING;
    let mut lost_at: Option<u32> = None;
    let mut silence = Silence::new(s);
    for k in 0..=n {
        if let Some(r) = io.interruption() {
            board.force_safe();
            return Ok(r);
        }
        let deadline = at(grid.t_ns(k));
        // samples delayed by the sensor link leave when their time comes
        send_due(&mut queue, io, c, &mut silence, grid.t_ns(k), &at)?;
        sleep_until(deadline);
        let mut timing = TickTiming::default();
        if k > 0 {
            let up_ns = |tick: u32| match sensor_delay_ns[ring(tick)] {
                (t, d) if t == tick => d,
                _ => 0,
            };
            let heard = c.commands_received;
            timing = take_commands(io, board, net, c, t0, &up_ns);
            if c.commands_received > heard {
                silence.heard();
            }
            if let Some(end) = board.advance().end() {
                io.publish_status(board, timing)?;
                return Ok(end);
            }
        }
        if let Some(d) = net.send(&mut queue, (board.latch(), board.effort()), grid.t_ns(k), &mut c.link) {
            sensor_delay_ns[ring(k)] = (k, d);
        }
        // the tick's lateness ends where its sample is handed to the sensor link, before
        // Zenoh's put: read after the put, it counted what ran on this core while the put
        // woke Zenoh's sending thread (the round trip's time, measured there) as the
        // tick's (BENCHMARKS.md, "The tick's lateness at the hand-off")
        timing.lateness_ns = Instant::now().saturating_duration_since(deadline).as_nanos() as u64;
        if timing.lateness_ns > slack_ns {
            c.deadline_misses += 1;
        }
        while let Some(d) = queue.pop_due(Some(Instant::now().saturating_duration_since(t0).as_nanos() as Nanos + 1)) {
            send_sample(io, c, &mut silence, &d.sample, d.effort)?;
        }
        let status_ns = grid.t_ns(k) + grid.period_ns / STATUS_PHASE_DIV;
        send_due(&mut queue, io, c, &mut silence, status_ns, &at)?;
        if let Some(wait) = at(status_ns).checked_duration_since(Instant::now()) {
            std::thread::sleep(wait);
        }
        io.hold_status(board, timing);
        if (u64::from(k) + 1) % burst_ticks == 0 {
            io.flush_streams()?;
        }
        if let Some(end) = end_after_tick(io, board, &mut lost_at, &mut silence, k, reconnect_ticks, w) {
            return Ok(end);
        }
    }
    // the answers to the last samples are still in flight: count them, they are not lost
    let grace = Instant::now();
    while grace.elapsed() < END_GRACE {
        if io.commands.recv_timeout(Duration::from_millis(1)).is_ok() {
            c.commands_received += 1;
        }
    }
    Ok(EndReason::Complete)
}

/// What ends a real-time trial once tick `k`'s status is out: the board's fault, the
/// controller gone past the reconnect window, or present and silent too long (the arm
/// made safe).
fn end_after_tick(
    io: &Io,
    board: &mut Board,
    lost_at: &mut Option<u32>,
    silence: &mut Silence,
    k: u32,
    reconnect_ticks: u64,
    watchdog_ticks: u64,
) -> Option<EndReason> {
    if let Some(end) = board.fault_end() {
        return Some(end);
    }
    let controller_lost = io.presence.was_lost(Role::Controller);
    if controller_gone_for_good(controller_lost, board, lost_at, k, reconnect_ticks, watchdog_ticks) {
        return Some(EndReason::ControllerLost);
    }
    if controller_lost {
        silence.absent();
    }
    if silence.too_long() {
        report!("plant: no command for {:?} while samples went out, the controller still present", silence.bound);
        board.force_safe();
        return Some(EndReason::NoAnswer);
    }
    None
}

/// `plant` binary and `hilbench plant`.
pub fn main_with(args: &PlantArgs) -> std::process::ExitCode {
    role_main("plant", || {
        Ok::<_, anyhow::Error>(match run(args)? {
            // a stop asked for (control key, signal) is a normal end
            r if r.is_normal() => std::process::ExitCode::SUCCESS,
            r => {
                report!("plant: {}", r.describe());
                std::process::ExitCode::from(EXIT_ABORTED)
            }
        })
    })
}
