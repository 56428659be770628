//! The bench's controller of one arm: sample k in, command k out, by [`LawStep`] (the
//! estimator, the integral state z, the timing) around the scenario's law.
//!
//! Inputs: sensor samples. State: the velocity estimator, the integral state z and the
//! previous error. Outputs: the command and a trace of what the controller saw.
//!
//! z integrates by forward Euler (eqs. 14, 16, 19): the torque at tick k uses the errors
//! up to tick k-1, z_k = z_j + (k - j) h e_j over the previous sample j. A sample older
//! than (or as old as) the newest one used is stale: the controller keeps what it had.
//! The paper's arm's laws run in the scenario's arithmetic (`controller.arith`: f64 or
//! the DSP's f32), a URDF arm's in f64.

use crate::api::{LawStep, LawTick, Real, TorqueLaw};
use crate::arm_laws::{ArmGains, ArmLawInput, arm_torque};
use crate::laws::{LawInput, LawParams, torque};
use crate::step::{StepError, StepOutput};
use hil_common::arm::ArmModel;
use hil_common::joints::Joints;
use hil_common::robot::SerialArm;
use hil_common::scenario::{Arith, Law, Scenario};
use hil_common::wire::Sample;

/// The three laws on the paper's arm (section 3's closed forms, [`torque`]), on the
/// controller's model of it (the plant's, scaled by the model error), in arithmetic `T`.
#[derive(Debug, Clone)]
pub struct PaperLaw<T: Real> {
    pub law: LawParams<T>,
    pub model: ArmModel<T>,
}

impl<T: Real> PaperLaw<T> {
    pub fn of(s: &Scenario) -> Self {
        PaperLaw {
            law: LawParams::new(s.controller.law, &s.gains()),
            model: ArmModel::new(&s.arm.params.scaled_by(&s.controller.model_error)),
        }
    }
}

impl<T: Real> TorqueLaw<T> for PaperLaw<T> {
    fn torque(&mut self, x: &LawTick<T>) -> Joints<T> {
        let input = LawInput {
            q: x.q_rad.to_vector2(),
            dq: x.dq_rad_s.to_vector2(),
            qd_dot: x.qd_dot_rad_s.to_vector2(),
            qd_ddot: x.qd_ddot_rad_s2.to_vector2(),
            z: x.z_rad.to_vector2(),
        };
        torque(&self.law, &self.model, &input).into()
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

/// The bench's controller of the scenario's arm, in the scenario's arithmetic.
#[derive(Clone)]
pub enum AnyController {
    F64(LawStep<PaperLaw<f64>, f64>),
    F32(LawStep<PaperLaw<f32>, f32>),
    /// A URDF arm's: the n-joint laws.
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
            AnyController::F64(c) => c.law().fmt(f),
            AnyController::F32(c) => c.law().fmt(f),
            AnyController::Urdf(c) => c.law().fmt(f),
        }
    }
}

impl AnyController {
    /// The controller of scenario `s`, for its arm (a URDF arm is the one parsed when
    /// the scenario was resolved).
    pub fn from_scenario(s: &Scenario) -> Result<Self, hil_common::scenario::ScenarioError> {
        Ok(match (s.arm.serial_arm()?, s.controller.arith) {
            (None, Arith::F64) => AnyController::F64(LawStep::in_arith(PaperLaw::of(s), s)),
            (None, Arith::F32) => AnyController::F32(LawStep::in_arith(PaperLaw::of(s), s)),
            (Some(arm), _) => {
                let g = s.gains();
                let law = UrdfLaw { law: s.controller.law, gains: ArmGains { kv: g.kv, ki: g.ki }, arm };
                AnyController::Urdf(Box::new(LawStep::new(law, s)))
            }
        })
    }

    pub fn step(&mut self, s: &Sample) -> Result<StepOutput, StepError> {
        use crate::api::Step;
        match self {
            AnyController::F64(c) => c.step(s),
            AnyController::F32(c) => c.step(s),
            AnyController::Urdf(c) => c.as_mut().step(s),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use hil_common::scenario::VelocitySource;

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
