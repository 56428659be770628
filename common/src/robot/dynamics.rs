//! Rigid-body dynamics of a [`SerialArm`]:
//!
//! M(q) q'' + C(q, q') q' + g(q) = tau (friction not included: the plant adds it)
//!
//! - [`SerialArm::inverse_dynamics`]: tau for (q, q', q''), the recursive Newton-Euler
//!   algorithm (Featherstone 2008, table 5.1), gravity as an upward acceleration of the
//!   base (section 5.3);
//! - [`SerialArm::bias`] = C(q, q') q' + g(q) = RNEA(q, q', 0), [`SerialArm::gravity`] =
//!   g(q) = RNEA(q, 0, 0);
//! - [`SerialArm::mass_matrix`]: M(q), the composite-rigid-body algorithm (table 6.2);
//! - [`SerialArm::forward_dynamics`]: q'' = M(q)^-1 (tau - C q' - g), by Cholesky;
//! - [`SerialArm::coriolis_times`]: C(q, q') v for any v, C of the Christoffel symbols
//!   (the C of the paper's eqs. 7-8, with M' - 2C skew-symmetric), by polarisation of the
//!   velocity term h(x) = C(q, x) x = RNEA(q, x, 0) - g(q): since C(q, x) y is symmetric
//!   in x and y for that C, C(q, q') v = (h(q' + v) - h(q') - h(v)) / 2;
//! - [`SerialArm::mass_coriolis_gravity`]: M(q) a + C(q, q') w + g(q), the terms of the PD
//!   laws (eqs. 15, 18), by the same polarisation in three RNEA passes.
//!
//! Inputs are joint vectors of length n (rad, rad/s, rad/s^2, N m).

use super::RobotError;
use super::chain::SerialArm;
use super::spatial::{Force, Inertia, JointXform, Motion, with_twist};
use crate::joints::{JointMatrix, Joints, MAX_JOINTS};
use nalgebra::{DMatrix, DVector, Vector3};

/// The joints' transforms X_i(q_i), on the stack.
type Xforms = [JointXform; MAX_JOINTS];

impl SerialArm {
    /// sin and cos of joint i's angle in its body's frame, q_i + offset.
    fn sin_cos_of(&self, i: usize, q_rad: f64) -> (f64, f64) {
        super::spatial::sin_cos(q_rad + self.joints[i].offset_rad)
    }

    fn check(&self, what: &str, v: &[f64]) -> Result<(), RobotError> {
        if self.dof() > MAX_JOINTS {
            return Err(RobotError::State(format!("{} joints: the bench carries at most {MAX_JOINTS}", self.dof())));
        }
        if v.len() != self.dof() {
            return Err(RobotError::State(format!("{what}: {} values for an arm of {} joints", v.len(), self.dof())));
        }
        if let Some(k) = v.iter().position(|x| !x.is_finite()) {
            return Err(RobotError::State(format!("{what}: value {} ({}) is not finite", k + 1, v[k])));
        }
        Ok(())
    }

    /// n zeros.
    fn zeros(&self) -> Joints<f64> {
        Joints::splat(self.dof(), 0.0).unwrap_or_default()
    }

    /// tau = M(q) q'' + C(q, q') q' + g(q) (N m): the recursive Newton-Euler algorithm.
    pub fn inverse_dynamics(
        &self,
        q_rad: &[f64],
        dq_rad_s: &[f64],
        ddq_rad_s2: &[f64],
    ) -> Result<Joints<f64>, RobotError> {
        self.check("q", q_rad)?;
        self.check("q'", dq_rad_s)?;
        self.check("q''", ddq_rad_s2)?;
        Ok(self.rnea_with(&self.xforms(q_rad), dq_rad_s, ddq_rad_s2, 1.0))
    }

    /// X_i(q_i) of every joint (`q` of n <= [`MAX_JOINTS`] values: checked by the callers).
    fn xforms(&self, q: &[f64]) -> Xforms {
        self.xforms_near(&Angles::NONE, q)
    }

