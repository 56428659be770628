//! Delay margins: the spectral radius of the sampled loop against a constant delay.
//!
//! The loop is stable at delay d when rho(F(d)) < 1 ([`crate::sampled`]). The fractional
//! boundary is the first d at which rho reaches 1 (a scan at h/4, then bisection to
//! 1e-3 h); the whole-tick margin is the largest n with the loop stable at d = n h (what
//! `next-tick` actuation gives); `on-arrival` rounds a delay up to the plant's substeps.

use crate::sampled::{Delay, Loop, spectral_radius};
use hil_common::scenario::Actuation;

/// The scan's step, as a fraction of h.
const SCAN_DIV: f64 = 4.0;
/// The bisection's resolution, as a fraction of h.
const BISECT_TOL: f64 = 1e-3;

/// rho(F) at the constant delay `d_s`.
pub fn rho(lp: &Loop, d_s: f64) -> f64 {
    spectral_radius(&lp.close(Delay::split(d_s, lp.h_s)).f)
}

pub(crate) fn unstable(r: f64) -> bool {
    r.is_nan() || r >= 1.0
}

/// The first delay in [from_s, max_s] at which the loop is not stable (None: stable
/// over the whole range).
pub fn boundary_s(lp: &Loop, from_s: f64, max_s: f64) -> Option<f64> {
    let step = lp.h_s / SCAN_DIV;
    if unstable(rho(lp, from_s)) {
        return Some(from_s);
    }
    let mut lo = from_s;
    while lo < max_s {
        let hi = (lo + step).min(max_s);
        if unstable(rho(lp, hi)) {
            let (mut a, mut b) = (lo, hi);
            while b - a > BISECT_TOL * lp.h_s {
                let m = 0.5 * (a + b);
                if unstable(rho(lp, m)) { b = m } else { a = m }
            }
            return Some(b);
        }
        lo = hi;
    }
    None
}

/// The whole-tick delay at which the loop's eigenvalues could not be computed: its
/// stability there is unknown (not "unstable").
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct UnknownAt(pub usize);

/// The first whole-tick delay n in from..=max at which the loop is not stable (None:
/// stable over the whole range; Err: rho could not be computed at n before that).
pub fn first_unstable_ticks(lp: &Loop, from: usize, max: usize) -> Result<Option<usize>, UnknownAt> {
    for n in from..=max {
        let r = spectral_radius(&lp.close(Delay { ticks: n, frac_s: 0.0 }).f);
        if r.is_nan() {
            return Err(UnknownAt(n));
        }
        if unstable(r) {
            return Ok(Some(n));
        }
    }
    Ok(None)
}

/// How the board turns a command's delay into the time it takes effect.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Policy {
    pub actuation: Actuation,
    pub h_s: f64,
    pub substep_s: f64,
}

impl Policy {
    /// The delay with which a command of delay `d_s` acts: rounded up to a tick
    /// (`next-tick`) or to a substep (`on-arrival`).
    pub fn effective_s(&self, d_s: f64) -> f64 {
        let step = match self.actuation {
            Actuation::NextTick => self.h_s,
            Actuation::OnArrival => self.substep_s,
        };
        ((d_s / step) - 1e-9).ceil().max(0.0) * step
    }

    /// The largest extra delay x >= 0 with the loop stable at effective(d0 + x), given
    /// the loop's first unstable delay `boundary_s` (None: stable up to `max_s`). None
    /// when the loop is not stable at d0 itself.
    pub fn margin_s(&self, d0_s: f64, boundary_s: Option<f64>, max_s: f64) -> Option<f64> {
        let Some(b) = boundary_s else { return Some((max_s - d0_s).max(0.0)) };
        let step = match self.actuation {
            Actuation::NextTick => self.h_s,
            Actuation::OnArrival => self.substep_s,
        };
        // effective delays are multiples of `step`: the first unstable one is the first
        // multiple at or past b, the largest stable one a step before it
        let first_bad = ((b / step) - 1e-9).ceil().max(0.0) * step;
        if first_bad <= self.effective_s(d0_s) + 1e-15 {
            return None;
        }
        Some((first_bad - step - d0_s).max(0.0))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sampled::tests_support::scalar;

    /// x_k+1 = x_k - a x_{k-d} is stable exactly for 0 < a < 2 sin(pi / (2 (2d + 1))).
    #[test]
    fn the_scalar_delayed_loop_meets_its_closed_form() {
        for d in 0..6usize {
            let bound = 2.0 * (std::f64::consts::PI / (2.0 * (2.0 * d as f64 + 1.0))).sin();
            for (a, stable) in [(bound * 0.999, true), (bound * 1.001, false)] {
                let got = first_unstable_ticks(&scalar(a), d, d) == Ok(None);
                assert_eq!(got, stable, "d = {d}, a = {a} (bound {bound})");
            }
            // and by bisection on a: the boundary within 1e-9
            let (mut lo, mut hi) = (1e-6, 2.0);
            while hi - lo > 1e-10 {
                let m = 0.5 * (lo + hi);
                if first_unstable_ticks(&scalar(m), d, d) == Ok(None) { lo = m } else { hi = m }
            }
            assert!((lo - bound).abs() < 1e-8, "d = {d}: {lo} vs {bound}");
        }
    }

    #[test]
    fn policies_round_delays_up() {
        let p = Policy { actuation: Actuation::NextTick, h_s: 0.0025, substep_s: 0.00025 };
        assert_eq!(p.effective_s(0.0), 0.0);
        assert!((p.effective_s(1e-6) - 0.0025).abs() < 1e-15);
        assert!((p.effective_s(0.0025) - 0.0025).abs() < 1e-15);
        // stable below 2.2 h: with next-tick up to 2 h, so from d0 = 0 the margin is 2 h
        assert!((p.margin_s(0.0, Some(0.0055), 0.01).unwrap() - 0.005).abs() < 1e-12);
        assert_eq!(p.margin_s(0.003, Some(0.0049), 0.01), None);
        let q = Policy { actuation: Actuation::OnArrival, ..p };
        assert!((q.margin_s(0.0, Some(0.0055), 0.01).unwrap() - 0.00525).abs() < 1e-12);
    }

    #[test]
    fn the_boundary_of_a_fractional_delay_is_found() {
        // x' = u, u = -a x with delay d (h = 1): stable while d < the boundary; check
        // that rho crosses 1 there
        let lp = scalar(0.9);
        let b = boundary_s(&lp, 0.0, 6.0).expect("a delay destabilises");
        assert!(rho(&lp, b - 1e-3) < 1.0 && rho(&lp, b + 1e-3) >= 1.0, "{b}");
    }

    #[test]
    fn a_loop_whose_radius_cannot_be_computed_is_unknown_not_unstable() {
        assert_eq!(first_unstable_ticks(&scalar(f64::NAN), 0, 3), Err(UnknownAt(0)));
        assert_eq!(first_unstable_ticks(&scalar(0.5), 0, 0), Ok(None));
    }
}
