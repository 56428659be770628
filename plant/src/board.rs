//! The DSP board: the arm, its sensors and actuators, and the board's timing.
//!
//! Inputs: commands with their arrival time ([`Board::deliver`]). State: the arm, the
//! command in force (zero-order hold), commands waiting to take effect, the watchdog.
//! Outputs: sample k latched at t_k ([`Board::latch`]) and the truth ([`Board::status`]).
//!
//! At tick k the plant latches sample k; commands take effect by the actuation policy
//! (`next-tick`: first tick boundary at or after arrival; `on-arrival`: first substep
//! boundary at or after it) and are held until a newer one takes effect; a command older
//! than the newest applied is discarded. With no fresh command for W ticks the watchdog
//! puts the arm in the safe state (zero torque).

use crate::actuator::Actuator;
use crate::dynamics::{ArmState, rk4_step_from};
use crate::encoder::Encoder;
use crate::friction::Coulomb;
use hil_common::arm::ArmModel;
use hil_common::scenario::{Actuation, Rearm, Scenario, VelocitySource};
use hil_common::time::{Nanos, TickGrid};
use hil_common::wire::{BoardInput, Command, ExactState, MAX_COPIES, PlantStatus, Sample, Validate, flags};
use nalgebra::Vector2;
use std::collections::VecDeque;

/// Everything the board needs from the scenario.
#[derive(Debug, Clone)]
pub struct BoardConfig {
    pub grid: TickGrid,
    pub actuation: Actuation,
    pub watchdog_ticks: u32,
    pub rearm: Rearm,
    pub actuator: Actuator,
    pub encoder: Encoder,
    pub coulomb: Coulomb,
    /// Put the exact state into each sample (no quantization, or exact velocity asked).
    pub exact_in_sample: bool,
    pub model: ArmModel<f64>,
    pub initial: ArmState,
}

impl BoardConfig {
    pub fn from_scenario(s: &Scenario) -> Self {
        let counts = s.sensor.encoder_counts;
        let quantized = counts != [0, 0];
        BoardConfig {
            grid: s.timing.grid(),
            actuation: s.timing.actuation,
            watchdog_ticks: s.timing.watchdog_ticks,
            rearm: s.timing.rearm,
            actuator: Actuator { limit_nm: s.actuator.torque_limit_nm, dac_bits: s.actuator.dac_bits },
            encoder: Encoder { counts_per_rev: quantized.then_some(counts) },
            coulomb: Coulomb {
                fc_nm: s.friction.coulomb_nm,
                fs_nm: s.friction.static_nm.unwrap_or(s.friction.coulomb_nm),
                vs_rad_s: s.friction.stribeck_rad_s,
            },
            exact_in_sample: !quantized || s.controller.velocity == VelocitySource::Exact,
            model: ArmModel::new(&s.arm),
            initial: ArmState { q_rad: s.initial.q_rad.into(), dq_rad_s: s.initial.dq_rad_s.into() },
        }
    }
}

/// What became of a delivered command.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Delivery {
    /// It will take effect at this time (ns), unless a newer one overtakes it.
    Scheduled { effective_ns: Nanos },
    /// Older than (or as old as) a command already applied: discarded.
    Stale,
    /// Answering a sample not yet taken: discarded.
    Rejected(&'static str),
    /// A non-finite or out-of-range torque: the controller is faulty. The arm goes to
    /// the safe state at once (no waiting for the watchdog) and stays there.
    Fault,
}

/// What happened over one integration interval [t_k, t_k+1].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct IntervalReport {
    pub saturated: [bool; 2],
    pub safe: bool,
    pub tripped: bool,
    /// The arm's state stopped being finite: the board holds its last state, safe.
    pub diverged: bool,
}

#[derive(Debug, Clone, Copy)]
struct Pending {
    effective_ns: Nanos,
    cmd: Command,
}

