//! Builds a run's summary from its streams.
//!
//! Inputs: plant status (one per tick, in order), controller trace (one per sample the
//! controller used), loop payload sizes, the plant's end-of-run event. Output: [`Summary`].

use hil_common::hist::LatencyHist;
use hil_common::metrics::{MessageCounts, Summary, TimingSummary, Tracking, WatchdogTrip};
use hil_common::scenario::{ClockMode, Scenario};
use hil_common::time::Tick;
use hil_common::wire::{ControllerTrace, EndReason, PlantCounters, PlantStatus, RunEvent, flags};

/// One message of a run's streams, as the monitor handles (and records) it.
#[derive(Debug, Clone, PartialEq)]
pub enum Record {
    Status(PlantStatus),
    Trace(ControllerTrace),
    Event(RunEvent),
    /// A payload on one of the bench's keys that did not decode.
    Rejected,
}

#[derive(Debug, Clone)]
pub struct Collector {
    /// Receive time of the Started event and of the last message (ns, monitor clock).
    started_ns: Option<u64>,
    last_ns: u64,
    controller: String,
    clock: ClockMode,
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
    pub rejected_payloads: u64,
    end: Option<(EndReason, PlantCounters)>,
}

impl Collector {
    pub fn new(s: &Scenario) -> Self {
        Collector {
            started_ns: None,
            last_ns: 0,
            controller: s.controller.law.name().into(),
            clock: s.clock,
            duration_s: s.duration_s,
            ticks: s.ticks(),
            seed: s.seed,
            tracking: Tracking::new(s.timing.grid()),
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
            end: None,
        }
    }

    /// Handles one message received at `at_ns`; returns the end event's last tick.
    pub fn handle(&mut self, r: &Record, at_ns: u64) -> Option<u32> {
        self.last_ns = at_ns;
        match r {
            Record::Status(st) => {
                self.started_ns.get_or_insert(at_ns);
                self.on_status(st);
            }
            Record::Trace(tr) => self.on_trace(tr),
            Record::Rejected => self.rejected_payloads += 1,
            Record::Event(RunEvent::Started { .. }) => self.started_ns = Some(at_ns),
            Record::Event(RunEvent::Done { last_tick, reason, counters, .. }) => {
                self.on_end(*reason, *counters);
                return Some(*last_tick);
            }
        }
        None
    }

    /// Everything of the trial has arrived: the plant's end, its last status, and the
    /// trace of the last tick.
    pub fn complete(&self, last_tick: u32) -> bool {
        self.last_status_tick == Some(last_tick) && self.last_trace_tick >= Some(last_tick)
    }

    pub fn on_status(&mut self, st: &PlantStatus) {
        if st.tick < self.next_status {
            self.status_gaps += 1; // an old or repeated status: not counted twice
            return;
        }
        self.status_gaps += u64::from(st.tick - self.next_status);
        self.next_status = st.tick + 1;
        self.last_status_tick = Some(st.tick);
        if st.tick > 0 {
            let sat = [st.flags & flags::SATURATED_1 != 0, st.flags & flags::SATURATED_2 != 0];
            self.tracking.record_interval(sat, st.flags & flags::SAFE != 0);
        }
        self.tracking.record_true(Tick(st.tick), st.dq_rad_s);
        if st.rtt_ns > 0 {
            self.rtt.record_ns(u64::from(st.rtt_ns));
            self.injected.record_ns(u64::from(st.injected_ns));
        }
        if self.clock == ClockMode::Realtime {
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

    pub fn on_trace(&mut self, tr: &ControllerTrace) {
        self.tracking.record_measured(tr.error_rad_s);
        self.compute.record_ns(u64::from(tr.compute_ns));
        self.ctl_rejected = self.ctl_rejected.max(tr.rejected);
        self.last_trace_tick = Some(tr.tick);
    }

    pub fn on_end(&mut self, reason: EndReason, counters: PlantCounters) {
        self.end = Some((reason, counters));
    }

    pub fn ended(&self) -> Option<EndReason> {
        self.end.map(|(r, _)| r)
    }

    /// The summary so far; `outcome` overrides the plant's when the run was cut short.
    pub fn summary(&self, outcome: Option<&str>) -> Summary {
        let wall_s = self.started_ns.map(|t| self.last_ns.saturating_sub(t) as f64 / 1e9).unwrap_or(0.0);
        let (reason, c) = self.end.unwrap_or((EndReason::Stopped, PlantCounters::default()));
        let ticks_run = self.last_status_tick.unwrap_or(0);
        let (sent, received) = (c.samples_sent, c.commands_received);
        let l = c.link;
        Summary {
            controller: self.controller.clone(),
            clock: match self.clock {
                ClockMode::Lockstep => "lockstep".into(),
                ClockMode::Realtime => "realtime".into(),
            },
            duration_s: self.duration_s,
            ticks: if reason == EndReason::Complete { self.ticks } else { ticks_run },
            seed: self.seed,
            tracking: self.tracking.finish(self.ticks),
            watchdog_trips: c.watchdog_trips.max(self.trips_seen),
            link: l,
            outcome: outcome.map(str::to_owned).unwrap_or_else(|| reason.describe().to_owned()),
            timing: Some(TimingSummary {
                rtt_us: self.rtt.percentiles_us(),
                injected_us: self.injected.percentiles_us(),
                tick_jitter_us: self.jitter.percentiles_us(),
                compute_us: self.compute.percentiles_us(),
                deadline_misses: c.deadline_misses,
                messages: MessageCounts {
                    sent,
                    received,
                    lost: l.samples_lost + l.commands_lost + self.status_gaps,
                    stale: l.samples_stale + l.commands_stale,
                    rejected: c.commands_rejected + u64::from(self.ctl_rejected) + self.rejected_payloads,
                },
                sample_bytes: c.sample_bytes,
                command_bytes: c.command_bytes,
                wall_s,
                first_trip: self.first_trip,
            }),
        }
    }
}
