//! The sampled closed loop with a constant command delay (Wittenmark's split hold).
//!
//! A continuous plant x' = A x + B u is sampled every h; at tick k the controller reads
//! y_k = x_k (then the plant's reset R applies: a state that restarts each period) and
//! computes u_k; u_k takes effect d = n h + f after t_k (0 <= f < h) and is held until the
//! next command does. Over [t_k, t_k+1) the plant sees u_{k-n-1} for f and u_{k-n} after:
//!
//!   x_k+1 = Phi R x_k + Gamma_a u_{k-n-1} + Gamma_b u_{k-n},
//!   Gamma_b = int_0^{h-f} e^{As} ds B,  Gamma_a = e^{A(h-f)} int_0^f e^{As} ds B.
//!
//! The controller is discrete: xc_k+1 = Ac xc_k + Bc y_k, u_k = Cc xc_k + Dc y_k. The
//! closed-loop state is X_k = [x_k, xc_k, u_{k-1}, ..., u_{k-n-1}].

use crate::expm::zoh;
use nalgebra::{Complex, DMatrix};

/// A continuous plant, its reset at each sample, and a discrete controller.
#[derive(Debug, Clone)]
pub struct Loop {
    pub a: DMatrix<f64>,
    pub b: DMatrix<f64>,
    /// Applied to x after each sample is read (identity: no reset).
    pub reset: DMatrix<f64>,
    pub ac: DMatrix<f64>,
    pub bc: DMatrix<f64>,
    pub cc: DMatrix<f64>,
    pub dc: DMatrix<f64>,
    pub h_s: f64,
    /// (Phi(h), Gamma(h)), computed once for every delay of this loop.
    pub hold_h: std::sync::OnceLock<(DMatrix<f64>, DMatrix<f64>)>,
}

/// A command delay in whole periods and a fraction of one.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Delay {
    pub ticks: usize,
    pub frac_s: f64,
}

impl Delay {
    /// `d_s` split on periods of `h_s` (a fraction within 1e-12 h of a period rounds to it).
    pub fn split(d_s: f64, h_s: f64) -> Delay {
        let x = (d_s / h_s).max(0.0);
        let mut ticks = x.floor();
        let mut frac = x - ticks;
        if frac > 1.0 - 1e-12 {
            ticks += 1.0;
            frac = 0.0;
        }
        Delay { ticks: ticks as usize, frac_s: if frac < 1e-12 { 0.0 } else { frac * h_s } }
    }
}

/// The closed loop's matrices: X_k+1 = F X_k, and the maps the analyses read.
#[derive(Debug, Clone)]
pub struct ClosedLoop {
    pub f: DMatrix<f64>,
    /// Plant states, controller states, inputs, buffered commands.
    pub nx: usize,
    pub nc: usize,
    pub nu: usize,
    pub delay: Delay,
    /// u_{k-j} = U_j X_k for j = 0..=n+1.
    pub u: Vec<DMatrix<f64>>,
}

impl ClosedLoop {
    pub fn dim(&self) -> usize {
        self.f.nrows()
    }
}

impl Loop {
    /// (Phi(h), Gamma(h)): the hold over a whole period, computed once per loop.
    pub fn hold(&self) -> &(DMatrix<f64>, DMatrix<f64>) {
        self.hold_h.get_or_init(|| zoh(&self.a, &self.b, self.h_s))
    }

    /// The closed loop with command delay `delay`.
    pub fn close(&self, delay: Delay) -> ClosedLoop {
        self.close_with_slots(delay, delay.ticks + 1)
    }

    /// [`Loop::close`] with a buffer of `slots` >= n + 1 past commands (loops of several
    /// delays on one state, [`crate::cost`]).
    pub fn close_with_slots(&self, delay: Delay, slots: usize) -> ClosedLoop {
        let (nx, nu, nc) = (self.a.nrows(), self.b.ncols(), self.ac.nrows());
        let n = delay.ticks;
        let slots = slots.max(n + 1);
        let dim = nx + nc + nu * slots;
        let h = self.h_s;
        let (phi, gamma_h) = self.hold();
        let (gamma_b, gamma_a) = if delay.frac_s == 0.0 {
            (gamma_h.clone(), DMatrix::zeros(nx, nu))
        } else {
            let (phi_rest, gamma_b) = zoh(&self.a, &self.b, h - delay.frac_s);
            let (_, gamma_f) = zoh(&self.a, &self.b, delay.frac_s);
            (gamma_b, phi_rest * gamma_f)
        };
        // u_{k-j} as a row block over X
        let mut u = Vec::with_capacity(n + 2);
        let mut u0 = DMatrix::zeros(nu, dim);
        u0.view_mut((0, 0), (nu, nx)).copy_from(&self.dc);
        u0.view_mut((0, nx), (nu, nc)).copy_from(&self.cc);
        u.push(u0);
        for j in 1..=slots {
            let mut uj = DMatrix::zeros(nu, dim);
            uj.view_mut((0, nx + nc + nu * (j - 1)), (nu, nu)).copy_from(&DMatrix::identity(nu, nu));
            u.push(uj);
        }
        let mut f = DMatrix::zeros(dim, dim);
        // plant
        let mut plant = DMatrix::zeros(nx, dim);
        plant.view_mut((0, 0), (nx, nx)).copy_from(&(phi * &self.reset));
        plant += &gamma_a * &u[n + 1] + &gamma_b * &u[n];
        f.view_mut((0, 0), (nx, dim)).copy_from(&plant);
        // controller
        f.view_mut((nx, 0), (nc, nx)).copy_from(&self.bc);
        f.view_mut((nx, nx), (nc, nc)).copy_from(&self.ac);
        // the buffer shifts: slot j (u_{k-j-1} next tick) takes u_{k-j}
        for (j, uj) in u.iter().take(slots).enumerate() {
            f.view_mut((nx + nc + nu * j, 0), (nu, dim)).copy_from(uj);
        }
        ClosedLoop { f, nx, nc, nu, delay, u }
    }
}

