//! A URDF arm's body for the board: eq. (7) for n joints,
//! M(q) q'' + C(q, q') q' + g(q) + B q' = tau, with M by CRBA and C q' + g by RNEA
//! ([`hil_common::robot`]), B the joints' `<dynamics damping>`; Coulomb friction solved
//! per substep as for the paper's arm ([`crate::friction`]).
//!
//! A substep is fixed-step RK4 on the whole of eq. (7), as long as the stiffest damper's
//! rate (B_i against the inertia it moves, up to [`UrdfBody::damping_rate_per_s`]) times
//! the step is within [`RK4_DAMPING_LIMIT`]: every arm whose damping is light (the
//! paper's, the Panda's, the UR5's none) integrates as it always did. Past it (xArm7's
//! 2-10 N m s/rad on light links: rates of 10^4-10^5 /s, far past explicit RK4's
//! stability limit of 2.78 / dt) the damping is taken implicitly: the IMEX Runge-Kutta
//! scheme ARS(2,2,2) (Ascher, Ruuth and Spiteri, "Implicit-explicit Runge-Kutta methods
//! for time-dependent partial differential equations", Appl. Numer. Math. 25, 1997),
//! explicit in the rest of the dynamics, L-stable and stiffly accurate in the damping
//! (as MuJoCo's implicit integrators take joint damping): stable at every step, a damper
//! only takes energy out, and a stiffly damped joint's terminal velocity comes out right
//! at any step (a splitting of the damping from the rest does not: it gets it wrong by a
//! factor that depends on the step).

use super::{Coords, FrictionStart, JointState, rk4};
use crate::friction::Coulomb;
use hil_common::joints::Joints;
use hil_common::robot::SerialArm;
use hil_common::robot::dynamics::Angles;

/// The arm and its viscous friction.
#[derive(Debug, Clone)]
pub struct UrdfBody {
    pub arm: SerialArm,
    damping_nms: Joints<f64>,
    /// An upper bound of the fastest damping rate, the largest eigenvalue of M(q)^-1 B
    /// (1/s): its trace, sum B_i (M^-1)_ii, at most over configurations spread over the
    /// joints' ranges, times [`RATE_MARGIN`]; 0 without damping.
    pub damping_rate_per_s: f64,
}

/// ARS(2,2,2)'s gamma = 1 - 1/sqrt(2) (its implicit part L-stable: R(z) -> 0 as
/// z -> -inf, a stiff damper's velocity decays, never rings) and delta = 1 - 1/(2 gamma).
const ARS_GAMMA: f64 = 1.0 - std::f64::consts::FRAC_1_SQRT_2;
const ARS_DELTA: f64 = 1.0 - 1.0 / (2.0 * ARS_GAMMA);

/// The largest dt x (damping rate) at which a substep is explicit RK4 (its stability
/// function on the negative real axis is within 1e-3 of exp there; its limit is 2.78).
pub const RK4_DAMPING_LIMIT: f64 = 0.5;

/// Configurations the damping rate is taken over (and the factor over their largest).
const RATE_SAMPLES: usize = 64;
const RATE_MARGIN: f64 = 2.0;

impl UrdfBody {
    /// The body of `arm` (at most [`hil_common::joints::MAX_JOINTS`] joints, as every
    /// [`SerialArm`] from a URDF).
    pub fn new(arm: SerialArm) -> Self {
        let damping_nms = Joints::try_from_fn(arm.dof(), |i| arm.joints[i].damping_nms).unwrap_or_default();
        Self::with_damping(arm, damping_nms)
    }

    /// The body of `arm` with the joints' viscous damping `damping_nms` (N m s/rad).
    pub fn with_damping(arm: SerialArm, damping_nms: Joints<f64>) -> Self {
        let damping_rate_per_s = damping_rate(&arm, &damping_nms);
        UrdfBody { arm, damping_nms, damping_rate_per_s }
    }

    /// The substep of `dt_s` takes the damping implicitly.
    pub fn is_stiff_at(&self, dt_s: f64) -> bool {
        self.damping_rate_per_s * dt_s > RK4_DAMPING_LIMIT
    }

