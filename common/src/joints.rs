//! One value per joint: the vector type of every joint quantity on the wire, in the
//! scenario and in the loop, for an arm of 1 to [`MAX_JOINTS`] joints.
//!
//! `Joints<T>` is a fixed-capacity array with a length: `Copy`, no allocation on the
//! loop's hot path, and postcard encodes it as the length (one byte) followed by the
//! values, so a frame says how many joints it carries and a two-joint sample stays
//! 16 bytes. It derefs to `[T]`: index it, iterate it, compare it with an array.

use serde::de::{Error as _, SeqAccess, Visitor};
use serde::{Deserialize, Deserializer, Serialize, Serializer};
use std::ops::{Deref, DerefMut};

/// Most joints an arm of the bench may have: every serial arm in common use (7-joint
/// arms, 6-joint arms, the paper's 2) fits, with one to spare; the joint masks of the
/// wire are one byte.
pub const MAX_JOINTS: usize = 8;

/// More values than [`MAX_JOINTS`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
#[error("{0} joints: the bench carries at most {MAX_JOINTS}")]
pub struct TooManyJoints(pub usize);

/// One `T` per joint (see the module's documentation).
#[derive(Clone, Copy)]
pub struct Joints<T> {
    n: u8,
    v: [T; MAX_JOINTS],
}

impl<T: Copy + Default> Joints<T> {
    /// `n` copies of `x`.
    pub fn splat(n: usize, x: T) -> Result<Self, TooManyJoints> {
        Self::try_from_fn(n, |_| x)
    }

    /// `f(i)` for joint i = 0..n.
    #[inline]
    pub fn try_from_fn(n: usize, mut f: impl FnMut(usize) -> T) -> Result<Self, TooManyJoints> {
        if n > MAX_JOINTS {
            return Err(TooManyJoints(n));
        }
        // built in place (no copy of the whole array on the hot path)
        Ok(Joints { n: n as u8, v: std::array::from_fn(|i| if i < n { f(i) } else { T::default() }) })
    }

    /// The same length as `like`, `f(i)` for each joint (cannot exceed the capacity).
    #[inline]
    pub fn from_fn_like<U>(like: &Joints<U>, f: impl FnMut(usize) -> T) -> Self {
        Self::try_from_fn(like.len(), f).unwrap_or_else(|_| unreachable!("a Joints is never longer than MAX_JOINTS"))
    }

    pub fn from_slice(xs: &[T]) -> Result<Self, TooManyJoints> {
        Self::try_from_fn(xs.len(), |i| xs[i])
    }

    /// Each value through `f`.
    pub fn map<U: Copy + Default>(&self, mut f: impl FnMut(T) -> U) -> Joints<U> {
        Joints::from_fn_like(self, |i| f(self.v[i]))
    }

    /// `f(self_i, other_i)` joint by joint (`other` as long as `self`, else the
    /// missing values are `U::default()`).
    pub fn zip_map<U: Copy + Default, R: Copy + Default>(
        &self,
        other: &Joints<U>,
        mut f: impl FnMut(T, U) -> R,
    ) -> Joints<R> {
        Joints::from_fn_like(self, |i| f(self.v[i], other.v[i]))
    }
}

impl<T: Copy + Default> Default for Joints<T> {
    fn default() -> Self {
        Joints { n: 0, v: [T::default(); MAX_JOINTS] }
    }
}

impl<T> Deref for Joints<T> {
    type Target = [T];
    fn deref(&self) -> &[T] {
        &self.v[..usize::from(self.n)]
    }
}

impl<T> DerefMut for Joints<T> {
    fn deref_mut(&mut self) -> &mut [T] {
        &mut self.v[..usize::from(self.n)]
    }
}

impl<T: Copy + Default, const N: usize> From<[T; N]> for Joints<T> {
    /// An array of at most [`MAX_JOINTS`] values (checked when compiled).
    fn from(xs: [T; N]) -> Self {
        const { assert!(N <= MAX_JOINTS, "more values than MAX_JOINTS") };
        Self::try_from_fn(N, |i| xs[i]).unwrap_or_else(|_| unreachable!())
    }
}

impl<T: Copy + Default + nalgebra::Scalar> From<nalgebra::Vector2<T>> for Joints<T> {
    fn from(x: nalgebra::Vector2<T>) -> Self {
        Joints::from([x[0], x[1]])
    }
}

impl<T: Copy + nalgebra::Scalar> Joints<T> {
    /// Joints 1 and 2 as the paper's two-link closed form takes them (a `Vector2`; a
    /// shorter `Joints` gives its unused values).
    pub fn to_vector2(&self) -> nalgebra::Vector2<T> {
        nalgebra::Vector2::new(self.v[0], self.v[1])
    }
}

