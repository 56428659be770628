//! Builds a run's summary from its streams.
//!
//! Inputs: plant status (one per tick, in order), controller trace (one per sample the
//! controller used), loop payload sizes, the plant's end-of-run event. Output: [`Summary`].

use hil_common::hist::LatencyHist;
use hil_common::joints::Joints;
use hil_common::metrics::{
    MessageCounts, Outcome, RunClock, Summary, TickRecord, TimingSummary, Tracking, TrackingSummary, WINDOW_TICKS,
    WatchdogTrip,
};
use hil_common::scenario::{Law, Scenario};
use hil_common::wire::LiveMetrics;
use hil_common::wire::{BoardInput, ControllerTrace, EndReason, PlantCounters, PlantStatus, RunEvent, flags};

/// One message of a run's streams, as the monitor handles (and records) it.
#[derive(Debug, Clone, PartialEq)]
pub enum Record {
    Status(PlantStatus),
    Trace(ControllerTrace),
    Event(RunEvent),
    /// What the plant's board was given (the run's timing, for `hilbench rerun`).
    Input(BoardInput),
    /// A payload on one of the bench's keys that did not decode.
    Rejected,
}

/// Most records the figures' series holds: a 40-s trial at h = 2.5 ms in full.
pub const MAX_RECORDS: usize = 16_384;

/// Statuses held back to be handled in tick order when one arrives ahead of its
/// predecessor (a replay overtaking the genuine message): past this many, the oldest
/// missing status is counted lost and the buffer moves on.
pub const REORDER_WINDOW: usize = 256;

#[derive(Debug, Clone)]
pub struct Collector {
    /// Receive time of the Started event and of the last message (ns, monitor clock).
    started_ns: Option<u64>,
    saw_started: bool,
    last_ns: u64,
    controller: Law,
    clock: RunClock,
    duration_s: f64,
    ticks: u32,
    seed: u64,
    tracking: Tracking,
    rtt: LatencyHist,
    injected: LatencyHist,
    jitter: LatencyHist,
    compute: LatencyHist,
    next_status: u32,
    status_gaps: u64,
    pub last_status_tick: Option<u32>,
    pub last_trace_tick: Option<u32>,
    trips_seen: u64,
    /// First watchdog trip.
    pub first_trip: Option<WatchdogTrip>,
    ctl_rejected: u32,
    /// Payloads that did not decode, or named a tick beyond the trial.
    pub rejected_payloads: u64,
    /// Messages that repeat (or precede) one already handled: a replay or a duplicate.
    pub replayed: u64,
    /// One record per status tick (figures); the measured error as of that tick. Past
    /// [`MAX_RECORDS`] every other one is dropped and the stride doubles, so that a run
    /// of any length holds a bounded series.
    pub records: Vec<TickRecord>,
    record_stride: u32,
    last_measured: Joints<f64>,
    /// The arm's joints: a status or trace of another count is a rejected payload.
    joints: usize,
    /// Squared true errors of the last [`WINDOW_TICKS`] ticks (windowed L2).
    window: std::collections::VecDeque<f64>,
    late_ticks: u64,
    deadline_slack_ns: u64,
    safe_now: bool,
    /// The plant's end event as taken: its reason, counters and last tick.
    end: Option<(EndReason, PlantCounters)>,
    end_tick: u32,
    /// Two different end events were heard (a second publisher on the plant's event
    /// key): what they said, for `degraded`.
    end_conflict: Option<String>,
    /// The statuses applied last (at most [`REORDER_WINDOW`]): a copy of one of them
    /// with other values is a second publisher's, not a replay.
    recent: std::collections::VecDeque<PlantStatus>,
    /// The first such conflict, for `degraded`.
    status_conflict: Option<String>,
    /// The board's step-doubling check of its integration (the in-process trial's).
    integration: Option<hil_common::metrics::IntegrationCheck>,
    /// Statuses ahead of `next_status`, by tick (see [`REORDER_WINDOW`]).
    pending: std::collections::BTreeMap<u32, PlantStatus>,
    /// Ticks whose trace was handled (one bit each): a trace is handled once, whatever
    /// order its copies come in.
    traced: Vec<u64>,
    /// The plant's last input ([`BoardInput::End`]) has arrived.
    inputs_ended: bool,
    /// What the controller was when it was not the bench's own ([`Summary`]).
    pub controller_command: Option<String>,
    /// A URDF arm's joints' position limits (URDF `<limit lower upper>`, rad) and how far
    /// the arm went past them: the plant does not stop a joint at its limit (a real arm
    /// would), so a trial that drove one past it says so.
    limits: Vec<JointRange>,
}