/// Spectral radius of `m`: the largest eigenvalue modulus (NaN if the eigenvalues could
/// not be computed, e.g. for a matrix with non-finite entries).
pub fn spectral_radius(m: &DMatrix<f64>) -> f64 {
    eigenvalues(m).map_or(f64::NAN, |e| e.iter().map(|z| z.norm()).fold(0.0, f64::max))
}

/// The eigenvalues of `m`, each block of it apart (None: not finite, or the iteration
/// did not converge). Always bounded: nalgebra's own `complex_eigenvalues` iterates
/// without a limit, and ran forever on a UR5's velocity loop (identical joints).
pub fn eigenvalues(m: &DMatrix<f64>) -> Option<Vec<Complex<f64>>> {
    if !m.iter().all(|x| x.is_finite()) {
        return None;
    }
    // the eigenvalues of a block-diagonal matrix (up to a permutation) are its blocks':
    // loops that do not couple (an arm's joints under inverse dynamics at rest) are
    // solved one by one, which also spares the QR iteration the exactly repeated
    // eigenvalues of identical blocks, on which it stalls
    let mut all = Vec::with_capacity(m.nrows());
    for idx in decoupled_blocks(m) {
        if idx.len() == m.nrows() {
            all.extend(block_eigenvalues(m)?);
        } else {
            all.extend(block_eigenvalues(&m.select_rows(&idx).select_columns(&idx))?);
        }
    }
    Some(all)
}

/// The index sets of `m`'s irreducible diagonal blocks: i and j together when m_ij or
/// m_ji is not zero (union-find over the entries).
fn decoupled_blocks(m: &DMatrix<f64>) -> Vec<Vec<usize>> {
    let n = m.nrows();
    let mut parent: Vec<usize> = (0..n).collect();
    fn root(parent: &mut [usize], mut i: usize) -> usize {
        while parent[i] != i {
            parent[i] = parent[parent[i]];
            i = parent[i];
        }
        i
    }
    for j in 0..n {
        for i in 0..n {
            if i != j && m[(i, j)] != 0.0 {
                let (a, b) = (root(&mut parent, i), root(&mut parent, j));
                if a != b {
                    parent[a.max(b)] = a.min(b);
                }
            }
        }
    }
    let mut blocks: Vec<Vec<usize>> = Vec::new();
    let mut block_of = vec![usize::MAX; n];
    for i in 0..n {
        let r = root(&mut parent, i);
        if block_of[r] == usize::MAX {
            block_of[r] = blocks.len();
            blocks.push(Vec::new());
        }
        blocks[block_of[r]].push(i);
    }
    blocks
}

/// The eigenvalues of one block: Schur's (Francis QR) with a budget of iterations per
/// row; if that does not converge, on B - c I (c its mean eigenvalue), then on a matrix
/// similar to that, Q^T (B - c I) Q (Q a fixed pseudo-random rotation, which breaks the
/// exact structure the iteration stalls on); and last by EISPACK's `hqr` ([`crate::hqr`]).
fn block_eigenvalues(b: &DMatrix<f64>) -> Option<Vec<Complex<f64>>> {
    let n = b.nrows();
    if n == 1 {
        return Some(vec![Complex::new(b[(0, 0)], 0.0)]);
    }
    let budget = 40 * n + 100;
    let schur = |m: DMatrix<f64>| {
        nalgebra::linalg::Schur::try_new(m, f64::EPSILON, budget)
            .map(|s| s.complex_eigenvalues().iter().copied().collect())
    };
    if let Some(e) = schur(b.clone()) {
        return Some(e);
    }
    // near a multiple c I of the identity (identical joints' rates), the iteration's
    // deflation test is relative to c: eig(B) = c + eig(B - c I)
    let c = b.trace() / n as f64;
    let shifted = b - DMatrix::identity(n, n) * c;
    let unshift = |e: Vec<Complex<f64>>| e.into_iter().map(|z| z + c).collect::<Vec<_>>();
    if let Some(e) = schur(shifted.clone()) {
        return Some(unshift(e));
    }
    let mut seed = 0x9E37_79B9_7F4A_7C15_u64;
    let random = DMatrix::from_fn(n, n, |_, _| {
        seed ^= seed << 13;
        seed ^= seed >> 7;
        seed ^= seed << 17;
        (seed >> 11) as f64 / (1u64 << 53) as f64 - 0.5
    });
    let q = random.qr().q();
    if let Some(e) = schur(q.transpose() * &shifted * &q) {
        return Some(unshift(e));
    }
    // last, a QR iteration with exceptional shifts, which breaks the cycles of the double
    // shifts (the clusters of n nearly identical joints' loops)
    crate::hqr::eigenvalues(b)
}

