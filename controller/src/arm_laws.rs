//! The three velocity control laws of section 3 for a serial arm of n joints (the
//! matrix forms of eqs. 13-19), on a [`SerialArm`] model from a URDF, with per-joint
//! diagonal gains.
//!
//! Inputs: the law, Kv and Ki (one value per joint), the arm's model, and what the law
//! sees at a tick (q, q', qd', qd'', z). Output: tau (N m), one value per joint.
//! Viscous friction is compensated as for the two-link arm ([`crate::laws`]): B, the
//! joints' `<dynamics damping>`, is added to C. The model's terms: inverse dynamics by
//! the RNEA, M(q) a + C(q, q') w + g(q) by [`SerialArm::mass_coriolis_gravity`] (the
//! Christoffel C of eq. 8), so that on the paper's arm each law is the two-link law
//! (tested).

use hil_common::joints::Joints;
use hil_common::robot::{RobotError, SerialArm};
use hil_common::scenario::Law;

/// Diagonal gains, one value per joint: Kv (1/s for inverse dynamics, N m s/rad for the
/// PD laws) and Ki.
#[derive(Debug, Clone, PartialEq)]
pub struct ArmGains {
    pub kv: Joints<f64>,
    pub ki: Joints<f64>,
}

/// What a law sees at tick k, one value per joint.
#[derive(Debug, Clone, Copy)]
pub struct ArmLawInput<'a> {
    pub q_rad: &'a [f64],
    /// Joint velocity as the controller measures (estimates) it.
    pub dq_rad_s: &'a [f64],
    /// Desired velocity qd'(t_k) and acceleration qd''(t_k).
    pub qd_dot_rad_s: &'a [f64],
    pub qd_ddot_rad_s2: &'a [f64],
    /// Integral of the velocity error, z' = qd' - q' (eqs. 14, 16, 19).
    pub z_rad: &'a [f64],
}

/// f(i) for each of the n joints.
fn each(n: usize, f: impl FnMut(usize) -> f64) -> Joints<f64> {
    Joints::try_from_fn(n, f).unwrap_or_default()
}

