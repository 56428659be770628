//! The velocity loop of one law linearised at a frozen point of the trial's desired
//! motion, for an arm of n joints.
//!
//! Inputs: the scenario (arm, gains, model error) and a frozen point (q, qd', qd'').
//! Output: [`VelocityLoop`], the n x n matrices of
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
//!
//! The paper's arm is linearised on its two-link model ([`ArmModel`], the path the
//! bench's paper runs take); an arm from a URDF on its [`SerialArm`] (the plant's RNEA,
//! CRBA and forward dynamics, the laws of [`arm_torque`]).

use hil_common::arm::ArmModel;
use hil_common::joints::Joints;
use hil_common::robot::SerialArm;
use hil_common::scenario::{Gains, Law, Scenario, ScenarioError};
use hil_common::trajectory::Motion;
use hil_controller::arm_laws::{ArmGains, ArmLawInput, arm_torque};
use hil_controller::laws::{LawInput, LawParams, torque};
use nalgebra::{DMatrix, Vector2};

/// A configuration of the arm on the desired motion at time `t_s`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Frozen {
    pub t_s: f64,
    pub q_rad: Joints<f64>,
    /// qd'(t)
    pub dq_rad_s: Joints<f64>,
    /// qd''(t)
    pub ddq_rad_s2: Joints<f64>,
}

/// The time step of M(q)' by central differences along the motion (s).
const RATE_STEP_S: f64 = 1e-6;

/// Integration step of the desired position qd(t) = q(0) + int qd' (s).
const POSITION_STEP_S: f64 = 1e-3;

/// `n` frozen points evenly spread over [0, duration_s] of `motion` from `q0_rad` (the
/// arm starts at rest and tracks qd', so q follows qd).
pub fn along_trajectory(motion: &Motion, q0_rad: &Joints<f64>, duration_s: f64, n: usize) -> Vec<Frozen> {
    let n = n.max(1);
    let mut out = Vec::with_capacity(n);
    let mut q = *q0_rad;
    let mut t = 0.0;
    for i in 0..n {
        let target = duration_s * i as f64 / (n.max(2) - 1) as f64;
        while t < target - 1e-12 {
            let dt = POSITION_STEP_S.min(target - t);
            // Simpson's rule on qd' over [t, t + dt]
            let (a, b, c) = (motion.velocity(t), motion.velocity(t + dt / 2.0), motion.velocity(t + dt));
            for j in 0..q.len() {
                q[j] += (a[j] + b[j] * 4.0 + c[j]) * (dt / 6.0);
            }
            t += dt;
        }
        out.push(Frozen { t_s: t, q_rad: q, dq_rad_s: motion.velocity(t), ddq_rad_s2: motion.acceleration(t) });
    }
    out
}

/// The frozen point at configuration q2 of the paper's arm at rest (q1 = 0, qd' = qd'' = 0).
pub fn at_rest(q2_rad: f64) -> Frozen {
    Frozen { t_s: 0.0, q_rad: [0.0, q2_rad].into(), dq_rad_s: [0.0; 2].into(), ddq_rad_s2: [0.0; 2].into() }
}

/// The linearised velocity loop at one frozen point (n x n each).
#[derive(Debug, Clone, PartialEq)]
pub struct VelocityLoop {
    pub a_v: DMatrix<f64>,
    pub b_v: DMatrix<f64>,
    /// d tau / d q'_measured
    pub k_dq: DMatrix<f64>,
    /// d tau / d z
    pub k_z: DMatrix<f64>,
}

impl VelocityLoop {
    /// The joints n.
    pub fn joints(&self) -> usize {
        self.a_v.nrows()
    }

    /// The velocity loop's rates (1/s): the real parts of the eigenvalues of
    /// R = -(A_v + B_v K_dq), dv' = -R dv + ..., smaller first (NaN if they could not be computed).
    pub fn rates_per_s(&self) -> Vec<f64> {
        let r = -(&self.a_v + &self.b_v * &self.k_dq);
        if r.nrows() == 2 {
            // the closed form of the 2 x 2 case
            let (half_tr, det) = (r.trace() / 2.0, r.determinant());
            let disc = half_tr * half_tr - det;
            return if disc >= 0.0 { vec![half_tr - disc.sqrt(), half_tr + disc.sqrt()] } else { vec![half_tr; 2] };
        }
        let Some(eig) = crate::sampled::eigenvalues(&r) else { return vec![f64::NAN; r.nrows()] };
        let mut re: Vec<f64> = eig.iter().map(|z| z.re).collect();
        re.sort_by(f64::total_cmp);
        re
    }

