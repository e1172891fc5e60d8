//! The joint vector of an n-joint arm (n = 6 or 7): a small `Copy` vector with the arithmetic the
//! planners, the follower and the kinematics use, stored inline so that no stage allocates per
//! configuration.
//!
//! Two vectors in one expression must have the same length; mixing lengths is a programming
//! error and panics in debug builds.

use std::ops::{Add, AddAssign, Div, Index, IndexMut, Mul, MulAssign, Neg, Sub, SubAssign};

use nalgebra::DVector;
use serde::{Deserialize, Deserializer, Serialize, Serializer};

/// The most movable joints an rpar robot may have.
pub const MAX_DOF: usize = 7;

/// The fewest movable joints an rpar robot may have.
pub const MIN_DOF: usize = 6;

/// A joint configuration in radians (metres for prismatic joints), `q1..qn`.
#[derive(Clone, Copy)]
pub struct Joints {
    v: [f64; MAX_DOF],
    n: u8,
}

impl Joints {
    /// `n` zeros.
    pub fn zeros(n: usize) -> Self {
        assert!(n <= MAX_DOF, "at most {MAX_DOF} joints, asked for {n}");
        Self {
            v: [0.0; MAX_DOF],
            n: n as u8,
        }
    }

    /// `n` copies of `x`.
    pub fn repeat(n: usize, x: f64) -> Self {
        Self::from_fn(n, |_| x)
    }

    /// `q_i = f(i)` for `i = 0..n`.
    pub fn from_fn(n: usize, mut f: impl FnMut(usize) -> f64) -> Self {
        let mut q = Self::zeros(n);
        for i in 0..n {
            q.v[i] = f(i);
        }
        q
    }

    /// The values of a slice of at most [`MAX_DOF`] numbers.
    pub fn from_slice(s: &[f64]) -> Self {
        Self::from_fn(s.len(), |i| s[i])
    }

    /// The values of a slice, or `None` when it is longer than [`MAX_DOF`].
    pub fn try_from_slice(s: &[f64]) -> Option<Self> {
        (s.len() <= MAX_DOF).then(|| Self::from_slice(s))
    }

    /// Number of joints.
    pub fn len(&self) -> usize {
        self.n as usize
    }

    /// Whether there are no joints.
    pub fn is_empty(&self) -> bool {
        self.n == 0
    }

    /// The values.
    pub fn as_slice(&self) -> &[f64] {
        &self.v[..self.len()]
    }

    /// The values, mutably.
    pub fn as_mut_slice(&mut self) -> &mut [f64] {
        let n = self.len();
        &mut self.v[..n]
    }

    /// Iterates over the values.
    pub fn iter(&self) -> std::slice::Iter<'_, f64> {
        self.as_slice().iter()
    }

    /// Iterates over the values mutably.
    pub fn iter_mut(&mut self) -> std::slice::IterMut<'_, f64> {
        self.as_mut_slice().iter_mut()
    }

    /// `f` applied to every value.
    pub fn map(&self, mut f: impl FnMut(f64) -> f64) -> Self {
        Self::from_fn(self.len(), |i| f(self.v[i]))
    }

    /// `f(self_i, other_i)` for every joint.
    pub fn zip_map(&self, other: &Self, mut f: impl FnMut(f64, f64) -> f64) -> Self {
        debug_assert_eq!(self.n, other.n, "joint vectors of different lengths");
        Self::from_fn(self.len(), |i| f(self.v[i], other.v[i]))
    }

    /// Euclidean norm.
    pub fn norm(&self) -> f64 {
        self.norm_squared().sqrt()
    }

    /// Squared Euclidean norm.
    pub fn norm_squared(&self) -> f64 {
        self.iter().map(|x| x * x).sum()
    }

    /// Dot product.
    pub fn dot(&self, other: &Self) -> f64 {
        debug_assert_eq!(self.n, other.n, "joint vectors of different lengths");
        self.iter().zip(other.iter()).map(|(a, b)| a * b).sum()
    }

    /// Element-wise product.
    pub fn component_mul(&self, other: &Self) -> Self {
        self.zip_map(other, |a, b| a * b)
    }

    /// Element-wise absolute value.
    pub fn abs(&self) -> Self {
        self.map(f64::abs)
    }

    /// Sum of the values.
    pub fn sum(&self) -> f64 {
        self.iter().sum()
    }

    /// Largest absolute value (0 for no joints).
    pub fn amax(&self) -> f64 {
        self.iter().fold(0.0, |m, x| m.max(x.abs()))
    }

    /// The index and value of the largest entry (`(0, −∞)` for no joints).
    pub fn argmax(&self) -> (usize, f64) {
        self.iter()
            .enumerate()
            .fold((0, f64::NEG_INFINITY), |(bi, bv), (i, &v)| {
                if v > bv { (i, v) } else { (bi, bv) }
            })
    }

    /// Largest value (−∞ for no joints).
    pub fn max(&self) -> f64 {
        self.iter().fold(f64::NEG_INFINITY, |m, &x| m.max(x))
    }

    /// Smallest value (+∞ for no joints).
    pub fn min(&self) -> f64 {
        self.iter().fold(f64::INFINITY, |m, &x| m.min(x))
    }

    /// Whether every value is finite.
    pub fn is_finite(&self) -> bool {
        self.iter().all(|x| x.is_finite())
    }

    /// As a dynamically sized nalgebra vector, for linear algebra with the 6×n Jacobian.
    pub fn to_dvector(&self) -> DVector<f64> {
        DVector::from_column_slice(self.as_slice())
    }

    /// From a dynamically sized nalgebra vector of at most [`MAX_DOF`] values.
    pub fn from_dvector(v: &DVector<f64>) -> Self {
        Self::from_slice(v.as_slice())
    }

    /// The values in degrees.
    pub fn to_degrees(&self) -> Vec<f64> {
        self.iter().map(|v| v.to_degrees()).collect()
    }

    /// The values as a vector.
    pub fn to_vec(&self) -> Vec<f64> {
        self.as_slice().to_vec()
    }
}

