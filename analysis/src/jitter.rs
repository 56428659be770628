//! The jitter margin: how much extra time-varying delay the sampled loop tolerates.
//!
//! After Cervin, Lincoln, Eker, Arzen and Buttazzo (2004), "The jitter margin and its
//! application in the design of real-time control systems", written on the sampled loop
//! itself: a command due at d = n h + f that acts delta_k later (0 <= delta_k <= J,
//! f + J <= h) leaves the previous command in force for delta_k longer, which adds
//!
//!   w_k = E(delta_k) (u_{k-n-1} - u_{k-n}),  E(delta) = e^{A(h-f-delta)} int_0^delta e^{As} ds B
//!
//! to the plant state at t_k+1. With G(z) the nominal loop's transfer from w (into the
//! plant state) to y = u_{k-n-1} - u_{k-n}, the small-gain theorem keeps the loop stable
//! for every delay sequence in [0, J] when sup_delta<=J |T E(delta)| ||G T^-1||_inf < 1,
//! for any fixed scaling T of the plant state (searched over a grid). The bound is
//! sufficient, not necessary; it covers jitter that stays inside one period after the
//! nominal actuation instant (larger jitter reorders commands: [`crate::cost`]).

use crate::expm::zoh;
use crate::sampled::{ClosedLoop, Delay, Loop};
use nalgebra::{Complex, DMatrix, Matrix2};

/// Frequencies on [0, pi] at which ||G|| is evaluated first; the peak of the chosen
/// scaling is then refined between its neighbours (golden section, [`REFINE_STEPS`]).
const FREQUENCIES: usize = 48;
const REFINE_STEPS: usize = 16;
/// Jitter widths tried on (0, h - f].
const WIDTHS: usize = 32;
/// Scalings of the position rows of the plant state (1e-3 .. 1e3).
const SCALINGS: [f64; 13] = [1e-3, 3e-3, 1e-2, 3e-2, 1e-1, 3e-1, 1.0, 3.0, 10.0, 30.0, 100.0, 300.0, 1e3];

/// Largest singular value of a complex or real matrix with 2 rows or columns, from the
/// 2x2 Gram matrix.
fn sigma_max_gram(g: &Matrix2<f64>, off: f64) -> f64 {
    let (a, d) = (g[(0, 0)], g[(1, 1)]);
    ((a + d) / 2.0 + (((a - d) / 2.0).powi(2) + off * off).sqrt()).max(0.0).sqrt()
}

/// |M| for a complex n x m matrix (n joints: closed forms for one and two).
fn sigma_complex(m: &DMatrix<Complex<f64>>) -> f64 {
    let r = m.nrows();
    let dot = |i: usize, j: usize| -> Complex<f64> { (0..m.ncols()).map(|c| m[(i, c)] * m[(j, c)].conj()).sum() };
    match r {
        1 => dot(0, 0).re.sqrt(),
        2 => sigma_max_gram(&Matrix2::new(dot(0, 0).re, 0.0, 0.0, dot(1, 1).re), dot(0, 1).norm()),
        _ => m.singular_values().max(),
    }
}

/// |M| for a real m x n matrix (n joints: closed forms for one and two).
fn sigma_real(m: &DMatrix<f64>) -> f64 {
    let g = m.transpose() * m;
    match g.nrows() {
        1 => g[(0, 0)].sqrt(),
        2 => sigma_max_gram(&Matrix2::new(g[(0, 0)], 0.0, 0.0, g[(1, 1)]), g[(0, 1)]),
        _ => g.symmetric_eigenvalues().max().max(0.0).sqrt(),
    }
}

/// The closed loop's pieces of G(z) = Cy (zI - F)^-1 Bw, in complex arithmetic.
struct Transfer {
    f: DMatrix<Complex<f64>>,
    bw: DMatrix<Complex<f64>>,
    cy: DMatrix<Complex<f64>>,
}

impl Transfer {
    /// y = u_{k-n-1} - u_{k-n}; w enters the plant state.
    fn of(cl: &ClosedLoop) -> Transfer {
        let n = cl.delay.ticks;
        let dim = cl.dim();
        let cy = (&cl.u[n + 1] - &cl.u[n]).map(|x| Complex::new(x, 0.0));
        let mut bw = DMatrix::<Complex<f64>>::zeros(dim, cl.nx);
        for i in 0..cl.nx {
            bw[(i, i)] = Complex::new(1.0, 0.0);
        }
        Transfer { f: cl.f.map(|x| Complex::new(x, 0.0)), bw, cy }
    }

    /// G(e^{i w}).
    fn at(&self, w: f64) -> Option<DMatrix<Complex<f64>>> {
        let dim = self.f.nrows();
        let m = DMatrix::<Complex<f64>>::identity(dim, dim) * Complex::new(w.cos(), w.sin()) - &self.f;
        m.lu().solve(&self.bw).map(|x| &self.cy * x)
    }
}

/// The scaling T = diag(1 on the first `unscaled` rows, s on the rest).
fn scale_cols(g: &DMatrix<Complex<f64>>, unscaled: usize, s: f64) -> DMatrix<Complex<f64>> {
    let mut out = g.clone();
    for c in unscaled..g.ncols() {
        out.column_mut(c).scale_mut(1.0 / s);
    }
    out
}

