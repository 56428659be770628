//! The two-link direct-drive arm of section 4: eq. (7) with M, C, g and Table 1.
//!
//! M(q) q'' + C(q, q') q' + g(q) + B q' = tau, with B = diag(b1, b2) the viscous
//! friction of section 4 (the footnote of section 2 adds it to C).

use nalgebra::{Matrix2, RealField, Vector2};
use serde::{Deserialize, Serialize};

/// Physical parameters of the arm. Defaults: Table 1 and section 4 of the paper.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ArmParams {
    /// Length of link 1, l1 (m). Table 1: 0.45.
    pub l1_m: f64,
    /// Length of link 2, l2 (m). Table 1: 0.45 (does not enter M, C, g).
    pub l2_m: f64,
    /// Centre of gravity of link 1, lc1 (m). Table 1: 0.091.
    pub lc1_m: f64,
    /// Centre of gravity of link 2, lc2 (m). Table 1: 0.048.
    pub lc2_m: f64,
    /// Mass of link 1, m1 (kg). Table 1: 23.90.
    pub m1_kg: f64,
    /// Mass of link 2, m2 (kg). Table 1: 3.88.
    pub m2_kg: f64,
    /// Inertia of link 1, I1 (kg m^2). Table 1: 1.27.
    pub i1_kgm2: f64,
    /// Inertia of link 2, I2 (kg m^2). Table 1: 0.09.
    pub i2_kgm2: f64,
    /// Gravity acceleration g (m/s^2). Table 1: 9.8.
    pub g_m_s2: f64,
    /// Viscous friction of joint 1, b1 (N m s/rad). Section 4: 2.288.
    pub b1_nms: f64,
    /// Viscous friction of joint 2, b2 (N m s/rad). Section 4: 0.175.
    pub b2_nms: f64,
}

impl ArmParams {
    /// Table 1 and the viscous friction of section 4.
    pub const PAPER: ArmParams = ArmParams {
        l1_m: 0.45,
        l2_m: 0.45,
        lc1_m: 0.091,
        lc2_m: 0.048,
        m1_kg: 23.90,
        m2_kg: 3.88,
        i1_kgm2: 1.27,
        i2_kgm2: 0.09,
        g_m_s2: 9.8,
        b1_nms: 2.288,
        b2_nms: 0.175,
    };

