//! Numbers a contact law is evaluated on: one `f64`, or [`F4`], four contacts at once.
//!
//! Every part of a law is written once, generic over [`Real`], and the force loop runs it
//! on four contacts per call (SIMD: one vector instruction per operation). Each lane of
//! [`F4`] applies exactly the IEEE operation the scalar `f64` does (`+ - * /`, `sqrt`,
//! `f64::max`), and branches become [`Real::select`] between values computed by
//! the same operations, so a contact gives the same bits whichever lane it runs in, or
//! whether it runs alone. No operation is fused or reordered (Rust never contracts
//! a·b + c into an FMA by itself).

use std::ops::{Add, BitAnd, BitOr, Div, Mul, Neg, Not, Sub};

/// A number, or a bundle of numbers evaluated in lock-step.
pub trait Real:
    Copy
    + Add<Output = Self>
    + Sub<Output = Self>
    + Mul<Output = Self>
    + Div<Output = Self>
    + Neg<Output = Self>
{
    /// The result of a comparison, one truth value per lane.
    type Mask: Copy
        + BitAnd<Output = Self::Mask>
        + BitOr<Output = Self::Mask>
        + Not<Output = Self::Mask>;
    fn splat(v: f64) -> Self;
    fn sqrt(self) -> Self;
    /// `f64::max` per lane (the other operand where one is NaN).
    fn max(self, o: Self) -> Self;
    fn abs(self) -> Self;
    fn lt(self, o: Self) -> Self::Mask;
    fn le(self, o: Self) -> Self::Mask;
    fn gt(self, o: Self) -> Self::Mask;
    fn ge(self, o: Self) -> Self::Mask;
    fn eq(self, o: Self) -> Self::Mask;
    fn is_nan(self) -> Self::Mask;
    /// `a` where `m` holds, else `b`, per lane.
    fn select(m: Self::Mask, a: Self, b: Self) -> Self;
    /// Whether `m` holds in any lane.
    fn any(m: Self::Mask) -> bool;
}

impl Real for f64 {
    type Mask = bool;
    #[inline(always)]
    fn splat(v: f64) -> f64 {
        v
    }
    #[inline(always)]
    fn sqrt(self) -> f64 {
        f64::sqrt(self)
    }
    #[inline(always)]
    fn max(self, o: f64) -> f64 {
        f64::max(self, o)
    }
    #[inline(always)]
    fn abs(self) -> f64 {
        f64::abs(self)
    }
    #[inline(always)]
    fn lt(self, o: f64) -> bool {
        self < o
    }
    #[inline(always)]
    fn le(self, o: f64) -> bool {
        self <= o
    }
    #[inline(always)]
    fn gt(self, o: f64) -> bool {
        self > o
    }
    #[inline(always)]
    fn ge(self, o: f64) -> bool {
        self >= o
    }
    #[inline(always)]
    fn eq(self, o: f64) -> bool {
        self == o
    }
    #[inline(always)]
    fn is_nan(self) -> bool {
        f64::is_nan(self)
    }
    #[inline(always)]
    fn select(m: bool, a: f64, b: f64) -> f64 {
        if m {
            a
        } else {
            b
        }
    }
    #[inline(always)]
    fn any(m: bool) -> bool {
        m
    }
}

/// Lanes of [`F4`].
pub const LANES: usize = 4;

/// Four f64 evaluated in lock-step (the compiler turns each lane loop into one vector
/// instruction).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
#[repr(C, align(32))]
pub struct F4(pub [f64; LANES]);

/// Four truth values, as all-ones / all-zeros lanes (the form vector compares give).
#[derive(Debug, Clone, Copy, PartialEq)]
#[repr(C, align(32))]
pub struct M4(pub [u64; LANES]);

macro_rules! lanewise {
    ($a:expr, $b:expr, |$x:ident, $y:ident| $e:expr) => {
        F4(std::array::from_fn(|l| {
            let ($x, $y) = ($a.0[l], $b.0[l]);
            $e
        }))
    };
}