    /// The fastest growth of the frozen loop in continuous time, without sampling or
    /// delay (1/s; > 0: it grows): the largest real part of the eigenvalues of
    /// [[A_v + B_v K_dq, B_v K_z], [-1, 0]] (z' = -dv, the integral state), NaN if they
    /// could not be computed. A sampled loop that grows while this does not is the
    /// sampling's doing.
    pub fn continuous_growth_per_s(&self) -> f64 {
        let n = self.joints();
        let mut a = DMatrix::zeros(2 * n, 2 * n);
        a.view_mut((0, 0), (n, n)).copy_from(&(&self.a_v + &self.b_v * &self.k_dq));
        a.view_mut((0, n), (n, n)).copy_from(&(&self.b_v * &self.k_z));
        a.view_mut((n, 0), (n, n)).copy_from(&(-DMatrix::<f64>::identity(n, n)));
        crate::sampled::eigenvalues(&a).map_or(f64::NAN, |e| e.iter().map(|z| z.re).fold(f64::NEG_INFINITY, f64::max))
    }
}

/// Relative step of the central differences (the functions are smooth polynomials and
/// trigonometric terms of order 1: an error near 1e-10 relative).
const DIFF_STEP: f64 = 1e-6;

/// Central-difference Jacobian of `f` at `x` (columns: the inputs).
fn jacobian(x: &[f64], f: impl Fn(&Joints<f64>) -> Joints<f64>) -> DMatrix<f64> {
    let n = x.len();
    let x = Joints::from_slice(x).unwrap_or_default();
    let mut j = DMatrix::zeros(n, n);
    for i in 0..n {
        let step = DIFF_STEP * (1.0 + x[i].abs());
        let (mut up, mut down) = (x, x);
        up[i] += step;
        down[i] -= step;
        let (a, b) = (f(&up), f(&down));
        for r in 0..n {
            j[(r, i)] = (a[r] - b[r]) / (2.0 * step);
        }
    }
    j
}

/// n NaN: what a failed evaluation gives (the loop it enters is then not stable).
fn nan(n: usize) -> Joints<f64> {
    Joints::splat(n, f64::NAN).unwrap_or_default()
}

/// The arm of a scenario as the linearisation sees it: built once (a URDF arm's file is
/// read here), linearised at many frozen points.
#[derive(Debug, Clone)]
pub struct Linear<'s> {
    s: &'s Scenario,
    urdf: Option<SerialArm>,
}

