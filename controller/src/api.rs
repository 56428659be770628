//! The public API for a controller of one's own: write a [`Law`] (what torque for what
//! the controller sees at tick k) and [`crate::process::serve_law`] puts it in the
//! loop of a bench, with the bench's timing semantics (docs/timing.md): fresh samples
//! in tick order, stale ones skipped, the velocity by backward difference of the
//! encoder angles, the integral state by forward Euler (the torque at tick k uses the
//! errors up to tick k-1).
//!
//! Lower level, [`Step`] is what the serve loop calls: sample in, command and trace
//! out. The bench's own controller ([`crate::AnyController`]) is a [`Step`].

use crate::control::{StepError, StepOutput, check_fresh, position_rad};
use crate::estimator::BackwardDifference;
use hil_common::scenario::Scenario;
use hil_common::time::{NS_PER_S, TickGrid};
use hil_common::trajectory::{desired_acceleration, desired_velocity};
use hil_common::wire::{Command, ControllerTrace, Sample};
use nalgebra::Vector2;

/// One step of a controller: sample k in, command k (and its trace) out.
pub trait Step: Send + Sync + 'static {
    fn step(&mut self, sample: &Sample) -> Result<StepOutput, StepError>;
}

impl Step for crate::AnyController {
    fn step(&mut self, sample: &Sample) -> Result<StepOutput, StepError> {
        crate::AnyController::step(self, sample)
    }
}

/// What a [`Law`] sees at tick k.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LawTick {
    pub tick: u32,
    /// t_k (s).
    pub t_s: f64,
    /// Time since the previous sample used (s): h, or a multiple of it after a loss.
    pub dt_s: f64,
    /// Joint angles from the encoders (rad).
    pub q_rad: [f64; 2],
    /// Backward difference of the angles over the previous sample used (rad/s).
    pub dq_rad_s: [f64; 2],
    /// Desired velocity qd'(t_k), eq. (21).
    pub qd_dot_rad_s: [f64; 2],
    /// Desired acceleration qd''(t_k).
    pub qd_ddot_rad_s2: [f64; 2],
    /// Integral of the velocity error up to tick k-1 (forward Euler, eqs. 14, 16, 19).
    pub z_rad: [f64; 2],
}

/// A user's velocity control law: the torque for tick k.
pub trait Law: Send + Sync + 'static {
    fn torque(&mut self, x: &LawTick) -> [f64; 2];
}

/// A [`Law`] with the bench's estimator, integral state and timing around it.
pub struct LawStep<L: Law> {
    law: L,
    counts_per_rev: Option<[i64; 2]>,
    grid: TickGrid,
    estimator: BackwardDifference<f64>,
    z: [f64; 2],
    /// (tick, error) of the newest sample used.
    last: Option<(u32, [f64; 2])>,
    seq: u32,
}

impl<L: Law> LawStep<L> {
    pub fn new(law: L, s: &Scenario) -> Self {
        let counts = s.sensor.encoder_counts;
        LawStep {
            law,
            counts_per_rev: (counts != [0, 0]).then_some(counts),
            grid: s.timing.grid(),
            estimator: BackwardDifference::new(),
            z: [0.0; 2],
            last: None,
            seq: 0,
        }
    }
}

impl<L: Law> Step for LawStep<L> {
    fn step(&mut self, s: &Sample) -> Result<StepOutput, StepError> {
        check_fresh(self.last.map(|(t, _)| t), s.tick)?;
        let q = position_rad(self.counts_per_rev, s)?;
        let h_s = self.grid.period_s();
        let dq = self.estimator.update(s.tick, Vector2::from(q), h_s);
        let dt_s = self.last.map_or(h_s, |(j, _)| h_s * f64::from(s.tick - j));
        if let Some((_, e_j)) = self.last {
            self.z = [0, 1].map(|i| self.z[i] + e_j[i] * dt_s);
        }
        let t_s = self.grid.t_ns(s.tick) as f64 / NS_PER_S;
        let (qd, qdd) = (desired_velocity(t_s), desired_acceleration(t_s));
        let x = LawTick {
            tick: s.tick,
            t_s,
            dt_s,
            q_rad: q,
            dq_rad_s: [dq[0], dq[1]],
            qd_dot_rad_s: [qd[0], qd[1]],
            qd_ddot_rad_s2: [qdd[0], qdd[1]],
            z_rad: self.z,
        };
        let tau_nm = self.law.torque(&x);
        let e = [qd[0] - dq[0], qd[1] - dq[1]];
        self.last = Some((s.tick, e));
        let command = Command { seq: self.seq, tick: s.tick, tau_nm };
        self.seq = self.seq.wrapping_add(1);
        let trace = ControllerTrace {
            tick: s.tick,
            dq_measured_rad_s: x.dq_rad_s,
            qd_dot_rad_s: x.qd_dot_rad_s,
            error_rad_s: e,
            z_rad: self.z,
            tau_nm,
            compute_ns: 0,
            rejected: 0,
        };
        Ok(StepOutput { command, trace: Some(trace) })
    }
}
