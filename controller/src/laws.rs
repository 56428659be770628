//! The three velocity control laws of section 3, generic over f32 and f64.
//!
//! Viscous friction is compensated as section 2's footnote says: B is added to C,
//! written C' = C + B below.

use hil_common::arm::ArmModel;
use hil_common::scenario::{Gains, Law};
use nalgebra::{Matrix2, RealField, Vector2};

/// A law with its diagonal gains in arithmetic `T`.
#[derive(Debug, Clone, Copy)]
pub struct LawParams<T: RealField + Copy> {
    pub law: Law,
    pub kv: Matrix2<T>,
    pub ki: Matrix2<T>,
    /// Lambda = Kv^-1 Ki (eq. 15); diag(15.81, 66.67) 1/s with the gains (25)-(26).
    pub lambda: Matrix2<T>,
}

impl<T: RealField + Copy> LawParams<T> {
    pub fn new(law: Law, g: &Gains) -> Self {
        let v = |a: &[f64]| Vector2::new(nalgebra::convert::<f64, T>(a[0]), nalgebra::convert::<f64, T>(a[1]));
        let (kv, ki) = (v(&g.kv), v(&g.ki));
        LawParams {
            law,
            kv: Matrix2::from_diagonal(&kv),
            ki: Matrix2::from_diagonal(&ki),
            lambda: Matrix2::from_diagonal(&ki.component_div(&kv)),
        }
    }
}

/// What a law sees at tick k.
#[derive(Debug, Clone, Copy)]
pub struct LawInput<T: RealField + Copy> {
    pub q: Vector2<T>,
    /// Joint velocity as measured (estimated) by the controller.
    pub dq: Vector2<T>,
    /// Desired velocity qd'(t_k), eq. (21).
    pub qd_dot: Vector2<T>,
    /// Desired acceleration qd''(t_k).
    pub qd_ddot: Vector2<T>,
    /// Integral of the velocity error, z' = qd' - q' (eqs. 14, 16, 19).
    pub z: Vector2<T>,
}

/// The torque of `p.law` for input `x` on the controller's model `m`.
pub fn torque<T: RealField + Copy>(p: &LawParams<T>, m: &ArmModel<T>, x: &LawInput<T>) -> Vector2<T> {
    let e = x.qd_dot - x.dq;
    let mm = m.inertia(&x.q);
    let cc = m.coriolis_with_viscous(&x.q, &x.dq);
    let g = m.gravity(&x.q);
    match p.law {
        // eq. (13): tau = M(q)[qd'' + Kv e + Ki z] + C(q, q') q' + g(q)
        Law::InverseDynamics => mm * (x.qd_ddot + p.kv * e + p.ki * x.z) + cc * x.dq + g,
        // eq. (15): tau = M(q)[qd'' + L e] + C(q, q')[qd' + L z] + g(q) + Kv e + Ki z
        Law::PdCompensation => {
            mm * (x.qd_ddot + p.lambda * e) + cc * (x.qd_dot + p.lambda * x.z) + g + p.kv * e + p.ki * x.z
        }
        // eq. (18): tau = M(q) qd'' + C(q, q') qd' + g(q) + Kv e + Ki z
        Law::PdPlus => mm * x.qd_ddot + cc * x.qd_dot + g + p.kv * e + p.ki * x.z,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use hil_common::arm::ArmParams;

    /// With e = 0, z = 0 every law is the inverse dynamics of the desired motion.
    #[test]
    fn on_the_desired_motion_all_laws_agree() {
        let m = ArmModel::<f64>::new(&ArmParams::PAPER);
        let x = LawInput {
            q: Vector2::new(0.4, -0.9),
            dq: Vector2::new(1.5, -2.0),
            qd_dot: Vector2::new(1.5, -2.0),
            qd_ddot: Vector2::new(3.0, 7.0),
            z: Vector2::zeros(),
        };
        let taus: Vec<_> = Law::ALL.iter().map(|l| torque(&LawParams::new(*l, &l.paper_gains()), &m, &x)).collect();
        for t in &taus[1..] {
            assert!((t - taus[0]).norm() < 1e-9, "{taus:?}");
        }
    }

    /// Lambda = Kv^-1 Ki = diag(15.81, 66.66) for gains (25)-(26) (section 4.3).
    #[test]
    fn lambda_matches_section_4_3() {
        let p = LawParams::<f64>::new(Law::PdCompensation, &Law::PdCompensation.paper_gains());
        assert!((p.lambda[(0, 0)] - 15.81).abs() < 0.01 && (p.lambda[(1, 1)] - 66.66).abs() < 0.01);
    }

    /// DC-motor reduction (10)-(12): with M = J, C = F (constant), g = 0 each law is a
    /// PI velocity regulator with damping compensation and acceleration feedforward,
    /// v = kv e + ki z + F w + J qd'' (eq. 4 with w = q', eq. 6 with w = qd'), and the
    /// gains of section 3: inverse dynamics kv = J Kv, ki = J Ki (form 4); PD with
    /// compensation kv = J L + Kv, ki = F L + Ki (form 6); PD+ kv = Kv, ki = Ki (form 6).
    #[test]
    fn dc_motor_reduction_gives_the_stated_pi_gains() {
        // joint 1 alone: l1 = lc1 = lc2 = m2 = 0 make C = 0 and g = 0, M11 = J constant
        let p = ArmParams { l1_m: 0.0, lc1_m: 0.0, lc2_m: 0.0, m2_kg: 0.0, ..ArmParams::PAPER };
        let m = ArmModel::<f64>::new(&p);
        assert_eq!(m.coriolis(&Vector2::new(0.3, 0.2), &Vector2::new(1.0, 2.0)), Matrix2::zeros());
        assert_eq!(m.gravity(&Vector2::new(0.3, 0.2)), Vector2::zeros());
        let j = m.inertia(&Vector2::new(0.3, 0.2))[(0, 0)];
        let f = p.b1_nms;
        for law in Law::ALL {
            let lp = LawParams::<f64>::new(law, &law.paper_gains());
            let (kv, ki, lam) = (lp.kv[(0, 0)], lp.ki[(0, 0)], lp.lambda[(0, 0)]);
            let (kv_pi, ki_pi, damping_on_desired) = match law {
                Law::InverseDynamics => (j * kv, j * ki, false),
                Law::PdCompensation => (j * lam + kv, f * lam + ki, true),
                Law::PdPlus => (kv, ki, true),
            };
            for (e, z, dq, qdd) in [(0.3, -0.2, 0.7, 2.0), (-1.1, 0.05, -3.0, -0.5), (0.0, 1.0, 0.0, 0.0)] {
                let x = LawInput {
                    q: Vector2::new(0.3, 0.2),
                    dq: Vector2::new(dq, 0.0),
                    qd_dot: Vector2::new(dq + e, 0.0),
                    qd_ddot: Vector2::new(qdd, 0.0),
                    z: Vector2::new(z, 0.0),
                };
                let w = if damping_on_desired { dq + e } else { dq };
                let pi_part = torque(&lp, &m, &x)[0] - f * w - j * qdd;
                let expected = kv_pi * e + ki_pi * z;
                assert!((pi_part - expected).abs() < 1e-9 * (1.0 + expected.abs()), "{law:?}: {pi_part} vs {expected}");
            }
        }
    }
}