macro_rules! binop {
    ($Tr:ident, $f:ident, $op:tt) => {
        impl $Tr for F4 {
            type Output = F4;
            #[inline(always)]
            fn $f(self, o: F4) -> F4 {
                lanewise!(self, o, |x, y| x $op y)
            }
        }
    };
}
binop!(Add, add, +);
binop!(Sub, sub, -);
binop!(Mul, mul, *);
binop!(Div, div, /);

impl Neg for F4 {
    type Output = F4;
    #[inline(always)]
    fn neg(self) -> F4 {
        F4(self.0.map(|x| -x))
    }
}

impl BitAnd for M4 {
    type Output = M4;
    #[inline(always)]
    fn bitand(self, o: M4) -> M4 {
        M4(std::array::from_fn(|l| self.0[l] & o.0[l]))
    }
}

impl BitOr for M4 {
    type Output = M4;
    #[inline(always)]
    fn bitor(self, o: M4) -> M4 {
        M4(std::array::from_fn(|l| self.0[l] | o.0[l]))
    }
}

impl Not for M4 {
    type Output = M4;
    #[inline(always)]
    fn not(self) -> M4 {
        M4(self.0.map(|m| !m))
    }
}

macro_rules! compare {
    ($f:ident, $op:tt) => {
        #[inline(always)]
        fn $f(self, o: F4) -> M4 {
            M4(std::array::from_fn(|l| 0u64.wrapping_sub((self.0[l] $op o.0[l]) as u64)))
        }
    };
}

impl Real for F4 {
    type Mask = M4;
    #[inline(always)]
    fn splat(v: f64) -> F4 {
        F4([v; LANES])
    }
    #[inline(always)]
    fn sqrt(self) -> F4 {
        F4(self.0.map(f64::sqrt))
    }
    #[inline(always)]
    fn max(self, o: F4) -> F4 {
        lanewise!(self, o, |x, y| x.max(y))
    }
    #[inline(always)]
    fn abs(self) -> F4 {
        F4(self.0.map(f64::abs))
    }
    compare!(lt, <);
    compare!(le, <=);
    compare!(gt, >);
    compare!(ge, >=);
    compare!(eq, ==);
    #[inline(always)]
    fn is_nan(self) -> M4 {
        self.eq(self).not()
    }
    #[inline(always)]
    fn select(m: M4, a: F4, b: F4) -> F4 {
        // Bitwise blend: exact, whatever the lanes hold.
        F4(std::array::from_fn(|l| {
            f64::from_bits((a.0[l].to_bits() & m.0[l]) | (b.0[l].to_bits() & !m.0[l]))
        }))
    }
    #[inline(always)]
    fn any(m: M4) -> bool {
        m.0.iter().fold(0, |a, &b| a | b) != 0
    }
}

/// A 3-vector of [`Real`]s, with the operations in the order nalgebra's `Vector3` does
/// them (dot = (x·x' + y·y') + z·z'), so that the scalar form gives the same bits.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct V3<F> {
    pub x: F,
    pub y: F,
    pub z: F,
}

impl<F: Real> V3<F> {
    #[inline(always)]
    pub fn new(x: F, y: F, z: F) -> Self {
        V3 { x, y, z }
    }
    #[inline(always)]
    pub fn zeros() -> Self {
        let z = F::splat(0.0);
        V3 { x: z, y: z, z }
    }
    #[inline(always)]
    pub fn dot(&self, o: &Self) -> F {
        self.x * o.x + self.y * o.y + self.z * o.z
    }
    #[inline(always)]
    pub fn norm_squared(&self) -> F {
        self.dot(self)
    }
    #[inline(always)]
    pub fn norm(&self) -> F {
        self.norm_squared().sqrt()
    }
    #[inline(always)]
    pub fn cross(&self, o: &Self) -> Self {
        V3 {
            x: self.y * o.z - self.z * o.y,
            y: self.z * o.x - self.x * o.z,
            z: self.x * o.y - self.y * o.x,
        }
    }
    /// `s · self`.
    #[inline(always)]
    pub fn scale(&self, s: F) -> Self {
        V3 {
            x: s * self.x,
            y: s * self.y,
            z: s * self.z,
        }
    }
    /// `self / s`, per component.
    #[inline(always)]
    pub fn div(&self, s: F) -> Self {
        V3 {
            x: self.x / s,
            y: self.y / s,
            z: self.z / s,
        }
    }
    #[inline(always)]
    pub fn select(m: F::Mask, a: Self, b: Self) -> Self {
        V3 {
            x: F::select(m, a.x, b.x),
            y: F::select(m, a.y, b.y),
            z: F::select(m, a.z, b.z),
        }
    }
}

