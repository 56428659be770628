//! Coulomb stick-slip friction, solved once per substep at the velocity level.
//!
//! Friction f (N m, opposing motion) is set-valued at zero velocity. Per substep we
//! predict the friction-free velocity v_free = q' + dt M^-1 (tau - C q' - B q' - g) and
//! pick f with |f_i| <= fc_i so that each joint either stops exactly (stick: v_i = 0,
//! |f_i| < fc_i) or slides against it (slip: |f_i| = fc_i, sign f_i = sign v_i). This is
//! the time-stepping treatment of Coulomb friction: exact at zero velocity, and as
//! cheap and non-stiff as the smooth dynamics (no tanh with a tiny velocity scale).

use hil_common::joints::{JointMatrix, Joints, MAX_JOINTS};

/// Projected Gauss-Seidel sweeps per two joints (8 for the paper's arm, 28 for seven);
/// the 2x2 problem converges in a few.
const PGS_SWEEPS: usize = 8;

/// Coulomb friction levels per joint (N m); zero disables a joint's friction. With a
/// static level fs > fc a joint at rest holds up to fs, and a sliding one feels
/// fc + (fs - fc) exp(-(v / vs)^2) (the Stribeck curve).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Coulomb {
    pub fc_nm: Joints<f64>,
    /// Static level; equal to `fc_nm` for plain Coulomb friction.
    pub fs_nm: Joints<f64>,
    pub vs_rad_s: f64,
}

impl Coulomb {
    /// Plain Coulomb friction (no stiction).
    pub fn plain(fc_nm: [f64; 2]) -> Coulomb {
        Coulomb { fc_nm: fc_nm.into(), fs_nm: fc_nm.into(), vs_rad_s: 1.0 }
    }

    /// The most friction joint i can give at velocity `v`: fs at rest, the Stribeck
    /// curve when sliding (fc exactly without stiction).
    fn bound(&self, i: usize, v: f64) -> f64 {
        let (fc, fs) = (self.fc_nm[i], self.fs_nm[i]);
        if fs <= fc {
            fc
        } else if v == 0.0 {
            fs
        } else {
            fc + (fs - fc) * (-(v / self.vs_rad_s).powi(2)).exp()
        }
    }

    pub fn is_off(&self) -> bool {
        self.fc_nm.iter().all(|f| *f == 0.0)
    }
}

/// The friction of one substep and which joints stick.
#[derive(Debug, Clone, PartialEq)]
pub struct FrictionSolution {
    pub f_nm: Joints<f64>,
    pub stuck: Joints<bool>,
}

/// Every joint with friction sliding through the substep: the friction (each joint's
/// bound, against its motion) and M^-1 f.
#[derive(Debug, Clone, PartialEq)]
pub struct Sliding {
    pub f_nm: Joints<f64>,
    pub m_inv_f: Joints<f64>,
}

impl Coulomb {
    /// The n-joint friction without M^-1 when every joint with friction slides: the
    /// guess f_i = bound_i sign(v_free_i), v_free = q' + dt `acc` (`acc` = M^-1 times
    /// the friction-free right-hand side), is the solution of [`Self::solve`]'s problem
    /// (its unique one, W = M^-1 dt positive definite) when each such joint's velocity
    /// after the substep, v_free - dt M^-1 f, keeps that sign: each f_i is then at its
    /// bound on the side that opposes the joint's motion, the fixed point the projected
    /// Gauss-Seidel sweeps converge to. Where they converge within their budget the two
    /// agree bit for bit; where coupled
    /// joints slide within a hair of stopping, the sweeps can run out first and return an
    /// iterate inside the bounds marked stuck, and this is the exact solution instead.
    /// None: a joint may stop (or the guess is not that solution); `solve` is M^-1
    /// applied to a vector (by Cholesky).
    pub fn sliding(
        &self,
        acc: &[f64],
        dq: &[f64],
        dt_s: f64,
        solve: impl Fn(&[f64]) -> Joints<f64>,
    ) -> Option<Sliding> {
        let n = dq.len();
        let mut f = Joints::splat(n, 0.0).ok()?;
        for i in 0..n {
            if self.fc_nm[i] == 0.0 {
                continue;
            }
            let v_free = dq[i] + acc[i] * dt_s;
            if v_free == 0.0 || !v_free.is_finite() {
                return None;
            }
            f[i] = self.bound(i, dq[i]).copysign(v_free);
        }
        let m_inv_f = solve(&f);
        let keeps = (0..n).all(|i| self.fc_nm[i] == 0.0 || (dq[i] + (acc[i] - m_inv_f[i]) * dt_s) * f[i] > 0.0);
        keeps.then_some(Sliding { f_nm: f, m_inv_f })
    }