/// The board: one arm, one clock of ticks, one command in force.
#[derive(Debug, Clone)]
pub struct Board {
    cfg: BoardConfig,
    tick: u32,
    x: ArmState,
    /// The command in force (zero-order hold), before saturation.
    tau_cmd_nm: [f64; 2],
    /// The torque the motors produced over the last substep.
    tau_applied_nm: Vector2<f64>,
    newest_applied: Option<u32>,
    last_effect_tick: u32,
    pending: VecDeque<Pending>,
    safe: bool,
    diverged: bool,
    /// Tick of the first non-finite or out-of-range command: the safe state is final.
    fault_tick: Option<u32>,
    flags: u8,
    /// The inputs taken since the last [`Board::drain_inputs`], when recording; and how
    /// many were taken in all.
    inputs: Option<Vec<BoardInput>>,
    inputs_taken: u32,
    pub trips: u64,
    pub stale: u64,
    pub rejected: u64,
    pub late: u64,
}

impl Board {
    pub fn new(cfg: BoardConfig) -> Self {
        Board {
            x: cfg.initial,
            cfg,
            tick: 0,
            tau_cmd_nm: [0.0; 2],
            tau_applied_nm: Vector2::zeros(),
            newest_applied: None,
            last_effect_tick: 0,
            pending: VecDeque::new(),
            safe: false,
            diverged: false,
            fault_tick: None,
            flags: 0,
            inputs: None,
            inputs_taken: 0,
            trips: 0,
            stale: 0,
            rejected: 0,
            late: 0,
        }
    }

    pub fn tick(&self) -> u32 {
        self.tick
    }

    pub fn grid(&self) -> TickGrid {
        self.cfg.grid
    }

    pub fn state(&self) -> &ArmState {
        &self.x
    }

    pub fn is_safe(&self) -> bool {
        self.safe
    }

    /// The tick of the first faulty (non-finite or out-of-range) command, if any.
    pub fn fault_tick(&self) -> Option<u32> {
        self.fault_tick
    }

    /// Sample k: the encoder counts of q(t_k), as the counter board latches them.
    pub fn latch(&self) -> Sample {
        let q = [self.x.q_rad[0], self.x.q_rad[1]];
        Sample {
            seq: self.tick,
            tick: self.tick,
            counts: self.cfg.encoder.read(q),
            exact: self
                .cfg
                .exact_in_sample
                .then_some(ExactState { q_rad: q, dq_rad_s: [self.x.dq_rad_s[0], self.x.dq_rad_s[1]] }),
        }
    }

    /// The truth at t_k and the flags of the interval that ended there.
    pub fn status(&self, lateness_ns: u32, rtt_ns: u32, injected_ns: u32) -> PlantStatus {
        PlantStatus {
            tick: self.tick,
            q_rad: [self.x.q_rad[0], self.x.q_rad[1]],
            dq_rad_s: [self.x.dq_rad_s[0], self.x.dq_rad_s[1]],
            tau_applied_nm: [self.tau_applied_nm[0], self.tau_applied_nm[1]],
            flags: self.flags | if self.safe { flags::SAFE } else { 0 },
            lateness_ns,
            rtt_ns,
            injected_ns,
            command_tick: self.newest_applied.unwrap_or(u32::MAX),
            last_effect_tick: self.last_effect_tick,
        }
    }

    /// When a command arriving at `arrival_ns` takes effect, by the actuation policy.
    pub fn effective_ns(&self, arrival_ns: Nanos) -> Nanos {
        let step = match self.cfg.actuation {
            Actuation::NextTick => self.cfg.grid.period_ns,
            Actuation::OnArrival => self.cfg.grid.substep_ns(),
        };
        TickGrid::ceil_to(arrival_ns, step)
    }

    /// Keeps every input from now on ([`BoardInput`]), for [`Board::drain_inputs`]: the
    /// run's timing, which the plant process publishes for the recording.
    pub fn record_inputs(&mut self) {
        self.inputs.get_or_insert_with(Vec::new);
    }