    /// tau - B q' (the motors' torque less viscous friction).
    fn undamped(&self, dq: &Joints<f64>, tau: &Joints<f64>) -> Joints<f64> {
        Joints::from_fn_like(dq, |i| tau[i] - self.damping_nms[i] * dq[i])
    }

    /// q'' of eq. (7) for torque `tau` (NaN where M(q) is singular: the board diverges).
    fn accel(&self, near: &Angles, q: &Joints<f64>, dq: &Joints<f64>, tau: &Joints<f64>) -> Joints<f64> {
        self.accel_without_damping(near, q, dq, &self.undamped(dq, tau))
    }

    /// One substep of `dt_s` under the motors' torque `tau_nm` with Coulomb friction:
    /// the next state (None: M(q) singular).
    pub fn substep(&self, x: &JointState, tau_nm: &Joints<f64>, coulomb: &Coulomb, dt_s: f64) -> Option<JointState> {
        self.substep_as(self.is_stiff_at(dt_s), x, tau_nm, coulomb, dt_s)
    }

    /// [`UrdfBody::substep`] by the method named (`implicit`: ARS(2,2,2), else RK4):
    /// step doubling compares a method with itself at half the step.
    pub fn substep_as(
        &self,
        implicit: bool,
        x: &JointState,
        tau_nm: &Joints<f64>,
        coulomb: &Coulomb,
        dt_s: f64,
    ) -> Option<JointState> {
        if implicit { self.imex(x, tau_nm, coulomb, dt_s) } else { self.rk4(x, tau_nm, coulomb, dt_s) }
    }

    /// Coulomb friction at the step's start: the torque left to move the arm, the joints
    /// friction holds and q'' there (`damped`: with the damping in q'', as RK4 takes it).
    fn friction_at(
        &self,
        x: &JointState,
        tau_nm: &Joints<f64>,
        coulomb: &Coulomb,
        dt_s: f64,
        (near, damped): (&Angles, bool),
    ) -> Option<FrictionStart<Joints<f64>>> {
        let (q, v) = (&x.q_rad, &x.dq_rad_s);
        if coulomb.is_off() {
            let a1 =
                if damped { self.accel(near, q, v, tau_nm) } else { self.accel_without_damping(near, q, v, tau_nm) };
            return Some(FrictionStart { tau_nm: *tau_nm, stuck: v.map(|_| false), a1 });
        }
        let (m, bias) = self.arm.mass_and_bias(near, q, v).ok()?;
        if damped {
            // M(q)^-1 and tau - C q' - B q' - g for the friction's solve, then q''; while
            // every joint slides, two solves instead of M^-1 ([`Coulomb::sliding`])
            let free = self.undamped(v, tau_nm).zip_map(&bias, |t, b| t - b);
            let chol = m.cholesky()?;
            let acc = chol.solve(&free);
            if let Some(sl) = coulomb.sliding(&acc, v, dt_s, |x| chol.solve(x)) {
                let a1 = acc.zip_map(&sl.m_inv_f, |a, b| a - b);
                let stuck = v.map(|_| false);
                return Some(FrictionStart { tau_nm: tau_nm.zip_map(&sl.f_nm, |t, f| t - f), stuck, a1 });
            }
            let m_inv = chol.inverse();
            let fr = coulomb.solve(&m_inv, &free, v, dt_s);
            let a1 = m_inv.times(&free.zip_map(&fr.f_nm, |a, f| a - f));
            return Some(FrictionStart { tau_nm: tau_nm.zip_map(&fr.f_nm, |t, f| t - f), stuck: fr.stuck, a1 });
        }
        // the implicit step: the friction's solve predicts the velocity as implicit Euler
        // does, v + dt (M + dt B)^-1 (tau - C q' - g - B q'), so that a stiffly damped
        // joint's torque reaches the others through M as the damper leaves it (an
        // undamped prediction puts (M_ij / M_jj) B_j q'_j on a held joint i); q'' itself
        // without the damping, which the scheme takes implicitly
        let free = tau_nm.zip_map(&bias, |t, b| t - b);
        let mut md = m;
        for (i, b) in self.damping_nms.iter().enumerate() {
            md[(i, i)] += dt_s * b;
        }
        let md_inv = md.cholesky()?.inverse();
        let fr = coulomb.solve(&md_inv, &self.undamped(v, &free), v, dt_s);
        let a1 = m.cholesky()?.solve(&free.zip_map(&fr.f_nm, |a, f| a - f));
        Some(FrictionStart { tau_nm: tau_nm.zip_map(&fr.f_nm, |t, f| t - f), stuck: fr.stuck, a1 })
    }

