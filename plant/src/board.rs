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
pub use crate::body::{Body, JointState};
use crate::body::{PaperBody, UrdfBody};
use crate::encoder::Encoder;
use crate::friction::Coulomb;
use hil_common::arm::ArmModel;
use hil_common::joints::{Joints, mask};
use hil_common::metrics::IntegrationCheck;
use hil_common::scenario::{Actuation, Rearm, Scenario, ScenarioError, VelocitySource};
use hil_common::time::{Nanos, TickGrid};
use hil_common::wire::{BoardInput, Command, EndReason, ExactState, MAX_COPIES, PlantStatus, Sample, Validate, flags};
use std::collections::VecDeque;
use std::sync::Arc;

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
    pub body: Body,
    pub initial: JointState,
}

impl BoardConfig {
    /// The board of scenario `s` (a URDF arm's file is read: it can fail).
    pub fn from_scenario(s: &Scenario) -> Result<Self, ScenarioError> {
        let quantized = s.sensor.quantized();
        let body = match s.arm.serial_arm()? {
            None => Body::Paper(PaperBody::new(ArmModel::new(&s.arm.params))),
            Some(arm) => Body::Urdf(Arc::new(UrdfBody::new(arm))),
        };
        Ok(BoardConfig {
            grid: s.timing.grid(),
            actuation: s.timing.actuation,
            watchdog_ticks: s.timing.watchdog_ticks,
            rearm: s.timing.rearm,
            actuator: Actuator { limit_nm: s.actuator.torque_limit_nm, dac_bits: s.actuator.dac_bits },
            encoder: Encoder { counts_per_rev: quantized },
            coulomb: Coulomb {
                fc_nm: s.friction.coulomb_nm,
                fs_nm: s.friction.static_nm.unwrap_or(s.friction.coulomb_nm),
                vs_rad_s: s.friction.stribeck_rad_s,
            },
            exact_in_sample: quantized.is_none() || s.controller.velocity == VelocitySource::Exact,
            body,
            initial: JointState { q_rad: s.initial.q_rad, dq_rad_s: s.initial.dq_rad_s },
        })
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
    pub saturated: Joints<bool>,
    pub safe: bool,
    pub tripped: bool,
    /// The arm's state stopped being finite: the board holds its last state, safe.
    pub diverged: bool,
    /// ... and the emulator's integration is what failed: the same substep taken in
    /// [`RETRY_SPLIT`] smaller steps stays finite (the arm did not diverge, the step did).
    pub integration_failed: bool,
}

impl IntervalReport {
    /// The trial ends here, and why (None: it goes on).
    pub fn end(&self) -> Option<EndReason> {
        match (self.diverged, self.integration_failed) {
            (true, true) => Some(EndReason::IntegrationFailed),
            (true, false) => Some(EndReason::Diverged),
            _ => None,
        }
    }
}

/// A diverged substep is taken again in this many steps to tell the emulator's failure
/// from the arm's.
pub const RETRY_SPLIT: u32 = 64;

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
    x: JointState,
    /// The command in force (zero-order hold), before saturation.
    tau_cmd_nm: Joints<f64>,
    /// The torque the motors produced over the last substep.
    tau_applied_nm: Joints<f64>,
    /// The joints saturated in the last interval.
    saturated: Joints<bool>,
    newest_applied: Option<u32>,
    last_effect_tick: u32,
    pending: VecDeque<Pending>,
    safe: bool,
    diverged: bool,
    integration_failed: bool,
    /// The step-doubling check of the emulator's integration (a URDF arm's).
    check: Option<IntegrationCheck>,
    /// The joint count of the first faulty command, when it was not the arm's.
    fault_joints: Option<usize>,
    /// Tick of the first non-finite or out-of-range command: the safe state is final.
    fault_tick: Option<u32>,
    flags: u8,
    /// The inputs taken since the last [`Board::drain_inputs`], when recording; and how
    /// many were taken in all.
    inputs: Option<Vec<BoardInput>>,
    inputs_taken: u32,
    /// Each sample goes with the torque in force at its tick ([`Board::keep_efforts`]).
    efforts: bool,
    pub trips: u64,
    pub stale: u64,
    pub rejected: u64,
    pub late: u64,
}

