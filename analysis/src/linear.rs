//! The velocity loop of one law linearised at a frozen point of eq. (21)'s trajectory.
//!
//! Inputs: the scenario (arm, gains, model error) and a frozen point (q, qd', qd'').
//! Output: [`VelocityLoop`], the 2x2 matrices of
//!
//!   dv' = A_v dv + B_v dtau           (the arm, eq. 7, at q frozen)
//!   dtau = K_dq dv_meas + K_z dz        (the law, eqs. 13, 15, 18, at the same point)
//!
//! in deviations from the desired motion (dv = q' - qd', dz = z - 0). Frozen time: M(q)
//! is that of the configuration, and the position derivatives (of g, of M along the
//! motion) are left out: the laws compensate them from the measured q, so only the
//! velocity-dependent terms the law leaves uncancelled (C(q, q') q' and B q' of the arm
//! against the law's model of them, with its model error) and the inertia mismatch stay.
//! Coulomb friction is a disturbance here, not a part of the loop ([`crate::cost`]).

use hil_common::arm::ArmModel;
use hil_common::scenario::{Law, Scenario};
use hil_common::trajectory::{desired_acceleration, desired_velocity};
use hil_controller::laws::{LawInput, LawParams, torque};
use nalgebra::{Matrix2, Vector2};

/// A configuration of the arm on the desired motion at time `t_s`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Frozen {
    pub t_s: f64,
    pub q_rad: Vector2<f64>,
    /// qd'(t)
    pub dq_rad_s: Vector2<f64>,
    /// qd''(t)
    pub ddq_rad_s2: Vector2<f64>,
}

/// Integration step of the desired position qd(t) = q(0) + int qd' (s).
const POSITION_STEP_S: f64 = 1e-3;

/// `n` frozen points evenly spread over [0, duration_s] of the desired motion from
/// `q0_rad` (the arm starts at rest and tracks qd', so q follows qd).
pub fn along_trajectory(q0_rad: [f64; 2], duration_s: f64, n: usize) -> Vec<Frozen> {
    let n = n.max(1);
    let mut out = Vec::with_capacity(n);
    let mut q = Vector2::from(q0_rad);
    let mut t = 0.0;
    for i in 0..n {
        let target = duration_s * i as f64 / (n.max(2) - 1) as f64;
        while t < target - 1e-12 {
            let dt = POSITION_STEP_S.min(target - t);
            // Simpson's rule on qd' over [t, t + dt]
            let v = |x: f64| desired_velocity::<f64>(x);
            q += (v(t) + v(t + dt / 2.0) * 4.0 + v(t + dt)) * (dt / 6.0);
            t += dt;
        }
        out.push(Frozen { t_s: t, q_rad: q, dq_rad_s: desired_velocity(t), ddq_rad_s2: desired_acceleration(t) });
    }
    out
}

/// The frozen point at configuration q2 with the arm at rest (q1 = 0, qd' = qd'' = 0).
pub fn at_rest(q2_rad: f64) -> Frozen {
    Frozen { t_s: 0.0, q_rad: Vector2::new(0.0, q2_rad), dq_rad_s: Vector2::zeros(), ddq_rad_s2: Vector2::zeros() }
}

/// The linearised velocity loop at one frozen point.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct VelocityLoop {
    pub a_v: Matrix2<f64>,
    pub b_v: Matrix2<f64>,
    /// d tau / d q'_measured
    pub k_dq: Matrix2<f64>,
    /// d tau / d z
    pub k_z: Matrix2<f64>,
}

/// Relative step of the central differences (the functions are smooth polynomials and
/// trigonometric terms of order 1: an error near 1e-10 relative).
const DIFF_STEP: f64 = 1e-6;

/// Central-difference Jacobian of `f` at `x` (columns: the two inputs).
fn jacobian(x: Vector2<f64>, f: impl Fn(Vector2<f64>) -> Vector2<f64>) -> Matrix2<f64> {
    let mut j = Matrix2::zeros();
    for i in 0..2 {
        let step = DIFF_STEP * (1.0 + x[i].abs());
        let mut e = Vector2::zeros();
        e[i] = step;
        j.set_column(i, &((f(x + e) - f(x - e)) / (2.0 * step)));
    }
    j
}

/// The loop of `law` (with its gains from the scenario when the scenario's law is
/// `law`, else the paper's) at `p`.
pub fn linearise(s: &Scenario, law: Law, p: &Frozen) -> VelocityLoop {
    let arm = ArmModel::<f64>::new(&s.arm.params);
    let model = ArmModel::<f64>::new(&s.arm.params.scaled_by(&s.controller.model_error));
    let gains = if law == s.controller.law { s.gains() } else { law.paper_gains() };
    let params = LawParams::<f64>::new(law, &gains);
    let input =
        |dq: Vector2<f64>, z: Vector2<f64>| LawInput { q: p.q_rad, dq, qd_dot: p.dq_rad_s, qd_ddot: p.ddq_rad_s2, z };
    let tau0 = torque(&params, &model, &input(p.dq_rad_s, Vector2::zeros()));
    let accel = |dq: Vector2<f64>| arm.forward_dynamics(&p.q_rad, &dq, &tau0).unwrap_or(Vector2::repeat(f64::NAN));
    VelocityLoop {
        a_v: jacobian(p.dq_rad_s, accel),
        b_v: arm.inertia(&p.q_rad).try_inverse().unwrap_or(Matrix2::repeat(f64::NAN)),
        k_dq: jacobian(p.dq_rad_s, |dq| torque(&params, &model, &input(dq, Vector2::zeros()))),
        k_z: jacobian(Vector2::zeros(), |z| torque(&params, &model, &input(p.dq_rad_s, z))),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_desired_position_integrates_the_desired_velocity() {
        let pts = along_trajectory([0.0, 0.0], 2.0, 5);
        assert_eq!(pts.len(), 5);
        assert!((pts[4].t_s - 2.0).abs() < 1e-12 && pts[0].q_rad == Vector2::zeros());
        // a finer integration of the same: trapezoid at 10 us
        let mut q = Vector2::zeros();
        for i in 0..100_000 {
            let t = f64::from(i) * 1e-5;
            q += (desired_velocity::<f64>(t) + desired_velocity::<f64>(t + 1e-5)) * 0.5e-5;
        }
        assert!((pts[2].q_rad - q).norm() < 1e-8, "{} vs {q}", pts[2].q_rad);
    }

    #[test]
    fn pd_plus_at_rest_is_the_inertia_and_the_gains() {
        // at rest C = 0: A_v = -M^-1 B, K_dq = -Kv, K_z = Ki
        let s = Scenario::default();
        let lp = linearise(&s, Law::PdPlus, &at_rest(0.7));
        let g = Law::PdPlus.paper_gains();
        let m = ArmModel::<f64>::new(&s.arm.params).inertia(&Vector2::new(0.0, 0.7));
        let b = Matrix2::from_diagonal(&Vector2::new(s.arm.params.b1_nms, s.arm.params.b2_nms));
        assert!((lp.a_v + m.try_inverse().unwrap() * b).amax() < 1e-7, "{}", lp.a_v);
        assert!((lp.k_dq + Matrix2::from_diagonal(&Vector2::new(g.kv[0], g.kv[1]))).amax() < 1e-6);
        assert!((lp.k_z - Matrix2::from_diagonal(&Vector2::new(g.ki[0], g.ki[1]))).amax() < 1e-6);
    }
}