    /// This arm's joints' sines and cosines at `q_rad`, for [`Angles::near`] (a joint
    /// past the values given has none: its angles go to `sin_cos`).
    pub fn angles(&self, q_rad: &[f64]) -> Angles {
        let mut a = Angles::NONE;
        for i in 0..self.dof().min(q_rad.len()).min(MAX_JOINTS) {
            a.q[i] = q_rad[i];
            (a.s[i], a.c[i]) = self.sin_cos_of(i, q_rad[i]);
        }
        a
    }

    /// X_i(q_i) of every joint, the sines and cosines from `near` where q_i is near its:
    /// the transform from body i-1 (for i = 0 the base's frame turned by [`SerialArm::base_turn`]) to
    /// body i, the joint's twist then Rz(q_i + offset) (each joint turns about its frame's
    /// z).
    fn xforms_near(&self, near: &Angles, q: &[f64]) -> Xforms {
        let mut xs = [JointXform::default(); MAX_JOINTS];
        for (i, (x, j)) in xs.iter_mut().zip(&self.joints).enumerate() {
            let (s, c) = near.near(i, q[i]).unwrap_or_else(|| self.sin_cos_of(i, q[i]));
            *x = JointXform { twist: j.twist, c, s, r: j.origin_m };
        }
        xs
    }

    /// RNEA given the joints' transforms, under `gravity_scale` times the arm's gravity:
    /// M(q) q'' + C(q, q') q' + gravity_scale g(q) (the scale 1 exactly the arm's).
    fn rnea_with(&self, xs: &Xforms, dq: &[f64], ddq: &[f64], gravity_scale: f64) -> Joints<f64> {
        let n = self.dof().min(MAX_JOINTS);
        let mut fs = [Force::zero(); MAX_JOINTS];
        // gravity as the base accelerating upwards (Featherstone section 5.3)
        let (c, s) = self.base_turn;
        let g = &self.gravity_m_s2;
        let up = -Vector3::new(c * g.x + s * g.y, c * g.y - s * g.x, g.z) * gravity_scale;
        let (mut v, mut a) = (Motion::zero(), Motion::zero());
        for i in 0..n {
            let body = &self.joints[i].body;
            (v, a) = if i == 0 {
                // the base at rest, accelerating upwards: X v = 0, X a = (0, E^T a_v)
                (Motion::zero(), Motion { w: Vector3::zeros(), v: with_twist!(xs[0], |x| x.tr_times(&up)) })
            } else {
                with_twist!(xs[i], |x| (x.motion_to_child(&v), x.motion_to_child(&a)))
            };
            v.w.z += dq[i];
            // a = X a + S q'' + v x S q' (S = z): v x (z q') = (w x z, v x z) q'
            let qd = dq[i];
            a.w += Vector3::new(v.w.y * qd, -v.w.x * qd, ddq[i]);
            a.v += Vector3::new(v.v.y * qd, -v.v.x * qd, 0.0);
            let iv = body.times(&v);
            fs[i] = body.times(&a).add(&v.cross_force(&iv));
        }
        let mut tau = self.zeros();
        for i in (0..n).rev() {
            tau[i] = fs[i].n.z;
            if i > 0 {
                let to_parent = with_twist!(xs[i], |x| x.force_to_parent(&fs[i]));
                fs[i - 1] = fs[i - 1].add(&to_parent);
            }
        }
        tau
    }

    /// C(q, q') q' + g(q) (N m).
    pub fn bias(&self, q_rad: &[f64], dq_rad_s: &[f64]) -> Result<Joints<f64>, RobotError> {
        self.inverse_dynamics(q_rad, dq_rad_s, &self.zeros())
    }

    /// g(q) (N m).
    pub fn gravity(&self, q_rad: &[f64]) -> Result<Joints<f64>, RobotError> {
        let zero = self.zeros();
        self.inverse_dynamics(q_rad, &zero, &zero)
    }

