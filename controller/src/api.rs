//! The public API for a controller of one's own: write a [`ControlLaw`] (what torque for what
//! the controller sees at tick k) and [`crate::process::serve_law`] puts it in the
//! loop of a bench, with the bench's timing semantics (docs/timing.md): fresh samples
//! in tick order, stale ones skipped, the velocity by backward difference of the
//! encoder angles (or the exact one when the scenario asks), the integral state by forward Euler (the torque at tick k uses the
//! errors up to tick k-1).
//!
//! Lower level, [`Step`] is what the serve loop calls: sample in, command and trace
//! out. The bench's own controller ([`crate::AnyController`]) is a [`Step`].

use crate::estimator::BackwardDifference;
use crate::step::{StepError, StepOutput, check_fresh, position_rad};
use hil_common::joints::Joints;
use hil_common::scenario::Scenario;
use hil_common::time::{NS_PER_S, TickGrid};
use hil_common::trajectory::{Motion, desired_acceleration, desired_velocity};
use hil_common::wire::{Command, ControllerTrace, Sample};
use nalgebra::RealField;

/// One step of a controller: sample k in, command k (and its trace) out.
pub trait Step: Send + Sync + 'static {
    fn step(&mut self, sample: &Sample) -> Result<StepOutput, StepError>;

    /// Once the controller's session is open, before its token tells the plant it is
    /// there: a step that hears more of the bench than the samples subscribes here (the
    /// ROS 2 bridge hears the plant's efforts). Nothing by default.
    #[cfg(feature = "zenoh")]
    fn join(&mut self, _session: &zenoh::Session, _keys: &hil_common::keys::BenchKeys) -> anyhow::Result<()> {
        Ok(())
    }
}

/// What a law sees at tick k, one value per joint of the bench's arm (joint 1 first; two
/// for the paper's arm), in the law's arithmetic `T`: f64 for a [`ControlLaw`]; the
/// paper's laws also run in f32 (`controller.arith`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LawTick<T = f64> {
    pub tick: u32,
    /// t_k (s).
    pub t_s: f64,
    /// Time since the previous sample used (s): h, or a multiple of it after a loss.
    pub dt_s: f64,
    /// Joint angles from the encoders (rad).
    pub q_rad: Joints<T>,
    /// Backward difference of the angles over the previous sample used (rad/s).
    pub dq_rad_s: Joints<T>,
    /// Desired velocity qd'(t_k) (eq. 21 on the paper's arm).
    pub qd_dot_rad_s: Joints<T>,
    /// Desired acceleration qd''(t_k).
    pub qd_ddot_rad_s2: Joints<T>,
    /// Integral of the velocity error up to tick k-1 (forward Euler, eqs. 14, 16, 19).
    pub z_rad: Joints<T>,
}

/// A user's velocity control law: the torque for tick k, one value per joint (a
/// torque of another length is refused by the plant, and the arm goes to its safe
/// state).
pub trait ControlLaw: Send + Sync + 'static {
    fn torque(&mut self, x: &LawTick) -> Joints<f64>;
}

/// A law in arithmetic `T`: every [`ControlLaw`] (f64), and the paper's laws in the
/// scenario's arithmetic ([`crate::control::PaperLaw`]).
pub trait TorqueLaw<T>: Send + Sync + 'static {
    fn torque(&mut self, x: &LawTick<T>) -> Joints<T>;
}

impl<L: ControlLaw> TorqueLaw<f64> for L {
    fn torque(&mut self, x: &LawTick) -> Joints<f64> {
        ControlLaw::torque(self, x)
    }
}

/// The arithmetic a law can run in: f64, or the paper's DSP's f32.
pub trait Real: RealField + Copy + Default {}
impl<T: RealField + Copy + Default> Real for T {}

/// A law with the bench's estimator, integral state and timing around it, in arithmetic
/// `T` (every value the law sees, and the estimator and z, in `T`): the bench's own
/// controller of every arm, and a [`ControlLaw`] of one's own ([`LawStep::new`]).
#[derive(Clone)]
pub struct LawStep<L, T: Real = f64> {
    law: L,
    joints: usize,
    counts_per_rev: Option<Joints<i64>>,
    grid: TickGrid,
    motion: Motion,
    estimator: BackwardDifference<T>,
    /// The scenario asks for the exact velocity (`controller.velocity = "exact"`).
    exact_velocity: bool,
    z: Joints<T>,
    /// (tick, error) of the newest sample used.
    last: Option<(u32, Joints<T>)>,
    seq: u32,
}