/// The jitter margin (s) of `lp` at the nominal delay `nominal` (its closed loop `cl`,
/// stable): the largest J <= h - f the small-gain bound proves. `unscaled`: the plant
/// rows left out of the scaling search (the velocity rows).
pub fn jitter_margin_s(lp: &Loop, cl: &ClosedLoop, unscaled: usize) -> f64 {
    let room = lp.h_s - cl.delay.frac_s;
    let tf = Transfer::of(cl);
    let grid: Vec<f64> = (0..=FREQUENCIES).map(|i| std::f64::consts::PI * i as f64 / FREQUENCIES as f64).collect();
    let g: Vec<Option<DMatrix<Complex<f64>>>> = grid.iter().map(|&w| tf.at(w)).collect();
    let widths: Vec<(f64, DMatrix<f64>)> = (1..=WIDTHS)
        .map(|j| {
            let delta = room * j as f64 / WIDTHS as f64;
            let (_, gamma) = zoh(&lp.a, &lp.b, delta);
            let (phi, _) = zoh(&lp.a, &lp.b, room - delta);
            (delta, phi * gamma)
        })
        .collect();
    let gain_at = |gi: &Option<DMatrix<Complex<f64>>>, s: f64| {
        gi.as_ref().map_or(f64::INFINITY, |m| sigma_complex(&scale_cols(m, unscaled, s)))
    };
    // the largest width whose worst E keeps the loop gain below 1
    let reached = |gain: f64, s: f64| {
        let mut worst_e: f64 = 0.0;
        let mut reached = 0.0;
        for (delta, e) in &widths {
            let mut te = e.clone();
            for r in unscaled..te.nrows() {
                te.row_mut(r).scale_mut(s);
            }
            worst_e = worst_e.max(sigma_real(&te));
            if gain * worst_e >= 1.0 {
                break;
            }
            reached = *delta;
        }
        reached
    };
    let scalings: &[f64] = if unscaled >= cl.nx { &[1.0] } else { &SCALINGS };
    // the best scaling on the coarse grid
    let (mut best_s, mut best_peak, mut best_j) = (1.0, 0usize, -1.0);
    for &s in scalings {
        let (peak, gain) =
            g.iter().map(|gi| gain_at(gi, s)).enumerate().fold((0, 0.0), |a, (i, x)| if x > a.1 { (i, x) } else { a });
        let j = reached(gain, s);
        if j > best_j {
            (best_s, best_peak, best_j) = (s, peak, j);
        }
    }
    // its peak refined between the grid's neighbours: a sharp resonance between two
    // grid points would otherwise be missed and the margin overstated
    let (mut a, mut b) = (grid[best_peak.saturating_sub(1)], grid[(best_peak + 1).min(FREQUENCIES)]);
    let gain_w = |w: f64| gain_at(&tf.at(w), best_s);
    let mut gain = g.iter().map(|gi| gain_at(gi, best_s)).fold(0.0, f64::max);
    let phi = 0.5 * (5f64.sqrt() - 1.0);
    for _ in 0..REFINE_STEPS {
        let (c, d) = (b - phi * (b - a), a + phi * (b - a));
        let (gc, gd) = (gain_w(c), gain_w(d));
        gain = gain.max(gc).max(gd);
        if gc > gd { b = d } else { a = c }
    }
    reached(gain, best_s)
}

/// The jitter margin at the constant delay `d_s` (0 when the loop is not stable there).
pub fn jitter_margin_at(lp: &Loop, d_s: f64, unscaled: usize) -> f64 {
    let cl = lp.close(Delay::split(d_s, lp.h_s));
    if crate::margins::unstable(crate::sampled::spectral_radius(&cl.f)) {
        return 0.0;
    }
    jitter_margin_s(lp, &cl, unscaled)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sampled::tests_support::scalar;

    #[test]
    fn a_loop_far_from_its_limit_tolerates_more_jitter() {
        // x' = u, u = -a x (h = 1): small gains tolerate a whole period, large ones less
        let soft = jitter_margin_at(&scalar(0.1), 0.0, 1);
        let hard = jitter_margin_at(&scalar(1.2), 0.0, 1);
        assert!(soft > hard && hard > 0.0, "{soft} {hard}");
    }

    /// The closed forms of one and two joints are the largest singular value that the
    /// n-joint path takes from the SVD (complex) or the Gram matrix's eigenvalues (real).
    #[test]
    fn the_closed_forms_are_the_largest_singular_value() {
        let c =
            DMatrix::from_fn(2, 5, |i, j| Complex::new((i * 5 + j) as f64 * 0.37 - 1.0, (j as f64 - i as f64).sin()));
        let svd = c.singular_values().max();
        assert!((sigma_complex(&c) - svd).abs() < 1e-12 * svd, "{} {svd}", sigma_complex(&c));
        let r = DMatrix::from_fn(6, 2, |i, j| ((i + 3 * j) as f64 * 0.71).cos());
        let svd = r.singular_values().max();
        assert!((sigma_real(&r) - svd).abs() < 1e-12 * svd, "{} {svd}", sigma_real(&r));
        let r3 = DMatrix::from_fn(6, 3, |i, j| ((i + 3 * j) as f64 * 0.71).cos());
        let svd = r3.singular_values().max();
        assert!((sigma_real(&r3) - svd).abs() < 1e-12 * svd, "{} {svd}", sigma_real(&r3));
    }

    #[test]
    fn the_bound_is_sufficient_on_the_scalar_loop() {
        // a = 0.9 at d = 0 tolerates J by the bound; a delay of J held for ever (the worst
        // constant case inside the range) must then be stable
        let lp = scalar(0.9);
        let j = jitter_margin_at(&lp, 0.0, 1);
        assert!(j > 0.0);
        assert!(crate::margins::rho(&lp, j) < 1.0, "J = {j}");
    }
}