impl Board {
    pub fn new(cfg: BoardConfig) -> Self {
        let zeros = cfg.initial.q_rad.map(|_| 0.0);
        Board {
            x: cfg.initial,
            cfg,
            tick: 0,
            tau_cmd_nm: zeros,
            tau_applied_nm: zeros,
            saturated: zeros.map(|_| false),
            newest_applied: None,
            last_effect_tick: 0,
            pending: VecDeque::new(),
            safe: false,
            diverged: false,
            integration_failed: false,
            check: None,
            fault_joints: None,
            fault_tick: None,
            flags: 0,
            inputs: None,
            inputs_taken: 0,
            efforts: false,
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

    pub fn state(&self) -> &JointState {
        &self.x
    }

    /// The number of joints n of the arm.
    pub fn joints(&self) -> usize {
        self.x.q_rad.len()
    }

    pub fn is_safe(&self) -> bool {
        self.safe
    }

    /// The tick of the first faulty (non-finite or out-of-range) command, if any.
    pub fn fault_tick(&self) -> Option<u32> {
        self.fault_tick
    }

    /// How a faulty controller ends the trial (None: none was): a command of another
    /// joint count than the arm's is named for that, not as a non-finite torque.
    pub fn fault_end(&self) -> Option<EndReason> {
        self.fault_tick.map(|_| match self.fault_joints {
            Some(_) => EndReason::ControllerJointCount,
            None => EndReason::ControllerFault,
        })
    }

    /// The joint count of the first faulty command, when that was its fault.
    pub fn fault_joints(&self) -> Option<usize> {
        self.fault_joints
    }

    /// Sample k: the encoder counts of q(t_k), as the counter board latches them.
    pub fn latch(&self) -> Sample {
        Sample {
            seq: self.tick,
            tick: self.tick,
            counts: self.cfg.encoder.read(&self.x.q_rad),
            exact: self.cfg.exact_in_sample.then_some(ExactState { q_rad: self.x.q_rad, dq_rad_s: self.x.dq_rad_s }),
        }
    }

    /// From now on each latched sample goes with the torque in force at its tick
    /// ([`Board::effort`]: a ROS 2 trial's JointState efforts).
    pub fn keep_efforts(&mut self) {
        self.efforts = true;
    }

    /// The torque in force at t_k, the board's tick (what the motors applied over the
    /// substep that ended there: the status's `tau_applied_nm`), if kept.
    pub fn effort(&self) -> Option<Joints<f64>> {
        self.efforts.then_some(self.tau_applied_nm)
    }

    /// The truth at t_k and the flags of the interval that ended there.
    pub fn status(&self, lateness_ns: u32, rtt_ns: u32, injected_ns: u32) -> PlantStatus {
        PlantStatus {
            tick: self.tick,
            q_rad: self.x.q_rad,
            dq_rad_s: self.x.dq_rad_s,
            tau_applied_nm: self.tau_applied_nm,
            flags: self.flags | if self.safe { flags::SAFE } else { 0 },
            saturated: mask(self.saturated.iter().copied()),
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
    pub fn replay(&mut self, input: &BoardInput, tau_nm: Option<Joints<f64>>) {
        match *input {
            BoardInput::Command { command, copies, arrival_ns, non_finite, .. } => {
                let tau_nm = match tau_nm {
                    Some(t) => t,
                    None if non_finite => command.tau_nm.map(|_| f64::NAN),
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
        // a torque that is not finite, out of range or not one per joint: a faulty controller
        if cmd.validate().is_err() || cmd.tau_nm.len() != self.joints() {
            self.rejected += 1;
            if self.fault_tick.is_none() {
                self.fault_tick = Some(cmd.tick);
                self.fault_joints = (cmd.tau_nm.len() != self.joints()).then_some(cmd.tau_nm.len());
            }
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
        // never off (a scenario refuses 0; a board made without one takes it as 1)
        let w = self.cfg.watchdog_ticks.max(1);
        if !self.safe && self.tick - self.last_effect_tick >= w {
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

    /// The end-of-trial rule, one for every clock (the in-process trial, the plant
    /// process, the rerun): a trial of `ticks` ticks that ran to its end while no command
    /// of the controller ever took effect (none came, or every one was lost, rejected or
    /// stale) did not control the arm: it ends [`EndReason::NoCommand`], not complete.
    pub fn end_of_trial(&self, reason: EndReason, ticks: u32) -> EndReason {
        if reason == EndReason::Complete && !self.applied_any() && ticks > 0 { EndReason::NoCommand } else { reason }
    }

    /// [`Board::end_of_trial`] where the trial runs (not a replay): an end the rule
    /// decides puts the arm in its safe state, as any end without control.
    pub fn end_trial(&mut self, reason: EndReason, ticks: u32) -> EndReason {
        let end = self.end_of_trial(reason, ticks);
        if end != reason {
            self.end_safe();
        }
        end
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

    /// The arm safe at the trial's end, after its last status (a stop, a lost, silent or
    /// second peer, no command taken): the trial's end, not a trip of the watchdog, and
    /// no input of its own (the record's [`BoardInput::End`] closes the trial). An older
    /// recording has a [`BoardInput::ForcedSafe`] there instead: its rerun counts the trip
    /// its run counted.
    pub fn end_safe(&mut self) {
        self.safe = true;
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
        self.x.dq_rad_s = self.x.dq_rad_s.map(|_| 0.0);
    }

    /// One substep of `dt_s` from `x` under `tau` (None: M(q) singular).
    fn substep(&self, x: &JointState, tau: &Joints<f64>, dt_s: f64) -> Option<JointState> {
        self.cfg.body.substep(x, tau, &self.cfg.coulomb, dt_s)
    }

    /// The tick from `x0` again in twice the substeps under the same torques, against the
    /// state the board reached: the step-doubling estimate of its integration error.
    fn double_check(&mut self, x0: &JointState, taus: &[Joints<f64>], dt_s: f64) {
        let Body::Urdf(body) = &self.cfg.body else { return };
        // the same method at half the step (not whichever the half step would choose)
        let implicit = body.is_stiff_at(dt_s);
        let mut x = Some(*x0);
        for tau in taus {
            for _ in 0..2 {
                x = x.and_then(|x| body.substep_as(implicit, &x, tau, &self.cfg.coulomb, dt_s / 2.0));
            }
        }
        let Some(check) = &mut self.check else { return };
        let Some(fine) = x.filter(|x| x.is_finite()) else {
            check.max_velocity_error_rad_s = f64::INFINITY;
            check.ticks_checked += 1;
            return;
        };
        let most =
            |a: &Joints<f64>, b: &Joints<f64>| a.iter().zip(b.iter()).map(|(a, b)| (a - b).abs()).fold(0.0, f64::max);
        check.max_velocity_error_rad_s = check.max_velocity_error_rad_s.max(most(&fine.dq_rad_s, &self.x.dq_rad_s));
        check.max_position_error_rad = check.max_position_error_rad.max(most(&fine.q_rad, &self.x.q_rad));
        check.ticks_checked += 1;
    }

    /// Checks the emulator's integration from now on by step doubling (a URDF arm's; the
    /// paper's closed form is not checked): every [`IntegrationCheck::EVERY`]-th tick
    /// integrated again at twice the substeps. The in-process trial asks for it; the
    /// real-time plant does not (three ticks' work on one tick in fifty).
    pub fn check_integration(&mut self) {
        if let Body::Urdf(b) = &self.cfg.body {
            let dt_s = self.cfg.grid.substep_ns() as f64 / hil_common::time::NS_PER_S;
            self.check = Some(IntegrationCheck {
                method: if b.is_stiff_at(dt_s) { "imex-ars222".into() } else { "rk4".into() },
                substeps: self.cfg.grid.substeps,
                ..IntegrationCheck::default()
            });
        }
    }

    /// The step-doubling check of the trial so far (None: not asked for, or the paper's arm).
    pub fn integration_check(&self) -> Option<IntegrationCheck> {
        self.check.clone()
    }

    /// A state the board can go on from: finite, and within the encoders' range.
    fn holds(&self, x: &JointState) -> bool {
        x.is_finite() && self.cfg.encoder.holds(&x.q_rad)
    }

    /// Integrates [t_k, t_k+1] with S RK4 substeps; the torque changes only on substep
    /// boundaries. Afterwards the board is at tick k+1.
    pub fn advance(&mut self) -> IntervalReport {
        self.flags = 0;
        let grid = self.cfg.grid;
        let t0 = grid.t_ns(self.tick);
        let dt_ns = grid.substep_ns();
        let dt_s = dt_ns as f64 / hil_common::time::NS_PER_S;
        let mut saturated = self.tau_cmd_nm.map(|_| false);
        let mut tripped = false;
        let checked = self.check.is_some() && self.tick.is_multiple_of(IntegrationCheck::EVERY);
        let (x0, mut taus) = (self.x, Vec::with_capacity(if checked { grid.substeps as usize } else { 0 }));
        for s in 0..u64::from(grid.substeps) {
            self.apply_due(t0 + s * dt_ns);
            if s == 0 {
                tripped = self.watchdog();
            }
            let (tau, sat) = if self.safe {
                (self.tau_cmd_nm.map(|_| 0.0), saturated.map(|_| false))
            } else {
                self.cfg.actuator.apply(&self.tau_cmd_nm)
            };
            saturated = saturated.zip_map(&sat, |a, b| a | b);
            self.tau_applied_nm = tau;
            if checked {
                taus.push(tau);
            }
            let next = self.substep(&self.x, &tau, dt_s);
            // a state past the encoders' 32-bit range is one no sample can tell: the
            // run has left what the bench emulates (the end reads "diverged")
            let Some(next) = next.filter(|n| self.holds(n)) else {
                // the same substep in smaller steps: if that holds, the step failed, not the arm
                let mut x = Some(self.x);
                for _ in 0..RETRY_SPLIT {
                    x = x.and_then(|x| self.substep(&x, &tau, dt_s / f64::from(RETRY_SPLIT))).filter(|n| self.holds(n));
                }
                self.integration_failed = x.is_some();
                self.diverge();
                break;
            };
            self.x = next;
        }
        if checked && !self.diverged {
            self.double_check(&x0, &taus, dt_s);
        }
        if saturated.iter().any(|s| *s) {
            self.flags |= flags::SATURATED;
        }
        self.saturated = saturated;
        self.tick += 1;
        IntervalReport {
            saturated,
            safe: self.safe,
            tripped,
            diverged: self.diverged,
            integration_failed: self.integration_failed,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn board(actuation: Actuation) -> Board {
        let mut s = Scenario::default();
        s.timing.actuation = actuation;
        Board::new(BoardConfig::from_scenario(&s).unwrap())
    }

    fn cmd(tick: u32, tau: f64) -> Command {
        Command { seq: tick, tick, tau_nm: [tau, 0.0].into() }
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

    /// A command of another joint count than the arm's (3, 1 or 0 on the paper's two) is a
    /// faulty controller named for that, not for a non-finite torque; a NaN stays that.
    #[test]
    fn a_command_of_another_joint_count_is_named_for_it() {
        for tau in [vec![1.0, 2.0, 3.0], vec![1.0], vec![]] {
            let mut b = board(Actuation::NextTick);
            let c = Command { seq: 0, tick: 0, tau_nm: hil_common::joints::Joints::from_slice(&tau).unwrap() };
            assert_eq!(b.deliver(c, 0), Delivery::Fault);
            assert_eq!(b.fault_end(), Some(EndReason::ControllerJointCount), "{tau:?}");
            assert_eq!(b.fault_joints(), Some(tau.len()));
            assert!(b.is_safe());
        }
        let mut b = board(Actuation::NextTick);
        b.deliver(cmd(0, f64::NAN), 0);
        assert_eq!(b.fault_end(), Some(EndReason::ControllerFault));
    }

    /// A non-finite torque is never applied: the arm goes safe at once and no fresh
    /// command re-arms it.
    #[test]
    fn a_non_finite_command_puts_the_arm_in_the_safe_state_for_good() {
        let mut b = board(Actuation::NextTick);
        b.deliver(cmd(0, 10.0), 0);
        b.advance();
        for bad in [f64::NAN, f64::INFINITY, 2.0 * hil_common::wire::MAX_COMMAND_NM] {
            let c = Command { tau_nm: [bad, 0.0].into(), ..cmd(1, 0.0) };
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
        let mut cfg = BoardConfig::from_scenario(&Scenario::default()).unwrap();
        cfg.initial = JointState { q_rad: [13_170.0, 0.0].into(), dq_rad_s: [100.0, 0.0].into() };
        cfg.coulomb = Coulomb { fc_nm: [0.0; 2].into(), fs_nm: [0.0; 2].into(), vs_rad_s: cfg.coulomb.vs_rad_s };
        let mut b = Board::new(cfg);
        let diverged = (0..400).any(|_| b.advance().diverged);
        assert!(diverged && b.is_safe());
        assert!(b.state().q_rad[0] < 13_177.0, "held at its last state inside the range");
    }

    const W: u32 = hil_common::scenario::DEFAULT_WATCHDOG_TICKS;

    /// A substep that diverges while the same interval in smaller steps does not is the
    /// emulator's failure, and the end says so: a stiff damper forced through explicit RK4
    /// (the rate bound zeroed) blows up at 0.25 ms; the board ends "integration failed",
    /// not "plant state diverged". The implicit step (the bound as computed) completes.
    #[test]
    fn an_integration_failure_is_named_for_what_it_is() {
        let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../examples/arms/panda.urdf");
        let text = format!("[arm]\nurdf = {:?}\n", path.to_str().unwrap());
        let s = Scenario::from_toml_str(&text, "panda.toml").unwrap();
        let mut cfg = BoardConfig::from_scenario(&s).unwrap();
        let Body::Urdf(b) = &cfg.body else { unreachable!() };
        let stiff = UrdfBody::with_damping(b.arm.clone(), Joints::splat(7, 1000.0).unwrap());
        let mut forced = stiff.clone();
        forced.damping_rate_per_s = 0.0;
        cfg.initial.dq_rad_s = [0.5, -0.4, 0.3, 0.6, -0.8, 0.7, 1.0].into();
        for (body, want) in [(forced, Some(EndReason::IntegrationFailed)), (stiff, None)] {
            let mut board = Board::new(BoardConfig { body: Body::Urdf(Arc::new(body)), ..cfg.clone() });
            let end = (0..40).find_map(|_| board.advance().end());
            assert_eq!(end, want);
        }
    }
}
