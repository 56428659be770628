//! The lockstep clock: the in-process trial (`hilbench sim`) and the lockstep plant
//! process run the engine on this same clock, so that they are bit-identical by
//! construction and end the same ways.
//!
//! Inputs: the scenario, the board, the virtual network, and a [`Port`] to the
//! controller (in process: a call; over Zenoh: publish, then wait for the answer).
//! State: the samples in flight and the answers still to come. Outputs: the board's
//! ticks, a status per tick through the port, the counters and how the trial ended.
//!
//! At tick k the plant latches sample k and puts it on the sensor link; it hands the
//! controller, in delivery order, every sample delivered before any sample still to be
//! taken can be (t_k+1, plus the link's least delay when pipelining); before integrating
//! [t_k, t_k+1] it waits for every answer that can act in it (at the end: all). A fresh
//! sample gets an answer, a stale one (overtaken, duplicated) not.

use super::{Clock, Tick};
use crate::board::Board;
use crate::network::{Impairments, SensorQueue};
use hil_common::joints::Joints;
use hil_common::time::Nanos;
use hil_common::wire::{Command, EndReason, LinkCounts, PlantCounters, Sample};
use std::collections::VecDeque;
use std::time::{Duration, Instant};

/// How long the lockstep clock waits for an answer before asking the port what to do.
pub const ANSWER_POLL: Duration = Duration::from_millis(20);

/// The lockstep clock's way to the controller and to whoever watches the plant.
pub trait Port {
    /// Hands the controller a sample, with the torque in force at its tick if the board
    /// keeps it ([`Board::effort`]).
    fn hand(&mut self, sample: &Sample, effort: Option<Joints<f64>>) -> anyhow::Result<()>;
    /// The next answer, waiting up to `wait`, with the instant it came; None: none yet.
    fn answer(&mut self, wait: Duration) -> anyhow::Result<Option<(Command, Instant)>>;
    /// Answers the clock waits for have not come for `waited`: the reason to end the
    /// trial now, if there is one (an error if the trial cannot go on).
    fn idle(&mut self, waited: Duration, missing: &[u32], answered_unsent: bool) -> anyhow::Result<Option<EndReason>>;
    /// Before each tick: a reason to end the trial (a stop request, a second role).
    fn interruption(&self) -> Option<EndReason>;
    /// The status of the board at its current tick; `rtt_ns` the round trip of the
    /// answer received since the previous status (0: none).
    fn status(&mut self, board: &mut Board, rtt_ns: u64) -> anyhow::Result<()>;
}

/// A fresh sample handed to the controller whose answer has not come back yet.
struct Outstanding {
    tick: u32,
    /// Arrivals of its command at the plant (empty: the command link loses it).
    arrivals: Vec<Nanos>,
    /// The first time the command can act: the plant must have it before integrating
    /// past this.
    needed_ns: Nanos,
    handed: Instant,
}

/// What the lockstep clock keeps between ticks.
struct InFlight {
    queue: SensorQueue,
    /// Answers still to come, in the order the controller will send them; with a delay
    /// of a tick or more, several are in flight and the plant does not wait for each.
    outstanding: VecDeque<Outstanding>,
    /// The newest sample handed out, and whether a command answered one never handed out.
    handed_max: Option<u32>,
    answered_unsent: bool,
    /// Round trip of the answer received since the last status.
    rtt_ns: u64,
}

impl InFlight {
    /// Hands the controller, in delivery order, every sample due by `horizon` (None:
    /// all), and notes the answers to expect.
    fn hand_due(
        &mut self,
        horizon: Option<Nanos>,
        board: &Board,
        net: &mut Impairments,
        port: &mut impl Port,
        c: &mut PlantCounters,
    ) -> anyhow::Result<()> {
        while let Some(d) = self.queue.pop_due(horizon) {
            port.hand(&d.sample, d.effort)?;
            c.samples_sent += 1;
            self.handed_max = self.handed_max.max(Some(d.sample.tick));
            if d.fresh {
                let arrivals = net.command_arrivals(d.sample.tick, d.at_ns);
                LinkCounts::count(&mut c.link.commands_lost, &mut c.link.commands_duplicated, arrivals.len());
                let needed_ns = arrivals.iter().map(|a| board.effective_ns(*a)).min().unwrap_or(Nanos::MAX);
                let o = Outstanding { tick: d.sample.tick, arrivals, needed_ns, handed: Instant::now() };
                self.outstanding.push_back(o);
            } else {
                c.link.samples_stale += 1;
            }
        }
        Ok(())
    }

