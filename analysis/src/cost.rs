//! The expected cost: the stationary mean-square velocity error of the loop under noise,
//! with constant or random command delays (Jitterbug's method, at the tick).
//!
//! Noise: the encoder's quantisation as measurement noise on the positions (variance
//! q^2/12 per joint, q one count; it enters the backward difference twice, as
//! eps_k - eps_k-1) and the unmodelled Coulomb torque as a torque disturbance held over
//! each tick (variance fc^2 per joint, white at the tick rate: it flips with the
//! velocity's sign, so this overstates its fast part and the cost is an upper figure).
//!
//! Random delays: each command's delay in whole ticks is drawn independently from the
//! scenario's links; the board keeps the newest command that has arrived, so the mode
//! a_k, the age of the command in force over [t_k, t_k+1), is a Markov chain: from a the
//! next age is the smallest b in 0..=a whose command arrives now (its hazard), else a+1.
//! The loop is then a Markov jump linear system X_k+1 = F(a_k) X_k + G(a_k) n_k; its
//! second moments Q_a = E[X X^T 1{a}] obey Q'_b = F_b (sum_a P_ab Q_a) F_b^T + pi_b G W G^T.
//! It is mean-square stable when they converge; J = sum_a tr(C Q_a C^T), C the velocity
//! rows. Whole ticks: exact for `next-tick`, conservative by up to h for `on-arrival`.

use crate::arm_loop::{position_rows, velocity_rows};
use crate::expm::zoh;
use crate::sampled::{ClosedLoop, Delay, Loop};
use hil_common::joints::Joints;
use hil_common::scenario::VelocitySource;
use nalgebra::{DMatrix, DVector};

/// What disturbs the loop: per-joint variances.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Noise {
    /// Position measurement noise (rad^2), q^2/12 per joint.
    pub position_var: Joints<f64>,
    /// Torque disturbance held over a tick (N^2 m^2).
    pub torque_var: Joints<f64>,
}

/// The distribution of a command's delay in whole ticks: p[j] = P(delay = j ticks), for
/// j = 0..p.len(); the rest (1 - sum) never arrives (lost, or stale at the controller).
#[derive(Debug, Clone, PartialEq)]
pub struct TickDelays {
    pub p: Vec<f64>,
}

/// Iterations of the second-moment recursion before it is called divergent.
const MAX_ITERATIONS: usize = 20_000;
const CONVERGED: f64 = 1e-10;
const DIVERGED: f64 = 1e12;
/// Relative size of the extrapolated remainder at which the iteration stops.
const EXTRAPOLATED: f64 = 1e-8;

/// The loop with its noise inputs: X~ = [X, eps_k-1], n = [eps_k, w_k].
struct NoisyLoop {
    f: DMatrix<f64>,
    g: DMatrix<f64>,
}

/// The closed loop `cl` of `lp` with the noise inputs appended.
fn noisy(lp: &Loop, cl: &ClosedLoop, velocity: VelocitySource) -> NoisyLoop {
    let (nx, nc, nu, dim) = (cl.nx, cl.nc, cl.nu, cl.dim());
    let np = nu;
    let (_, gamma_h) = lp.hold();
    // an additive error eta on the positions the controller reads
    let mut p = DMatrix::zeros(nx, np);
    if let Some(rows) = position_rows(velocity, np) {
        p.view_mut((rows.start, 0), (np, np)).copy_from(&DMatrix::identity(np, np));
    }
    let du = &lp.dc * &p; // u_k += du eta
    let mut m = DMatrix::zeros(dim, np);
    if cl.delay.ticks == 0 {
        // u_k acts in this very period: Gamma_b u_k (and Gamma_a u_k-1, untouched)
        let (_, gamma_b) = zoh(&lp.a, &lp.b, lp.h_s - cl.delay.frac_s);
        m.view_mut((0, 0), (nx, np)).copy_from(&(gamma_b * &du));
    }
    m.view_mut((nx, 0), (nc, np)).copy_from(&(&lp.bc * &p));
    m.view_mut((nx + nc, 0), (nu, np)).copy_from(&du);
    let mut f = DMatrix::zeros(dim + np, dim + np);
    f.view_mut((0, 0), (dim, dim)).copy_from(&cl.f);
    f.view_mut((0, dim), (dim, np)).copy_from(&(-&m));
    let mut g = DMatrix::zeros(dim + np, np + nu);
    g.view_mut((0, 0), (dim, np)).copy_from(&m);
    g.view_mut((0, np), (nx, nu)).copy_from(gamma_h);
    g.view_mut((dim, 0), (np, np)).copy_from(&DMatrix::identity(np, np));
    NoisyLoop { f, g }
}