/// One joint's position limits and the ticks its position was outside them.
#[derive(Debug, Clone)]
struct JointRange {
    name: String,
    lower_rad: f64,
    upper_rad: f64,
    ticks_outside: u64,
    first_tick: u32,
    /// The position farthest past the range (rad).
    farthest_rad: f64,
}

impl JointRange {
    fn overshoot(&self, q: f64) -> f64 {
        (self.lower_rad - q).max(q - self.upper_rad)
    }
}

impl Collector {
    /// The collector of a run of `s` on its own clock.
    pub fn new(s: &Scenario) -> Self {
        Self::on_clock(s, s.clock.into())
    }

    /// The collector of a run of `s` on `clock` (`sim`: [`RunClock::InProcess`], whose
    /// summary has no timing part).
    pub fn on_clock(s: &Scenario, clock: RunClock) -> Self {
        Collector {
            started_ns: None,
            saw_started: false,
            last_ns: 0,
            controller: s.controller.law,
            clock,
            duration_s: s.duration_s,
            ticks: s.ticks(),
            seed: s.seed,
            tracking: Tracking::new(s.timing.grid(), s.desired()),
            rtt: LatencyHist::new(),
            injected: LatencyHist::new(),
            jitter: LatencyHist::new(),
            compute: LatencyHist::new(),
            next_status: 0,
            status_gaps: 0,
            last_status_tick: None,
            last_trace_tick: None,
            trips_seen: 0,
            first_trip: None,
            ctl_rejected: 0,
            rejected_payloads: 0,
            replayed: 0,
            records: Vec::new(),
            record_stride: 1,
            last_measured: Joints::splat(s.joints(), f64::NAN).unwrap_or_default(),
            joints: s.joints(),
            window: std::collections::VecDeque::new(),
            late_ticks: 0,
            deadline_slack_ns: s.timing.tick_ns / 2,
            safe_now: false,
            end: None,
            end_tick: 0,
            end_conflict: None,
            recent: std::collections::VecDeque::new(),
            status_conflict: None,
            integration: None,
            pending: std::collections::BTreeMap::new(),
            traced: Vec::new(),
            inputs_ended: false,
            controller_command: None,
            limits: s
                .arm
                .facts
                .iter()
                .flat_map(|f| f.joint_names.iter().zip(f.position_rad.iter()))
                .map(|(name, &(lower_rad, upper_rad))| JointRange {
                    name: name.clone(),
                    lower_rad,
                    upper_rad,
                    ticks_outside: 0,
                    first_tick: 0,
                    farthest_rad: 0.0,
                })
                .collect(),
        }
    }

    /// The plant's end as taken ([`Collector::handle`]'s rules for end events).
    pub fn end_reason(&self) -> Option<EndReason> {
        self.end.map(|(r, _)| r)
    }

    /// Handles one message received at `at_ns`; returns the end event's last tick.
    pub fn handle(&mut self, r: &Record, at_ns: u64) -> Option<u32> {
        self.last_ns = at_ns;
        let beyond = |tick: u32| tick > self.ticks;
        let n = self.joints;
        match r {
            Record::Status(st) if beyond(st.tick) || st.q_rad.len() != n => self.rejected_payloads += 1,
            Record::Trace(tr) if beyond(tr.tick) || tr.error_rad_s.len() != n => self.rejected_payloads += 1,
            Record::Status(st) => {
                self.started_ns.get_or_insert(at_ns);
                self.on_status(st);
            }
            Record::Trace(tr) => self.on_trace(tr),
            Record::Rejected => self.rejected_payloads += 1,
            Record::Input(BoardInput::End { .. }) => self.inputs_ended = true,
            Record::Input(_) => {}
            Record::Event(RunEvent::Started { .. }) if self.saw_started => self.replayed += 1,
            Record::Event(RunEvent::Started { .. }) => {
                self.saw_started = true;
                self.started_ns = Some(at_ns);
            }
            // the plant completes a trial at its last tick, and ends it at none beyond
            Record::Event(RunEvent::Done { last_tick, reason, .. }) if !reason.possible_end(*last_tick, self.ticks) => {
                self.rejected_payloads += 1
            }
            Record::Event(RunEvent::Done { last_tick, reason, counters, .. }) => {
                return self.on_done(*reason, *counters, *last_tick);
            }
        }
        None
    }

