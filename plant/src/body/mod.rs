//! The arm's body the board integrates: eq. (7), M(q) q'' + C(q, q') q' + B q' + g(q) =
//! tau, with Coulomb friction solved per substep ([`crate::friction`]).
//!
//! Inputs: the state at a substep's start and the motors' torque, held over it. State:
//! none (the arm's model). Output: the state at the substep's end (None: M(q) singular).
//! Two arms, one integrator: the paper's closed form of section 4 ([`paper`]) and a
//! URDF arm's rigid-body dynamics ([`urdf`]) each give the friction's solve M(q)^-1 and
//! q'', and [`rk4`] is the one fixed-step RK4 both take (a URDF arm's stiff dampers take
//! the IMEX scheme of [`urdf`] instead).

pub mod paper;
pub mod urdf;

use crate::friction::Coulomb;
use hil_common::joints::Joints;
pub use paper::PaperBody;
use std::sync::Arc;
pub use urdf::UrdfBody;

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

/// The arm's body: the paper's closed form of section 4 (the code path of the paper's
/// runs), or a URDF arm's n-joint dynamics.
#[derive(Debug, Clone)]
pub enum Body {
    Paper(PaperBody),
    Urdf(Arc<UrdfBody>),
}

impl Body {
    pub fn joints(&self) -> usize {
        match self {
            Body::Paper(_) => 2,
            Body::Urdf(b) => b.arm.dof(),
        }
    }

    /// One substep of `dt_s` from `x` under the motors' torque `tau_nm` with Coulomb
    /// friction (None: M(q) singular).
    pub fn substep(&self, x: &JointState, tau_nm: &Joints<f64>, coulomb: &Coulomb, dt_s: f64) -> Option<JointState> {
        match self {
            Body::Paper(b) => b.substep(x, tau_nm, coulomb, dt_s),
            Body::Urdf(b) => b.substep(x, tau_nm, coulomb, dt_s),
        }
    }
}

/// What the friction's solve at a substep's start leaves for the integrator, in the
/// arm's coordinates `V`.
#[derive(Debug, Clone, Copy)]
pub struct FrictionStart<V> {
    /// The motors' torque less the Coulomb friction, held over the substep.
    pub tau_nm: V,
    /// The joints friction holds: at rest after the substep.
    pub stuck: Joints<bool>,
    /// q'' at the start under `tau_nm`.
    pub a1: V,
}

/// Joint values the integrator works on: [`Joints`] for n joints, the paper's arm's
/// `Vector2` (its closed form's own type). Both do the same arithmetic, joint by joint.
pub trait Coords: Copy {
    /// self + b s
    fn axpy(&self, b: &Self, s: f64) -> Self;
    /// self + (k1 + 2 k2 + 2 k3 + k4) s, RK4's combination
    fn rk4_sum(&self, k: [&Self; 4], s: f64) -> Self;
    /// Joint i set to 0.
    fn zero_at(&mut self, i: usize);
}

impl Coords for Joints<f64> {
    fn axpy(&self, b: &Self, s: f64) -> Self {
        self.zip_map(b, |a, b| a + b * s)
    }
    fn rk4_sum(&self, [k1, k2, k3, k4]: [&Self; 4], s: f64) -> Self {
        Joints::from_fn_like(self, |i| self[i] + (k1[i] + k2[i] * 2.0 + k3[i] * 2.0 + k4[i]) * s)
    }
    fn zero_at(&mut self, i: usize) {
        self[i] = 0.0;
    }
}

impl Coords for nalgebra::Vector2<f64> {
    fn axpy(&self, b: &Self, s: f64) -> Self {
        self + b * s
    }
    fn rk4_sum(&self, [k1, k2, k3, k4]: [&Self; 4], s: f64) -> Self {
        self + (k1 + k2 * 2.0 + k3 * 2.0 + k4) * s
    }
    fn zero_at(&mut self, i: usize) {
        self[i] = 0.0;
    }
}

/// One fixed-step RK4 step of `dt_s` on eq. (7) from (q, q'), the friction solved at its
/// start (`f`), `accel(q, q', tau)` the arm's q'': the next (q, q').
pub fn rk4<V: Coords>((q, v): (&V, &V), f: &FrictionStart<V>, dt_s: f64, accel: impl Fn(&V, &V, &V) -> V) -> (V, V) {
    let tau = &f.tau_nm;
    let half = dt_s / 2.0;
    let (q2, v2) = (q.axpy(v, half), v.axpy(&f.a1, half));
    let a2 = accel(&q2, &v2, tau);
    let (q3, v3) = (q.axpy(&v2, half), v.axpy(&a2, half));
    let a3 = accel(&q3, &v3, tau);
    let (q4, v4) = (q.axpy(&v3, dt_s), v.axpy(&a3, dt_s));
    let a4 = accel(&q4, &v4, tau);
    let sixth = dt_s / 6.0;
    let q_next = q.rk4_sum([v, &v2, &v3, &v4], sixth);
    let mut dq_next = v.rk4_sum([&f.a1, &a2, &a3, &a4], sixth);
    for (i, stuck) in f.stuck.iter().enumerate() {
        if *stuck {
            dq_next.zero_at(i);
        }
    }
    (q_next, dq_next)
}