    /// M(q) a + C(q, q') w + g(q) (N m), C of the Christoffel symbols, on one set of the
    /// joints' transforms in three RNEA passes instead of five:
    /// (RNEA_2(q, q' + w, 2 a) - RNEA_0(q, q', 0) - RNEA_0(q, w, 0)) / 2, RNEA_s being the
    /// RNEA under s times gravity, RNEA_s(q, x, a) = M a + h(x) + s g with h(x) = C(q, x) x,
    /// and h(q' + w) - h(q') - h(w) = 2 C(q, q') w (the polarisation of `coriolis_times`).
    pub fn mass_coriolis_gravity(
        &self,
        q_rad: &[f64],
        dq_rad_s: &[f64],
        a_rad_s2: &[f64],
        w_rad_s: &[f64],
    ) -> Result<Joints<f64>, RobotError> {
        self.check("q", q_rad)?;
        self.check("q'", dq_rad_s)?;
        self.check("a", a_rad_s2)?;
        self.check("w", w_rad_s)?;
        let (xs, zero) = (self.xforms(q_rad), self.zeros());
        let sum = Joints::try_from_fn(self.dof(), |i| dq_rad_s[i] + w_rad_s[i]).unwrap_or_default();
        let two_a = Joints::try_from_fn(self.dof(), |i| 2.0 * a_rad_s2[i]).unwrap_or_default();
        let all = self.rnea_with(&xs, &sum, &two_a, 2.0);
        let (h_dq, h_w) = (self.rnea_with(&xs, dq_rad_s, &zero, 0.0), self.rnea_with(&xs, w_rad_s, &zero, 0.0));
        Ok(Joints::from_fn_like(&all, |i| 0.5 * (all[i] - h_dq[i] - h_w[i])))
    }

    /// C(q, q') v (N m), C of the Christoffel symbols: (h(q' + v) - h(q') - h(v)) / 2 with
    /// h(x) = RNEA(q, x, 0) - g(q) = C(q, x) x.
    pub fn coriolis_times(&self, q_rad: &[f64], dq_rad_s: &[f64], v: &[f64]) -> Result<Joints<f64>, RobotError> {
        self.check("v", v)?;
        Ok(self.polarised(q_rad, dq_rad_s)?.times(v))
    }

    /// C(q, q') (N m s/rad), column j being C(q, q') e_j.
    pub fn coriolis_matrix(&self, q_rad: &[f64], dq_rad_s: &[f64]) -> Result<DMatrix<f64>, RobotError> {
        let p = self.polarised(q_rad, dq_rad_s)?;
        let n = self.dof();
        let mut c = DMatrix::zeros(n, n);
        for j in 0..n {
            let mut e = self.zeros();
            e[j] = 1.0;
            c.set_column(j, &DVector::from_column_slice(&p.times(&e)));
        }
        Ok(c)
    }