impl<L: ControlLaw> LawStep<L> {
    /// A [`ControlLaw`] of one's own for scenario `s`.
    pub fn new(law: L, s: &Scenario) -> Self {
        Self::in_arith(law, s)
    }
}

/// `x` in arithmetic `T`.
fn arith<T: Real>(x: f64) -> T {
    nalgebra::convert(x)
}

/// `v` back in f64 (NaN where it does not convert).
fn to_f64<T: Real>(v: &Joints<T>) -> Joints<f64> {
    v.map(|x| nalgebra::try_convert::<T, f64>(x).unwrap_or(f64::NAN))
}

/// qd'(t) and qd''(t) in arithmetic `T`: eq. (21) computed in it, another motion in f64.
fn desired<T: Real>(motion: &Motion, t_s: f64) -> (Joints<T>, Joints<T>) {
    match motion {
        Motion::Eq21 => {
            let t: T = arith(t_s);
            (desired_velocity(t).into(), desired_acceleration(t).into())
        }
        m => {
            let (v, a) = m.velocity_and_acceleration(t_s);
            (v.map(arith), a.map(arith))
        }
    }
}

impl<L: TorqueLaw<T>, T: Real> LawStep<L, T> {
    /// `law` in arithmetic `T` for scenario `s`.
    pub fn in_arith(law: L, s: &Scenario) -> Self {
        let joints = s.joints();
        LawStep {
            law,
            joints,
            counts_per_rev: s.sensor.quantized(),
            grid: s.timing.grid(),
            motion: s.desired(),
            estimator: BackwardDifference::new(),
            exact_velocity: s.controller.velocity == hil_common::scenario::VelocitySource::Exact,
            z: Joints::splat(joints, T::zero()).unwrap_or_default(),
            last: None,
            seq: 0,
        }
    }

    pub fn law(&self) -> &L {
        &self.law
    }
}

impl<L: TorqueLaw<T>, T: Real> Step for LawStep<L, T> {
    fn step(&mut self, s: &Sample) -> Result<StepOutput, StepError> {
        check_fresh(self.last.map(|(t, _)| t), s.tick)?;
        let q = position_rad(self.counts_per_rev, self.joints, s)?.map(arith::<T>);
        let h_s = self.grid.period_s();
        let h: T = arith(h_s);
        let dq_est = self.estimator.update(s.tick, q, h);
        let dq = match (self.exact_velocity, &s.exact) {
            (false, _) => dq_est,
            (true, Some(e)) => e.dq_rad_s.map(arith),
            (true, None) => return Err(StepError::MissingExact(s.tick)),
        };
        let dt_s = self.last.map_or(h_s, |(j, _)| h_s * f64::from(s.tick - j));
        // forward Euler: z_k = z_j + (k - j) h e_j
        if let Some((j, e_j)) = self.last {
            let dt: T = h * arith(f64::from(s.tick - j));
            self.z = self.z.zip_map(&e_j, |z, e| z + e * dt);
        }
        let t_s = self.grid.t_ns(s.tick) as f64 / NS_PER_S;
        let (qd, qdd) = desired::<T>(&self.motion, t_s);
        let x = LawTick {
            tick: s.tick,
            t_s,
            dt_s,
            q_rad: q,
            dq_rad_s: dq,
            qd_dot_rad_s: qd,
            qd_ddot_rad_s2: qdd,
            z_rad: self.z,
        };
        let tau_nm = to_f64(&self.law.torque(&x));
        let e = qd.zip_map(&dq, |a, b| a - b);
        self.last = Some((s.tick, e));
        let command = Command { seq: self.seq, tick: s.tick, tau_nm };
        self.seq = self.seq.wrapping_add(1);
        let trace = ControllerTrace {
            tick: s.tick,
            dq_measured_rad_s: to_f64(&dq),
            qd_dot_rad_s: to_f64(&qd),
            error_rad_s: to_f64(&e),
            z_rad: to_f64(&self.z),
            tau_nm,
            compute_ns: 0,
            rejected: 0,
        };
        Ok(StepOutput { command, trace: Some(trace) })
    }
}