    /// Parameters as (name, value) pairs, in declaration order.
    pub fn fields(&self) -> [(&'static str, f64); 11] {
        [
            ("l1_m", self.l1_m),
            ("l2_m", self.l2_m),
            ("lc1_m", self.lc1_m),
            ("lc2_m", self.lc2_m),
            ("m1_kg", self.m1_kg),
            ("m2_kg", self.m2_kg),
            ("i1_kgm2", self.i1_kgm2),
            ("i2_kgm2", self.i2_kgm2),
            ("g_m_s2", self.g_m_s2),
            ("b1_nms", self.b1_nms),
            ("b2_nms", self.b2_nms),
        ]
    }

    /// The field called `name`, to set.
    pub fn field_mut(&mut self, name: &str) -> Option<&mut f64> {
        Some(match name {
            "l1_m" => &mut self.l1_m,
            "l2_m" => &mut self.l2_m,
            "lc1_m" => &mut self.lc1_m,
            "lc2_m" => &mut self.lc2_m,
            "m1_kg" => &mut self.m1_kg,
            "m2_kg" => &mut self.m2_kg,
            "i1_kgm2" => &mut self.i1_kgm2,
            "i2_kgm2" => &mut self.i2_kgm2,
            "g_m_s2" => &mut self.g_m_s2,
            "b1_nms" => &mut self.b1_nms,
            "b2_nms" => &mut self.b2_nms,
            _ => return None,
        })
    }

    /// Each parameter scaled by (1 + rel), rel taken field by field from `rel_error`.
    pub fn scaled_by(&self, rel_error: &ArmParams) -> ArmParams {
        ArmParams {
            l1_m: self.l1_m * (1.0 + rel_error.l1_m),
            l2_m: self.l2_m * (1.0 + rel_error.l2_m),
            lc1_m: self.lc1_m * (1.0 + rel_error.lc1_m),
            lc2_m: self.lc2_m * (1.0 + rel_error.lc2_m),
            m1_kg: self.m1_kg * (1.0 + rel_error.m1_kg),
            m2_kg: self.m2_kg * (1.0 + rel_error.m2_kg),
            i1_kgm2: self.i1_kgm2 * (1.0 + rel_error.i1_kgm2),
            i2_kgm2: self.i2_kgm2 * (1.0 + rel_error.i2_kgm2),
            g_m_s2: self.g_m_s2 * (1.0 + rel_error.g_m_s2),
            b1_nms: self.b1_nms * (1.0 + rel_error.b1_nms),
            b2_nms: self.b2_nms * (1.0 + rel_error.b2_nms),
        }
    }

    /// All-zero relative error (the controller's model equals the plant).
    pub const ZERO: ArmParams = ArmParams {
        l1_m: 0.0,
        l2_m: 0.0,
        lc1_m: 0.0,
        lc2_m: 0.0,
        m1_kg: 0.0,
        m2_kg: 0.0,
        i1_kgm2: 0.0,
        i2_kgm2: 0.0,
        g_m_s2: 0.0,
        b1_nms: 0.0,
        b2_nms: 0.0,
    };
}

impl Default for ArmParams {
    fn default() -> Self {
        ArmParams::PAPER
    }
}

/// The arm's dynamics in arithmetic `T` (f64 for the plant, f32 or f64 for the
/// controller's model), with Table 1 folded into five base parameters.
#[derive(Debug, Clone, Copy)]
pub struct ArmModel<T: RealField + Copy> {
    /// m1 lc1^2 + m2 (l1^2 + lc2^2) + I1 + I2
    theta1: T,
    /// m2 l1 lc2
    theta2: T,
    /// m2 lc2^2 + I2
    theta3: T,
    /// (m1 lc1 + m2 l1) g
    theta4: T,
    /// m2 lc2 g
    theta5: T,
    /// diag(b1, b2)
    b: Vector2<T>,
}

fn c<T: RealField + Copy>(x: f64) -> T {
    nalgebra::convert(x)
}

impl<T: RealField + Copy> ArmModel<T> {
    pub fn new(p: &ArmParams) -> Self {
        ArmModel {
            theta1: c(p.m1_kg * p.lc1_m.powi(2) + p.m2_kg * (p.l1_m.powi(2) + p.lc2_m.powi(2)) + p.i1_kgm2 + p.i2_kgm2),
            theta2: c(p.m2_kg * p.l1_m * p.lc2_m),
            theta3: c(p.m2_kg * p.lc2_m.powi(2) + p.i2_kgm2),
            theta4: c((p.m1_kg * p.lc1_m + p.m2_kg * p.l1_m) * p.g_m_s2),
            theta5: c(p.m2_kg * p.lc2_m * p.g_m_s2),
            b: Vector2::new(c(p.b1_nms), c(p.b2_nms)),
        }
    }

    /// Inertia matrix M(q), section 4.
    pub fn inertia(&self, q: &Vector2<T>) -> Matrix2<T> {
        let c2 = q[1].cos();
        let two: T = c(2.0);
        let m11 = self.theta1 + two * self.theta2 * c2;
        let m12 = self.theta3 + self.theta2 * c2;
        Matrix2::new(m11, m12, m12, self.theta3)
    }

    /// Time derivative of M(q) along q'.
    pub fn inertia_dot(&self, q: &Vector2<T>, dq: &Vector2<T>) -> Matrix2<T> {
        let s2 = q[1].sin();
        let two: T = c(2.0);
        let d12 = -self.theta2 * s2 * dq[1];
        Matrix2::new(two * d12, d12, d12, T::zero())
    }

    /// Centrifugal and Coriolis matrix C(q, q') (Christoffel symbols), section 4.
    pub fn coriolis(&self, q: &Vector2<T>, dq: &Vector2<T>) -> Matrix2<T> {
        let h = self.theta2 * q[1].sin();
        Matrix2::new(-h * dq[1], -h * (dq[0] + dq[1]), h * dq[0], T::zero())
    }

