//! The real-time clock: ticks on absolute deadlines of the monotonic clock (sleep, then
//! spin); samples leave after their injected sensor delay, commands take effect at their
//! real arrival plus the injected compute time and command-link delay.
//!
//! Inputs: the commands the subscriber received, with their arrival instants; the
//! controller's presence. State: the samples still held by the sensor link, the recent
//! ticks' injected sensor delays, the controller's silence. Outputs: the samples, a
//! status per tick h / [`STATUS_PHASE_DIV`] after its deadline (held for the stream's
//! burst), the deadline misses.

use super::{Io, TickTiming};
use crate::board::Board;
use crate::engine::{Clock, Tick};
use crate::network::{Impairments, SensorQueue};
use hil_common::canary::Canary;
use hil_common::joints::Joints;
use hil_common::keys::Role;
use hil_common::report;
use hil_common::scenario::Scenario;
use hil_common::time::{Nanos, sleep_until, tighten_timer_slack};
use hil_common::waits::{END_GRACE, REALTIME_SILENCE, START_MARGIN};
use hil_common::wire::{EndReason, LinkCounts, PlantCounters, Sample};
use std::time::{Duration, Instant};

/// A tick whose sample is handed to the sensor link (to the transport, without an
/// injected delay) later than h / DEADLINE_SLACK_DIV after its deadline is a deadline
/// miss (the canary's threshold for a late wake-up, [`hil_common::canary::LATE_DIV`]).
/// The put's own time is the round trip's, which runs from the deadline to the command's
/// arrival: a put held up shows in `rtt_ns` and in the commands late for their tick.
pub const DEADLINE_SLACK_DIV: u64 = hil_common::canary::LATE_DIV as u64;
/// A tick's status leaves h / STATUS_PHASE_DIV after its deadline, out of the loop's way
/// (the sample is out and the command usually back by then): published at the deadline,
/// right behind the sample, it delayed the round trip (BENCHMARKS.md, "Affinity per
/// role").
pub const STATUS_PHASE_DIV: u64 = 2;
/// The canary sleeps to deadlines h / CANARY_PHASE_DIV after the loop's, so that its
/// wake-ups do not land in the loop's round trip on a shared core; the platform's
/// lateness does not depend on the phase. (At 4 kHz h / 4 is inside the round trip's
/// tail; 3 h / 4, tried, woke the canary just before the tick thread's own wake-up and
/// made the ticks later: BENCHMARKS.md, "Holding faster loops".)
pub const CANARY_PHASE_DIV: u32 = 4;
/// Ticks of sensor delays the clock remembers: answers older than this many ticks (10 s
/// at h = 2.5 ms) report no injected part.
const SENSOR_DELAY_RING: usize = 4096;

/// Runs a real-time trial on the engine, with the canary ([`hil_common::canary`])
/// sleeping to the same deadlines: its late wake-ups go in the counters beside the
/// plant's misses.
pub(super) fn realtime(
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
    let r = {
        let mut clock = Realtime::new(s, board, io, net, c, t0);
        let r = crate::engine::run(s.ticks(), board, &mut clock);
        if let Ok(EndReason::Complete) = r {
            clock.drain_answers();
        }
        r
    };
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

/// The real-time clock's state between ticks.
struct Realtime<'a> {
    io: &'a Io,
    net: &'a mut Impairments,
    c: &'a mut PlantCounters,
    /// The instant of t = 0.
    t0: Instant,
    slack_ns: Nanos,
    burst_ticks: u64,
    watchdog_ticks: u64,
    reconnect_ticks: u64,
    queue: SensorQueue,
    /// Injected sensor delay of the recent ticks' samples, for the round trip's injected
    /// part: a ring, so that a run of any length holds the same memory.
    sensor_delay_ns: Vec<(u32, Nanos)>,
    /// The tick at which the controller's token was found gone.
    lost_at: Option<u32>,
    silence: Silence,
    /// What the clock measured for the status of the board's tick.
    timing: TickTiming,
}

