//! The paper's arm's body: eq. (7) in section 4's closed form,
//! M(q) q'' + C(q, q') q' + B q' + g(q) = tau, by the one RK4 ([`super::rk4`]).

use super::{FrictionStart, JointState, rk4};
use crate::friction::Coulomb;
use hil_common::arm::ArmModel;
use hil_common::joints::{JointMatrix, Joints};
use nalgebra::Vector2;

/// The paper's arm on its closed form (Table 1's parameters, or a scenario's).
#[derive(Debug, Clone)]
pub struct PaperBody {
    pub model: ArmModel<f64>,
}

impl PaperBody {
    pub fn new(model: ArmModel<f64>) -> Self {
        PaperBody { model }
    }

    /// q'' of eq. (7) (NaN where M(q) is singular: the board diverges).
    fn accel(&self, q: &Vector2<f64>, dq: &Vector2<f64>, tau: &Vector2<f64>) -> Vector2<f64> {
        self.model.forward_dynamics(q, dq, tau).unwrap_or(Vector2::new(f64::NAN, f64::NAN))
    }

    /// One substep of `dt_s` under the motors' torque `tau_nm` with Coulomb friction:
    /// the friction's solve on the closed form's M(q)^-1, then RK4 (None: M(q) singular).
    pub fn substep(&self, x: &JointState, tau_nm: &Joints<f64>, coulomb: &Coulomb, dt_s: f64) -> Option<JointState> {
        let (q, dq, tau) = (x.q_rad.to_vector2(), x.dq_rad_s.to_vector2(), tau_nm.to_vector2());
        let (m_inv, free) = self.model.inverse_inertia_and_rhs(&q, &dq, &tau)?;
        let fr = coulomb.solve(&JointMatrix::from(m_inv), free.as_slice(), &x.dq_rad_s, dt_s);
        let f_nm = fr.f_nm.to_vector2();
        let start = FrictionStart { tau_nm: tau - f_nm, stuck: fr.stuck, a1: m_inv * (free - f_nm) };
        let (q, dq) = rk4((&q, &dq), &start, dt_s, |q, v, tau| self.accel(q, v, tau));
        Some(JointState { q_rad: q.into(), dq_rad_s: dq.into() })
    }

    /// Total mechanical energy (1/2 q'^T M q' + U), for conservation checks.
    pub fn energy(&self, x: &JointState) -> f64 {
        let (q, dq) = (x.q_rad.to_vector2(), x.dq_rad_s.to_vector2());
        0.5 * (dq.transpose() * self.model.inertia(&q) * dq)[0] + self.model.potential(&q)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use hil_common::arm::ArmParams;

    fn moving() -> JointState {
        JointState { q_rad: [1.0, -0.5].into(), dq_rad_s: [2.0, -3.0].into() }
    }

    #[test]
    fn energy_is_conserved_without_friction_and_torque() {
        let b = PaperBody::new(ArmModel::new(&ArmParams { b1_nms: 0.0, b2_nms: 0.0, ..ArmParams::PAPER }));
        let mut x = moving();
        let e0 = b.energy(&x);
        for _ in 0..40_000 {
            x = b.substep(&x, &[0.0, 0.0].into(), &Coulomb::plain([0.0, 0.0]), 2.5e-4).unwrap();
        }
        let e1 = b.energy(&x);
        assert!((e1 - e0).abs() < 1e-6 * e0.abs(), "{e0} -> {e1}");
    }

    #[test]
    fn viscous_friction_dissipates() {
        let b = PaperBody::new(ArmModel::new(&ArmParams::PAPER));
        let mut x = moving();
        let e0 = b.energy(&x);
        for _ in 0..4000 {
            x = b.substep(&x, &[0.0, 0.0].into(), &Coulomb::plain([0.0, 0.0]), 2.5e-4).unwrap();
        }
        assert!(b.energy(&x) < e0 - 1.0);
    }
}
