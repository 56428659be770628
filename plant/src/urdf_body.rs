//! A URDF arm's body for the board: eq. (7) for n joints, M(q) q'' + C(q, q') q' + g(q)
//! + B q' = tau, with M by CRBA and C q' + g by RNEA ([`hil_common::robot`]), B the
//! joints' `<dynamics damping>`; Coulomb friction solved per substep as for the paper's
//! arm ([`crate::friction`]); fixed-step RK4.

use crate::friction::Coulomb;
use hil_common::joints::Joints;
use hil_common::robot::SerialArm;
use nalgebra::{DMatrix, DVector};

/// Joint positions and velocities of an n-joint arm.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct JointState {
    pub q_rad: Joints<f64>,
    pub dq_rad_s: Joints<f64>,
}

impl JointState {
    pub fn is_finite(&self) -> bool {
        self.q_rad.iter().chain(self.dq_rad_s.iter()).all(|x| x.is_finite())
    }
}

/// The arm and its viscous friction.
#[derive(Debug, Clone)]
pub struct UrdfBody {
    pub arm: SerialArm,
    damping_nms: Vec<f64>,
}

impl UrdfBody {
    pub fn new(arm: SerialArm) -> Self {
        let damping_nms = arm.joints.iter().map(|j| j.damping_nms).collect();
        UrdfBody { arm, damping_nms }
    }

    /// M(q)^-1 (None if not positive definite) and tau - C q' - B q' - g.
    fn inverse_inertia_and_rhs(&self, q: &[f64], dq: &[f64], tau: &[f64]) -> Option<(DMatrix<f64>, DVector<f64>)> {
        let (m, bias) = self.arm.mass_and_bias(q, dq).ok()?;
        let rhs = DVector::from_iterator(q.len(), (0..q.len()).map(|i| tau[i] - bias[i] - self.damping_nms[i] * dq[i]));
        Some((m.cholesky()?.inverse(), rhs))
    }

    /// q'' of eq. (7) for torque `tau` (NaN where M(q) is singular: the board diverges).
    fn accel(&self, q: &[f64], dq: &[f64], tau: &[f64]) -> DVector<f64> {
        let eff: Vec<f64> = (0..q.len()).map(|i| tau[i] - self.damping_nms[i] * dq[i]).collect();
        match self.arm.forward_dynamics(q, dq, &eff) {
            Ok(a) => DVector::from_vec(a),
            Err(_) => DVector::from_element(q.len(), f64::NAN),
        }
    }

    /// One substep of `dt_s` under the motors' torque `tau_nm` with Coulomb friction:
    /// the next state (None: M(q) singular).
    pub fn substep(&self, x: &JointState, tau_nm: &Joints<f64>, coulomb: &Coulomb, dt_s: f64) -> Option<JointState> {
        let n = x.q_rad.len();
        let (q, v) = (DVector::from_column_slice(&x.q_rad), DVector::from_column_slice(&x.dq_rad_s));
        let (tau, stuck, a1) = if coulomb.is_off() {
            let tau = DVector::from_column_slice(tau_nm);
            let a1 = self.accel(&x.q_rad, &x.dq_rad_s, tau.as_slice());
            (tau, Joints::splat(n, false).unwrap_or_default(), a1)
        } else {
            let (m_inv, free) = self.inverse_inertia_and_rhs(&x.q_rad, &x.dq_rad_s, tau_nm)?;
            let fr = coulomb.solve_n(&m_inv, &free, &x.dq_rad_s, dt_s);
            let a1 = &m_inv * (free - &fr.f_nm);
            (DVector::from_column_slice(tau_nm) - fr.f_nm, fr.stuck, a1)
        };
        let t = tau.as_slice();
        let half = dt_s / 2.0;
        let (q2, v2) = (&q + &v * half, &v + &a1 * half);
        let a2 = self.accel(q2.as_slice(), v2.as_slice(), t);
        let (q3, v3) = (&q + &v2 * half, &v + &a2 * half);
        let a3 = self.accel(q3.as_slice(), v3.as_slice(), t);
        let (q4, v4) = (&q + &v3 * dt_s, &v + &a3 * dt_s);
        let a4 = self.accel(q4.as_slice(), v4.as_slice(), t);
        let q_next = &q + (&v + &v2 * 2.0 + &v3 * 2.0 + &v4) * (dt_s / 6.0);
        let v_next = &v + (&a1 + &a2 * 2.0 + &a3 * 2.0 + &a4) * (dt_s / 6.0);
        let mut next = JointState {
            q_rad: Joints::from_slice(q_next.as_slice()).ok()?,
            dq_rad_s: Joints::from_slice(v_next.as_slice()).ok()?,
        };
        for i in 0..n {
            if stuck[i] {
                next.dq_rad_s[i] = 0.0;
            }
        }
        Some(next)
    }

    /// Kinetic energy 1/2 q'^T M(q) q' (for conservation checks without gravity).
    pub fn kinetic_energy(&self, x: &JointState) -> f64 {
        let m = self.arm.mass_matrix(&x.q_rad);
        let v = DVector::from_column_slice(&x.dq_rad_s);
        0.5 * (v.transpose() * m * &v)[0]
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::path::Path;

    fn panda() -> UrdfBody {
        let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../examples/arms/panda.urdf");
        let mut arm = SerialArm::from_urdf_file(&path, None, None).unwrap();
        arm.set_gravity(0.0);
        UrdfBody { damping_nms: vec![0.0; arm.dof()], arm }
    }

    /// Without gravity, damping, friction or torque, kinetic energy is conserved.
    #[test]
    fn energy_is_conserved_without_friction_and_torque() {
        let b = panda();
        let off =
            Coulomb { fc_nm: Joints::splat(7, 0.0).unwrap(), fs_nm: Joints::splat(7, 0.0).unwrap(), vs_rad_s: 1.0 };
        let mut x = JointState {
            q_rad: [0.1, -0.3, 0.2, -1.5, 0.4, 1.2, -0.2].into(),
            dq_rad_s: [0.5, -0.4, 0.3, 0.6, -0.8, 0.7, 1.0].into(),
        };
        let e0 = b.kinetic_energy(&x);
        let tau = Joints::splat(7, 0.0).unwrap();
        for _ in 0..4000 {
            x = b.substep(&x, &tau, &off, 2.5e-4).unwrap();
        }
        let e1 = b.kinetic_energy(&x);
        assert!((e1 - e0).abs() < 1e-6 * e0, "{e0} -> {e1}");
    }

    /// A torque below a joint's Coulomb level leaves the arm at rest (gravity off).
    #[test]
    fn friction_holds_a_small_torque() {
        let b = panda();
        let fc = Joints::splat(7, 1.0).unwrap();
        let c = Coulomb { fc_nm: fc, fs_nm: fc, vs_rad_s: 1.0 };
        let mut x = JointState { q_rad: Joints::splat(7, 0.0).unwrap(), dq_rad_s: Joints::splat(7, 0.0).unwrap() };
        let tau: Joints<f64> = [0.9, -0.5, 0.3, 0.8, -0.9, 0.2, 0.1].into();
        for _ in 0..400 {
            x = b.substep(&x, &tau, &c, 2.5e-4).unwrap();
        }
        assert!(x.dq_rad_s.iter().all(|v| *v == 0.0), "{:?}", x.dq_rad_s);
        let tau_big: Joints<f64> = [3.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0].into();
        for _ in 0..40 {
            x = b.substep(&x, &tau_big, &c, 2.5e-4).unwrap();
        }
        assert!(x.dq_rad_s[0] > 0.0, "{:?}", x.dq_rad_s);
    }
}