impl<'a> Realtime<'a> {
    fn new(
        s: &Scenario,
        board: &Board,
        io: &'a Io,
        net: &'a mut Impairments,
        c: &'a mut PlantCounters,
        t0: Instant,
    ) -> Self {
        let period_ns = board.grid().period_ns;
        Realtime {
            io,
            net,
            c,
            t0,
            slack_ns: period_ns / DEADLINE_SLACK_DIV,
            burst_ticks: hil_common::time::stream_burst_ticks(period_ns),
            watchdog_ticks: u64::from(s.timing.watchdog_ticks.max(1)),
            reconnect_ticks: s.timing.reconnect_ticks(),
            queue: SensorQueue::default(),
            sensor_delay_ns: vec![(u32::MAX, 0); SENSOR_DELAY_RING],
            lost_at: None,
            silence: Silence::new(s),
            timing: TickTiming::default(),
        }
    }

    fn at(&self, ns: Nanos) -> Instant {
        self.t0 + Duration::from_nanos(ns)
    }

    fn now_ns(&self) -> Nanos {
        Instant::now().saturating_duration_since(self.t0).as_nanos() as Nanos
    }

    /// Publishes the samples of the sensor link due strictly before `before_ns`, each
    /// when its time comes.
    fn send_due(&mut self, before_ns: Nanos) -> anyhow::Result<()> {
        while let Some(d) = self.queue.pop_due(Some(before_ns)) {
            sleep_until(self.at(d.at_ns));
            self.send(&d.sample, d.effort)?;
        }
        Ok(())
    }

    /// Sends what is due before `t_ns`, then sleeps (and spins) to it.
    fn wait_for(&mut self, t_ns: Nanos) -> anyhow::Result<()> {
        self.send_due(t_ns)?;
        sleep_until(self.at(t_ns));
        Ok(())
    }

    /// A sample out to the controller: published, counted, and the controller's silence
    /// timed from it.
    fn send(&mut self, sample: &Sample, effort: Option<Joints<f64>>) -> anyhow::Result<()> {
        self.io.publish_sample(sample, effort)?;
        self.c.samples_sent += 1;
        self.silence.sent();
        Ok(())
    }

    /// The injected sensor delay of `tick`'s sample, if the ring still holds it.
    fn up_ns(&self, tick: u32) -> Nanos {
        match self.sensor_delay_ns[tick as usize % SENSOR_DELAY_RING] {
            (t, d) if t == tick => d,
            _ => 0,
        }
    }

    /// The commands that arrived since the last tick, each given its injected compute
    /// and command-link delay, delivered to the board; the next status's round trip.
    fn take_commands(&mut self, board: &mut Board) {
        let grid = board.grid();
        let mut timing = TickTiming::default();
        let heard = self.c.commands_received;
        while let Ok((cmd, arrived)) = self.io.commands.try_recv() {
            self.c.commands_received += 1;
            let real_ns = arrived.saturating_duration_since(self.t0).as_nanos() as Nanos;
            let injected = self.net.injected_command_ns(cmd.tick);
            LinkCounts::count(&mut self.c.link.commands_lost, &mut self.c.link.commands_duplicated, injected.len());
            let arrivals: Vec<Nanos> = injected.iter().map(|inj| real_ns + inj).collect();
            if let (Some(arrival), Some(inj)) = (arrivals.last(), injected.last()) {
                timing.rtt_ns = arrival.saturating_sub(grid.t_ns(cmd.tick));
                timing.injected_ns = self.up_ns(cmd.tick) + inj;
            }
            board.receive(cmd, &arrivals);
        }
        if self.c.commands_received > heard {
            self.silence.heard();
        }
        self.timing = timing;
    }

    /// What ends the trial once tick `k`'s status is out: the controller gone past the
    /// reconnect window, or present and silent too long.
    fn controller_end(&mut self, board: &mut Board, tick: Tick) -> Option<EndReason> {
        let lost = self.io.presence.was_lost(Role::Controller);
        if self.controller_gone_for_good(lost, board, tick) {
            return Some(EndReason::ControllerLost);
        }
        if lost {
            self.silence.absent();
        }
        if self.silence.too_long() {
            report!(
                "plant: no command for {:?} while samples went out, the controller still present",
                self.silence.bound
            );
            return Some(EndReason::NoAnswer);
        }
        None
    }