    /// The plant's start event (or a status) has arrived.
    pub fn started(&self) -> bool {
        self.saw_started || self.started_ns.is_some()
    }

    /// Everything of the trial has arrived: the plant's end, its last status, and the
    /// trace of the last tick that had a sample.
    pub fn complete(&self, last_tick: u32) -> bool {
        self.last_status_tick == Some(last_tick)
            && self.pending.is_empty()
            && self.last_trace_tick >= Some(self.last_sampled(last_tick))
            && self.inputs_ended
    }

    /// The last tick whose sample the plant put out: in lockstep, a trial its board ended
    /// (a faulty command, a divergence) has none at its last tick (docs/timing.md, the
    /// end rules), so no trace of it is waited for.
    fn last_sampled(&self, last_tick: u32) -> u32 {
        let board_end = self.end.is_some_and(|(r, _)| r.is_board_end());
        if self.clock == RunClock::Lockstep && board_end { last_tick.saturating_sub(1) } else { last_tick }
    }

    /// Statuses come in tick order from the plant: one older than the next expected is
    /// a copy (a replay, a duplicate); one ahead of it is held until its predecessors
    /// arrive, so that a replay that overtakes the genuine message changes nothing.
    pub fn on_status(&mut self, st: &PlantStatus) {
        if st.tick < self.next_status || self.pending.contains_key(&st.tick) {
            self.replayed += 1;
            let earlier = self.pending.get(&st.tick).or_else(|| self.recent.iter().find(|r| r.tick == st.tick));
            if earlier.is_some_and(|e| e != st) {
                self.status_conflict.get_or_insert_with(|| {
                    format!(
                        "two different statuses of tick {} were heard (a second publisher on the plant's status \
                         key?): the first was taken, and the tracking figures may not be the plant's",
                        st.tick
                    )
                });
            }
            return;
        }
        if st.tick > self.next_status {
            self.pending.insert(st.tick, *st);
            if self.pending.len() > REORDER_WINDOW {
                self.release_oldest();
            }
            return;
        }
        self.apply_status(st);
        while let Some(next) = self.pending.remove(&self.next_status) {
            self.apply_status(&next);
        }
    }

    /// Handles the oldest held status (the ones before it are lost) and what follows it.
    fn release_oldest(&mut self) {
        if let Some((_, st)) = self.pending.pop_first() {
            self.apply_status(&st);
            while let Some(next) = self.pending.remove(&self.next_status) {
                self.apply_status(&next);
            }
        }
    }

    /// The end of the streams: every held status is handled, the missing ones counted.
    pub fn flush(&mut self) {
        while !self.pending.is_empty() {
            self.release_oldest();
        }
    }

    fn apply_status(&mut self, st: &PlantStatus) {
        if self.recent.len() == REORDER_WINDOW {
            self.recent.pop_front();
        }
        self.recent.push_back(*st);
        self.status_gaps += u64::from(st.tick - self.next_status);
        self.next_status = st.tick + 1;
        self.last_status_tick = Some(st.tick);
        if st.tick > 0 {
            let sat = Joints::from_fn_like(&st.q_rad, |i| st.saturated & (1 << i) != 0);
            self.tracking.record_interval(&sat, st.flags & flags::SAFE != 0);
        }
        for (r, &q) in self.limits.iter_mut().zip(st.q_rad.iter()) {
            let past = r.overshoot(q);
            if past > 0.0 {
                if r.ticks_outside == 0 || past > r.overshoot(r.farthest_rad) {
                    r.farthest_rad = q;
                }
                if r.ticks_outside == 0 {
                    r.first_tick = st.tick;
                }
                r.ticks_outside += 1;
            }
        }
        let e = self.tracking.record_true(st.tick, &st.dq_rad_s);
        let t_s = self.tracking.t_s(st.tick);
        if st.tick.is_multiple_of(self.record_stride) {
            self.records.push(TickRecord {
                tick: st.tick,
                t_s,
                error_true_rad_s: e,
                error_measured_rad_s: self.last_measured,
                tau_applied_nm: st.tau_applied_nm,
            });
            if self.records.len() >= MAX_RECORDS {
                self.record_stride *= 2;
                let stride = self.record_stride;
                self.records.retain(|r| r.tick % stride == 0);
            }
        }
        self.window.push_back(hil_common::metrics::sum_sq(&e));
        if self.window.len() > WINDOW_TICKS {
            self.window.pop_front();
        }
        if u64::from(st.lateness_ns) > self.deadline_slack_ns {
            self.late_ticks += 1;
        }
        self.safe_now = st.flags & flags::SAFE != 0;
        if st.rtt_ns > 0 {
            self.rtt.record_ns(u64::from(st.rtt_ns));
            self.injected.record_ns(u64::from(st.injected_ns));
        }
        if self.clock == RunClock::Realtime {
            self.jitter.record_ns(u64::from(st.lateness_ns));
        }
        if st.flags & flags::TRIPPED != 0 {
            self.trips_seen += 1;
            // the status of tick k describes the interval [t_k-1, t_k]: the trip was at t_k-1
            self.first_trip.get_or_insert(WatchdogTrip {
                tick: st.tick.saturating_sub(1),
                command_tick: st.command_tick,
                last_effect_tick: st.last_effect_tick,
            });
        }
    }