    /// M(q)^-1 (tau - C q' - g), the damping left out.
    fn accel_without_damping(
        &self,
        near: &Angles,
        q: &Joints<f64>,
        dq: &Joints<f64>,
        tau: &Joints<f64>,
    ) -> Joints<f64> {
        match self.arm.forward_dynamics_near(near, q, dq, tau) {
            Ok(a) => a,
            Err(_) => dq.map(|_| f64::NAN),
        }
    }

    /// Fixed-step RK4 on eq. (7), Coulomb friction solved at the step's start.
    fn rk4(&self, x: &JointState, tau_nm: &Joints<f64>, coulomb: &Coulomb, dt_s: f64) -> Option<JointState> {
        // the stages' angles are within a step's motion of the start's: their sines and
        // cosines from its (`Angles`)
        let near = self.arm.angles(&x.q_rad);
        let start = self.friction_at(x, tau_nm, coulomb, dt_s, (&near, true))?;
        let (q_rad, dq_rad_s) = rk4((&x.q_rad, &x.dq_rad_s), &start, dt_s, |q, v, tau| self.accel(&near, q, v, tau));
        Some(JointState { q_rad, dq_rad_s })
    }

    /// (M(q) + g dt B) v = M(q) w: a stage's velocity with the damping implicit.
    fn implicit_velocity(&self, q: &Joints<f64>, w: &Joints<f64>, dt_s: f64) -> Option<Joints<f64>> {
        let mut a = self.arm.mass_matrix(q);
        let m_w = a.times(w);
        for (i, b) in self.damping_nms.iter().enumerate() {
            a[(i, i)] += ARS_GAMMA * dt_s * b;
        }
        Some(a.cholesky()?.solve(&m_w))
    }

    /// ARS(2,2,2): stages at c = (0, gamma, 1); explicit in q' = v and in M^-1 (tau - C q'
    /// - g - F_c), implicit in -M^-1 B v; the last stage is the step (stiffly accurate).
    fn imex(&self, x: &JointState, tau_nm: &Joints<f64>, coulomb: &Coulomb, dt_s: f64) -> Option<JointState> {
        let (q, v) = (&x.q_rad, &x.dq_rad_s);
        let near = self.arm.angles(q);
        let FrictionStart { tau_nm: tau, stuck, a1 } = self.friction_at(x, tau_nm, coulomb, dt_s, (&near, false))?;
        let (g, d) = (ARS_GAMMA, ARS_DELTA);
        // stage 2
        let q2 = q.axpy(v, g * dt_s);
        let w2 = v.axpy(&a1, g * dt_s);
        let v2 = self.implicit_velocity(&q2, &w2, dt_s)?;
        // its damping term -M^-1 B v2, from its own equation: v2 = w2 + g dt k2
        let k2 = Joints::from_fn_like(v, |i| (v2[i] - w2[i]) / (g * dt_s));
        let a2 = self.accel_without_damping(&near, &q2, &v2, &tau);
        // stage 3, the step
        let q3 = Joints::from_fn_like(q, |i| q[i] + dt_s * (d * v[i] + (1.0 - d) * v2[i]));
        let w3 = Joints::from_fn_like(v, |i| v[i] + dt_s * (d * a1[i] + (1.0 - d) * a2[i] + (1.0 - g) * k2[i]));
        let v3 = self.implicit_velocity(&q3, &w3, dt_s)?;
        let dq_rad_s = Joints::from_fn_like(&v3, |i| if stuck[i] { 0.0 } else { v3[i] });
        Some(JointState { q_rad: q3, dq_rad_s })
    }