    /// C(q, q') + B: viscous friction added to C (footnote of section 2).
    pub fn coriolis_with_viscous(&self, q: &Vector2<T>, dq: &Vector2<T>) -> Matrix2<T> {
        self.coriolis(q, dq) + Matrix2::from_diagonal(&self.b)
    }

    /// Gravitational torques g(q), section 4.
    pub fn gravity(&self, q: &Vector2<T>) -> Vector2<T> {
        let s12 = (q[0] + q[1]).sin();
        Vector2::new(self.theta4 * q[0].sin() + self.theta5 * s12, self.theta5 * s12)
    }

    /// Potential energy U(q) with g(q) = dU/dq (zero reference at q = 0, arm hanging).
    pub fn potential(&self, q: &Vector2<T>) -> T {
        self.theta4 * (T::one() - q[0].cos()) + self.theta5 * (T::one() - (q[0] + q[1]).cos())
    }

    /// Viscous friction torque B q'.
    pub fn viscous(&self, dq: &Vector2<T>) -> Vector2<T> {
        self.b.component_mul(dq)
    }

    /// M(q)^-1 and the friction-free right-hand side tau - C q' - B q' - g of eq. (7),
    /// with each trigonometric function evaluated once (the plant's hot path).
    /// `None` if M(q) is singular (impossible for physical parameters).
    pub fn inverse_inertia_and_rhs(
        &self,
        q: &Vector2<T>,
        dq: &Vector2<T>,
        tau: &Vector2<T>,
    ) -> Option<(Matrix2<T>, Vector2<T>)> {
        let (s1, c1) = q[0].sin_cos();
        let (s2, c2) = q[1].sin_cos();
        let s12 = s1 * c2 + c1 * s2;
        let two: T = c(2.0);
        let m11 = self.theta1 + two * self.theta2 * c2;
        let m12 = self.theta3 + self.theta2 * c2;
        let m22 = self.theta3;
        let det = m11 * m22 - m12 * m12;
        if det <= T::zero() {
            return None;
        }
        let m_inv = Matrix2::new(m22 / det, -m12 / det, -m12 / det, m11 / det);
        let h = self.theta2 * s2;
        // C q' + B q' + g, section 4
        let n1 =
            -h * dq[1] * dq[0] - h * (dq[0] + dq[1]) * dq[1] + self.b[0] * dq[0] + self.theta4 * s1 + self.theta5 * s12;
        let n2 = h * dq[0] * dq[0] + self.b[1] * dq[1] + self.theta5 * s12;
        Some((m_inv, Vector2::new(tau[0] - n1, tau[1] - n2)))
    }

