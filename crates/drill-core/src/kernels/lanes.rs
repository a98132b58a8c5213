//! lane arithmetic: the bit law, the Newton iteration, the bookkeeping of a step and the
//! full-order step written once, for one `f64` (one realization) and for [`Lanes`] of four or
//! eight realizations stepped together, one per vector lane ([`F64x4`], [`F64x8`]).
//!
//! every operation is an IEEE operation applied lane by lane (no fused multiply-add, the same
//! order), so a realization gives the same bits in a lane of a batch as alone, whatever the
//! instruction set the loop is compiled for.

// the lane loops index several lane arrays by the same lane: explicit indices read best.
#![allow(clippy::needless_range_loop)]

use std::ops::{Add, Div, Mul, Neg, Sub};

/// a set of lanes as bits (lane `i` is bit `i`).
pub type Mask = u32;

/// a real number, or a few of them operated on together.
pub trait Real:
    Copy
    + Add<Output = Self>
    + Sub<Output = Self>
    + Mul<Output = Self>
    + Div<Output = Self>
    + Neg<Output = Self>
{
    /// the lanes of a value.
    const LANES: usize;
    /// every lane.
    const ALL: Mask = if Self::LANES >= 32 {
        Mask::MAX
    } else {
        (1 << Self::LANES) - 1
    };
    fn splat(x: f64) -> Self;
    fn sqrt(self) -> Self;
    fn abs(self) -> Self;
    /// `f64::min` and `f64::max` lane by lane (the other operand where one is NaN), with a
    /// fixed choice between equal operands (`self`): the same bits on every instruction set.
    fn min(self, other: Self) -> Self;
    fn max(self, other: Self) -> Self;
    /// `if self > other { then } else { otherwise }`, lane by lane (false for NaN).
    fn if_gt(self, other: Self, then: Self, otherwise: Self) -> Self;
    /// the lanes where `self < other`, `self <= other` (false for NaN).
    fn lt(self, other: Self) -> Mask;
    fn le(self, other: Self) -> Mask;
    /// the lanes that are finite.
    fn finite(self) -> Mask;
    /// `then` in the lanes of `mask`, `otherwise` elsewhere.
    fn select(mask: Mask, then: Self, otherwise: Self) -> Self;
    /// lane `i`.
    fn lane(self, i: usize) -> f64;
    /// sets lane `i`.
    fn set_lane(&mut self, i: usize, x: f64);
}

/// `N` lanes in one value: `f64` holds one, [`Lanes`] four or eight.
pub trait Pack<const N: usize>: Real {
    fn pack(lanes: [f64; N]) -> Self;
    fn unpack(self) -> [f64; N];

    /// marks the body of a loop over packs (over the DOFs of a batch): with several lanes
    /// its operations are vector instructions on one pack at a time, so the loop itself
    /// must not be vectorized across packs (the compiler would gather the lanes of eight
    /// packs instead); with one lane it may be.
    #[inline(always)]
    fn pack_loop() {
        #[cfg(any(target_arch = "x86_64", target_arch = "aarch64"))]
        if N > 1 {
            // SAFETY: an empty instruction sequence that touches no memory, stack or flags;
            // it only keeps the loop vectorizer away from the loop that contains it.
            unsafe { std::arch::asm!("", options(nomem, nostack, preserves_flags)) }
        }
    }
}

impl Pack<1> for f64 {
    #[inline(always)]
    fn pack(lanes: [f64; 1]) -> Self {
        lanes[0]
    }
    #[inline(always)]
    fn unpack(self) -> [f64; 1] {
        [self]
    }
}

/// `f64::min`, `self` between equal operands.
#[inline(always)]
fn min(a: f64, b: f64) -> f64 {
    if b < a || a.is_nan() {
        b
    } else {
        a
    }
}

/// `f64::max`, `self` between equal operands.
#[inline(always)]
fn max(a: f64, b: f64) -> f64 {
    if b > a || a.is_nan() {
        b
    } else {
        a
    }
}

