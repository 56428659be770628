//! The matrix exponential and the zero-order hold.
//!
//! For x' = A x + B u with u held over [0, t): x(t) = Phi(t) x(0) + Gamma(t) u, where
//! Phi(t) = e^{At} and Gamma(t) = int_0^t e^{As} ds B, read off one exponential of the
//! block matrix [[A, B], [0, 0]] t (Van Loan).

use nalgebra::DMatrix;

/// Largest infinity norm the Taylor series is summed at; scaling and squaring bring the
/// argument below it. 20 terms of a series at norm 1/2 leave an error under 1e-25.
const TAYLOR_NORM: f64 = 0.5;
const TAYLOR_TERMS: u32 = 20;

/// e^M by scaling and squaring with a Taylor series.
pub fn expm(m: &DMatrix<f64>) -> DMatrix<f64> {
    let norm = m.row_iter().map(|r| r.iter().map(|x| x.abs()).sum::<f64>()).fold(0.0, f64::max);
    let squarings = if norm > TAYLOR_NORM { (norm / TAYLOR_NORM).log2().ceil() as i32 } else { 0 };
    let scaled = m / 2f64.powi(squarings);
    let n = m.nrows();
    let mut term = DMatrix::identity(n, n);
    let mut sum = term.clone();
    for k in 1..=TAYLOR_TERMS {
        term = &term * &scaled / f64::from(k);
        sum += &term;
    }
    for _ in 0..squarings {
        sum = &sum * &sum;
    }
    sum
}

/// (Phi(t), Gamma(t)) of x' = A x + B u over a hold of length `t_s`.
pub fn zoh(a: &DMatrix<f64>, b: &DMatrix<f64>, t_s: f64) -> (DMatrix<f64>, DMatrix<f64>) {
    let (n, m) = (a.nrows(), b.ncols());
    let mut big = DMatrix::zeros(n + m, n + m);
    big.view_mut((0, 0), (n, n)).copy_from(&(a * t_s));
    big.view_mut((0, n), (n, m)).copy_from(&(b * t_s));
    let e = expm(&big);
    (e.view((0, 0), (n, n)).into_owned(), e.view((0, n), (n, m)).into_owned())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn scalar_exponential_and_hold() {
        // x' = -2 x + 3 u: Phi = e^{-2t}, Gamma = 3 (1 - e^{-2t}) / 2
        let (phi, gamma) = zoh(&DMatrix::from_element(1, 1, -2.0), &DMatrix::from_element(1, 1, 3.0), 0.7);
        assert!((phi[(0, 0)] - (-1.4f64).exp()).abs() < 1e-14);
        assert!((gamma[(0, 0)] - 1.5 * (1.0 - (-1.4f64).exp())).abs() < 1e-14);
    }

    #[test]
    fn a_rotation_of_large_angle() {
        // e^{[[0, w], [-w, 0]]} = [[cos w, sin w], [-sin w, cos w]], w = 20: needs squarings
        let w = 20.0;
        let e = expm(&DMatrix::from_row_slice(2, 2, &[0.0, w, -w, 0.0]));
        let want = DMatrix::from_row_slice(2, 2, &[w.cos(), w.sin(), -w.sin(), w.cos()]);
        assert!((e - want).amax() < 1e-11);
    }

    #[test]
    fn a_double_integrator_hold() {
        // q'' = u: Phi = [[1, t], [0, 1]], Gamma = [t^2/2, t]
        let a = DMatrix::from_row_slice(2, 2, &[0.0, 1.0, 0.0, 0.0]);
        let b = DMatrix::from_row_slice(2, 1, &[0.0, 1.0]);
        let (phi, gamma) = zoh(&a, &b, 0.3);
        assert!((phi[(0, 1)] - 0.3).abs() < 1e-15 && (gamma[(0, 0)] - 0.045).abs() < 1e-15);
    }
}
