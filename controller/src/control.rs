//! The controller of one arm: sample k in, command k out.
//!
//! Inputs: sensor samples. State: the velocity estimator, the integral state z and the
//! previous error. Outputs: the command and a trace of what the controller saw.
//!
//! z integrates by forward Euler (eqs. 14, 16, 19): the torque at tick k uses the errors
//! up to tick k-1, z_k = z_j + (k - j) h e_j over the previous sample j. A sample older
//! than (or as old as) the newest one used is stale: the controller keeps what it had.

use crate::api::{LawStep, LawTick};
use crate::arm_laws::{ArmGains, ArmLawInput, arm_torque};
use crate::estimator::BackwardDifference;
use crate::laws::{LawInput, LawParams, torque};
use crate::step::{StepError, StepOutput, check_fresh, position_rad};
use hil_common::arm::{ArmModel, ArmParams};
use hil_common::joints::Joints;
use hil_common::robot::SerialArm;
use hil_common::scenario::{Arith, Gains, Law, Scenario, VelocitySource};
use hil_common::time::{NS_PER_S, TickGrid};
use hil_common::trajectory::{Motion, desired_acceleration, desired_velocity};
use hil_common::wire::{Command, ControllerTrace, Sample};
use nalgebra::{RealField, Vector2};

/// Everything the controller needs from the scenario.
#[derive(Debug, Clone)]
pub struct ControllerConfig {
    pub law: Law,
    pub gains: Gains,
    pub velocity: VelocitySource,
    pub arith: Arith,
    /// None: positions come exact in the sample (no quantization).
    pub encoder_counts: Option<Joints<i64>>,
    /// The controller's model of the paper's arm (the plant's, scaled by the model error).
    pub model: ArmParams,
    /// A URDF arm's model (the plant's); None: the paper's arm.
    pub urdf_arm: Option<SerialArm>,
    pub grid: TickGrid,
    pub motion: Motion,
}

impl ControllerConfig {
    /// The controller of scenario `s` (a URDF arm's file is read: it can fail).
    pub fn from_scenario(s: &Scenario) -> Result<Self, hil_common::scenario::ScenarioError> {
        Ok(ControllerConfig {
            law: s.controller.law,
            gains: s.gains(),
            velocity: s.controller.velocity,
            arith: s.controller.arith,
            encoder_counts: s.sensor.quantized(),
            model: s.arm.params.scaled_by(&s.controller.model_error),
            urdf_arm: s.arm.serial_arm()?,
            grid: s.timing.grid(),
            motion: s.desired(),
        })
    }
}

/// The controller in arithmetic `T`.
#[derive(Debug, Clone)]
pub struct Controller<T: RealField + Copy> {
    cfg: ControllerConfig,
    model: ArmModel<T>,
    law: LawParams<T>,
    estimator: BackwardDifference<T>,
    z: Vector2<T>,
    /// (tick, error) of the newest sample used.
    last: Option<(u32, Vector2<T>)>,
    seq: u32,
}

fn to_f64<T: RealField + Copy>(v: &Vector2<T>) -> Joints<f64> {
    [0, 1].map(|i| nalgebra::try_convert::<T, f64>(v[i]).unwrap_or(f64::NAN)).into()
}

impl<T: RealField + Copy> Controller<T> {
    pub fn new(cfg: ControllerConfig) -> Self {
        Controller {
            model: ArmModel::new(&cfg.model),
            law: LawParams::new(cfg.law, &cfg.gains),
            estimator: BackwardDifference::new(),
            z: Vector2::zeros(),
            last: None,
            seq: 0,
            cfg,
        }
    }

    /// Sample k in, command k out.
    pub fn step(&mut self, s: &Sample) -> Result<StepOutput, StepError> {
        check_fresh(self.last.map(|(t, _)| t), s.tick)?;
        let c = |x: f64| -> T { nalgebra::convert(x) };
        let h_s: T = c(self.cfg.grid.period_s());
        let q_rad = position_rad(self.cfg.encoder_counts, 2, s)?;
        let q: Vector2<T> = Vector2::new(c(q_rad[0]), c(q_rad[1]));
        let dq_est = self.estimator.update(s.tick, q, h_s);
        let dq = match (self.cfg.velocity, &s.exact) {
            (VelocitySource::BackwardDifference, _) => dq_est,
            (VelocitySource::Exact, Some(e)) => Vector2::new(c(e.dq_rad_s[0]), c(e.dq_rad_s[1])),
            (VelocitySource::Exact, None) => return Err(StepError::MissingExact(s.tick)),
        };
        // forward Euler: z_k = z_j + (k - j) h e_j
        if let Some((j, e_j)) = self.last {
            self.z += e_j * (h_s * c(f64::from(s.tick - j)));
        }
        let t_s = self.cfg.grid.t_ns(s.tick) as f64 / NS_PER_S;
        let t: T = c(t_s);
        // eq. (21) in the controller's arithmetic; another motion in f64
        let (qd_dot, qd_ddot) = match self.cfg.motion {
            Motion::Eq21 => (desired_velocity(t), desired_acceleration(t)),
            m => {
                let (v, a) = m.velocity_and_acceleration(t_s);
                (Vector2::new(c(v[0]), c(v[1])), Vector2::new(c(a[0]), c(a[1])))
            }
        };
        let x = LawInput { q, dq, qd_dot, qd_ddot, z: self.z };
        let tau = torque(&self.law, &self.model, &x);
        let e = qd_dot - dq;
        self.last = Some((s.tick, e));
        let tau_nm = to_f64(&tau);
        let command = Command { seq: self.seq, tick: s.tick, tau_nm };
        self.seq = self.seq.wrapping_add(1);
        let trace = ControllerTrace {
            tick: s.tick,
            dq_measured_rad_s: to_f64(&dq),
            qd_dot_rad_s: to_f64(&qd_dot),
            error_rad_s: to_f64(&e),
            z_rad: to_f64(&self.z),
            tau_nm,
            compute_ns: 0,
            rejected: 0,
        };
        Ok(StepOutput { command, trace: Some(trace) })
    }
}