#[cfg(test)]
pub(crate) mod tests_support {
    use super::*;

    /// x' = u, u_k = -a x_{k-d} with h = 1: x_k+1 = x_k - a x_{k-d}.
    pub fn scalar(a: f64) -> Loop {
        let one = |v: f64| DMatrix::from_element(1, 1, v);
        Loop {
            a: one(0.0),
            b: one(1.0),
            reset: one(1.0),
            ac: DMatrix::zeros(0, 0),
            bc: DMatrix::zeros(0, 1),
            cc: DMatrix::zeros(1, 0),
            dc: one(-a),
            h_s: 1.0,
            hold_h: Default::default(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::tests_support::scalar;
    use super::*;

    #[test]
    fn delay_splits_on_periods() {
        assert_eq!(Delay::split(0.0075, 0.0025), Delay { ticks: 3, frac_s: 0.0 });
        let d = Delay::split(0.003, 0.0025);
        assert_eq!(d.ticks, 1);
        assert!((d.frac_s - 0.0005).abs() < 1e-15);
    }

    #[test]
    fn the_scalar_loop_with_delay_is_the_recursion() {
        // x_k+1 = x_k - a x_{k-2}: characteristic z^3 - z^2 + a = 0
        let cl = scalar(0.3).close(Delay { ticks: 2, frac_s: 0.0 });
        let mut x = DMatrix::zeros(cl.dim(), 1);
        x[(0, 0)] = 1.0;
        // the recursion from x_0 = 1, no command before it (x_{-2} = x_{-1} = 0)
        let mut hist = vec![0.0, 0.0, 1.0];
        for _ in 0..10 {
            x = &cl.f * &x;
            let n = hist.len();
            let next = hist[n - 1] - 0.3 * hist[n - 3];
            hist.push(next);
            assert!((x[(0, 0)] - next).abs() < 1e-12, "{} vs {next}", x[(0, 0)]);
        }
    }

    #[test]
    fn a_fractional_delay_splits_the_hold() {
        // x' = u, u_k = -a x_k, d = f: x_k+1 = x_k - a (h - f) x_k - a f x_{k-1}
        let (a, f) = (0.5, 0.25);
        let cl = scalar(a).close(Delay { ticks: 0, frac_s: f });
        let rho = spectral_radius(&cl.f);
        // z^2 - (1 - a (1 - f)) z + a f = 0
        let (b, c) = (-(1.0 - a * (1.0 - f)), a * f);
        let disc: f64 = b * b - 4.0 * c;
        let want = if disc < 0.0 { c.sqrt() } else { ((-b).abs() + disc.sqrt()) / 2.0 };
        assert!((rho - want).abs() < 1e-12, "{rho} vs {want}");
    }

    /// The loop x_k+1 = x_k - a x_{k-2} with a = 0.3 (the scalar test above) as a 3x3
    /// companion block; its radius is the largest root of z^3 - z^2 + 0.3.
    fn companion() -> (DMatrix<f64>, f64) {
        let c = DMatrix::from_row_slice(3, 3, &[1.0, 0.0, -0.3, 1.0, 0.0, 0.0, 0.0, 1.0, 0.0]);
        let roots = nalgebra::linalg::Schur::new(c.clone()).complex_eigenvalues();
        (c, roots.iter().map(|z| z.norm()).fold(0.0, f64::max))
    }

    #[test]
    fn identical_decoupled_loops_have_the_radius_of_one() {
        // six identical joints, interleaved as an arm's state is (q1..q6, then ...)
        let (c, want) = companion();
        let (n, k) = (6, 3);
        let m = DMatrix::from_fn(n * k, n * k, |i, j| if i % n == j % n { c[(i / n, j / n)] } else { 0.0 });
        assert_eq!(decoupled_blocks(&m).len(), n);
        let rho = spectral_radius(&m);
        assert!((rho - want).abs() < 1e-12, "{rho} vs {want}");
        // a coupling entry joins two blocks, and the radius still comes out
        let mut coupled = m.clone();
        coupled[(0, 1)] = 1e-3;
        assert_eq!(decoupled_blocks(&coupled).len(), n - 1);
        let direct = nalgebra::linalg::Schur::new(coupled.clone()).complex_eigenvalues();
        let direct = direct.iter().map(|z| z.norm()).fold(0.0, f64::max);
        assert!((spectral_radius(&coupled) - direct).abs() < 1e-9);
    }

    #[test]
    fn a_radius_that_cannot_be_computed_is_nan_not_zero() {
        let (mut c, _) = companion();
        c[(1, 1)] = f64::INFINITY;
        assert!(spectral_radius(&c).is_nan());
    }
}