fn noise_cov(n: &Noise) -> DMatrix<f64> {
    DMatrix::from_diagonal(&DVector::from_iterator(
        n.position_var.len() + n.torque_var.len(),
        n.position_var.iter().chain(n.torque_var.iter()).copied(),
    ))
}

/// The velocity rows' share of the second moments `q` of a loop of `n` joints.
fn velocity_cost(q: &DMatrix<f64>, n: usize) -> f64 {
    velocity_rows(n).map(|i| q[(i, i)]).sum()
}

/// J (rad^2/s^2) of the loop at the constant delay `d_s`; None if it is not stable.
pub fn constant_delay_cost(lp: &Loop, velocity: VelocitySource, d_s: f64, noise: &Noise) -> Option<f64> {
    let cl = lp.close(Delay::split(d_s, lp.h_s));
    if crate::margins::unstable(crate::sampled::spectral_radius(&cl.f)) {
        return None;
    }
    let nl = noisy(lp, &cl, velocity);
    // Smith's doubling: P = sum_k F^k Q F^kT, squared until the terms vanish
    let mut a = nl.f.clone();
    let mut p = &nl.g * noise_cov(noise) * nl.g.transpose();
    for _ in 0..64 {
        let add = &a * &p * a.transpose();
        p += &add;
        if add.amax() <= CONVERGED * p.amax() {
            break;
        }
        a = &a * &a;
    }
    Some(velocity_cost(&p, lp.b.ncols()))
}

/// The age chain: P[a][b] from age a to age b (0..=cap).
fn age_chain(d: &TickDelays, cap: usize) -> Vec<Vec<f64>> {
    let cdf: Vec<f64> = (0..=cap + 1).map(|j| d.p.iter().take(j + 1).sum::<f64>().min(1.0)).collect();
    let hazard = |b: usize| {
        let before = if b == 0 { 0.0 } else { cdf[b - 1] };
        if before >= 1.0 { 1.0 } else { ((cdf[b] - before) / (1.0 - before)).clamp(0.0, 1.0) }
    };
    (0..=cap)
        .map(|a| {
            let mut row = vec![0.0; cap + 1];
            let mut none = 1.0;
            for (b, r) in row.iter_mut().enumerate().take(a + 1) {
                *r = none * hazard(b);
                none *= 1.0 - hazard(b);
            }
            row[(a + 1).min(cap)] += none;
            row
        })
        .collect()
}

/// The outcome of the jump-linear analysis.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct JumpCost {
    /// J (rad^2/s^2), None when the second moments diverge (not mean-square stable).
    pub j: Option<f64>,
    /// The stationary probability that the command in force is older than one tick.
    pub p_older: f64,
}