impl<T: PartialEq> PartialEq for Joints<T> {
    fn eq(&self, other: &Self) -> bool {
        **self == **other
    }
}

impl<T: PartialEq, const N: usize> PartialEq<[T; N]> for Joints<T> {
    fn eq(&self, other: &[T; N]) -> bool {
        **self == other[..]
    }
}

impl<T: std::fmt::Debug> std::fmt::Debug for Joints<T> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_list().entries(self.iter()).finish()
    }
}

impl<T: Serialize> Serialize for Joints<T> {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.collect_seq(self.iter())
    }
}

impl<'de, T: Deserialize<'de> + Copy + Default> Deserialize<'de> for Joints<T> {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct V<T>(std::marker::PhantomData<T>);
        impl<'de, T: Deserialize<'de> + Copy + Default> Visitor<'de> for V<T> {
            type Value = Joints<T>;
            fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
                write!(f, "one value per joint (at most {MAX_JOINTS})")
            }
            fn visit_seq<A: SeqAccess<'de>>(self, mut seq: A) -> Result<Joints<T>, A::Error> {
                let mut out = Joints::default();
                while let Some(x) = seq.next_element::<T>()? {
                    if usize::from(out.n) == MAX_JOINTS {
                        return Err(A::Error::custom(TooManyJoints(MAX_JOINTS + 1)));
                    }
                    out.v[usize::from(out.n)] = x;
                    out.n += 1;
                }
                Ok(out)
            }
        }
        d.deserialize_seq(V(std::marker::PhantomData))
    }
}

impl<T: postcard::experimental::max_size::MaxSize> postcard::experimental::max_size::MaxSize for Joints<T> {
    /// The length (a one-byte varint: at most 8) and the values.
    const POSTCARD_MAX_SIZE: usize = 1 + MAX_JOINTS * T::POSTCARD_MAX_SIZE;
}

impl<T: schemars::JsonSchema> schemars::JsonSchema for Joints<T> {
    fn schema_name() -> std::borrow::Cow<'static, str> {
        format!("Joints_of_{}", T::schema_name()).into()
    }

    fn json_schema(generator: &mut schemars::SchemaGenerator) -> schemars::Schema {
        let mut schema = <Vec<T>>::json_schema(generator);
        schema.insert("maxItems".into(), MAX_JOINTS.into());
        schema.insert("description".into(), "one value per joint, joint 1 first".into());
        schema
    }

    fn inline_schema() -> bool {
        true
    }
}

/// A bit mask of joints (bit i: joint i + 1), as the wire's one-byte joint masks.
pub fn mask(bits: impl IntoIterator<Item = bool>) -> u8 {
    bits.into_iter().take(MAX_JOINTS).enumerate().fold(0, |m, (i, b)| m | (u8::from(b) << i))
}

/// A square matrix of one row and one column per joint (n x n, n <= [`MAX_JOINTS`]) on
/// the stack: M(q), its inverse, its Cholesky factor on the loop's hot path. The
/// default is the 0 x 0 matrix.
#[derive(Clone, Copy, PartialEq, Default)]
pub struct JointMatrix {
    n: u8,
    a: [[f64; MAX_JOINTS]; MAX_JOINTS],
}

impl JointMatrix {
    /// The n x n zero matrix.
    pub fn zeros(n: usize) -> Result<JointMatrix, TooManyJoints> {
        if n > MAX_JOINTS {
            return Err(TooManyJoints(n));
        }
        Ok(Self::zeros_within(n))
    }

    /// The n x n zero matrix of an n known to be within [`MAX_JOINTS`] (a larger n is
    /// taken as [`MAX_JOINTS`]): no `Result` to move the matrix through on the hot path.
    #[inline]
    pub fn zeros_within(n: usize) -> JointMatrix {
        JointMatrix { n: n.min(MAX_JOINTS) as u8, a: [[0.0; MAX_JOINTS]; MAX_JOINTS] }
    }

    /// Sets a_ij and a_ji to `x` (i, j < n: the caller's loop bounds; unchecked against n,
    /// for the composite-rigid-body algorithm's inner loop).
    #[inline]
    pub fn set_symmetric(&mut self, i: usize, j: usize, x: f64) {
        debug_assert!(i < self.n() && j < self.n());
        self.a[i][j] = x;
        self.a[j][i] = x;
    }

    /// Rows (= columns).
    pub fn n(&self) -> usize {
        usize::from(self.n)
    }

    /// M v.
    #[inline]
    pub fn times(&self, v: &[f64]) -> Joints<f64> {
        let n = self.n();
        Joints::try_from_fn(n, |i| (0..n).map(|j| self.a[i][j] * v[j]).sum()).unwrap_or_default()
    }