    /// Kinetic energy 1/2 q'^T M(q) q' (for conservation checks without gravity).
    pub fn kinetic_energy(&self, x: &JointState) -> f64 {
        let mv = self.arm.mass_matrix(&x.q_rad).times(&x.dq_rad_s);
        0.5 * mv.iter().zip(x.dq_rad_s.iter()).map(|(a, b)| a * b).sum::<f64>()
    }
}

/// [`UrdfBody::damping_rate_per_s`]: sum B_i (M(q)^-1)_ii, the largest over q = 0 and
/// configurations spread over each joint's range ([-pi, pi] where it has none) by a
/// fixed sequence, times [`RATE_MARGIN`].
fn damping_rate(arm: &SerialArm, damping_nms: &Joints<f64>) -> f64 {
    if damping_nms.iter().all(|b| *b == 0.0) {
        return 0.0;
    }
    let n = arm.dof();
    let mut worst = 0.0f64;
    for k in 0..RATE_SAMPLES {
        let q = Joints::try_from_fn(n, |i| {
            let (lo, hi) = arm.joints[i]
                .limits
                .map(|l| (l.lower_rad, l.upper_rad))
                .filter(|(lo, hi)| lo.is_finite() && hi.is_finite())
                .unwrap_or((-std::f64::consts::PI, std::f64::consts::PI));
            // a Weyl sequence per joint: evenly spread, the same on every machine
            let u = if k == 0 { 0.5 } else { ((k * (2 * i + 3)) as f64 * 0.618_033_988_749_894_9).fract() };
            if k == 0 && lo <= 0.0 && 0.0 <= hi { 0.0 } else { lo + u * (hi - lo) }
        })
        .unwrap_or_default();
        let Some(chol) = arm.mass_matrix(&q).cholesky() else { continue };
        let inv = chol.inverse();
        worst = worst.max((0..n).map(|i| damping_nms[i] * inv[(i, i)]).sum());
    }
    worst * RATE_MARGIN
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::path::Path;

    fn panda() -> UrdfBody {
        let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../examples/arms/panda.urdf");
        let mut arm = SerialArm::from_urdf_file(&path, None, None).unwrap();
        arm.set_gravity(0.0);
        UrdfBody::with_damping(arm, Joints::splat(7, 0.0).unwrap())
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

    /// While every joint slides, the friction without M^-1 ([`Coulomb::sliding`]) is the
    /// projected Gauss-Seidel's, bit for bit (each joint at its bound against its
    /// motion); where the sweeps stick a joint, the shortcut declines. Over states from
    /// slow (some joints stop) to fast (all slide), with stiction.
    #[test]
    fn sliding_friction_is_the_solve_without_the_inverse() {
        let b = panda();
        let c = Coulomb { fc_nm: Joints::splat(7, 0.5).unwrap(), fs_nm: Joints::splat(7, 0.8).unwrap(), vs_rad_s: 0.1 };
        let (mut slid, mut declined) = (0, 0);
        for k in 0..200 {
            let speed = 0.002 * k as f64;
            let q = Joints::try_from_fn(7, |i| ((k * 7 + i) as f64 * 0.37).sin()).unwrap();
            let dq = Joints::try_from_fn(7, |i| ((k * 5 + i) as f64 * 0.91).cos() * speed).unwrap();
            let tau = Joints::try_from_fn(7, |i| ((k + i) as f64).sin() * 3.0).unwrap();
            let (m, bias) = b.arm.mass_and_bias(&b.arm.angles(&q), &q, &dq).unwrap();
            let free = tau.zip_map(&bias, |t, b| t - b);
            let chol = m.cholesky().unwrap();
            let acc = chol.solve(&free);
            let pgs = c.solve(&chol.inverse(), &free, &dq, 1e-3);
            match c.sliding(&acc, &dq, 1e-3, |v| chol.solve(v)) {
                Some(sl) => {
                    slid += 1;
                    assert_eq!(sl.f_nm, pgs.f_nm, "state {k}");
                    assert!(pgs.stuck.iter().all(|s| !s), "state {k}: {:?}", pgs.stuck);
                }
                None => declined += 1,
            }
        }
        assert!(slid > 20 && declined > 20, "slid {slid}, declined {declined}");
    }

    fn off() -> Coulomb {
        Coulomb { fc_nm: Joints::splat(7, 0.0).unwrap(), fs_nm: Joints::splat(7, 0.0).unwrap(), vs_rad_s: 1.0 }
    }

    fn moving() -> JointState {
        JointState {
            q_rad: [0.1, -0.3, 0.2, -1.5, 0.4, 1.2, -0.2].into(),
            dq_rad_s: [0.5, -0.4, 0.3, 0.6, -0.8, 0.7, 1.0].into(),
        }
    }

    /// A damper only takes energy out, however stiff: 1000 N m s/rad on every joint of
    /// the Panda (rates up to ~10^5 /s, 25x explicit RK4's limit at 0.25 ms) leaves the
    /// kinetic energy falling at every substep and the arm at rest, not diverged.
    #[test]
    fn a_stiff_damper_dissipates_at_any_step() {
        let b = UrdfBody::with_damping(panda().arm, Joints::splat(7, 1000.0).unwrap());
        assert!(b.is_stiff_at(2.5e-4), "{}", b.damping_rate_per_s);
        let tau = Joints::splat(7, 0.0).unwrap();
        let mut x = moving();
        let mut e = b.kinetic_energy(&x);
        for _ in 0..400 {
            x = b.substep(&x, &tau, &off(), 2.5e-4).unwrap();
            let e1 = b.kinetic_energy(&x);
            assert!(x.is_finite() && e1 <= e, "{e} -> {e1}");
            e = e1;
        }
        assert!(e < 1e-12, "{e}");
        // under a constant torque each joint reaches its damper's terminal velocity
        // tau_i / B_i (gravity off, slow enough for C q' to vanish), at any step
        let tau: Joints<f64> = [2.0, -1.0, 0.5, 1.0, -0.3, 0.2, 0.1].into();
        for dt_s in [1e-3, 2.5e-4, 1e-5] {
            let mut x = moving();
            for _ in 0..(0.1 / dt_s) as usize {
                x = b.substep(&x, &tau, &off(), dt_s).unwrap();
            }
            for i in 0..7 {
                let want = tau[i] / 1000.0;
                assert!((x.dq_rad_s[i] - want).abs() < 1e-3 * want.abs(), "dt {dt_s}, joint {i}: {:?}", x.dq_rad_s);
            }
        }
    }

    /// With damping, the result does not depend on the step: 1 ms in one substep against
    /// 16, under a constant torque with xArm7's damping (2-10 N m s/rad).
    #[test]
    fn a_damped_arm_converges_as_the_step_shrinks() {
        let b = UrdfBody::with_damping(panda().arm, [10.0, 10.0, 5.0, 5.0, 5.0, 2.0, 2.0].into());
        let tau: Joints<f64> = [2.0, -1.0, 0.5, 1.0, -0.3, 0.2, 0.1].into();
        let run = |substeps: u32| {
            let mut x = moving();
            for _ in 0..200 * substeps {
                x = b.substep(&x, &tau, &off(), 1e-3 / f64::from(substeps)).unwrap();
            }
            x
        };
        let (coarse, fine) = (run(1), run(16));
        let scale = fine.dq_rad_s.iter().fold(0.0f64, |m, v| m.max(v.abs()));
        for i in 0..7 {
            assert!((coarse.dq_rad_s[i] - fine.dq_rad_s[i]).abs() < 2e-3 * scale, "joint {i}: {coarse:?} {fine:?}");
            assert!((coarse.q_rad[i] - fine.q_rad[i]).abs() < 1e-4, "joint {i}: {coarse:?} {fine:?}");
        }
    }
}