    /// Acceleration q'' of eq. (7) with viscous friction, for an applied torque.
    /// `None` if M(q) is singular (impossible for physical parameters).
    pub fn forward_dynamics(&self, q: &Vector2<T>, dq: &Vector2<T>, tau: &Vector2<T>) -> Option<Vector2<T>> {
        self.inverse_inertia_and_rhs(q, dq, tau).map(|(m_inv, rhs)| m_inv * rhs)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn model() -> ArmModel<f64> {
        ArmModel::new(&ArmParams::PAPER)
    }

    proptest! {
        /// eq. (8): x^T [M'/2 - C] x = 0 for all x, q, q'.
        #[test]
        fn eq8_skew_symmetry(q1 in -10.0..10.0f64, q2 in -10.0..10.0f64, dq1 in -20.0..20.0f64,
                             dq2 in -20.0..20.0f64, x1 in -5.0..5.0f64, x2 in -5.0..5.0f64) {
            let m = model();
            let (q, dq, x) = (Vector2::new(q1, q2), Vector2::new(dq1, dq2), Vector2::new(x1, x2));
            let n = m.inertia_dot(&q, &dq) * 0.5 - m.coriolis(&q, &dq);
            let scale = 1.0 + x.norm_squared() * (1.0 + dq.norm());
            prop_assert!((x.transpose() * n * x)[0].abs() < 1e-12 * scale);
        }

        /// eq. (9): M' = C + C^T.
        #[test]
        fn eq9_inertia_derivative(q1 in -10.0..10.0f64, q2 in -10.0..10.0f64,
                                  dq1 in -20.0..20.0f64, dq2 in -20.0..20.0f64) {
            let m = model();
            let (q, dq) = (Vector2::new(q1, q2), Vector2::new(dq1, dq2));
            let cc = m.coriolis(&q, &dq);
            let diff = m.inertia_dot(&q, &dq) - (cc + cc.transpose());
            prop_assert!(diff.norm() < 1e-12 * (1.0 + dq.norm()));
        }

        /// M'(q) computed analytically agrees with a finite difference of M along q'.
        #[test]
        fn inertia_dot_is_the_time_derivative(q1 in -10.0..10.0f64, q2 in -10.0..10.0f64,
                                              dq1 in -20.0..20.0f64, dq2 in -20.0..20.0f64) {
            let m = model();
            let (q, dq) = (Vector2::new(q1, q2), Vector2::new(dq1, dq2));
            let eps = 1e-6;
            let fd = (m.inertia(&(q + dq * eps)) - m.inertia(&(q - dq * eps))) / (2.0 * eps);
            prop_assert!((fd - m.inertia_dot(&q, &dq)).norm() < 1e-6 * (1.0 + dq.norm_squared()));
        }

        /// M is symmetric positive definite everywhere.
        #[test]
        fn inertia_is_spd(q1 in -10.0..10.0f64, q2 in -10.0..10.0f64) {
            let mm = model().inertia(&Vector2::new(q1, q2));
            prop_assert_eq!(mm[(0, 1)], mm[(1, 0)]);
            prop_assert!(mm[(0, 0)] > 0.0 && mm.determinant() > 0.0);
        }

        /// g(q) is the gradient of the potential energy.
        #[test]
        fn gravity_is_gradient_of_potential(q1 in -10.0..10.0f64, q2 in -10.0..10.0f64) {
            let m = model();
            let q = Vector2::new(q1, q2);
            let eps = 1e-6;
            let e1 = Vector2::new(eps, 0.0);
            let e2 = Vector2::new(0.0, eps);
            let grad = Vector2::new(
                (m.potential(&(q + e1)) - m.potential(&(q - e1))) / (2.0 * eps),
                (m.potential(&(q + e2)) - m.potential(&(q - e2))) / (2.0 * eps),
            );
            prop_assert!((grad - m.gravity(&q)).norm() < 1e-6);
        }
    }

    proptest! {
        /// The fused hot-path form equals M^-1 (tau - C q' - B q' - g) from the parts.
        #[test]
        fn fused_forward_dynamics_matches_the_parts(q1 in -10.0..10.0f64, q2 in -10.0..10.0f64,
                dq1 in -20.0..20.0f64, dq2 in -20.0..20.0f64, t1 in -200.0..200.0f64, t2 in -15.0..15.0f64) {
            let m = model();
            let (q, dq, tau) = (Vector2::new(q1, q2), Vector2::new(dq1, dq2), Vector2::new(t1, t2));
            let parts = m.inertia(&q).try_inverse().unwrap() * (tau - m.coriolis(&q, &dq) * dq - m.viscous(&dq) - m.gravity(&q));
            let fused = m.forward_dynamics(&q, &dq, &tau).unwrap();
            prop_assert!((parts - fused).norm() < 1e-9 * (1.0 + parts.norm()));
        }
    }

    #[test]
    fn f32_model_tracks_f64_model() {
        let m64 = model();
        let m32: ArmModel<f32> = ArmModel::new(&ArmParams::PAPER);
        let g64 = m64.gravity(&Vector2::new(0.3, -1.1));
        let g32 = m32.gravity(&Vector2::new(0.3, -1.1));
        assert!(((g32[0] as f64) - g64[0]).abs() < 1e-4 * g64[0].abs());
        assert_ne!(g32[0] as f64, g64[0], "f32 must really be single precision");
    }
}