impl Default for Joints {
    fn default() -> Self {
        Self::zeros(MIN_DOF)
    }
}

impl PartialEq for Joints {
    fn eq(&self, other: &Self) -> bool {
        self.as_slice() == other.as_slice()
    }
}

impl std::fmt::Debug for Joints {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_list().entries(self.iter()).finish()
    }
}

impl std::fmt::Display for Joints {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "[")?;
        for (i, v) in self.iter().enumerate() {
            if i > 0 {
                write!(f, ", ")?;
            }
            write!(f, "{v}")?;
        }
        write!(f, "]")
    }
}

impl<const N: usize> From<[f64; N]> for Joints {
    fn from(a: [f64; N]) -> Self {
        Self::from_slice(&a)
    }
}

impl Index<usize> for Joints {
    type Output = f64;
    fn index(&self, i: usize) -> &f64 {
        &self.as_slice()[i]
    }
}

impl IndexMut<usize> for Joints {
    fn index_mut(&mut self, i: usize) -> &mut f64 {
        &mut self.as_mut_slice()[i]
    }
}

impl<'a> IntoIterator for &'a Joints {
    type Item = &'a f64;
    type IntoIter = std::slice::Iter<'a, f64>;
    fn into_iter(self) -> Self::IntoIter {
        self.iter()
    }
}

macro_rules! binop {
    ($tr:ident, $f:ident, $op:tt) => {
        impl $tr<Joints> for Joints {
            type Output = Joints;
            fn $f(self, o: Joints) -> Joints {
                self.zip_map(&o, |a, b| a $op b)
            }
        }
        impl $tr<&Joints> for Joints {
            type Output = Joints;
            fn $f(self, o: &Joints) -> Joints {
                self.zip_map(o, |a, b| a $op b)
            }
        }
        impl $tr<Joints> for &Joints {
            type Output = Joints;
            fn $f(self, o: Joints) -> Joints {
                self.zip_map(&o, |a, b| a $op b)
            }
        }
        impl $tr<&Joints> for &Joints {
            type Output = Joints;
            fn $f(self, o: &Joints) -> Joints {
                self.zip_map(o, |a, b| a $op b)
            }
        }
    };
}
binop!(Add, add, +);
binop!(Sub, sub, -);

impl AddAssign<Joints> for Joints {
    fn add_assign(&mut self, o: Joints) {
        *self = *self + o;
    }
}
impl AddAssign<&Joints> for Joints {
    fn add_assign(&mut self, o: &Joints) {
        *self = *self + o;
    }
}
impl SubAssign<Joints> for Joints {
    fn sub_assign(&mut self, o: Joints) {
        *self = *self - o;
    }
}
impl SubAssign<&Joints> for Joints {
    fn sub_assign(&mut self, o: &Joints) {
        *self = *self - o;
    }
}

impl Mul<f64> for Joints {
    type Output = Joints;
    fn mul(self, s: f64) -> Joints {
        self.map(|a| a * s)
    }
}
impl Mul<f64> for &Joints {
    type Output = Joints;
    fn mul(self, s: f64) -> Joints {
        self.map(|a| a * s)
    }
}
impl Mul<Joints> for f64 {
    type Output = Joints;
    fn mul(self, q: Joints) -> Joints {
        q * self
    }
}
impl Mul<&Joints> for f64 {
    type Output = Joints;
    fn mul(self, q: &Joints) -> Joints {
        q * self
    }
}
impl Div<f64> for Joints {
    type Output = Joints;
    fn div(self, s: f64) -> Joints {
        self.map(|a| a / s)
    }
}
impl Div<f64> for &Joints {
    type Output = Joints;
    fn div(self, s: f64) -> Joints {
        self.map(|a| a / s)
    }
}
impl MulAssign<f64> for Joints {
    fn mul_assign(&mut self, s: f64) {
        *self = *self * s;
    }
}
impl Neg for Joints {
    type Output = Joints;
    fn neg(self) -> Joints {
        self.map(|a| -a)
    }
}
impl Neg for &Joints {
    type Output = Joints;
    fn neg(self) -> Joints {
        self.map(|a| -a)
    }
}

impl Serialize for Joints {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        self.as_slice().serialize(s)
    }
}

impl<'de> Deserialize<'de> for Joints {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        let v = Vec::<f64>::deserialize(d)?;
        Joints::try_from_slice(&v).ok_or_else(|| {
            serde::de::Error::custom(format!(
                "expected at most {MAX_DOF} joint values, found {}",
                v.len()
            ))
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn arithmetic_and_length() {
        let a = Joints::from([1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0]);
        let b = Joints::repeat(7, 1.0);
        assert_eq!(a.len(), 7);
        assert_eq!((a - b)[6], 6.0);
        assert_eq!((a + b).sum(), 35.0);
        assert_eq!((a * 2.0).dot(&b), 56.0);
        assert!((Joints::from([3.0, 4.0]).norm() - 5.0).abs() < 1e-15);
        assert_eq!(Joints::zeros(6), Joints::from([0.0; 6]));
        assert_ne!(Joints::zeros(6), Joints::zeros(7));
        let json = serde_json::to_string(&a).expect("serialises");
        assert_eq!(json, "[1.0,2.0,3.0,4.0,5.0,6.0,7.0]");
        let back: Joints = serde_json::from_str(&json).expect("parses");
        assert_eq!(back, a);
        assert!(serde_json::from_str::<Joints>("[1,2,3,4,5,6,7,8]").is_err());
    }
}