    /// g(q) and h(q') once, for C(q, q') v by polarisation.
    fn polarised<'a>(&'a self, q_rad: &'a [f64], dq_rad_s: &'a [f64]) -> Result<Polarised<'a>, RobotError> {
        self.check("q", q_rad)?;
        self.check("q'", dq_rad_s)?;
        let zero = self.zeros();
        let xs = self.xforms(q_rad);
        let g = self.rnea_with(&xs, &zero, &zero, 1.0);
        let mut p = Polarised { arm: self, xs, dq: dq_rad_s, g, h_dq: zero };
        p.h_dq = p.h(dq_rad_s);
        Ok(p)
    }

    /// M(q) (kg m^2): the composite-rigid-body algorithm. `q_rad` must have n values.
    pub fn mass_matrix(&self, q_rad: &[f64]) -> JointMatrix {
        self.crba_with(&self.xforms(q_rad))
    }

    /// CRBA given the joints' transforms.
    fn crba_with(&self, xs: &Xforms) -> JointMatrix {
        let n = self.dof().min(MAX_JOINTS);
        let mut ic = [Inertia::zero(); MAX_JOINTS];
        for (c, j) in ic.iter_mut().zip(&self.joints) {
            *c = j.body;
        }
        for i in (1..n).rev() {
            let to_parent = with_twist!(xs[i], |x| x.inertia_to_parent(&ic[i]));
            ic[i - 1] = ic[i - 1].add(&to_parent);
        }
        let mut m = JointMatrix::zeros_within(n);
        for i in 0..n {
            // F = Ic S, S = (z, 0): (Ic's rotational inertia's third column, -h x z)
            let (c, h) = (&ic[i], &ic[i].h);
            let mut f = Force { n: c.i_o.column(2).into_owned(), f: Vector3::new(-h.y, h.x, 0.0) };
            m.set_symmetric(i, i, f.n.z);
            for j in (1..i).rev() {
                f = with_twist!(xs[j + 1], |x| x.force_to_parent(&f));
                m.set_symmetric(i, j, f.n.z);
            }
            if i > 0 {
                m.set_symmetric(i, 0, with_twist!(xs[1], |x| x.moment_z_to_parent(&f)));
            }
        }
        m
    }

    /// M(q) (kg m^2), the configuration checked.
    pub fn inertia(&self, q_rad: &[f64]) -> Result<DMatrix<f64>, RobotError> {
        self.check("q", q_rad)?;
        Ok(self.mass_matrix(q_rad).to_dmatrix())
    }

    /// M(q) and the bias C(q, q') q' + g(q), the joints' transforms computed once (the
    /// plant's hot path: each RK4 stage needs both), the angles' sines and cosines from
    /// `near` ([`Angles::near`]).
    pub fn mass_and_bias(
        &self,
        near: &Angles,
        q_rad: &[f64],
        dq_rad_s: &[f64],
    ) -> Result<(JointMatrix, Joints<f64>), RobotError> {
        self.check("q", q_rad)?;
        self.check("q'", dq_rad_s)?;
        let xs = self.xforms_near(near, q_rad);
        Ok((self.crba_with(&xs), self.rnea_with(&xs, dq_rad_s, &self.zeros(), 1.0)))
    }

    /// q'' = M(q)^-1 (tau - C(q, q') q' - g(q)) (rad/s^2).
    pub fn forward_dynamics(&self, q_rad: &[f64], dq_rad_s: &[f64], tau_nm: &[f64]) -> Result<Joints<f64>, RobotError> {
        self.forward_dynamics_near(&Angles::NONE, q_rad, dq_rad_s, tau_nm)
    }

    /// [`SerialArm::forward_dynamics`], the angles' sines and cosines from `near` where
    /// the angles are near its (the stages of an integration step, [`Angles::near`]).
    pub fn forward_dynamics_near(
        &self,
        near: &Angles,
        q_rad: &[f64],
        dq_rad_s: &[f64],
        tau_nm: &[f64],
    ) -> Result<Joints<f64>, RobotError> {
        self.check("tau", tau_nm)?;
        self.check("q", q_rad)?;
        self.check("q'", dq_rad_s)?;
        // M and the bias on one set of transforms, as `mass_and_bias` (not through it: the
        // 8 x 8 matrix is then built where it is factored, not moved through a Result)
        let xs = self.xforms_near(near, q_rad);
        let b = self.rnea_with(&xs, dq_rad_s, &self.zeros(), 1.0);
        let rhs = Joints::try_from_fn(self.dof(), |i| tau_nm[i] - b[i]).unwrap_or_default();
        self.crba_with(&xs)
            .solve_spd(&rhs)
            .ok_or_else(|| RobotError::State("M(q) is not positive definite at this configuration".into()))
    }
}

/// The sines and cosines of a configuration's angles ([`SerialArm::angles`], of one arm:
/// its joints' offsets are in them): those of an angle within [`NEAR_RAD`] of one of them
/// by the sum formulas, sin(a + d) = sin a cos d + cos a sin d, d's by their Taylor series,
/// at a fifth of `sin_cos`'s cost (an integration step's stages are that near its start).
/// Within 2.2e-16 of the exact sine and cosine of the start's angle plus d; `sin_cos` of
/// the angle rounds q + offset first, so the two can differ by that rounding (an ulp of
/// the angle, 4.4e-16 at 3 rad), in absolute terms: near a zero of either, many ulps of
/// the small value.
#[derive(Debug, Clone, Copy)]
pub struct Angles {
    q: [f64; MAX_JOINTS],
    s: [f64; MAX_JOINTS],
    c: [f64; MAX_JOINTS],
}