impl Real for f64 {
    const LANES: usize = 1;
    #[inline(always)]
    fn splat(x: f64) -> Self {
        x
    }
    #[inline(always)]
    fn sqrt(self) -> Self {
        f64::sqrt(self)
    }
    #[inline(always)]
    fn abs(self) -> Self {
        f64::abs(self)
    }
    #[inline(always)]
    fn min(self, other: Self) -> Self {
        min(self, other)
    }
    #[inline(always)]
    fn max(self, other: Self) -> Self {
        max(self, other)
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
    fn lt(self, other: Self) -> Mask {
        Mask::from(self < other)
    }
    #[inline(always)]
    fn le(self, other: Self) -> Mask {
        Mask::from(self <= other)
    }
    #[inline(always)]
    fn finite(self) -> Mask {
        Mask::from(self.is_finite())
    }
    #[inline(always)]
    fn select(mask: Mask, then: Self, otherwise: Self) -> Self {
        if mask & 1 != 0 {
            then
        } else {
            otherwise
        }
    }
    #[inline(always)]
    fn lane(self, _: usize) -> f64 {
        self
    }
    #[inline(always)]
    fn set_lane(&mut self, _: usize, x: f64) {
        *self = x;
    }
}

/// `N` `f64` lanes (one AVX2 register for four, one AVX-512 register for eight, when the
/// caller is compiled for it).
#[derive(Debug, Clone, Copy, PartialEq)]
#[repr(C, align(64))]
pub struct Lanes<const N: usize>(pub [f64; N]);

/// four lanes.
pub type F64x4 = Lanes<4>;
/// eight lanes.
pub type F64x8 = Lanes<8>;

// the lane loops are written out with a mutable array: `std::array::from_fn` is not always
// inlined, and then not vectorised.
impl<const N: usize> Lanes<N> {
    #[inline(always)]
    fn map2(self, o: Self, f: impl Fn(f64, f64) -> f64) -> Self {
        let mut out = [0.0; N];
        for i in 0..N {
            out[i] = f(self.0[i], o.0[i]);
        }
        Lanes(out)
    }

    #[inline(always)]
    fn map(self, f: impl Fn(f64) -> f64) -> Self {
        let mut out = [0.0; N];
        for i in 0..N {
            out[i] = f(self.0[i]);
        }
        Lanes(out)
    }

