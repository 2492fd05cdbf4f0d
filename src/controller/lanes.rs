//! One sample of arithmetic written once for one run (`f64`) or for two runs side by side
//! ([`L2`]): a controller's step generic over [`Lane`] does, in each lane of an `L2`, exactly
//! the IEEE operations it does on an `f64`, in the same order (a lane never reads the other,
//! and nothing is fused), so a lane's bits are the single run's. Two runs of one loop stepped
//! together this way share the serial chain of dependent operations (divisions, the filters'
//! recursions) that one run alone waits on; see [`crate::controller::mmi::MmiController::step_two`].
//!
//! Written by hand: the portable-SIMD crates (`wide`, `std::simd`) either fuse or reorder
//! nothing either but bring their own lane counts and a nightly compiler; two plain lanes are
//! all this needs, and the compiler packs them where it can.
use std::ops::{Add, Div, Mul, Neg, Sub};

/// A number of one run (`f64`) or of two runs ([`L2`]): the operations of a step.
pub trait Lane:
    Copy
    + Add<Output = Self>
    + Sub<Output = Self>
    + Mul<Output = Self>
    + Div<Output = Self>
    + Neg<Output = Self>
{
    /// The same value in every lane.
    fn splat(v: f64) -> Self;
    /// `f` applied to each lane's value.
    fn map(self, f: impl Fn(f64) -> f64) -> Self;
    /// `f` applied to each lane's pair of values (`a`'s and `b`'s of that lane).
    fn map2(a: Self, b: Self, f: impl Fn(f64, f64) -> (f64, f64)) -> (Self, Self);
}

impl Lane for f64 {
    #[inline(always)]
    fn splat(v: f64) -> Self {
        v
    }
    #[inline(always)]
    fn map(self, f: impl Fn(f64) -> f64) -> Self {
        f(self)
    }
    #[inline(always)]
    fn map2(a: Self, b: Self, f: impl Fn(f64, f64) -> (f64, f64)) -> (Self, Self) {
        f(a, b)
    }
}

/// Two runs' values, lane 0 and lane 1.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct L2(pub [f64; 2]);

impl L2 {
    /// Lane 0's and lane 1's values.
    #[inline(always)]
    pub fn new(a: f64, b: f64) -> Self {
        L2([a, b])
    }
}

macro_rules! lane_op {
    ($tr:ident, $f:ident, $op:tt) => {
        impl $tr for L2 {
            type Output = L2;
            #[inline(always)]
            fn $f(self, o: L2) -> L2 {
                L2([self.0[0] $op o.0[0], self.0[1] $op o.0[1]])
            }
        }
    };
}
lane_op!(Add, add, +);
lane_op!(Sub, sub, -);
lane_op!(Mul, mul, *);
lane_op!(Div, div, /);

impl Neg for L2 {
    type Output = L2;
    #[inline(always)]
    fn neg(self) -> L2 {
        L2([-self.0[0], -self.0[1]])
    }
}

impl Lane for L2 {
    #[inline(always)]
    fn splat(v: f64) -> Self {
        L2([v, v])
    }
    #[inline(always)]
    fn map(self, f: impl Fn(f64) -> f64) -> Self {
        L2([f(self.0[0]), f(self.0[1])])
    }
    #[inline(always)]
    fn map2(a: Self, b: Self, f: impl Fn(f64, f64) -> (f64, f64)) -> (Self, Self) {
        let (a0, b0) = f(a.0[0], b.0[0]);
        let (a1, b1) = f(a.0[1], b.0[1]);
        (L2([a0, a1]), L2([b0, b1]))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A chain of every operation on `L2` gives, lane by lane, the bits of the same chain on
    /// `f64`, signed zeros and infinities included (a NaN is a NaN in both: which NaN's payload
    /// an operation on two of them keeps is the compiler's choice of operand order).
    #[test]
    fn each_lane_gives_the_scalar_bits() {
        fn chain<V: Lane>(x: V, y: V) -> V {
            let a = (x + V::splat(0.3)) * y - x / (y + V::splat(1e-300));
            let b = -a.map(f64::abs);
            let (c, d) = V::map2(a, b, |p, q| (p.clamp(-1e3, 1e3), (p * q).max(-0.0)));
            c / d + (x - y) * V::splat(-0.0)
        }
        let vals = [
            0.0,
            -0.0,
            1.0,
            -2.5,
            1e-310,
            3.7e300,
            f64::INFINITY,
            f64::NEG_INFINITY,
            f64::NAN,
            0.1,
        ];
        for &x0 in &vals {
            for &y0 in &vals {
                for &(x1, y1) in &[(0.7, -0.2), (y0, x0)] {
                    let l = chain(L2::new(x0, x1), L2::new(y0, y1));
                    let same =
                        |a: f64, b: f64| a.to_bits() == b.to_bits() || a.is_nan() && b.is_nan();
                    assert!(same(l.0[0], chain(x0, y0)), "{x0} {y0}");
                    assert!(same(l.0[1], chain(x1, y1)), "{x1} {y1}");
                }
            }
        }
    }
}