    /// The live metrics as of now (published at about 10 Hz while a run goes).
    pub fn live(&self) -> LiveMetrics {
        let t = self.tracking.finish(self.last_status_tick.unwrap_or(0).max(1));
        let window_l2 = if self.window.is_empty() {
            0.0
        } else {
            (self.window.iter().sum::<f64>() / self.window.len() as f64).sqrt()
        };
        LiveMetrics {
            tick: self.last_status_tick.unwrap_or(0),
            ticks: self.ticks,
            // before the first status there is no error yet (the summary says "not
            // measured"; a metrics frame carries finite numbers)
            l2_true_rad_s: if t.samples_true == 0 { 0.0 } else { t.l2_true_rad_s },
            l2_window_rad_s: window_l2,
            max_abs_error_true_rad_s: t.max_abs_error_true_rad_s,
            deadline_misses: self.late_ticks,
            rtt_us: self.rtt.percentiles_us(),
            tick_jitter_us: self.jitter.percentiles_us(),
            safe: self.safe_now,
            watchdog_trips: self.trips_seen,
            saturated_ticks: t.saturated_ticks,
            status_gaps: self.status_gaps,
            rejected: u64::from(self.ctl_rejected) + self.rejected_payloads + self.replayed,
        }
    }

    pub fn controller(&self) -> Law {
        self.controller
    }

    /// t_k in seconds for tick `k`.
    pub fn t_s_of(&self, k: u32) -> f64 {
        self.tracking.t_s(k)
    }