/// How far an angle may be from [`Angles`]' for the sum formulas (their Taylor series'
/// first term left out, d^7 / 5040, is then under 2e-18).
pub const NEAR_RAD: f64 = 1e-2;

impl Angles {
    /// No angles: every angle by `sin_cos`.
    pub const NONE: Angles = Angles { q: [f64::NAN; MAX_JOINTS], s: [0.0; MAX_JOINTS], c: [1.0; MAX_JOINTS] };

    /// sin and cos of joint `i`'s angle at `q_rad`, if near this configuration's.
    #[inline]
    fn near(&self, i: usize, q_rad: f64) -> Option<(f64, f64)> {
        let d = q_rad - self.q[i];
        if !(d.abs() <= NEAR_RAD) {
            return None;
        }
        let z = d * d;
        let sd = d * (1.0 - z * (1.0 / 6.0) * (1.0 - z * (1.0 / 20.0)));
        let cd = 1.0 - z * 0.5 * (1.0 - z * (1.0 / 12.0) * (1.0 - z * (1.0 / 30.0)));
        let (s, c) = (self.s[i], self.c[i]);
        Some((s * cd + c * sd, c * cd - s * sd))
    }
}

/// What C(q, q') v by polarisation needs for any v: g(q) and h(q').
struct Polarised<'a> {
    arm: &'a SerialArm,
    /// X_i(q_i), once for every pass.
    xs: Xforms,
    dq: &'a [f64],
    g: Joints<f64>,
    h_dq: Joints<f64>,
}