impl<'s> Linear<'s> {
    pub fn of(s: &'s Scenario) -> Result<Linear<'s>, ScenarioError> {
        Ok(Linear { s, urdf: s.arm.serial_arm()? })
    }

    /// The gains of `law`: the scenario's when the scenario's law is `law`, else the
    /// defaults of `law` for this arm (the paper's for the paper's arm).
    fn gains(&self, law: Law) -> Gains {
        if law == self.s.controller.law {
            return self.s.gains();
        }
        let mut other = self.s.clone();
        other.controller.law = law;
        other.controller.kv = None;
        other.controller.ki = None;
        other.gains()
    }

    /// The loop of `law` at `p`.
    pub fn at(&self, law: Law, p: &Frozen) -> VelocityLoop {
        match &self.urdf {
            None => self.paper(law, p),
            Some(arm) => self.serial(arm, law, p),
        }
    }

    /// How fast the motion changes the arm's inertia at `p` (1/s): half the largest
    /// |lambda| of M(q)' x = lambda M(q) x, M' along the desired velocity (the paper's
    /// arm: its closed form; a URDF arm: central differences). It bounds the rate at
    /// which the term a frozen point leaves out, C's symmetric part M' / 2 against M, can
    /// make the frozen loop grow; NaN where M is not positive definite.
    pub fn inertia_rate_per_s(&self, p: &Frozen) -> f64 {
        let (m, m_dot) = match &self.urdf {
            None => {
                let arm = ArmModel::<f64>::new(&self.s.arm.params);
                let v2 = |x: &[f64]| Vector2::new(x[0], x[1]);
                let (q, qd) = (v2(&p.q_rad), v2(&p.dq_rad_s));
                let d = |m: nalgebra::Matrix2<f64>| DMatrix::from_iterator(2, 2, m.iter().copied());
                (d(arm.inertia(&q)), d(arm.inertia_dot(&q, &qd)))
            }
            Some(arm) => {
                let at = |t: f64| {
                    let q = Joints::from_fn_like(&p.q_rad, |i| p.q_rad[i] + t * p.dq_rad_s[i]);
                    arm.inertia(&q).unwrap_or_else(|_| DMatrix::repeat(q.len(), q.len(), f64::NAN))
                };
                (at(0.0), (at(RATE_STEP_S) - at(-RATE_STEP_S)) / (2.0 * RATE_STEP_S))
            }
        };
        let Some(l_inv) = m.cholesky().and_then(|c| c.l().try_inverse()) else { return f64::NAN };
        let sym = &l_inv * m_dot * l_inv.transpose();
        let sym = (&sym + sym.transpose()) / 2.0;
        nalgebra::SymmetricEigen::new(sym).eigenvalues.iter().fold(0.0, |a: f64, l| a.max(l.abs())) / 2.0
    }

    /// The paper's arm on its two-link model.
    fn paper(&self, law: Law, p: &Frozen) -> VelocityLoop {
        let s = self.s;
        let arm = ArmModel::<f64>::new(&s.arm.params);
        let model = ArmModel::<f64>::new(&s.arm.params.scaled_by(&s.controller.model_error));
        let params = LawParams::<f64>::new(law, &self.gains(law));
        let v2 = |x: &[f64]| Vector2::new(x[0], x[1]);
        let (q, qd, qdd) = (v2(&p.q_rad), v2(&p.dq_rad_s), v2(&p.ddq_rad_s2));
        let input = |dq: Vector2<f64>, z: Vector2<f64>| LawInput { q, dq, qd_dot: qd, qd_ddot: qdd, z };
        let tau0 = torque(&params, &model, &input(qd, Vector2::zeros()));
        let accel =
            |dq: &Joints<f64>| -> Joints<f64> { arm.forward_dynamics(&q, &v2(dq), &tau0).map_or(nan(2), Joints::from) };
        let law_at = |dq: Vector2<f64>, z: Vector2<f64>| Joints::from(torque(&params, &model, &input(dq, z)));
        let inv = arm.inertia(&q).try_inverse().unwrap_or(nalgebra::Matrix2::repeat(f64::NAN));
        VelocityLoop {
            a_v: jacobian(&p.dq_rad_s, accel),
            b_v: DMatrix::from_iterator(2, 2, inv.iter().copied()),
            k_dq: jacobian(&p.dq_rad_s, |dq| law_at(v2(dq), Vector2::zeros())),
            k_z: jacobian(&[0.0, 0.0], |z| law_at(qd, v2(z))),
        }
    }

    /// An arm from a URDF on its rigid-body model (the controller's model is the plant's).
    fn serial(&self, arm: &SerialArm, law: Law, p: &Frozen) -> VelocityLoop {
        let n = arm.dof();
        let g = self.gains(law);
        let gains = ArmGains { kv: g.kv, ki: g.ki };
        let zero = Joints::splat(n, 0.0).unwrap_or_default();
        let law_at = |dq: &[f64], z: &[f64]| -> Joints<f64> {
            let x = ArmLawInput {
                q_rad: &p.q_rad,
                dq_rad_s: dq,
                qd_dot_rad_s: &p.dq_rad_s,
                qd_ddot_rad_s2: &p.ddq_rad_s2,
                z_rad: z,
            };
            arm_torque(law, &gains, arm, &x).unwrap_or(nan(n))
        };
        let tau0 = law_at(&p.dq_rad_s, &zero);
        // the plant: M q'' = tau - C q' - g - B q' (Coulomb friction is noise here)
        let accel = |dq: &Joints<f64>| -> Joints<f64> {
            let tau = Joints::from_fn_like(dq, |i| tau0[i] - arm.joints[i].damping_nms * dq[i]);
            arm.forward_dynamics(&p.q_rad, dq, &tau).unwrap_or(nan(n))
        };
        let b_v =
            arm.inertia(&p.q_rad).ok().and_then(|m| m.try_inverse()).unwrap_or_else(|| DMatrix::repeat(n, n, f64::NAN));
        VelocityLoop {
            a_v: jacobian(&p.dq_rad_s, accel),
            b_v,
            k_dq: jacobian(&p.dq_rad_s, |dq| law_at(dq, &zero)),
            k_z: jacobian(&zero, |z| law_at(&p.dq_rad_s, z)),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use hil_common::trajectory::desired_velocity;

    #[test]
    fn the_desired_position_integrates_the_desired_velocity() {
        let pts = along_trajectory(&Motion::Eq21, &[0.0, 0.0].into(), 2.0, 5);
        assert_eq!(pts.len(), 5);
        assert!((pts[4].t_s - 2.0).abs() < 1e-12 && pts[0].q_rad == [0.0, 0.0]);
        // a finer integration of the same: trapezoid at 10 us
        let mut q = Vector2::zeros();
        for i in 0..100_000 {
            let t = f64::from(i) * 1e-5;
            q += (desired_velocity::<f64>(t) + desired_velocity::<f64>(t + 1e-5)) * 0.5e-5;
        }
        let got = Vector2::new(pts[2].q_rad[0], pts[2].q_rad[1]);
        assert!((got - q).norm() < 1e-8, "{got} vs {q}");
    }

    #[test]
    fn pd_plus_at_rest_is_the_inertia_and_the_gains() {
        // at rest C = 0: A_v = -M^-1 B, K_dq = -Kv, K_z = Ki
        let s = Scenario::default();
        let lp = Linear::of(&s).unwrap().at(Law::PdPlus, &at_rest(0.7));
        let g = Law::PdPlus.paper_gains();
        let m = ArmModel::<f64>::new(&s.arm.params).inertia(&Vector2::new(0.0, 0.7));
        let b = nalgebra::Matrix2::from_diagonal(&Vector2::new(s.arm.params.b1_nms, s.arm.params.b2_nms));
        let dm = |m: nalgebra::Matrix2<f64>| DMatrix::from_iterator(2, 2, m.iter().copied());
        assert!((&lp.a_v + dm(m.try_inverse().unwrap() * b)).amax() < 1e-7, "{}", lp.a_v);
        let diag = |x: &Joints<f64>| DMatrix::from_diagonal(&nalgebra::DVector::from_column_slice(x));
        assert!((&lp.k_dq + diag(&g.kv)).amax() < 1e-6);
        assert!((&lp.k_z - diag(&g.ki)).amax() < 1e-6);
    }

    /// The paper's arm from its URDF (the rigid-body path) linearises as its two-link
    /// model does (to the central differences' error).
    #[test]
    fn the_paper_arm_linearises_alike_on_both_models() {
        for law in Law::ALL {
            let mut s = Scenario::default();
            s.controller.law = law;
            let g = law.paper_gains();
            (s.controller.kv, s.controller.ki) = (Some(g.kv), Some(g.ki));
            let mut u = s.clone();
            u.arm.urdf = Some(concat!(env!("CARGO_MANIFEST_DIR"), "/../assets/arms/paper-two-link.urdf").into());
            let (two, rigid) = (Linear::of(&s).unwrap(), Linear::of(&u).unwrap());
            assert!(rigid.urdf.is_some());
            for p in along_trajectory(&s.desired(), &s.initial.q_rad, s.duration_s, 6) {
                let (a, b) = (two.at(law, &p), rigid.at(law, &p));
                for (x, y, what) in [
                    (&a.a_v, &b.a_v, "A_v"),
                    (&a.b_v, &b.b_v, "B_v"),
                    (&a.k_dq, &b.k_dq, "K_dq"),
                    (&a.k_z, &b.k_z, "K_z"),
                ] {
                    let err = (x - y).amax() / x.amax().max(1e-9);
                    assert!(err < 1e-6, "{law:?} at t = {}: {what} {x} vs {y}", p.t_s);
                }
            }
        }
    }
}