    /// The histograms behind the timing figure.
    pub fn timing_hists(&self) -> [(&'static str, &LatencyHist); 3] {
        [("round trip", &self.rtt), ("tick lateness", &self.jitter), ("controller compute", &self.compute)]
    }

    pub fn on_trace(&mut self, tr: &ControllerTrace) {
        // one trace per tick: a second copy is a replay, whatever came first (the sum
        // behind the measured L2 does not depend on the order of the traces)
        let (word, bit) = (tr.tick as usize / 64, tr.tick % 64);
        if self.traced.len() <= word {
            self.traced.resize(word + 1, 0);
        }
        if self.traced[word] & (1 << bit) != 0 {
            self.replayed += 1;
            return;
        }
        self.traced[word] |= 1 << bit;
        let newest = self.last_trace_tick.is_none_or(|t| tr.tick > t);
        self.tracking.record_measured(&tr.error_rad_s);
        self.compute.record_ns(u64::from(tr.compute_ns));
        self.ctl_rejected = self.ctl_rejected.max(tr.rejected);
        if newest {
            self.last_trace_tick = Some(tr.tick);
            self.last_measured = tr.error_rad_s;
        }
    }

    pub fn on_end(&mut self, reason: EndReason, counters: PlantCounters) {
        self.end = Some((reason, counters));
    }

    /// An end event: the first is taken; a copy of it is a replay; a different one means
    /// a second publisher on the plant's event key, said in `degraded`, and replaces the
    /// first only by [`EndReason::replaces`] (an abort after a "complete"). The last tick
    /// of the end taken, when it changes.
    fn on_done(&mut self, reason: EndReason, counters: PlantCounters, last_tick: u32) -> Option<u32> {
        let Some((first, first_counters)) = self.end else {
            self.on_end(reason, counters);
            self.end_tick = last_tick;
            return Some(last_tick);
        };
        if (first, first_counters, self.end_tick) == (reason, counters, last_tick) {
            self.replayed += 1;
            return None;
        }
        let replaces = reason.replaces(first);
        self.end_conflict.get_or_insert_with(|| {
            format!(
                "two different end events were heard, \"{}\" at tick {} and \"{}\" at tick {last_tick} (a second \
                 publisher on the plant's event key?): the {} was taken{}",
                first.describe(),
                self.end_tick,
                reason.describe(),
                if replaces { "second" } else { "first" },
                if replaces { ", as a \"complete\" must not hide an abort" } else { "" }
            )
        });
        if !replaces {
            return None;
        }
        self.on_end(reason, counters);
        self.end_tick = last_tick;
        Some(last_tick)
    }

    /// The board's integration check, for the summary (and its `degraded`).
    pub fn on_integration(&mut self, check: hil_common::metrics::IntegrationCheck) {
        self.integration = Some(check);
    }

    /// What made the result worse than the loop alone makes it, said plainly, from the
    /// summary's own figures (`t`, the watchdog's `trips`) and the plant's counters.
    fn degraded(
        &self,
        t: &TrackingSummary,
        trips: u64,
        c: &PlantCounters,
        ticks_run: u32,
        complete: bool,
    ) -> Vec<String> {
        let mut why: Vec<String> = self.end_conflict.iter().chain(&self.status_conflict).cloned().collect();
        if t.l2_true_rad_s.is_infinite() || t.max_abs_error_true_rad_s.iter().any(|e| e.is_infinite()) {
            why.push("the tracking error overflowed (statuses of values near f64's limit: not an arm's)".to_owned());
        }
        if trips > 0 || t.safe_ticks > 0 {
            let times = hil_common::metrics::times(trips);
            let safe = match t.safe_ticks {
                0 => "the trial ended before a tick ran in the safe state".to_owned(),
                1 => "the arm was safe for 1 tick (no torque applied there)".to_owned(),
                n => format!("the arm was safe for {n} ticks (no torque applied there)"),
            };
            why.push(format!("the watchdog tripped {times} and {safe}"));
        }
        let late = c.link.commands_late;
        if late as f64 > hil_common::metrics::LATE_SHARE * f64::from(ticks_run.max(1)) {
            why.push(format!(
                "{late} commands ({:.1} % of the ticks) acted after their next tick",
                100.0 * late as f64 / f64::from(ticks_run.max(1))
            ));
        }
        // lost on the way, or (a trial the plant completed) missing at its end
        let expected = if complete { u64::from(self.ticks) + 1 } else { t.samples_true + self.status_gaps };
        let missing = expected.saturating_sub(t.samples_true);
        if missing > 0 {
            why.push(format!(
                "{missing} statuses never reached the monitor: the tracking figures are over the {} ticks recorded",
                t.samples_true
            ));
        }
        for (i, r) in self.limits.iter().enumerate().filter(|(_, r)| r.ticks_outside > 0) {
            why.push(format!(
                "joint {} ({}) left its limits [{}, {}] rad at tick {} (to {:.4} rad) and was outside them for {} \
                 ticks: the plant does not stop a joint at its limit, a real arm would",
                i + 1,
                r.name,
                r.lower_rad,
                r.upper_rad,
                r.first_tick,
                r.farthest_rad,
                r.ticks_outside
            ));
        }
        if let Some(check) = &self.integration {
            let peak = t.max_qd_dot_rad_s.iter().fold(0.0f64, |m, v| m.max(v.abs()));
            if !(check.max_velocity_error_rad_s <= hil_common::metrics::IntegrationCheck::DEGRADED_SHARE * peak) {
                why.push(format!(
                    "the emulator's integration error estimate (step doubling on {} ticks) reached {:.3e} rad/s, \
                     over {} of the motion's peak velocity {peak} rad/s: the result depends on the step; raise \
                     timing.substeps (now {})",
                    check.ticks_checked,
                    check.max_velocity_error_rad_s,
                    hil_common::metrics::IntegrationCheck::DEGRADED_SHARE,
                    check.substeps
                ));
            }
        }
        if self.clock == RunClock::Realtime
            && hil_common::canary::is_busy(c.platform_late_wakeups, u64::from(ticks_run))
        {
            why.push(format!(
                "the machine was busy (a thread that only sleeps woke late {})",
                hil_common::metrics::times(c.platform_late_wakeups)
            ));
        }
        why
    }

    /// The summary so far; `outcome` overrides the plant's when the run was cut short.
    /// The one place a [`Summary`] is made: the monitor, `replay` and `sim` all call it.
    pub fn summary(&self, outcome: Option<Outcome>) -> Summary {
        let wall_s = self.started_ns.map(|t| self.last_ns.saturating_sub(t) as f64 / 1e9).unwrap_or(0.0);
        let (reason, c) = self.end.unwrap_or((EndReason::Stopped, PlantCounters::default()));
        let ticks_run = self.last_status_tick.unwrap_or(0);
        let (sent, received) = (c.samples_sent, c.commands_received);
        let l = c.link;
        let tracking = self.tracking.finish(self.ticks);
        let trips = c.watchdog_trips.max(self.trips_seen);
        let degraded = self.degraded(&tracking, trips, &c, ticks_run, reason == EndReason::Complete);
        Summary {
            controller: self.controller,
            controller_command: self.controller_command.clone(),
            clock: self.clock,
            duration_s: self.duration_s,
            ticks: if reason == EndReason::Complete { self.ticks } else { ticks_run },
            seed: self.seed,
            tracking,
            watchdog_trips: trips,
            link: l,
            outcome: outcome.unwrap_or(match reason {
                EndReason::NoCommand => Outcome::NoCommand { safe_ticks: self.tracking.safe_ticks(), ticks: ticks_run },
                _ => Outcome::Ended(reason),
            }),
            degraded,
            integration: self.integration.clone(),
            timing: (self.clock != RunClock::InProcess).then(|| TimingSummary {
                rtt_us: self.rtt.percentiles_us(),
                injected_us: self.injected.percentiles_us(),
                tick_jitter_us: self.jitter.percentiles_us(),
                compute_us: self.compute.percentiles_us(),
                deadline_misses: c.deadline_misses,
                platform_late_wakeups: c.platform_late_wakeups,
                messages: MessageCounts {
                    sent,
                    received,
                    lost: l.samples_lost + l.commands_lost + self.status_gaps,
                    stale: l.samples_stale + l.commands_stale,
                    rejected: c.commands_rejected
                        + u64::from(self.ctl_rejected)
                        + self.rejected_payloads
                        + self.replayed,
                },
                sample_bytes: c.sample_bytes,
                command_bytes: c.command_bytes,
                wall_s,
                first_trip: self.first_trip,
            }),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use hil_common::trajectory::desired_velocity;

    fn status(tick: u32, dq: [f64; 2], lateness_ns: u32) -> PlantStatus {
        PlantStatus {
            tick,
            q_rad: [0.0; 2].into(),
            dq_rad_s: dq.into(),
            tau_applied_nm: [0.0; 2].into(),
            flags: 0,
            saturated: 0,
            lateness_ns,
            rtt_ns: 200_000,
            injected_ns: 0,
            command_tick: tick.saturating_sub(1),
            last_effect_tick: tick,
        }
    }

    /// A forged end event cannot make an aborted run complete: a "complete" short of the
    /// trial's last tick is rejected, and of two different ends the one that did not
    /// complete is the result, in either order, named in `degraded`; a copy is a replay.
    #[test]
    fn a_forged_end_does_not_complete_an_aborted_run() {
        let s = Scenario { duration_s: 1.0, ..Scenario::default() };
        let done = |last_tick: u32, reason: EndReason| {
            Record::Event(RunEvent::Done {
                last_tick,
                complete: reason == EndReason::Complete,
                reason,
                counters: PlantCounters::default(),
            })
        };
        let mut c = Collector::new(&s);
        assert_eq!(c.handle(&done(202, EndReason::Complete), 0), None);
        assert_eq!(c.rejected_payloads, 1);
        assert_eq!(c.handle(&done(500, EndReason::ControllerLost), 0), None, "beyond the trial");
        let forged_first = [done(400, EndReason::Complete), done(215, EndReason::ControllerLost)];
        for order in [forged_first.clone(), [forged_first[1].clone(), forged_first[0].clone()]] {
            let mut c = Collector::new(&s);
            let ticks: Vec<Option<u32>> = order.iter().map(|r| c.handle(r, 0)).collect();
            assert_eq!(ticks.iter().flatten().last(), Some(&215), "the end waited for is the plant's: {ticks:?}");
            let sum = c.summary(None);
            assert_eq!(sum.outcome, Outcome::Ended(EndReason::ControllerLost));
            assert!(sum.degraded.iter().any(|d| d.contains("two different end events")), "{:?}", sum.degraded);
        }
        let mut c = Collector::new(&s);
        c.handle(&done(400, EndReason::Complete), 0);
        c.handle(&done(400, EndReason::Complete), 0);
        assert_eq!((c.replayed, c.summary(None).outcome), (1, Outcome::Ended(EndReason::Complete)));
    }

    /// A lockstep trial its board ended (a faulty command) hands out no sample at its last
    /// tick: the monitor has it all without that tick's trace; in real time, which puts
    /// that sample out, it waits for the trace.
    #[test]
    fn a_board_end_in_lockstep_waits_for_no_trace_of_its_last_tick() {
        use hil_common::scenario::ClockMode;
        let z = Joints::from_slice(&[0.0, 0.0]).unwrap();
        let trace = |tick| ControllerTrace {
            tick,
            dq_measured_rad_s: z,
            qd_dot_rad_s: z,
            error_rad_s: z,
            z_rad: z,
            tau_nm: z,
            compute_ns: 0,
            rejected: 0,
        };
        for (clock, complete) in [(ClockMode::Lockstep, true), (ClockMode::Realtime, false)] {
            let s = Scenario { duration_s: 1.0, clock, ..Scenario::default() };
            let mut c = Collector::new(&s);
            for k in 0..=7 {
                c.handle(&Record::Status(status(k, [0.1, 0.2], 0)), 0);
            }
            for k in 0..=6 {
                c.handle(&Record::Trace(trace(k)), 0);
            }
            c.handle(&Record::Input(BoardInput::End { n: 0, board_tick: 7 }), 0);
            let reason = EndReason::ControllerFault;
            let done = RunEvent::Done { last_tick: 7, complete: false, reason, counters: PlantCounters::default() };
            assert_eq!(c.handle(&Record::Event(done), 0), Some(7));
            assert_eq!(c.complete(7), complete, "{clock:?}");
            c.handle(&Record::Trace(trace(7)), 0);
            assert!(c.complete(7), "{clock:?}");
        }
    }

    /// A status of a tick already heard is a replay when it is a copy, and a second
    /// publisher's when its values differ: said in `degraded`; an overflowing error too.
    #[test]
    fn a_different_status_of_a_tick_heard_is_said() {
        let s = Scenario { duration_s: 1.0, ..Scenario::default() };
        let mut c = Collector::new(&s);
        for k in 0..10 {
            c.handle(&Record::Status(status(k, [0.1, 0.2], 0)), 0);
        }
        c.handle(&Record::Status(status(4, [0.1, 0.2], 0)), 0);
        assert!(c.summary(None).degraded.iter().all(|d| !d.contains("two different statuses")));
        assert_eq!(c.replayed, 1);
        // ahead of the stream, held: the genuine one that follows differs
        c.handle(&Record::Status(status(12, [1e300, -1e300], 0)), 0);
        c.handle(&Record::Status(status(12, [0.1, 0.2], 0)), 0);
        c.handle(&Record::Status(status(3, [0.5, 0.2], 0)), 0);
        let d = c.summary(None).degraded;
        assert!(d.iter().any(|d| d.contains("two different statuses of tick 12")), "{d:?}");
        c.handle(&Record::Status(status(10, [0.1, 0.2], 0)), 0);
        c.handle(&Record::Status(status(11, [0.1, 0.2], 0)), 0);
        let d = c.summary(None).degraded;
        assert!(d.iter().any(|d| d.contains("the tracking error overflowed")), "{d:?}");
    }

    /// The series behind the error figure is the one the summary's L2 is made of, and
    /// the live metrics follow it.
    #[test]
    fn figure_series_live_metrics_and_summary_agree() {
        let s = Scenario { duration_s: 1.0, ..Scenario::default() };
        let mut c = Collector::new(&s);
        for k in 0..=400u32 {
            let qd = desired_velocity(f64::from(k) * 0.0025);
            let late = if k == 7 { 2_000_000 } else { 1000 };
            c.handle(&Record::Status(status(k, [qd[0] - 0.01, qd[1] + 0.02], late)), u64::from(k) * 2_500_000);
        }
        assert_eq!(c.records.len(), 401);
        assert!(
            c.records
                .iter()
                .all(|r| (r.error_true_rad_s[0] - 0.01).abs() < 1e-12 && (r.error_true_rad_s[1] + 0.02).abs() < 1e-12)
        );
        let l2 = c.summary(None).tracking.l2_true_rad_s;
        let expected = (0.01f64.powi(2) + 0.02f64.powi(2)).sqrt() * (401.0f64 / 400.0).sqrt();
        assert!((l2 - expected).abs() < 1e-12, "{l2} vs {expected}");
        let live = c.live();
        assert_eq!((live.tick, live.l2_true_rad_s, live.deadline_misses), (400, l2, 1));
        assert!((live.l2_window_rad_s - (0.01f64.powi(2) + 0.02f64.powi(2)).sqrt()).abs() < 1e-12);
        assert_eq!(c.summary(None).timing.unwrap().wall_s, 1.0);
    }

    /// Statuses lost on the way (a stopped monitor) do not count as ticks of zero
    /// error, and a controller that sent no trace has no measured L2 ("not measured",
    /// JSON null), not a perfect one.
    #[test]
    fn lost_statuses_do_not_flatter_l2_and_no_trace_is_not_measured() {
        let s = Scenario { duration_s: 1.0, ..Scenario::default() };
        let (mut all, mut some) = (Collector::new(&s), Collector::new(&s));
        for k in 0..=400u32 {
            let qd = desired_velocity(f64::from(k) * 0.0025);
            let st = Record::Status(status(k, [qd[0] - 0.03, qd[1] - 0.04], 0));
            all.handle(&st, u64::from(k));
            // 300 of 401 lost
            if k % 4 == 0 {
                some.handle(&st, u64::from(k));
            }
        }
        all.flush();
        some.flush();
        let (a, b) = (all.summary(None), some.summary(None));
        assert!((a.tracking.l2_true_rad_s - b.tracking.l2_true_rad_s).abs() < 1e-12, "{a:?} vs {b:?}");
        assert_eq!(b.tracking.samples_true, 101);
        assert!(b.tracking.l2_measured_rad_s.is_nan());
        let json = serde_json::to_value(&b).unwrap();
        assert!(json["l2_measured_rad_s"].is_null(), "{json}");
        assert!(b.to_text().contains("L2_T measured     not measured"), "{}", b.to_text());
    }

    /// A long run keeps a bounded, evenly thinned series; the summary still sees every tick.
    #[test]
    fn the_figure_series_stays_bounded() {
        let s = Scenario { duration_s: 200.0, ..Scenario::default() };
        let mut c = Collector::new(&s);
        for k in 0..=80_000u32 {
            c.handle(&Record::Status(status(k, [0.0, 0.0], 0)), u64::from(k) * 2_500_000);
        }
        assert!(c.records.len() < MAX_RECORDS && c.records.len() > MAX_RECORDS / 4, "{}", c.records.len());
        let stride = c.records[1].tick - c.records[0].tick;
        assert!(c.records.windows(2).all(|w| w[1].tick - w[0].tick == stride), "even spacing");
        assert_eq!(c.summary(None).tracking.samples_true, 80_001);
    }

    /// A URDF arm driven past a joint's position limits (the plant does not stop it
    /// there): the summary says which joint, from which tick, how far and for how long;
    /// within them it says nothing.
    #[test]
    fn a_joint_past_its_limits_degrades_the_trial() {
        let panda = concat!(env!("CARGO_MANIFEST_DIR"), "/../examples/arms/panda.urdf");
        let s = Scenario { duration_s: 0.25, ..Scenario::default() }.with_arm(panda, None).unwrap();
        let q0 = s.initial.q_rad;
        let at = |tick: u32, q: Joints<f64>| {
            let mut st = status(tick, [0.0; 2], 0);
            (st.q_rad, st.dq_rad_s, st.tau_applied_nm) = (q, q.map(|_| 0.0), q.map(|_| 0.0));
            Record::Status(st)
        };
        let (mut inside, mut past) = (Collector::new(&s), Collector::new(&s));
        for k in 0..=100u32 {
            inside.handle(&at(k, q0), u64::from(k));
            // the elbow (joint 4, up to -0.0698 rad) bent back past its limit for ticks 40-59
            let mut q = q0;
            if (40..60).contains(&k) {
                q[3] = -0.0698 + 0.001 * f64::from(k - 39);
            }
            past.handle(&at(k, q), u64::from(k));
        }
        assert!(inside.summary(None).degraded.iter().all(|d| !d.contains("limits")), "{:?}", inside.summary(None));
        let why = past.summary(None).degraded.join("; ");
        assert!(
            why.contains("joint 4 (panda_joint4) left its limits [-3.0718, -0.0698] rad at tick 40 (to -0.0498 rad)")
                && why.contains("outside them for 20 ticks"),
            "{why}"
        );
    }
}