    /// Waits for every outstanding answer `must_have` picks and delivers each to the
    /// board (unless `deliver` is false: the trial is over). Some(reason): the port
    /// ended the trial meanwhile.
    fn collect(
        &mut self,
        must_have: impl Fn(&Outstanding) -> bool,
        deliver: bool,
        board: &mut Board,
        port: &mut impl Port,
        c: &mut PlantCounters,
    ) -> anyhow::Result<Option<EndReason>> {
        let waited = Instant::now();
        while self.outstanding.iter().any(&must_have) {
            let Some((cmd, at)) = port.answer(ANSWER_POLL)? else {
                let missing: Vec<u32> = self.outstanding.iter().map(|o| o.tick).collect();
                if let Some(r) = port.idle(waited.elapsed(), &missing, self.answered_unsent)? {
                    return Ok(Some(r));
                }
                continue;
            };
            let Some(pos) = self.outstanding.iter().position(|o| o.tick == cmd.tick) else {
                c.commands_rejected += 1; // not an answer to a sample of ours
                // an answer to a sample never handed out: the controller may have been
                // fed a forged one (and then skips ours as stale)
                self.answered_unsent |= self.handed_max.is_none_or(|m| cmd.tick > m);
                continue;
            };
            let Some(o) = self.outstanding.remove(pos) else { continue };
            c.commands_received += 1;
            self.rtt_ns = at.saturating_duration_since(o.handed).as_nanos() as u64;
            if deliver {
                board.receive(cmd, &o.arrivals);
            }
        }
        Ok(None)
    }
}

/// The lockstep clock: virtual time. The plant plays the network: it hands the
/// controller each sample at its delivery time and, before each interval, waits for the
/// answers that can act in it.
pub struct Lockstep<'a, P: Port> {
    pipeline: bool,
    min_delay_ns: Nanos,
    net: &'a mut Impairments,
    port: &'a mut P,
    c: &'a mut PlantCounters,
    f: InFlight,
}

impl<'a, P: Port> Lockstep<'a, P> {
    pub fn new(pipeline: bool, net: &'a mut Impairments, port: &'a mut P, c: &'a mut PlantCounters) -> Self {
        let f = InFlight {
            queue: SensorQueue::default(),
            outstanding: VecDeque::new(),
            handed_max: None,
            answered_unsent: false,
            rtt_ns: 0,
        };
        Lockstep { pipeline, min_delay_ns: net.sensor_min_delay_ns(), net, port, c, f }
    }
}

impl<P: Port> Clock for Lockstep<'_, P> {
    fn interruption(&mut self) -> Option<EndReason> {
        self.port.interruption()
    }

    fn sample(&mut self, tick: Tick, board: &mut Board) -> anyhow::Result<()> {
        let grid = board.grid();
        let t_ns = grid.t_ns(tick.k);
        self.net.send(&mut self.f.queue, (board.latch(), board.effort()), t_ns, &mut self.c.link);
        let pipelined = self.min_delay_ns * u64::from(self.pipeline);
        let horizon = (!tick.last).then(|| grid.t_ns(tick.k + 1) + pipelined);
        self.f.hand_due(horizon, board, self.net, self.port, self.c)
    }

    fn status(&mut self, board: &mut Board) -> anyhow::Result<()> {
        self.port.status(board, self.f.rtt_ns)?;
        self.f.rtt_ns = 0;
        Ok(())
    }

    /// Before integrating [t_k, t_k+1]: every answer that can act in it (at the end: all,
    /// not delivered).
    fn inputs(&mut self, tick: Tick, board: &mut Board) -> anyhow::Result<Option<EndReason>> {
        let next_ns = board.grid().t_ns(tick.k + 1);
        let pipeline = self.pipeline;
        let must_have = |o: &Outstanding| !pipeline || tick.last || o.needed_ns < next_ns;
        self.f.collect(must_have, !tick.last, board, self.port, self.c)
    }
}

/// Runs a lockstep trial of `ticks` ticks to its end.
pub fn lockstep(
    ticks: u32,
    pipeline: bool,
    board: &mut Board,
    net: &mut Impairments,
    port: &mut impl Port,
    c: &mut PlantCounters,
) -> anyhow::Result<EndReason> {
    super::run(ticks, board, &mut Lockstep::new(pipeline, net, port, c))
}