    #[inline(always)]
    fn mask(self, o: Self, f: impl Fn(f64, f64) -> bool) -> Mask {
        let mut m = 0;
        for i in 0..N {
            m |= Mask::from(f(self.0[i], o.0[i])) << i;
        }
        m
    }
}

macro_rules! lanewise {
    ($tr:ident, $m:ident, $op:tt) => {
        impl<const N: usize> $tr for Lanes<N> {
            type Output = Lanes<N>;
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

impl<const N: usize> Neg for Lanes<N> {
    type Output = Lanes<N>;
    #[inline(always)]
    fn neg(self) -> Self {
        self.map(|a| -a)
    }
}

impl<const N: usize> Pack<N> for Lanes<N> {
    #[inline(always)]
    fn pack(lanes: [f64; N]) -> Self {
        Lanes(lanes)
    }
    #[inline(always)]
    fn unpack(self) -> [f64; N] {
        self.0
    }
}

impl<const N: usize> Real for Lanes<N> {
    const LANES: usize = N;
    #[inline(always)]
    fn splat(x: f64) -> Self {
        Lanes([x; N])
    }
    #[inline(always)]
    fn sqrt(self) -> Self {
        self.map(f64::sqrt)
    }
    #[inline(always)]
    fn abs(self) -> Self {
        self.map(f64::abs)
    }
    #[inline(always)]
    fn min(self, other: Self) -> Self {
        self.map2(other, min)
    }
    #[inline(always)]
    fn max(self, other: Self) -> Self {
        self.map2(other, max)
    }
    #[inline(always)]
    fn if_gt(self, other: Self, then: Self, otherwise: Self) -> Self {
        let mut out = [0.0; N];
        for i in 0..N {
            out[i] = if self.0[i] > other.0[i] {
                then.0[i]
            } else {
                otherwise.0[i]
            };
        }
        Lanes(out)
    }
    #[inline(always)]
    fn lt(self, other: Self) -> Mask {
        self.mask(other, |a, b| a < b)
    }
    #[inline(always)]
    fn le(self, other: Self) -> Mask {
        self.mask(other, |a, b| a <= b)
    }
    #[inline(always)]
    fn finite(self) -> Mask {
        self.mask(self, |a, _| a.is_finite())
    }
    #[inline(always)]
    fn select(mask: Mask, then: Self, otherwise: Self) -> Self {
        let mut out = [0.0; N];
        for i in 0..N {
            out[i] = if (mask >> i) & 1 != 0 {
                then.0[i]
            } else {
                otherwise.0[i]
            };
        }
        Lanes(out)
    }
    #[inline(always)]
    fn lane(self, i: usize) -> f64 {
        self.0[i]
    }
    #[inline(always)]
    fn set_lane(&mut self, i: usize, x: f64) {
        self.0[i] = x;
    }
}

/// `x - x`: 0 for a finite `x`, NaN for ±∞ and NaN. a sum of these is 0 exactly where
/// every term's value is finite ([`finite_where`]): no overflow (the terms are 0), and a NaN
/// stays NaN. a finiteness test of many values without a branch or a mask per value.
#[inline(always)]
// `x - x` is the point: it is not 0 for every `x`.
#[allow(clippy::eq_op)]
pub fn nonfinite_part<R: Real>(x: R) -> R {
    x - x
}

/// the lanes where `sum`, a sum of [`nonfinite_part`]s, is 0: those whose values were all
/// finite.
#[inline(always)]
pub fn finite_where<R: Real>(sum: R) -> Mask {
    sum.abs().le(R::splat(0.0))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sums_of_nonfinite_parts_find_the_lanes_with_a_value_that_is_not_finite() {
        let finite = [
            0.0,
            -0.0,
            5e-324,
            1e-310,
            3.5,
            -f64::MAX,
            f64::MAX,
            f64::MIN_POSITIVE,
        ];
        let sum_of = |values: &[F64x8]| {
            values
                .iter()
                .fold(F64x8::splat(0.0), |s, &x| s + nonfinite_part(x))
        };
        // every lane finite (the largest values too: their parts are 0, nothing overflows).
        let values: Vec<F64x8> = (0..8)
            .map(|k| F64x8::pack(std::array::from_fn(|l| finite[(k + l) % 8])))
            .collect();
        assert_eq!(finite_where(sum_of(&values)), F64x8::ALL);
        for bad in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
            for lane in 0..8 {
                let mut v = values.clone();
                v[3].set_lane(lane, bad);
                assert_eq!(
                    finite_where(sum_of(&v)),
                    F64x8::ALL & !(1 << lane),
                    "{bad} in {lane}"
                );
                // one lane alone, as f64.
                let s = v.iter().fold(0.0, |s, x| s + nonfinite_part(x.lane(lane)));
                assert_eq!(finite_where(s), 0);
            }
        }
        // +∞ and -∞ in one lane: their parts are NaN, not a sum that cancels.
        let mut v = values.clone();
        v[0].set_lane(2, f64::INFINITY);
        v[1].set_lane(2, f64::NEG_INFINITY);
        assert_eq!(finite_where(sum_of(&v)), F64x8::ALL & !(1 << 2));
        assert_eq!(
            finite_where(finite.iter().fold(0.0, |s, &x| s + nonfinite_part(x))),
            1
        );
    }

    fn same(u: f64, v: f64) -> bool {
        u.to_bits() == v.to_bits() || (u.is_nan() && v.is_nan())
    }

    fn check<const N: usize>(a: [f64; N], b: [f64; N])
    where
        Lanes<N>: Pack<N>,
    {
        let (pa, pb) = (Lanes(a), Lanes(b));
        for i in 0..N {
            let (x, y) = (a[i], b[i]);
            assert!(same((pa + pb).lane(i), x + y));
            assert!(same((pa - pb).lane(i), x - y));
            assert!(same((pa * pb).lane(i), x * y));
            assert!(same((pa / pb).lane(i), x / y));
            assert!(same((-pa).lane(i), -x));
            assert!(same(pb.sqrt().lane(i), y.sqrt()));
            assert!(same(pa.abs().lane(i), x.abs()));
            // f64::min, f64::max, the first operand between equal ones (±0).
            let tie = x == y;
            assert!(same(
                Real::min(pa, pb).lane(i),
                if tie { x } else { x.min(y) }
            ));
            assert!(same(
                Real::max(pa, pb).lane(i),
                if tie { x } else { x.max(y) }
            ));
            assert!(same(Real::min(pa, pb).lane(i), Real::min(x, y)));
            assert!(same(Real::max(pa, pb).lane(i), Real::max(x, y)));
            assert!(same(pa.if_gt(pb, pa, pb).lane(i), x.if_gt(y, x, y)));
            let bit = |m: Mask| (m >> i) & 1;
            assert_eq!(bit(pa.lt(pb)), x.lt(y));
            assert_eq!(bit(pa.le(pb)), x.le(y));
            assert_eq!(bit(pa.finite()), x.finite());
            let m = pa.lt(pb);
            assert!(same(
                Lanes::select(m, pa, pb).lane(i),
                f64::select(bit(m), x, y)
            ));
        }
        assert_eq!(Lanes::<N>::ALL, (1 << N) - 1);
    }

    #[test]
    fn lanes_apply_the_scalar_operations() {
        let a = [1.5, -2.0, f64::NAN, 4.0];
        let b = [0.5, 3.0, 1.0, -4.0];
        check(a, b);
        check(
            [1.5, -2.0, f64::NAN, 4.0, -0.0, f64::INFINITY, 1e-300, 2.0],
            [0.5, 3.0, 1.0, -4.0, 0.0, 1.0, 1e300, 2.0],
        );
        // NaN compares false: the `otherwise` lane.
        assert_eq!(Lanes(a).if_gt(Lanes(b), Lanes(a), Lanes(b)).lane(2), 1.0);
    }
}
