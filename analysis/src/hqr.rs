//! The eigenvalues of a real upper Hessenberg matrix by the shifted QR iteration with
//! exceptional shifts: EISPACK's `hqr` (Martin, Peters and Wilkinson, "The QR algorithm for
//! real Hessenberg matrices", Numer. Math. 14, 1970; public domain), here in 0-based Rust.
//!
//! nalgebra's Schur iterates Francis double shifts only; on clusters of nearly equal
//! eigenvalues (the inverse-dynamics loop of an arm whose joints all get the same rate:
//! n copies of one loop, coupled at 1e-9 by rounding) its shifts can cycle without
//! deflating. `hqr` breaks such cycles with an exceptional shift after 10 and 20
//! iterations without deflation, as LAPACK's `dlahqr` does.

use nalgebra::{Complex, DMatrix};

/// Iterations allowed in all, per row of the matrix, shared by every eigenvalue (EISPACK's
/// `ITN = 30 N`: a three-fold cluster may need more than 30 for its first root).
const ITERATIONS_PER_ROW: usize = 30;

/// The eigenvalues of `m` (any real square matrix: reduced to Hessenberg form first), or
/// None when they did not converge in [`ITERATIONS_PER_ROW`] n iterations, or are not
/// finite.
pub fn eigenvalues(m: &DMatrix<f64>) -> Option<Vec<Complex<f64>>> {
    let n = m.nrows();
    if n == 0 {
        return Some(Vec::new());
    }
    let mut a = nalgebra::linalg::Hessenberg::new(m.clone()).h();
    hessenberg_eigenvalues(&mut a).filter(|e| e.iter().all(|z| z.re.is_finite() && z.im.is_finite()))
}

/// The sum of the magnitudes of a Hessenberg matrix's entries (its nonzero part).
fn hessenberg_norm(a: &DMatrix<f64>) -> f64 {
    let n = a.nrows();
    let mut norm = 0.0;
    for i in 0..n {
        for j in i.saturating_sub(1)..n {
            norm += a[(i, j)].abs();
        }
    }
    norm
}

/// The start l of the unreduced block ending at row `nn`: the negligible subdiagonal
/// entry above it (against its diagonal neighbours, or `norm` where they are zero) is
/// set to zero.
fn unreduced_start(a: &mut DMatrix<f64>, nn: usize, norm: f64) -> usize {
    let mut l = nn;
    while l >= 1 {
        let mut s = a[(l - 1, l - 1)].abs() + a[(l, l)].abs();
        if s == 0.0 {
            s = norm;
        }
        if a[(l, l - 1)].abs() + s == s {
            a[(l, l - 1)] = 0.0;
            break;
        }
        l -= 1;
    }
    l
}

/// `hqr` on an upper Hessenberg `a` (overwritten).
fn hessenberg_eigenvalues(a: &mut DMatrix<f64>) -> Option<Vec<Complex<f64>>> {
    let n = a.nrows();
    let mut out = vec![Complex::new(0.0, 0.0); n];
    let norm = hessenberg_norm(a);
    // the shifts taken out of the diagonal so far (exceptional shifts)
    let mut shift = 0.0;
    // the active block is rows/columns ..=last
    let mut last = n as isize - 1;
    let mut budget = ITERATIONS_PER_ROW * n;
    while last >= 0 {
        let nn = last as usize;
        let mut its = 0;
        loop {
            let l = unreduced_start(a, nn, norm);
            let x = a[(nn, nn)];
            if l == nn {
                // one root
                out[nn] = Complex::new(x + shift, 0.0);
                last -= 1;
                break;
            }
            let y = a[(nn - 1, nn - 1)];
            let w = a[(nn, nn - 1)] * a[(nn - 1, nn)];
            if l + 1 == nn {
                // two roots, of the trailing 2 x 2 block
                let p = 0.5 * (y - x);
                let q = p * p + w;
                let z = q.abs().sqrt();
                let x = x + shift;
                if q >= 0.0 {
                    let z = p + z.copysign(p);
                    let second = if z != 0.0 { x - w / z } else { x + z };
                    out[nn - 1] = Complex::new(x + z, 0.0);
                    out[nn] = Complex::new(second, 0.0);
                } else {
                    out[nn - 1] = Complex::new(x + p, z);
                    out[nn] = Complex::new(x + p, -z);
                }
                last -= 2;
                break;
            }
            if budget == 0 {
                return None;
            }
            let (mut x, mut y, mut w) = (x, y, w);
            if its == 10 || its == 20 {
                // the exceptional shift
                shift += x;
                for i in 0..=nn {
                    a[(i, i)] -= x;
                }
                let s = a[(nn, nn - 1)].abs() + a[(nn - 1, nn - 2)].abs();
                x = 0.75 * s;
                y = x;
                w = -0.4375 * s * s;
            }
            its += 1;
            budget -= 1;
            double_shift_step(a, l, nn, x, y, w);
        }
    }
    Some(out)
}

