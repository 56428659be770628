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
    pub fn try_from_fn(n: usize, mut f: impl FnMut(usize) -> T) -> Result<Self, TooManyJoints> {
        if n > MAX_JOINTS {
            return Err(TooManyJoints(n));
        }
        let mut v = [T::default(); MAX_JOINTS];
        for (i, x) in v.iter_mut().enumerate().take(n) {
            *x = f(i);
        }
        Ok(Joints { n: n as u8, v })
    }

    /// The same length as `like`, `f(i)` for each joint (cannot exceed the capacity).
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
        Joints::from([x[0].clone(), x[1].clone()])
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
}