impl<F: Real> Add for V3<F> {
    type Output = Self;
    #[inline(always)]
    fn add(self, o: Self) -> Self {
        V3::new(self.x + o.x, self.y + o.y, self.z + o.z)
    }
}

impl<F: Real> Sub for V3<F> {
    type Output = Self;
    #[inline(always)]
    fn sub(self, o: Self) -> Self {
        V3::new(self.x - o.x, self.y - o.y, self.z - o.z)
    }
}

impl<F: Real> Neg for V3<F> {
    type Output = Self;
    #[inline(always)]
    fn neg(self) -> Self {
        V3::new(-self.x, -self.y, -self.z)
    }
}

impl From<nalgebra::Vector3<f64>> for V3<f64> {
    #[inline(always)]
    fn from(v: nalgebra::Vector3<f64>) -> Self {
        V3::new(v[0], v[1], v[2])
    }
}

impl From<V3<f64>> for nalgebra::Vector3<f64> {
    #[inline(always)]
    fn from(v: V3<f64>) -> Self {
        nalgebra::Vector3::new(v.x, v.y, v.z)
    }
}

impl V3<F4> {
    /// Lane `l` as a scalar vector.
    #[inline(always)]
    pub fn lane(&self, l: usize) -> V3<f64> {
        V3::new(self.x.0[l], self.y.0[l], self.z.0[l])
    }
    /// Set lane `l`.
    #[inline(always)]
    pub fn set_lane(&mut self, l: usize, v: V3<f64>) {
        self.x.0[l] = v.x;
        self.y.0[l] = v.y;
        self.z.0[l] = v.z;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lanes_match_scalar_bit_for_bit() {
        let a = [1.5, -0.0, f64::NAN, 3e-300];
        let b = [0.7, 0.0, 2.0, -1e10];
        let (fa, fb) = (F4(a), F4(b));
        for l in 0..LANES {
            let (x, y) = (a[l], b[l]);
            assert_eq!((fa / fb).0[l].to_bits(), (x / y).to_bits());
            assert_eq!(fa.max(fb).0[l].to_bits(), x.max(y).to_bits());
            assert_eq!(fb.abs().sqrt().0[l].to_bits(), y.abs().sqrt().to_bits());
            let m = fa.lt(fb);
            let s = F4::select(m, fa, fb).0[l];
            assert_eq!(s.to_bits(), if x < y { x } else { y }.to_bits());
            assert_eq!(m.0[l] != 0, x < y);
            assert_eq!(fa.is_nan().0[l] != 0, x.is_nan());
        }
        assert!(F4::any(fa.is_nan()));
        assert!(!F4::any(fb.is_nan()));
    }

    #[test]
    fn vector_operations_follow_nalgebra() {
        let a = nalgebra::Vector3::new(0.1, -2.3, 1e-7);
        let b = nalgebra::Vector3::new(3.3, 0.25, -7.0);
        let (va, vb) = (V3::from(a), V3::from(b));
        assert_eq!(va.dot(&vb).to_bits(), a.dot(&b).to_bits());
        assert_eq!(va.norm().to_bits(), a.norm().to_bits());
        assert_eq!(nalgebra::Vector3::from(va.cross(&vb)), a.cross(&b));
        assert_eq!(nalgebra::Vector3::from(va.scale(0.3)), 0.3 * a);
        assert_eq!(nalgebra::Vector3::from(va.div(0.3)), a / 0.3);
    }
}