    /// Friction over the next substep of `dt_s` from velocity `dq`, given M(q)^-1 and the
    /// friction-free right-hand side `free` of eq. (7) (tau - C q' - B q' - g): projected
    /// Gauss-Seidel, each joint against the friction of all the others.
    pub fn solve(&self, m_inv: &JointMatrix, free: &[f64], dq: &[f64], dt_s: f64) -> FrictionSolution {
        let n = dq.len();
        let mut f = Joints::splat(n, 0.0).unwrap_or_default();
        let mut stuck = Joints::splat(n, false).unwrap_or_default();
        if self.is_off() {
            return FrictionSolution { f_nm: f, stuck };
        }
        let acc = m_inv.times(free);
        let v_free = Joints::from_fn_like(&f, |i| dq[i] + acc[i] * dt_s);
        // W = M^-1 dt and the bounds once, not in every sweep (the same values, the same
        // sums: the result is bit for bit the same)
        let mut w = [[0.0; MAX_JOINTS]; MAX_JOINTS];
        for (i, row) in w.iter_mut().enumerate().take(n) {
            for (j, x) in row.iter_mut().enumerate().take(n) {
                *x = m_inv[(i, j)] * dt_s;
            }
        }
        let bounds = Joints::from_fn_like(&f, |i| self.bound(i, dq[i]));
        for _ in 0..PGS_SWEEPS * n.max(2) / 2 {
            let before = f;
            for i in 0..n {
                if self.fc_nm[i] == 0.0 {
                    continue;
                }
                let row = &w[i];
                let others: f64 = (0..n).filter(|j| *j != i).map(|j| row[j] * f[j]).sum();
                let stop = (v_free[i] - others) / row[i];
                let bound = bounds[i];
                stuck[i] = stop.abs() <= bound;
                f[i] = stop.clamp(-bound, bound);
            }
            if f == before {
                break;
            }
        }
        FrictionSolution { f_nm: f, stuck }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::body::{JointState, PaperBody};
    use hil_common::arm::{ArmModel, ArmParams};
    use nalgebra::Vector2;

    const DT: f64 = 2.5e-4;

    fn rest() -> JointState {
        JointState { q_rad: [0.0, 0.0].into(), dq_rad_s: [0.0, 0.0].into() }
    }

    /// A substep of the paper's arm, as the board takes it.
    fn step(c: &Coulomb, m: &ArmModel<f64>, x: &JointState, tau: [f64; 2]) -> JointState {
        PaperBody::new(m.clone()).substep(x, &tau.into(), c, DT).unwrap()
    }

    fn norm(x: &Joints<f64>) -> f64 {
        x.iter().map(|v| v * v).sum::<f64>().sqrt()
    }

    /// Two strongly coupled joints (M = [[2, 1.5], [1.5, 1.3]]) sliding so slowly that
    /// the friction leaves them 1e-5 rad/s after the substep: the sweeps run out of
    /// budget inside the bounds (and would mark both stuck); the shortcut gives the
    /// problem's exact solution, both at their bounds against the motion, still sliding.
    #[test]
    fn sliding_is_the_exact_solution_where_the_sweeps_stop_short() {
        let c = Coulomb { fc_nm: [0.5, 0.4].into(), fs_nm: [0.5, 0.4].into(), vs_rad_s: 1.0 };
        let m = nalgebra::Matrix2::new(2.0, 1.5, 1.5, 1.3);
        let m_inv = m.try_inverse().unwrap();
        let w = m_inv * DT;
        // q' = W b + 1e-5: under f = b the velocity after the substep is 1e-5 each
        let dq = w * Vector2::new(0.5, 0.4) + Vector2::new(1e-5, 1e-5);
        let acc = [0.0, 0.0];
        // the sweeps, from the same problem (free = 0): out of budget, both marked stuck
        let mut w_inv = JointMatrix::zeros(2).unwrap();
        for (i, j) in [(0, 0), (0, 1), (1, 0), (1, 1)] {
            w_inv[(i, j)] = m_inv[(i, j)];
        }
        let pgs = c.solve(&w_inv, &[0.0, 0.0], dq.as_slice(), DT);
        assert_eq!(pgs.stuck, [true, true], "{pgs:?}");
        let sl = c.sliding(&acc, dq.as_slice(), DT, |x| (m_inv * Vector2::new(x[0], x[1])).into()).unwrap();
        assert_eq!(sl.f_nm, [0.5, 0.4]);
        for i in 0..2 {
            let after = dq[i] - DT * sl.m_inv_f[i];
            assert!(after > 0.0 && (after - 1e-5).abs() < 1e-12, "joint {i}: {after}");
        }
    }

    #[test]
    fn torque_below_breakaway_does_not_move_the_arm() {
        let m = ArmModel::new(&ArmParams::PAPER);
        let c = Coulomb::plain([7.17, 1.734]);
        let mut x = rest();
        for _ in 0..4000 {
            x = step(&c, &m, &x, [7.0, 1.7]);
        }
        assert_eq!(x.dq_rad_s, [0.0, 0.0]);
        assert!(norm(&x.q_rad) < 1e-9, "{:?}", x.q_rad);
    }

    #[test]
    fn torque_above_breakaway_moves_it() {
        let m = ArmModel::new(&ArmParams::PAPER);
        let c = Coulomb::plain([7.17, 1.734]);
        let mut x = rest();
        for _ in 0..40 {
            x = step(&c, &m, &x, [20.0, 0.0]);
        }
        assert!(x.dq_rad_s[0] > 0.01, "{:?}", x.dq_rad_s);
    }

    #[test]
    fn stiction_holds_above_the_coulomb_level_until_breakaway() {
        let m = ArmModel::new(&ArmParams::PAPER);
        let c = Coulomb { fc_nm: [7.17, 1.734].into(), fs_nm: [10.0, 2.5].into(), vs_rad_s: 0.05 };
        // 9 N m: above Coulomb, below static: the arm stays
        let mut x = rest();
        for _ in 0..4000 {
            x = step(&c, &m, &x, [9.0, 0.0]);
        }
        assert_eq!(x.dq_rad_s, [0.0, 0.0]);
        // 11 N m breaks away, and once sliding the friction falls towards 7.17
        for _ in 0..400 {
            x = step(&c, &m, &x, [11.0, 0.0]);
        }
        assert!(x.dq_rad_s[0] > 0.02, "{:?}", x.dq_rad_s);
        let sliding = c.bound(0, x.dq_rad_s[0]);
        assert!(sliding < 10.0 && sliding > 7.17, "{sliding}");
        assert!((c.bound(0, 1.0) - 7.17).abs() < 1e-6 && c.bound(0, 0.0) == 10.0);
    }

    #[test]
    fn a_sliding_joint_stops_exactly_and_stays_stopped() {
        // joint 2 alone (joint 1 held by a large friction), spinning, no torque
        let m = ArmModel::new(&ArmParams { b1_nms: 0.0, b2_nms: 0.0, g_m_s2: 0.0, ..ArmParams::PAPER });
        let c = Coulomb::plain([1e4, 1.734]);
        let mut x = JointState { q_rad: [0.0, 0.0].into(), dq_rad_s: [0.0, 2.0].into() };
        let mut stopped_at = None;
        for k in 0..8000 {
            x = step(&c, &m, &x, [0.0, 0.0]);
            assert!(x.dq_rad_s[1] >= 0.0, "friction reversed the motion at substep {k}");
            if x.dq_rad_s[1] == 0.0 && stopped_at.is_none() {
                stopped_at = Some(k as f64 * DT);
            }
        }
        // Coulomb deceleration fc / J on joint 2 while joint 1 is stuck: t_stop = J dq0 / fc
        let j22 = m.inertia(&Vector2::zeros())[(1, 1)];
        let t_expected = j22 * 2.0 / 1.734;
        let t = stopped_at.expect("joint 2 never stopped");
        assert!((t - t_expected).abs() < 2.0 * DT, "stopped at {t}, expected {t_expected}");
        assert_eq!(x.dq_rad_s[1], 0.0);
    }
}