/// The torque of `law` for input `x` on the controller's model `arm`.
pub fn arm_torque(law: Law, gains: &ArmGains, arm: &SerialArm, x: &ArmLawInput) -> Result<Joints<f64>, RobotError> {
    let n = arm.dof();
    for (what, v) in [("Kv", &gains.kv), ("Ki", &gains.ki)] {
        if v.len() != n {
            return Err(RobotError::State(format!("{what}: {} gains for an arm of {n} joints", v.len())));
        }
    }
    let b = each(n, |i| arm.joints[i].damping_nms);
    let e = each(n, |i| x.qd_dot_rad_s[i] - x.dq_rad_s[i]);
    let kv_e = each(n, |i| gains.kv[i] * e[i]);
    let ki_z = each(n, |i| gains.ki[i] * x.z_rad[i]);
    Ok(match law {
        // eq. (13): tau = M(q)[qd'' + Kv e + Ki z] + C'(q, q') q' + g(q)
        Law::InverseDynamics => {
            let a = each(n, |i| x.qd_ddot_rad_s2[i] + kv_e[i] + ki_z[i]);
            let tau = arm.inverse_dynamics(x.q_rad, x.dq_rad_s, &a)?;
            each(n, |i| tau[i] + b[i] * x.dq_rad_s[i])
        }
        // eq. (15): tau = M(q)[qd'' + L e] + C'(q, q')[qd' + L z] + g(q) + Kv e + Ki z, L = Kv^-1 Ki
        Law::PdCompensation => {
            let lambda = each(n, |i| gains.ki[i] / gains.kv[i]);
            let a = each(n, |i| x.qd_ddot_rad_s2[i] + lambda[i] * e[i]);
            let w = each(n, |i| x.qd_dot_rad_s[i] + lambda[i] * x.z_rad[i]);
            let mcg = arm.mass_coriolis_gravity(x.q_rad, x.dq_rad_s, &a, &w)?;
            each(n, |i| mcg[i] + b[i] * w[i] + kv_e[i] + ki_z[i])
        }
        // eq. (18): tau = M(q) qd'' + C'(q, q') qd' + g(q) + Kv e + Ki z
        Law::PdPlus => {
            let mcg = arm.mass_coriolis_gravity(x.q_rad, x.dq_rad_s, x.qd_ddot_rad_s2, x.qd_dot_rad_s)?;
            each(n, |i| mcg[i] + b[i] * x.qd_dot_rad_s[i] + kv_e[i] + ki_z[i])
        }
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::laws::{LawInput, LawParams, torque};
    use hil_common::arm::{ArmModel, ArmParams};
    use nalgebra::Vector2;
    use std::path::Path;

    fn paper_arm() -> SerialArm {
        SerialArm::paper(None, None).unwrap()
    }

    /// On the paper's arm from its URDF, each n-joint law is the two-link law of
    /// `laws.rs` (eqs. 13, 15, 18 with the closed-form M, C, g and B of section 4).
    #[test]
    fn on_the_paper_arm_each_law_is_the_two_link_law() {
        let arm = paper_arm();
        let model = ArmModel::<f64>::new(&ArmParams::PAPER);
        let states = [
            ([0.4, -0.9], [1.5, -2.0], [1.2, -1.0], [3.0, 7.0], [0.01, -0.02]),
            ([-1.3, 2.2], [-0.5, 0.8], [0.0, 1.5], [-4.0, 0.5], [-0.2, 0.05]),
        ];
        for law in Law::ALL {
            let g = law.paper_gains();
            let gains = ArmGains { kv: g.kv, ki: g.ki };
            for (q, dq, qd, qdd, z) in states {
                let x = ArmLawInput { q_rad: &q, dq_rad_s: &dq, qd_dot_rad_s: &qd, qd_ddot_rad_s2: &qdd, z_rad: &z };
                let tau = arm_torque(law, &gains, &arm, &x).unwrap();
                let v = |a: [f64; 2]| Vector2::new(a[0], a[1]);
                let li = LawInput { q: v(q), dq: v(dq), qd_dot: v(qd), qd_ddot: v(qdd), z: v(z) };
                let expect = torque(&LawParams::new(law, &g), &model, &li);
                for k in 0..2 {
                    assert!(
                        (tau[k] - expect[k]).abs() < 1e-10 * (1.0 + expect[k].abs()),
                        "{law:?}: {tau:?} vs {expect}"
                    );
                }
            }
        }
    }

    /// On the desired motion (e = 0, z = 0) every law is the inverse dynamics of it, for
    /// a 7-joint arm too.
    #[test]
    fn on_the_desired_motion_all_laws_agree_for_seven_joints() {
        let arm = SerialArm::from_urdf_file(
            &Path::new(env!("CARGO_MANIFEST_DIR")).join("../examples/arms/panda.urdf"),
            None,
            None,
        )
        .unwrap();
        let q: Vec<f64> = (0..7).map(|k| 0.2 * k as f64 - 0.5).collect();
        let qd: Vec<f64> = (0..7).map(|k| 0.3 - 0.1 * k as f64).collect();
        let qdd: Vec<f64> = (0..7).map(|k| (k as f64).cos()).collect();
        let z = vec![0.0; 7];
        let x = ArmLawInput { q_rad: &q, dq_rad_s: &qd, qd_dot_rad_s: &qd, qd_ddot_rad_s2: &qdd, z_rad: &z };
        let gains = ArmGains { kv: Joints::splat(7, 20.0).unwrap(), ki: Joints::splat(7, 100.0).unwrap() };
        let taus: Vec<Joints<f64>> = Law::ALL.iter().map(|l| arm_torque(*l, &gains, &arm, &x).unwrap()).collect();
        for t in &taus[1..] {
            for k in 0..7 {
                assert!((t[k] - taus[0][k]).abs() < 1e-10 * (1.0 + taus[0][k].abs()), "{taus:?}");
            }
        }
        let short = ArmGains { kv: Joints::splat(6, 1.0).unwrap(), ki: Joints::splat(7, 1.0).unwrap() };
        assert!(arm_torque(Law::PdPlus, &short, &arm, &x).unwrap_err().to_string().contains("6 gains for an arm of 7"));
    }
}
