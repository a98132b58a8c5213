//! lane arithmetic: the bit law and the first Newton iteration written once, for one `f64`
//! (one realization) and for [`F64x4`] (four realizations stepped together, one per vector
//! lane; a wider pack is one more [`Pack`] impl).
//!
//! every operation is an IEEE operation applied lane by lane (no fused multiply-add, the same
//! order), so a realization gives the same bits in a lane of a batch as alone.

use std::ops::{Add, Div, Mul, Neg, Sub};

/// a real number, or a few of them operated on together.
pub trait Real:
    Copy
    + Add<Output = Self>
    + Sub<Output = Self>
    + Mul<Output = Self>
    + Div<Output = Self>
    + Neg<Output = Self>
{
    fn splat(x: f64) -> Self;
    fn sqrt(self) -> Self;
    /// `if self > other { then } else { otherwise }`, lane by lane (false for NaN).
    fn if_gt(self, other: Self, then: Self, otherwise: Self) -> Self;
    /// lane `i`.
    fn lane(self, i: usize) -> f64;
}

/// `N` lanes in one value: `f64` holds one, [`F64x4`] four.
pub trait Pack<const N: usize>: Real {
    fn pack(lanes: [f64; N]) -> Self;
}

impl Pack<1> for f64 {
    #[inline(always)]
    fn pack(lanes: [f64; 1]) -> Self {
        lanes[0]
    }
}

impl Pack<4> for F64x4 {
    #[inline(always)]
    fn pack(lanes: [f64; 4]) -> Self {
        F64x4(lanes)
    }
}

impl Real for f64 {
    #[inline(always)]
    fn splat(x: f64) -> Self {
        x
    }
    #[inline(always)]
    fn sqrt(self) -> Self {
        f64::sqrt(self)
    }
    #[inline(always)]
    fn if_gt(self, other: Self, then: Self, otherwise: Self) -> Self {
        if self > other {
            then
        } else {
            otherwise
        }
    }
    #[inline(always)]
    fn lane(self, _: usize) -> f64 {
        self
    }
}

/// four `f64` lanes (one AVX2 register when the caller is compiled for AVX2).
#[derive(Debug, Clone, Copy, PartialEq)]
#[repr(C, align(32))]
pub struct F64x4(pub [f64; 4]);

impl F64x4 {
    // written out lane by lane: `std::array::from_fn` is not always inlined, and then not
    // vectorised.
    #[inline(always)]
    fn map2(self, o: Self, f: impl Fn(f64, f64) -> f64) -> Self {
        let (a, b) = (self.0, o.0);
        F64x4([f(a[0], b[0]), f(a[1], b[1]), f(a[2], b[2]), f(a[3], b[3])])
    }

    #[inline(always)]
    fn map(self, f: impl Fn(f64) -> f64) -> Self {
        let a = self.0;
        F64x4([f(a[0]), f(a[1]), f(a[2]), f(a[3])])
    }
}

macro_rules! lanewise {
    ($tr:ident, $m:ident, $op:tt) => {
        impl $tr for F64x4 {
            type Output = F64x4;
            #[inline(always)]
            fn $m(self, o: Self) -> Self {
                self.map2(o, |a, b| a $op b)
            }
        }
    };
}
lanewise!(Add, add, +);
lanewise!(Sub, sub, -);
lanewise!(Mul, mul, *);
lanewise!(Div, div, /);

impl Neg for F64x4 {
    type Output = F64x4;
    #[inline(always)]
    fn neg(self) -> Self {
        self.map(|a| -a)
    }
}

impl Real for F64x4 {
    #[inline(always)]
    fn splat(x: f64) -> Self {
        F64x4([x; 4])
    }
    #[inline(always)]
    fn sqrt(self) -> Self {
        self.map(f64::sqrt)
    }
    #[inline(always)]
    fn if_gt(self, other: Self, then: Self, otherwise: Self) -> Self {
        let pick = |i: usize| {
            if self.0[i] > other.0[i] {
                then.0[i]
            } else {
                otherwise.0[i]
            }
        };
        F64x4([pick(0), pick(1), pick(2), pick(3)])
    }
    #[inline(always)]
    fn lane(self, i: usize) -> f64 {
        self.0[i]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lanes_apply_the_scalar_operations() {
        let a = F64x4([1.5, -2.0, f64::NAN, 4.0]);
        let b = F64x4([0.5, 3.0, 1.0, -4.0]);
        for i in 0..4 {
            let (x, y) = (a.0[i], b.0[i]);
            let same = |u: f64, v: f64| u.to_bits() == v.to_bits() || (u.is_nan() && v.is_nan());
            assert!(same((a + b).lane(i), x + y));
            assert!(same((a - b).lane(i), x - y));
            assert!(same((a * b).lane(i), x * y));
            assert!(same((a / b).lane(i), x / y));
            assert!(same((-a).lane(i), -x));
            assert!(same(b.sqrt().lane(i), y.sqrt()));
            assert!(same(a.if_gt(b, a, b).lane(i), x.if_gt(y, x, y)));
        }
        // NaN compares false: the `otherwise` lane.
        assert_eq!(a.if_gt(b, a, b).lane(2), 1.0);
    }
}