    /// A dead controller (`lost`: its token is gone): without a reconnect window, the
    /// watchdog takes the arm to the safe state, then the trial ends; with one, the arm
    /// goes safe at once and the plant waits for a controller to come back (a fresh
    /// command re-arms by the policy; not at the last tick, after which nothing is
    /// integrated). True: the trial ends (the engine makes the arm safe).
    fn controller_gone_for_good(&mut self, lost: bool, board: &mut Board, tick: Tick) -> bool {
        let k = tick.k;
        if !lost {
            self.lost_at = None;
            return false;
        }
        let gone = u64::from(k) - u64::from(*self.lost_at.get_or_insert(k));
        if self.reconnect_ticks > 0 {
            if gone > self.reconnect_ticks {
                return true;
            }
            if !tick.last {
                board.force_safe();
            }
            return false;
        }
        board.is_safe() || gone > 2 * self.watchdog_ticks
    }

    /// After the last tick: the answers to the last samples are still in flight; they
    /// are counted, not lost.
    fn drain_answers(&mut self) {
        let grace = Instant::now();
        while grace.elapsed() < END_GRACE {
            if self.io.commands.recv_timeout(Duration::from_millis(1)).is_ok() {
                self.c.commands_received += 1;
            }
        }
    }
}

impl Clock for Realtime<'_> {
    /// None: real time sees a stop (or a second role) where it takes the inputs, before
    /// it waits for the next deadline, so that the trial's last status is of a tick
    /// whose sample went out (the monitor has its trace and need not wait for one).
    fn interruption(&mut self) -> Option<EndReason> {
        None
    }

    /// At tick k's deadline: sample k to the sensor link, the tick's lateness, then the
    /// wait to the status's phase.
    fn sample(&mut self, tick: Tick, board: &mut Board) -> anyhow::Result<()> {
        let grid = board.grid();
        let t_ns = grid.t_ns(tick.k);
        if tick.k == 0 {
            self.wait_for(t_ns)?;
        }
        if let Some(d) = self.net.send(&mut self.queue, (board.latch(), board.effort()), t_ns, &mut self.c.link) {
            self.sensor_delay_ns[tick.k as usize % SENSOR_DELAY_RING] = (tick.k, d);
        }
        // the tick's lateness ends where its sample is handed to the sensor link, before
        // Zenoh's put: read after the put, it counted what ran on this core while the put
        // woke Zenoh's sending thread (the round trip's time, measured there) as the
        // tick's (BENCHMARKS.md, "The tick's lateness at the hand-off")
        self.timing.lateness_ns = Instant::now().saturating_duration_since(self.at(t_ns)).as_nanos() as u64;
        if self.timing.lateness_ns > self.slack_ns {
            self.c.deadline_misses += 1;
        }
        while let Some(d) = self.queue.pop_due(Some(self.now_ns() + 1)) {
            self.send(&d.sample, d.effort)?;
        }
        let status_ns = t_ns + grid.period_ns / STATUS_PHASE_DIV;
        self.send_due(status_ns)?;
        if let Some(wait) = self.at(status_ns).checked_duration_since(Instant::now()) {
            std::thread::sleep(wait);
        }
        Ok(())
    }

    /// As at every tick: the last tick's sample out, its lateness, the status's phase.
    fn end_sample(&mut self, tick: Tick, board: &mut Board) -> anyhow::Result<()> {
        self.sample(tick, board)
    }

    /// The status, held for the stream's next burst.
    fn status(&mut self, board: &mut Board) -> anyhow::Result<()> {
        self.io.hold_status(board, self.timing);
        if (u64::from(board.tick()) + 1) % self.burst_ticks == 0 {
            self.io.flush_streams()?;
        }
        Ok(())
    }

    /// The controller's end or a stop (before the last tick: a stop once tick n's sample
    /// is out lets the trial complete), if there is one; else, the commands that arrived
    /// by t_k+1's deadline.
    fn inputs(&mut self, tick: Tick, board: &mut Board) -> anyhow::Result<Option<EndReason>> {
        // a stop first: a controller lost at the tick it is seen makes the arm safe for
        // the end, not by a trip
        let mut end = if tick.last { None } else { self.io.interruption() };
        if end.is_none() {
            end = self.controller_end(board, tick);
        }
        if end.is_some() {
            return Ok(end);
        }
        if !tick.last {
            // samples delayed by the sensor link leave when their time comes
            self.wait_for(board.grid().t_ns(tick.k + 1))?;
            self.take_commands(board);
        }
        Ok(None)
    }
}

/// A controller that answered before and has sent nothing since a sample went out
/// [`REALTIME_SILENCE`] ago (or the reconnect window, when longer) has stopped answering
/// (hung, stopped by a signal) though still present.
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