/// One Francis double-shift step on rows and columns l..=nn of `a`, the shifts being the
/// roots of z^2 - (x + y) z + (x y - w).
fn double_shift_step(a: &mut DMatrix<f64>, l: usize, nn: usize, x: f64, y: f64, w: f64) {
    // m: where two consecutive small subdiagonal entries let the step start
    let (mut p, mut q, mut r): (f64, f64, f64);
    let mut m = nn - 2;
    loop {
        let z = a[(m, m)];
        let (rr, ss) = (x - z, y - z);
        p = (rr * ss - w) / a[(m + 1, m)] + a[(m, m + 1)];
        q = a[(m + 1, m + 1)] - z - rr - ss;
        r = a[(m + 2, m + 1)];
        let s = p.abs() + q.abs() + r.abs();
        p /= s;
        q /= s;
        r /= s;
        if m == l {
            break;
        }
        let u = a[(m, m - 1)].abs() * (q.abs() + r.abs());
        let v = p.abs() * (a[(m - 1, m - 1)].abs() + z.abs() + a[(m + 1, m + 1)].abs());
        if u + v == v {
            break;
        }
        m -= 1;
    }
    for i in m + 2..=nn {
        a[(i, i - 2)] = 0.0;
        if i != m + 2 {
            a[(i, i - 3)] = 0.0;
        }
    }
    for k in m..nn {
        let mut scale = 0.0;
        if k != m {
            p = a[(k, k - 1)];
            q = a[(k + 1, k - 1)];
            r = if k != nn - 1 { a[(k + 2, k - 1)] } else { 0.0 };
            scale = p.abs() + q.abs() + r.abs();
            if scale != 0.0 {
                p /= scale;
                q /= scale;
                r /= scale;
            }
        }
        let s = (p * p + q * q + r * r).sqrt().copysign(p);
        if s == 0.0 {
            continue;
        }
        if k == m {
            if l != m {
                a[(k, k - 1)] = -a[(k, k - 1)];
            }
        } else {
            a[(k, k - 1)] = -s * scale;
        }
        p += s;
        let (hx, hy, hz) = (p / s, q / s, r / s);
        let (q, r) = (q / p, r / p);
        // the reflection on the rows k..k+2
        for j in k..=nn {
            let mut t = a[(k, j)] + q * a[(k + 1, j)];
            if k != nn - 1 {
                t += r * a[(k + 2, j)];
                a[(k + 2, j)] -= t * hz;
            }
            a[(k + 1, j)] -= t * hy;
            a[(k, j)] -= t * hx;
        }
        // and on the columns k..k+2
        for i in l..=nn.min(k + 3) {
            let mut t = hx * a[(i, k)] + hy * a[(i, k + 1)];
            if k != nn - 1 {
                t += hz * a[(i, k + 2)];
                a[(i, k + 2)] -= t * r;
            }
            a[(i, k + 1)] -= t * q;
            a[(i, k)] -= t;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sorted(mut e: Vec<Complex<f64>>) -> Vec<Complex<f64>> {
        e.sort_by(|a, b| a.re.total_cmp(&b.re).then(a.im.total_cmp(&b.im)));
        e
    }

    fn close(a: &[Complex<f64>], b: &[Complex<f64>], tol: f64) -> bool {
        a.len() == b.len() && a.iter().zip(b).all(|(x, y)| (x - y).norm() <= tol)
    }

    #[test]
    fn agrees_with_schur_on_random_matrices() {
        let mut seed = 12345_u64;
        for n in [1, 2, 3, 5, 8, 13, 20] {
            let m = DMatrix::from_fn(n, n, |_, _| {
                seed = seed.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
                (seed >> 11) as f64 / (1u64 << 53) as f64 - 0.5
            });
            let ours = sorted(eigenvalues(&m).unwrap());
            let schur = sorted(nalgebra::linalg::Schur::new(m.clone()).complex_eigenvalues().iter().copied().collect());
            assert!(close(&ours, &schur, 1e-9), "n = {n}: {ours:?} against {schur:?}");
            // and the trace they must have
            let trace: f64 = ours.iter().map(|z| z.re).sum();
            assert!((trace - m.trace()).abs() < 1e-10, "n = {n}");
        }
    }

    #[test]
    fn companion_of_known_roots_and_a_rotation() {
        // (z - 1)(z + 2)(z^2 + 1): the companion matrix of z^4 + z^3 - z^2 + z - 2
        let c = DMatrix::from_row_slice(
            4,
            4,
            &[-1.0, 1.0, -1.0, 2.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0],
        );
        let e = sorted(eigenvalues(&c).unwrap());
        let want = sorted(vec![
            Complex::new(1.0, 0.0),
            Complex::new(-2.0, 0.0),
            Complex::new(0.0, 1.0),
            Complex::new(0.0, -1.0),
        ]);
        assert!(close(&e, &want, 1e-12), "{e:?}");
    }

    #[test]
    fn a_jordan_block_converges() {
        // 0 three times (a Jordan block): its first root takes more than 30 iterations
        let j = DMatrix::from_row_slice(3, 3, &[0.0, 2.0, 0.0, -2.0, 0.0, -2.0, 0.0, -2.0, 0.0]);
        let e = eigenvalues(&j).expect("converges within 30 n iterations");
        assert!(e.iter().all(|z| z.norm() < 1e-4), "{e:?}");
    }

    #[test]
    fn copies_of_one_loop_coupled_by_rounding_converge() {
        // k copies of one 3 x 3 block (a delayed loop's), coupled at 1e-9, rotated by a
        // fixed orthogonal Q so no structure is visible: the eigenvalues are the block's, k
        // times, to within the coupling's effect
        let block = DMatrix::from_row_slice(3, 3, &[0.7, -0.3, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0, 0.0]);
        let k = 6;
        let n = 3 * k;
        let mut m = DMatrix::zeros(n, n);
        let mut seed = 99_u64;
        let mut rnd = || {
            seed ^= seed << 13;
            seed ^= seed >> 7;
            seed ^= seed << 17;
            (seed >> 11) as f64 / (1u64 << 53) as f64 - 0.5
        };
        for b in 0..k {
            m.view_mut((3 * b, 3 * b), (3, 3)).copy_from(&(&block * (1.0 + 1e-10 * b as f64)));
        }
        for i in 0..n {
            for j in 0..n {
                m[(i, j)] += 1e-9 * rnd();
            }
        }
        let q = DMatrix::from_fn(n, n, |_, _| rnd()).qr().q();
        let m = q.transpose() * m * &q;
        let e = eigenvalues(&m).expect("converges");
        let radius = e.iter().map(|z| z.norm()).fold(0.0, f64::max);
        let block_radius = eigenvalues(&block).unwrap().iter().map(|z| z.norm()).fold(0.0, f64::max);
        assert!((radius - block_radius).abs() < 1e-3, "{radius} against {block_radius}");
    }
}