    pub fn to_dmatrix(&self) -> nalgebra::DMatrix<f64> {
        nalgebra::DMatrix::from_fn(self.n(), self.n(), |i, j| self.a[i][j])
    }

    /// The Cholesky factor L of a symmetric positive-definite matrix (M = L L^T; the
    /// lower triangle is read), None if it is not positive definite.
    pub fn cholesky(&self) -> Option<Cholesky> {
        let mut ch = Cholesky { l: *self, inv_d: [0.0; MAX_JOINTS] };
        factor_in_place(&mut ch.l, &mut ch.inv_d).then_some(ch)
    }

    /// x with M x = b for this M (symmetric positive definite: else None), factored in
    /// place, as [`Cholesky::solve`] of [`JointMatrix::cholesky`] to the bit (the forward
    /// dynamics' one solve, no factor to keep).
    #[inline]
    pub fn solve_spd(mut self, b: &[f64]) -> Option<Joints<f64>> {
        let mut inv_d = [0.0; MAX_JOINTS];
        if !factor_in_place(&mut self, &mut inv_d) {
            return None;
        }
        Some(substitute(&self, &inv_d, b))
    }
}

/// M's lower triangle overwritten by L (M = L L^T), `inv_d` by 1 / L_jj: false if M is
/// not positive definite. The upper triangle is left as it was (nothing reads it).
fn factor_in_place(m: &mut JointMatrix, inv_d: &mut [f64; MAX_JOINTS]) -> bool {
    // n within the arrays (as it always is), said so that the indexing needs no checks
    let (n, a) = (m.n().min(MAX_JOINTS), &mut m.a);
    for j in 0..n {
        let mut d = a[j][j];
        for k in 0..j {
            d -= a[j][k] * a[j][k];
        }
        if d.is_nan() || d <= 0.0 {
            return false;
        }
        let ljj = d.sqrt();
        a[j][j] = ljj;
        inv_d[j] = 1.0 / ljj;
        for i in j + 1..n {
            let mut s = a[i][j];
            for k in 0..j {
                s -= a[i][k] * a[j][k];
            }
            a[i][j] = s * inv_d[j];
        }
    }
    true
}

/// x with L L^T x = b (forward then back substitution), L the lower triangle of `l`.
fn substitute(l: &JointMatrix, inv_d: &[f64; MAX_JOINTS], b: &[f64]) -> Joints<f64> {
    let (n, l) = (l.n().min(MAX_JOINTS), &l.a);
    let mut x = [0.0; MAX_JOINTS];
    x[..n].copy_from_slice(&b[..n]);
    for i in 0..n {
        let s: f64 = l[i][..i].iter().zip(&x[..i]).map(|(a, b)| a * b).sum();
        x[i] = (x[i] - s) * inv_d[i];
    }
    for i in (0..n).rev() {
        let s: f64 = (i + 1..n).map(|k| l[k][i] * x[k]).sum();
        x[i] = (x[i] - s) * inv_d[i];
    }
    Joints::from_slice(&x[..n]).unwrap_or_default()
}

impl From<nalgebra::Matrix2<f64>> for JointMatrix {
    /// The paper's two-link closed form's 2 x 2 matrix (its M(q)^-1).
    fn from(m: nalgebra::Matrix2<f64>) -> Self {
        let mut out = JointMatrix::zeros_within(2);
        for (i, j) in [(0, 0), (0, 1), (1, 0), (1, 1)] {
            out.a[i][j] = m[(i, j)];
        }
        out
    }
}

impl std::ops::Index<(usize, usize)> for JointMatrix {
    type Output = f64;
    #[inline]
    fn index(&self, (i, j): (usize, usize)) -> &f64 {
        assert!(i < self.n() && j < self.n(), "({i}, {j}) outside a {0} x {0} matrix", self.n);
        &self.a[i][j]
    }
}

impl std::ops::IndexMut<(usize, usize)> for JointMatrix {
    #[inline]
    fn index_mut(&mut self, (i, j): (usize, usize)) -> &mut f64 {
        assert!(i < self.n() && j < self.n(), "({i}, {j}) outside a {0} x {0} matrix", self.n);
        &mut self.a[i][j]
    }
}

impl std::fmt::Debug for JointMatrix {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_list().entries(self.a.iter().take(self.n()).map(|r| &r[..self.n()])).finish()
    }
}

/// The Cholesky factor of a [`JointMatrix`] M = L L^T, with 1 / L_jj: the factor and its
/// solves multiply by it where they would divide (a division's latency is ten times a
/// product's, and forward and back substitution are chains of them).
#[derive(Debug, Clone, Copy)]
pub struct Cholesky {
    l: JointMatrix,
    inv_d: [f64; MAX_JOINTS],
}