impl Polarised<'_> {
    /// h(x) = RNEA(q, x, 0) - g(q) = C(q, x) x.
    fn h(&self, x: &[f64]) -> Joints<f64> {
        self.arm.rnea_with(&self.xs, x, &self.arm.zeros(), 1.0).zip_map(&self.g, |b, g| b - g)
    }

    /// (h(q' + v) - h(q') - h(v)) / 2.
    fn times(&self, v: &[f64]) -> Joints<f64> {
        let sum = Joints::try_from_fn(v.len(), |i| self.dq[i] + v[i]).unwrap_or_default();
        let (hs, hv) = (self.h(&sum), self.h(v));
        Joints::from_fn_like(&hs, |i| 0.5 * (hs[i] - self.h_dq[i] - hv[i]))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::arm::{ArmModel, ArmParams};
    use nalgebra::Vector2;
    use std::path::Path;

    fn paper() -> SerialArm {
        SerialArm::paper(None, None).unwrap()
    }

    /// The Panda example's URDF (seven joints).
    fn panda() -> SerialArm {
        let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../examples/arms/panda.urdf");
        SerialArm::from_urdf_file(&path, None, None).unwrap()
    }

    /// An angle near the configuration's: its sine and cosine by the sum formulas within
    /// rounding (absolute) of `sin_cos`'s, with joint offsets too (a URDF whose frames
    /// turn about z); the forward dynamics from them within rounding of the dynamics from
    /// `sin_cos`; an angle not near, or of a joint past those given, by `sin_cos` itself.
    #[test]
    fn angles_near_a_configuration_are_its_sines_and_cosines() {
        let turned = r#"<robot name="turned"><link name="base"/>
            <joint name="a" type="revolute"><parent link="base"/><child link="l1"/><origin rpy="0.3 0.2 1.1"/>
              <axis xyz="0 0 1"/><limit lower="-3" upper="3" effort="10" velocity="2"/></joint>
            <link name="l1"><inertial><mass value="1"/><origin xyz="0.2 0.1 0"/>
              <inertia ixx="0.1" iyy="0.1" izz="0.1" ixy="0" ixz="0" iyz="0"/></inertial></link>
            <joint name="b" type="revolute"><parent link="l1"/><child link="l2"/><origin xyz="0.4 0 0" rpy="1.2 -0.4 2.5"/>
              <axis xyz="0 1 0"/><limit lower="-3" upper="3" effort="10" velocity="2"/></joint>
            <link name="l2"><inertial><mass value="1"/><origin xyz="0.3 0 0"/>
              <inertia ixx="0.1" iyy="0.1" izz="0.1" ixy="0" ixz="0" iyz="0"/></inertial></link></robot>"#;
        let turned = SerialArm::from_urdf_text(turned, Path::new("turned.urdf"), None, None).unwrap();
        assert!(turned.joints.iter().any(|j| j.offset_rad.abs() > 0.1), "the test's arm has offsets");
        for arm in [&turned, &panda()] {
            let q0: Vec<f64> = (0..arm.dof()).map(|k| (k as f64 * 1.3).sin() * 2.5).collect();
            let near = arm.angles(&q0);
            for (i, j) in arm.joints.iter().enumerate() {
                for step in -200..=200 {
                    let q = q0[i] + f64::from(step) * (NEAR_RAD / 200.0) * 0.999_999;
                    let (s, c) = near.near(i, q).expect("near");
                    let (ws, wc) = crate::robot::spatial::sin_cos(q + j.offset_rad);
                    assert!(
                        (s - ws).abs() <= 1e-15 && (c - wc).abs() <= 1e-15,
                        "joint {i} at {q}: {s} {c} / {ws} {wc}"
                    );
                }
                assert!(near.near(i, q0[i] + 1.5 * NEAR_RAD).is_none() && near.near(i, f64::NAN).is_none());
                assert!(Angles::NONE.near(i, q0[i]).is_none());
                assert!(arm.angles(&q0[..i]).near(i, 0.0).is_none(), "joint {i} past the values given");
            }
        }
        let arm = panda();
        let q0: Vec<f64> = (0..7).map(|k| (k as f64 * 1.3).sin() * 2.5).collect();
        let near = arm.angles(&q0);
        let q: Vec<f64> = q0.iter().map(|x| x + 3e-3).collect();
        let (dq, tau) = (vec![0.7; 7], vec![1.5; 7]);
        let a = arm.forward_dynamics_near(&near, &q, &dq, &tau).unwrap();
        let b = arm.forward_dynamics(&q, &dq, &tau).unwrap();
        let scale = b.iter().map(|x| x.abs()).fold(0.0, f64::max);
        assert!(a.iter().zip(b.iter()).all(|(x, y)| (x - y).abs() <= 1e-13 * scale), "{a:?} {b:?}");
    }

    /// The paper's arm through its URDF has the closed form's M, C q' and g (section 4).
    #[test]
    fn the_paper_arm_from_its_urdf_has_the_closed_form_dynamics() {
        let arm = paper();
        assert_eq!(arm.joint_names(), ["joint1", "joint2"]);
        let model = ArmModel::<f64>::new(&ArmParams::PAPER);
        for (q, dq) in [([0.0, 0.0], [0.0, 0.0]), ([0.3, -1.2], [2.0, -0.5]), ([2.9, 1.7], [-3.0, 4.0])] {
            let (qv, dqv) = (Vector2::from(q), Vector2::from(dq));
            let m = arm.inertia(&q).unwrap();
            let m_ref = model.inertia(&qv);
            let c_ref = model.coriolis(&qv, &dqv) * dqv + model.gravity(&qv);
            let b = arm.bias(&q, &dq).unwrap();
            for r in 0..2 {
                assert!((b[r] - c_ref[r]).abs() < 1e-12 * (1.0 + c_ref[r].abs()), "{b:?} {c_ref}");
                for c in 0..2 {
                    assert!((m[(r, c)] - m_ref[(r, c)]).abs() < 1e-12, "{m} {m_ref}");
                }
            }
        }
    }

    /// Forward and inverse dynamics invert each other; M is symmetric positive definite.
    #[test]
    fn forward_dynamics_inverts_inverse_dynamics() {
        let arm = paper();
        let (q, dq, tau) = ([0.7, -0.4], [1.5, 2.5], [10.0, -3.0]);
        let ddq = arm.forward_dynamics(&q, &dq, &tau).unwrap();
        let back = arm.inverse_dynamics(&q, &dq, &ddq).unwrap();
        for k in 0..2 {
            assert!((back[k] - tau[k]).abs() < 1e-10, "{back:?}");
        }
        let m = arm.inertia(&q).unwrap();
        assert!((m.clone() - m.transpose()).norm() < 1e-15 && m.cholesky().is_some());
    }

    /// C(q, q') v is the closed form's C (section 4) for v other than q', and in general
    /// x^T (M' - 2C) x = 0 (eq. 8), M' by central differences along q'.
    #[test]
    fn coriolis_times_any_vector_is_the_christoffel_c() {
        let arm = paper();
        let model = ArmModel::<f64>::new(&ArmParams::PAPER);
        let (q, dq, v) = ([0.4, -1.1], [1.5, -0.7], [-2.0, 3.0]);
        let c = arm.coriolis_times(&q, &dq, &v).unwrap();
        let c_ref = model.coriolis(&Vector2::from(q), &Vector2::from(dq)) * Vector2::from(v);
        for k in 0..2 {
            assert!((c[k] - c_ref[k]).abs() < 1e-12 * (1.0 + c_ref[k].abs()), "{c:?} {c_ref}");
        }
        let panda = panda();
        let q: Vec<f64> = (0..7).map(|k| 0.3 * k as f64 - 0.8).collect();
        let dq: Vec<f64> = (0..7).map(|k| 1.0 - 0.25 * k as f64).collect();
        let x: Vec<f64> = (0..7).map(|k| (k as f64 * 1.7).sin()).collect();
        let eps = 1e-6;
        let shifted = |s: f64| -> Vec<f64> { q.iter().zip(&dq).map(|(q, d)| q + s * d).collect() };
        let m_dot = (panda.mass_matrix(&shifted(eps)).to_dmatrix() - panda.mass_matrix(&shifted(-eps)).to_dmatrix())
            / (2.0 * eps);
        let cx = panda.coriolis_times(&q, &dq, &x).unwrap();
        let xv = DVector::from_vec(x.clone());
        let power = (xv.transpose() * &m_dot * &xv)[0] - 2.0 * xv.dot(&DVector::from_column_slice(&cx));
        assert!(power.abs() < 1e-7, "x^T (M' - 2C) x = {power}");
        // and with v = q' it is the velocity term of the bias
        let b = panda.bias(&q, &dq).unwrap();
        let g = panda.gravity(&q).unwrap();
        let cq = panda.coriolis_times(&q, &dq, &dq).unwrap();
        for k in 0..7 {
            assert!((cq[k] - (b[k] - g[k])).abs() < 1e-12 * (1.0 + b[k].abs()), "{cq:?}");
        }
    }

    /// M(q) a + C(q, q') w + g(q) in three passes is M a + g and C w of their own
    /// functions, on the Panda at configurations where every term matters.
    #[test]
    fn mass_coriolis_gravity_is_its_three_terms() {
        let panda = panda();
        for k in 0..5 {
            let f = |s: f64| -> Vec<f64> { (0..7).map(|j| ((j * 7 + k * 3) as f64 * s).sin() * 2.0).collect() };
            let (q, dq, a, w) = (f(0.7), f(1.3), f(2.1), f(0.4));
            let zero = vec![0.0; 7];
            let got = panda.mass_coriolis_gravity(&q, &dq, &a, &w).unwrap();
            let mg = panda.inverse_dynamics(&q, &zero, &a).unwrap();
            let cw = panda.coriolis_times(&q, &dq, &w).unwrap();
            for j in 0..7 {
                let want = mg[j] + cw[j];
                assert!((got[j] - want).abs() < 1e-11 * (1.0 + mg[j].abs() + cw[j].abs()), "{got:?} {mg:?} {cw:?}");
            }
        }
        assert!(panda.mass_coriolis_gravity(&[0.0; 7], &[0.0; 7], &[0.0; 7], &[f64::NAN; 7]).is_err());
    }

    #[test]
    fn states_of_the_wrong_length_or_not_finite_are_refused() {
        let arm = paper();
        assert!(arm.bias(&[0.0], &[0.0, 0.0]).unwrap_err().to_string().contains("1 values for an arm of 2 joints"));
        assert!(arm.gravity(&[0.0, f64::NAN]).unwrap_err().to_string().contains("value 2 (NaN) is not finite"));
    }
}