/// J of the loop with random delays `d` (ages capped at `cap` ticks).
pub fn random_delay_cost(lp: &Loop, velocity: VelocitySource, d: &TickDelays, cap: usize, noise: &Noise) -> JumpCost {
    // every command arrives within `top` ticks: no age exceeds it (fewer modes, a
    // smaller state)
    let top = d.p.iter().rposition(|&x| x > 0.0).unwrap_or(0);
    let cap = if d.p.iter().sum::<f64>() > 1.0 - 1e-9 { cap.min(top.max(1)) } else { cap };
    let chain = age_chain(d, cap);
    let loops: Vec<NoisyLoop> = (0..=cap)
        .map(|a| noisy(lp, &lp.close_with_slots(Delay { ticks: a, frac_s: 0.0 }, cap + 1), velocity))
        .collect();
    let w = noise_cov(noise);
    let gwg: Vec<DMatrix<f64>> = loops.iter().map(|l| &l.g * &w * l.g.transpose()).collect();
    // the chain's stationary distribution
    let mut pi = vec![0.0; cap + 1];
    pi[0] = 1.0;
    for _ in 0..10_000 {
        let mut next = vec![0.0; cap + 1];
        for (a, row) in chain.iter().enumerate() {
            for (b, p) in row.iter().enumerate() {
                next[b] += pi[a] * p;
            }
        }
        let diff: f64 = next.iter().zip(&pi).map(|(x, y)| (x - y).abs()).sum();
        pi = next;
        if diff < 1e-14 {
            break;
        }
    }
    let p_older = pi.iter().skip(2).sum();
    let dim = loops[0].f.nrows();
    let ft: Vec<DMatrix<f64>> = loops.iter().map(|l| l.f.transpose()).collect();
    let mut q: Vec<DMatrix<f64>> = vec![DMatrix::zeros(dim, dim); cap + 1];
    let mut next: Vec<DMatrix<f64>> = q.clone();
    let (mut mix, mut tmp) = (DMatrix::zeros(dim, dim), DMatrix::zeros(dim, dim));
    let (mut last, mut last_step) = (0.0, f64::NAN);
    for it in 0..MAX_ITERATIONS {
        for b in 0..=cap {
            mix.fill(0.0);
            for a in 0..=cap {
                if chain[a][b] > 0.0 {
                    mix.zip_apply(&q[a], |m, x| *m += chain[a][b] * x);
                }
            }
            tmp.gemm(1.0, &loops[b].f, &mix, 0.0);
            next[b].copy_from(&gwg[b]);
            next[b].gemm(1.0, &tmp, &ft[b], pi[b]);
        }
        std::mem::swap(&mut q, &mut next);
        let j: f64 = q.iter().map(|x| velocity_cost(x, lp.b.ncols())).sum();
        if !j.is_finite() || j > DIVERGED {
            return JumpCost { j: None, p_older };
        }
        // the sum converges geometrically: when the steps shrink by r < 1 a tick, the
        // rest of it is step r / (1 - r) (Aitken); stop once that is negligible
        let step = j - last;
        let r = step / last_step;
        if it > 10 && r.is_finite() && (0.0..1.0).contains(&r) {
            let rest = step * r / (1.0 - r);
            if rest.abs() <= EXTRAPOLATED * j {
                return JumpCost { j: Some(j + rest), p_older };
            }
        }
        if it > 10 && step.abs() <= CONVERGED * j {
            return JumpCost { j: Some(j), p_older };
        }
        (last, last_step) = (j, step);
    }
    JumpCost { j: None, p_older }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_age_chain_of_a_fixed_delay_is_one_mode() {
        // every command takes exactly 2 ticks: the age is 2 for ever
        let chain = age_chain(&TickDelays { p: vec![0.0, 0.0, 1.0] }, 4);
        assert_eq!(chain[2][2], 1.0);
        assert_eq!(chain[0][1], 1.0);
        assert!(chain.iter().all(|r| (r.iter().sum::<f64>() - 1.0).abs() < 1e-12));
    }

    #[test]
    fn the_age_chain_of_a_two_point_delay() {
        // 1 or 2 ticks with equal chance: from age 1, command k+1-1 = k arrives with the
        // hazard of 1 tick (1/2) unless the newest (0 ticks, never) did
        let chain = age_chain(&TickDelays { p: vec![0.0, 0.5, 0.5] }, 4);
        assert!((chain[1][1] - 0.5).abs() < 1e-12 && (chain[1][2] - 0.5).abs() < 1e-12);
        // from age 2: command k-1 has not come in 1 tick; in 2 it surely does
        assert!((chain[2][1] - 0.5).abs() < 1e-12 && (chain[2][2] - 0.5).abs() < 1e-12);
    }
}