impl Cholesky {
    /// L's diagonal: L_jj^2 is what M_jj keeps once the joints before j are accounted for.
    pub fn diagonal(&self) -> Joints<f64> {
        Joints::try_from_fn(self.l.n(), |j| self.l.a[j][j]).unwrap_or_default()
    }

    /// x with M x = b (forward then back substitution).
    pub fn solve(&self, b: &[f64]) -> Joints<f64> {
        substitute(&self.l, &self.inv_d, b)
    }

    /// M^-1 = L^-T L^-1: the rows of X = L^-1 by forward substitution, then
    /// (M^-1)_ij = sum_k X_ki X_kj over the k >= i, j where X is not zero (X is lower
    /// triangular), each sum in the order of k, the lower triangle mirrored (exactly
    /// symmetric).
    pub fn inverse(&self) -> JointMatrix {
        let (n, l) = (self.l.n(), &self.l.a);
        let mut x = [[0.0; MAX_JOINTS]; MAX_JOINTS];
        for i in 0..n {
            let mut row = [0.0; MAX_JOINTS];
            row[i] = 1.0;
            for k in 0..i {
                let lik = l[i][k];
                for (r, xk) in row.iter_mut().zip(&x[k]) {
                    *r -= lik * xk;
                }
            }
            let d = self.inv_d[i];
            x[i] = row.map(|r| r * d);
        }
        let mut inv = JointMatrix { n: self.l.n, a: [[0.0; MAX_JOINTS]; MAX_JOINTS] };
        for i in 0..n {
            for j in 0..=i {
                let mut s = 0.0;
                for xk in &x[i..n] {
                    s += xk[i] * xk[j];
                }
                inv.set_symmetric(i, j, s);
            }
        }
        inv
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn postcard_writes_the_length_then_the_values() {
        let j: Joints<i32> = [1234, -567].into();
        assert_eq!(postcard::to_stdvec(&j).unwrap(), postcard::to_stdvec(&(2u8, 1234i32, -567i32)).unwrap());
        let back: Joints<i32> = postcard::from_bytes(&postcard::to_stdvec(&j).unwrap()).unwrap();
        assert_eq!(back, j);
        assert_eq!(back, [1234, -567]);
    }

    #[test]
    fn more_than_max_joints_are_refused() {
        let nine = postcard::to_stdvec(&vec![1.0f64; MAX_JOINTS + 1]).unwrap();
        assert!(postcard::from_bytes::<Joints<f64>>(&nine).is_err());
        let eight = postcard::to_stdvec(&vec![1.0f64; MAX_JOINTS]).unwrap();
        assert_eq!(postcard::from_bytes::<Joints<f64>>(&eight).unwrap().len(), MAX_JOINTS);
        assert_eq!(Joints::splat(9, 0.0), Err(TooManyJoints(9)));
        let e = toml::from_str::<std::collections::BTreeMap<String, Joints<f64>>>("x = [1, 2, 3, 4, 5, 6, 7, 8, 9]");
        assert!(e.unwrap_err().to_string().contains("at most 8"));
    }

    #[test]
    fn equality_ignores_the_unused_capacity() {
        let mut a: Joints<f64> = [1.0, 2.0, 3.0].into();
        a.v[5] = 9.0;
        assert_eq!(a, Joints::from([1.0, 2.0, 3.0]));
        assert_ne!(a, Joints::from([1.0, 2.0]));
        assert_eq!(mask([true, false, true]), 0b101);
    }
    #[test]
    fn the_cholesky_factor_solves_and_inverts_like_nalgebra() {
        let n = 7;
        let mut m = JointMatrix::zeros(n).unwrap();
        for i in 0..n {
            for j in 0..n {
                m[(i, j)] = 1.0 / (1.0 + i as f64 + j as f64) + if i == j { 1.0 } else { 0.0 };
            }
        }
        let b: Vec<f64> = (0..n).map(|k| (k as f64).sin() - 0.3).collect();
        let chol = m.cholesky().unwrap();
        let x = chol.solve(&b);
        let want = m.to_dmatrix().cholesky().unwrap().solve(&nalgebra::DVector::from_vec(b.clone()));
        for k in 0..n {
            assert!((x[k] - want[k]).abs() < 1e-13, "{x:?} {want}");
        }
        let inv = chol.inverse().to_dmatrix() * m.to_dmatrix();
        assert!((inv - nalgebra::DMatrix::identity(n, n)).amax() < 1e-13);
        assert_eq!(m.times(&x).iter().zip(&b).filter(|(a, b)| (*a - *b).abs() > 1e-13).count(), 0);
        m[(3, 3)] = -1.0;
        assert!(m.cholesky().is_none());
        assert!(JointMatrix::zeros(MAX_JOINTS + 1).is_err());
    }
}