/// The three laws on a URDF arm's model, in f64 ([`arm_torque`]), as a [`crate::ControlLaw`].
#[derive(Debug, Clone)]
pub struct UrdfLaw {
    pub law: Law,
    pub gains: ArmGains,
    pub arm: SerialArm,
}

impl crate::api::ControlLaw for UrdfLaw {
    fn torque(&mut self, x: &LawTick) -> Joints<f64> {
        let input = ArmLawInput {
            q_rad: &x.q_rad,
            dq_rad_s: &x.dq_rad_s,
            qd_dot_rad_s: &x.qd_dot_rad_s,
            qd_ddot_rad_s2: &x.qd_ddot_rad_s2,
            z_rad: &x.z_rad,
        };
        // the lengths are the arm's (the step checks the sample's): a failure here is
        // a torque the plant refuses (NaN), never a wrong one
        match arm_torque(self.law, &self.gains, &self.arm, &input) {
            Ok(tau) => tau,
            Err(_) => x.q_rad.map(|_| f64::NAN),
        }
    }
}

/// A controller in the scenario's arithmetic, for the scenario's arm.
#[derive(Clone)]
pub enum AnyController {
    F64(Controller<f64>),
    F32(Controller<f32>),
    /// A URDF arm's: the n-joint laws with the bench's estimator and integral state.
    Urdf(Box<LawStep<UrdfLaw>>),
}

impl crate::api::Step for AnyController {
    fn step(&mut self, sample: &Sample) -> Result<StepOutput, StepError> {
        AnyController::step(self, sample)
    }
}

impl std::fmt::Debug for AnyController {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            AnyController::F64(c) => c.fmt(f),
            AnyController::F32(c) => c.fmt(f),
            AnyController::Urdf(c) => c.law().fmt(f),
        }
    }
}

impl AnyController {
    /// The controller of the paper's arm (`cfg.urdf_arm` None) in its arithmetic.
    pub fn new(cfg: ControllerConfig) -> Self {
        match cfg.arith {
            Arith::F64 => AnyController::F64(Controller::new(cfg)),
            Arith::F32 => AnyController::F32(Controller::new(cfg)),
        }
    }

    /// The controller of scenario `s`, for its arm.
    pub fn from_scenario(s: &Scenario) -> Result<Self, hil_common::scenario::ScenarioError> {
        let cfg = ControllerConfig::from_scenario(s)?;
        Ok(match cfg.urdf_arm {
            None => Self::new(cfg),
            Some(arm) => {
                let gains = ArmGains { kv: cfg.gains.kv, ki: cfg.gains.ki };
                AnyController::Urdf(Box::new(LawStep::new(UrdfLaw { law: cfg.law, gains, arm }, s)))
            }
        })
    }

    pub fn step(&mut self, s: &Sample) -> Result<StepOutput, StepError> {
        match self {
            AnyController::F64(c) => c.step(s),
            AnyController::F32(c) => c.step(s),
            AnyController::Urdf(c) => crate::api::Step::step(c.as_mut(), s),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sample(tick: u32, counts: [i32; 2]) -> Sample {
        Sample { seq: tick, tick, counts: counts.into(), exact: None }
    }

    fn controller(s: &Scenario) -> AnyController {
        AnyController::from_scenario(s).unwrap()
    }

    #[test]
    fn integral_uses_errors_up_to_the_previous_tick() {
        let mut c = controller(&Scenario::default());
        let out0 = c.step(&sample(0, [0, 0])).unwrap();
        assert_eq!(out0.trace.unwrap().z_rad, [0.0, 0.0]);
        let out1 = c.step(&sample(1, [0, 0])).unwrap();
        // z_1 = h e_0, e_0 = qd'(0) - 0 = 0; z_2 = z_1 + h e_1
        assert_eq!(out1.trace.unwrap().z_rad, [0.0, 0.0]);
        let out2 = c.step(&sample(2, [0, 0])).unwrap();
        let h = 0.0025;
        for i in 0..2 {
            assert!((out2.trace.unwrap().z_rad[i] - h * out1.trace.unwrap().error_rad_s[i]).abs() < 1e-15);
        }
    }

    #[test]
    fn stale_samples_leave_the_state_alone() {
        let mut c = controller(&Scenario::default());
        c.step(&sample(3, [10, 10])).unwrap();
        assert_eq!(c.step(&sample(3, [99, 99])), Err(StepError::Stale { tick: 3, newest: 3 }));
        assert!(matches!(c.step(&sample(1, [0, 0])), Err(StepError::Stale { .. })));
        let out = c.step(&sample(4, [10, 10])).unwrap();
        assert_eq!(out.trace.unwrap().dq_measured_rad_s, [0.0, 0.0]);
        assert_eq!(out.command.seq, 1);
    }

    #[test]
    fn exact_velocity_needs_the_exact_state() {
        let mut s = Scenario::default();
        s.controller.velocity = VelocitySource::Exact;
        let mut c = controller(&s);
        assert_eq!(c.step(&sample(0, [0, 0])), Err(StepError::MissingExact(0)));
    }
}
