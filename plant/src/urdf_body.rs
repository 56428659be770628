//! A URDF arm's body for the board: eq. (7) for n joints,
//! M(q) q'' + C(q, q') q' + g(q) + B q' = tau, with M by CRBA and C q' + g by RNEA
//! ([`hil_common::robot`]), B the joints' `<dynamics damping>`; Coulomb friction solved per substep as for the paper's
//! arm ([`crate::friction`]); fixed-step RK4.

use crate::friction::Coulomb;
use hil_common::joints::Joints;
use hil_common::robot::SerialArm;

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
    damping_nms: Joints<f64>,
}

/// a + b s, joint by joint.
fn axpy(a: &Joints<f64>, b: &Joints<f64>, s: f64) -> Joints<f64> {
    a.zip_map(b, |a, b| a + b * s)
}

impl UrdfBody {
    /// The body of `arm` (at most [`hil_common::joints::MAX_JOINTS`] joints, as every
    /// [`SerialArm`] from a URDF).
    pub fn new(arm: SerialArm) -> Self {
        let damping_nms = Joints::try_from_fn(arm.dof(), |i| arm.joints[i].damping_nms).unwrap_or_default();
        UrdfBody { arm, damping_nms }
    }

    /// tau - B q' (the motors' torque less viscous friction).
    fn undamped(&self, dq: &Joints<f64>, tau: &Joints<f64>) -> Joints<f64> {
        Joints::from_fn_like(dq, |i| tau[i] - self.damping_nms[i] * dq[i])
    }

    /// q'' of eq. (7) for torque `tau` (NaN where M(q) is singular: the board diverges).
    fn accel(&self, q: &Joints<f64>, dq: &Joints<f64>, tau: &Joints<f64>) -> Joints<f64> {
        match self.arm.forward_dynamics(q, dq, &self.undamped(dq, tau)) {
            Ok(a) => a,
            Err(_) => dq.map(|_| f64::NAN),
        }
    }

    /// One substep of `dt_s` under the motors' torque `tau_nm` with Coulomb friction:
    /// the next state (None: M(q) singular).
    pub fn substep(&self, x: &JointState, tau_nm: &Joints<f64>, coulomb: &Coulomb, dt_s: f64) -> Option<JointState> {
        let (q, v) = (&x.q_rad, &x.dq_rad_s);
        let (tau, stuck, a1) = if coulomb.is_off() {
            (*tau_nm, v.map(|_| false), self.accel(q, v, tau_nm))
        } else {
            // M(q)^-1 and tau - C q' - B q' - g for the friction's solve, then q''
            let (m, bias) = self.arm.mass_and_bias(q, v).ok()?;
            let free = self.undamped(v, tau_nm).zip_map(&bias, |t, b| t - b);
            let m_inv = m.cholesky()?.inverse();
            let fr = coulomb.solve_n(&m_inv, &free, v, dt_s);
            let a1 = m_inv.times(&free.zip_map(&fr.f_nm, |a, f| a - f));
            (tau_nm.zip_map(&fr.f_nm, |t, f| t - f), fr.stuck, a1)
        };
        let half = dt_s / 2.0;
        let (q2, v2) = (axpy(q, v, half), axpy(v, &a1, half));
        let a2 = self.accel(&q2, &v2, &tau);
        let (q3, v3) = (axpy(q, &v2, half), axpy(v, &a2, half));
        let a3 = self.accel(&q3, &v3, &tau);
        let (q4, v4) = (axpy(q, &v3, dt_s), axpy(v, &a3, dt_s));
        let a4 = self.accel(&q4, &v4, &tau);
        let sixth = dt_s / 6.0;
        let q_next = Joints::from_fn_like(q, |i| q[i] + (v[i] + v2[i] * 2.0 + v3[i] * 2.0 + v4[i]) * sixth);
        let dq_next = Joints::from_fn_like(v, |i| {
            if stuck[i] { 0.0 } else { v[i] + (a1[i] + a2[i] * 2.0 + a3[i] * 2.0 + a4[i]) * sixth }
        });
        Some(JointState { q_rad: q_next, dq_rad_s: dq_next })
    }

    /// Kinetic energy 1/2 q'^T M(q) q' (for conservation checks without gravity).
    pub fn kinetic_energy(&self, x: &JointState) -> f64 {
        let mv = self.arm.mass_matrix(&x.q_rad).times(&x.dq_rad_s);
        0.5 * mv.iter().zip(x.dq_rad_s.iter()).map(|(a, b)| a * b).sum::<f64>()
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
        UrdfBody { damping_nms: Joints::splat(arm.dof(), 0.0).unwrap(), arm }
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