    /// The inputs kept since the last call (none unless recording); the buffer keeps
    /// its capacity, so that the real-time loop does not allocate a tick.
    pub fn drain_inputs(&mut self) -> impl Iterator<Item = BoardInput> + '_ {
        self.inputs.iter_mut().flat_map(|v| v.drain(..))
    }

    /// Closes the record of inputs: the last one, [`BoardInput::End`], with the
    /// number taken before it.
    pub fn end_inputs(&mut self) {
        let (n, board_tick) = (self.inputs_taken, self.tick);
        self.keep(BoardInput::End { n, board_tick });
    }

    fn keep(&mut self, input: BoardInput) {
        if let Some(v) = &mut self.inputs {
            v.push(input);
            self.inputs_taken += 1;
        }
    }

    /// A command received from the controller, delivered at each of `arrivals_ns` (none:
    /// the command link lost it; at most [`MAX_COPIES`]); kept as an input.
    pub fn receive(&mut self, cmd: Command, arrivals_ns: &[Nanos]) {
        if self.inputs.is_some() {
            let mut arrival_ns = [0; MAX_COPIES];
            for (a, t) in arrival_ns.iter_mut().zip(arrivals_ns) {
                *a = *t;
            }
            let non_finite = cmd.tau_nm.iter().any(|t| !t.is_finite());
            let command = Command { tau_nm: cmd.tau_nm.map(|t| if t.is_finite() { t } else { 0.0 }), ..cmd };
            let copies = arrivals_ns.len().min(MAX_COPIES) as u8;
            let n = self.inputs_taken;
            self.keep(BoardInput::Command { n, board_tick: self.tick, command, copies, arrival_ns, non_finite });
        }
        for a in arrivals_ns {
            self.deliver(cmd, *a);
        }
    }

    /// Takes an input of a recording again ([`BoardInput`]); `tau_nm` replaces the
    /// command's torque when given (another law's answer to the same sample).
    pub fn replay(&mut self, input: &BoardInput, tau_nm: Option<[f64; 2]>) {
        match *input {
            BoardInput::Command { command, copies, arrival_ns, non_finite, .. } => {
                let tau_nm = match tau_nm {
                    Some(t) => t,
                    None if non_finite => [f64::NAN; 2],
                    None => command.tau_nm,
                };
                let copies = usize::from(copies).min(MAX_COPIES);
                self.receive(Command { tau_nm, ..command }, &arrival_ns[..copies]);
            }
            BoardInput::ForcedSafe { .. } => self.force_safe(),
            BoardInput::End { .. } => {}
        }
    }

    /// Hands the board a command that arrived at `arrival_ns` (simulated time).
    pub fn deliver(&mut self, cmd: Command, arrival_ns: Nanos) -> Delivery {
        if cmd.validate().is_err() {
            self.rejected += 1;
            self.fault_tick.get_or_insert(cmd.tick);
            self.go_safe();
            return Delivery::Fault;
        }
        if cmd.tick > self.tick {
            self.rejected += 1;
            return Delivery::Rejected("answers a sample not yet taken");
        }
        let newest_known = self.pending.iter().map(|p| p.cmd.tick).chain(self.newest_applied).max();
        if newest_known.is_some_and(|n| cmd.tick <= n) {
            self.stale += 1;
            self.flags |= flags::STALE;
            return Delivery::Stale;
        }
        let now = self.cfg.grid.t_ns(self.tick);
        let effective_ns = self.effective_ns(arrival_ns).max(now);
        // commands arrive in increasing tick order here (older ones are stale), so
        // effective times only grow when arrival times do; keep the queue sorted anyway
        let at = self.pending.partition_point(|p| p.effective_ns <= effective_ns);
        self.pending.insert(at, Pending { effective_ns, cmd });
        Delivery::Scheduled { effective_ns }
    }

    /// Commands due at `t_ns` take effect; the newest wins, older ones are stale.
    fn apply_due(&mut self, t_ns: Nanos) {
        while self.pending.front().is_some_and(|p| p.effective_ns <= t_ns) {
            let Some(p) = self.pending.pop_front() else {
                break;
            };
            if self.newest_applied.is_some_and(|n| p.cmd.tick <= n) {
                self.stale += 1;
                self.flags |= flags::STALE;
                continue;
            }
            self.tau_cmd_nm = p.cmd.tau_nm;
            self.newest_applied = Some(p.cmd.tick);
            self.last_effect_tick = self.tick;
            if p.effective_ns > self.cfg.grid.t_ns(p.cmd.tick + 1) {
                self.late += 1;
                self.flags |= flags::LATE;
            }
            if self.safe && self.cfg.rearm == Rearm::FreshCommand && !self.diverged && self.fault_tick.is_none() {
                self.safe = false;
            }
        }
    }

    fn watchdog(&mut self) -> bool {
        let w = self.cfg.watchdog_ticks;
        if w > 0 && !self.safe && self.tick - self.last_effect_tick >= w {
            self.safe = true;
            self.trips += 1;
            self.flags |= flags::TRIPPED;
            return true;
        }
        false
    }

    /// Some command of the controller took effect during the trial.
    pub fn applied_any(&self) -> bool {
        self.newest_applied.is_some()
    }

    /// The board's own counts, into the counters of the plant's end event: stale and
    /// late commands, watchdog trips; the commands it rejected are added.
    pub fn settle_counters(&self, c: &mut hil_common::wire::PlantCounters) {
        c.link.commands_stale = self.stale;
        c.link.commands_late = self.late;
        c.commands_rejected += self.rejected;
        c.watchdog_trips = self.trips;
    }

    /// Puts the arm in the safe state now (e.g. the controller's liveliness vanished);
    /// kept as an input.
    pub fn force_safe(&mut self) {
        let (n, board_tick) = (self.inputs_taken, self.tick);
        self.keep(BoardInput::ForcedSafe { n, board_tick });
        self.go_safe();
    }

    /// The safe state, by the board's own decision (a faulty command, a divergence).
    fn go_safe(&mut self) {
        if !self.safe {
            self.safe = true;
            self.trips += 1;
            self.flags |= flags::TRIPPED;
        }
    }

    /// The state stopped being finite: hold the last finite position, at rest, safe.
    fn diverge(&mut self) {
        self.diverged = true;
        self.go_safe();
        self.x.dq_rad_s = Vector2::zeros();
    }

    /// Integrates [t_k, t_k+1] with S RK4 substeps; the torque changes only on substep
    /// boundaries. Afterwards the board is at tick k+1.
    pub fn advance(&mut self) -> IntervalReport {
        self.flags = 0;
        let grid = self.cfg.grid;
        let t0 = grid.t_ns(self.tick);
        let dt_ns = grid.substep_ns();
        let dt_s = dt_ns as f64 / hil_common::time::NS_PER_S;
        let mut saturated = [false; 2];
        let mut tripped = false;
        for s in 0..u64::from(grid.substeps) {
            self.apply_due(t0 + s * dt_ns);
            if s == 0 {
                tripped = self.watchdog();
            }
            let (tau, sat) =
                if self.safe { (Vector2::zeros(), [false; 2]) } else { self.cfg.actuator.apply(&self.tau_cmd_nm) };
            saturated[0] |= sat[0];
            saturated[1] |= sat[1];
            self.tau_applied_nm = tau;
            let Some((m_inv, free)) = self.cfg.model.inverse_inertia_and_rhs(&self.x.q_rad, &self.x.dq_rad_s, &tau)
            else {
                self.diverge();
                break;
            };
            let fr = self.cfg.coulomb.solve_with(&m_inv, &free, &self.x.dq_rad_s, dt_s);
            let a1 = m_inv * (free - fr.f_nm);
            let mut next = rk4_step_from(&self.cfg.model, &self.x, &(tau - fr.f_nm), dt_s, a1);
            for i in 0..2 {
                if fr.stuck[i] {
                    next.dq_rad_s[i] = 0.0;
                }
            }
            // a state past the encoders' 32-bit range is one no sample can tell: the
            // run has left what the bench emulates (the end reads "diverged")
            if !next.is_finite() || !self.cfg.encoder.holds([next.q_rad[0], next.q_rad[1]]) {
                self.diverge();
                break;
            }
            self.x = next;
        }
        if saturated[0] {
            self.flags |= flags::SATURATED_1;
        }
        if saturated[1] {
            self.flags |= flags::SATURATED_2;
        }
        self.tick = self.tick + 1;
        IntervalReport { saturated, safe: self.safe, tripped, diverged: self.diverged }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn board(actuation: Actuation) -> Board {
        let mut s = Scenario::default();
        s.timing.actuation = actuation;
        Board::new(BoardConfig::from_scenario(&s))
    }

    fn cmd(tick: u32, tau: f64) -> Command {
        Command { seq: tick, tick, tau_nm: [tau, 0.0] }
    }

    #[test]
    fn next_tick_holds_until_the_boundary_on_arrival_does_not() {
        for (policy, expected_ns) in [(Actuation::NextTick, 2_500_000), (Actuation::OnArrival, 250_000)] {
            let mut b = board(policy);
            assert_eq!(b.deliver(cmd(0, 50.0), 1), Delivery::Scheduled { effective_ns: expected_ns });
        }
    }

    #[test]
    fn stale_and_future_commands_never_reach_the_arm() {
        let mut b = board(Actuation::NextTick);
        assert!(matches!(b.deliver(cmd(0, 10.0), 0), Delivery::Scheduled { .. }));
        b.advance();
        assert_eq!(b.deliver(cmd(0, 99.0), 2_500_000), Delivery::Stale);
        assert!(matches!(b.deliver(cmd(5, 99.0), 2_500_000), Delivery::Rejected(_)));
        b.advance();
        assert_eq!(b.status(0, 0, 0).tau_applied_nm[0], 10.0);
        assert_eq!((b.stale, b.rejected), (1, 1));
    }

    /// A non-finite torque is never applied: the arm goes safe at once and no fresh
    /// command re-arms it.
    #[test]
    fn a_non_finite_command_puts_the_arm_in_the_safe_state_for_good() {
        let mut b = board(Actuation::NextTick);
        b.deliver(cmd(0, 10.0), 0);
        b.advance();
        for bad in [f64::NAN, f64::INFINITY, 2.0 * hil_common::wire::MAX_COMMAND_NM] {
            let c = Command { tau_nm: [bad, 0.0], ..cmd(1, 0.0) };
            assert_eq!(b.deliver(c, 2_500_000), Delivery::Fault);
        }
        assert_eq!((b.is_safe(), b.fault_tick(), b.trips), (true, Some(1), 1));
        let r = b.advance();
        assert!(r.safe && b.status(0, 0, 0).tau_applied_nm == [0.0, 0.0]);
        b.deliver(cmd(2, 20.0), 5_000_000);
        let r = b.advance();
        assert!(r.safe && b.status(0, 0, 0).tau_applied_nm == [0.0, 0.0], "a fault is not re-armed");
    }

    #[test]
    fn watchdog_trips_after_w_ticks_and_rearms_on_a_fresh_command() {
        let mut b = board(Actuation::NextTick);
        b.deliver(cmd(0, 20.0), 0);
        let mut trips_at = None;
        for k in 0..10 {
            let r = b.advance();
            if r.tripped {
                trips_at = Some(k);
            }
        }
        assert_eq!(trips_at, Some(crate::board::tests::W));
        assert!(b.is_safe());
        assert_eq!(b.status(0, 0, 0).tau_applied_nm, [0.0, 0.0]);
        let now = b.grid().t_ns(b.tick());
        b.deliver(cmd(b.tick(), 20.0), now);
        let r = b.advance();
        assert!(!r.safe && b.status(0, 0, 0).tau_applied_nm[0] == 20.0);
    }

    /// An arm driven past the encoders' 32-bit range is diverged, not "complete" with a
    /// stuck counter and a zero measured velocity.
    #[test]
    fn leaving_the_encoders_range_is_a_divergence() {
        let mut cfg = BoardConfig::from_scenario(&Scenario::default());
        cfg.initial = ArmState { q_rad: Vector2::new(13_170.0, 0.0), dq_rad_s: Vector2::new(100.0, 0.0) };
        cfg.coulomb = Coulomb { fc_nm: [0.0; 2], fs_nm: [0.0; 2], vs_rad_s: cfg.coulomb.vs_rad_s };
        let mut b = Board::new(cfg);
        let diverged = (0..400).map(|_| b.advance().diverged).any(|d| d);
        assert!(diverged && b.is_safe());
        assert!(b.state().q_rad[0] < 13_177.0, "held at its last state inside the range");
    }

    const W: u32 = hil_common::scenario::DEFAULT_WATCHDOG_TICKS;
}
