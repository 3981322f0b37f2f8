//! The scalar the physics is written over: `f64` (one robot) or [`F64x4`] (four
//! robots in SIMD lanes), behind one small trait, [`Real`].
//!
//! The plant, the controllers and RK4 are written once, generic over [`Real`]
//! (`sim::closed_loop`, `plant`, `control`, `integrate`, `reference`); the single env
//! instantiates them for `f64`, the batch for [`F64x4`] (`sim::lanes`). The two give the
//! same bits lane by lane, by construction:
//!
//! - every operation is an IEEE-754 operation rounded the same way in both (+, −, ×, ÷,
//!   √, comparisons, selects, sign and exponent bits), and none is contracted into a
//!   fused multiply-add (Rust never does so on its own), so the numbers do not depend
//!   on the instruction set the batch kernel is dispatched to at run time;
//! - the elementary functions (sin, cos, exp: `elementary.rs`, whose `Elementary` trait
//!   gives every [`Real`] the methods `sin_cos`, `sin` and `exp`) are written once over
//!   [`Real`] too, so the lanes and `f64` evaluate the same polynomials. Their accuracy
//!   against libm is tested there. (This module does not use them: `elementary` builds
//!   on `simd`, not the other way round.)
//!
//! [`Lanes`] (the kernel's four `f64`: [`F64x4`]) is a 32-byte-aligned array with
//! lane-wise operations: in the batch kernel's AVX2 clone (`multiversion`) the compiler turns them into 256-bit
//! instructions, in the baseline clone into pairs of SSE2 ones (why not `wide`, and
//! what eight lanes measured: docs/speed.md).
//!
//! A branch on data becomes a compare and a [`Real::select`]: both sides are evaluated,
//! as the lanes must.

use std::ops::{Add, AddAssign, BitAnd, BitOr, Div, Mul, MulAssign, Neg, Not, Sub, SubAssign};

/// A lane mask of a [`Real`]: `bool` for `f64`, [`M64x4`] for [`F64x4`].
pub trait Mask:
    Copy
    + PartialEq
    + std::fmt::Debug
    + BitAnd<Output = Self>
    + BitOr<Output = Self>
    + Not<Output = Self>
{
    /// Any lane set.
    fn any(self) -> bool;
    /// Every lane set.
    fn all(self) -> bool;
    /// Lane `i`.
    fn bit(self, i: usize) -> bool;
    /// Every lane `b`.
    fn splat_bool(b: bool) -> Self;
    /// Lane i = `f(i)`.
    fn from_bits_fn(f: impl FnMut(usize) -> bool) -> Self;
}

/// A value of one robot (`f64`, `bool`) or of one robot per SIMD lane (`F64x4`,
/// `M64x4`), and the structs and arrays made of them: the one trait that moves robots
/// into the lanes and back. The crate's `lanewise!` macro implements it for a struct field
/// by field.
pub trait Lanewise: Copy {
    /// One robot's value: the same struct with `f64` (and `bool`) fields.
    type One: Copy;
    /// Lane i holds `one(i)`.
    fn gather(one: impl Fn(usize) -> Self::One) -> Self;
    /// Lane `i`.
    fn lane(&self, i: usize) -> Self::One;
}

/// One robot's scalar is its own lane value (the scalar kernel: one lane).
macro_rules! scalar_lanewise {
    ($($t:ty),*) => {$(
        impl Lanewise for $t {
            type One = $t;
            #[inline(always)]
            fn gather(one: impl Fn(usize) -> $t) -> $t {
                one(0)
            }
            #[inline(always)]
            fn lane(&self, _i: usize) -> $t {
                *self
            }
        }
    )*};
}

scalar_lanewise!(f64, bool);

impl<X: Lanewise, const K: usize> Lanewise for [X; K] {
    type One = [X::One; K];
    #[inline(always)]
    fn gather(one: impl Fn(usize) -> [X::One; K]) -> [X; K] {
        std::array::from_fn(|k| X::gather(|i| one(i)[k]))
    }
    #[inline(always)]
    fn lane(&self, i: usize) -> [X::One; K] {
        std::array::from_fn(|k| self[k].lane(i))
    }
}

/// Implements [`Lanewise`] for `$name<T: Real>` (one robot: `$name<f64>`) from its
/// fields, each `Lanewise` itself (`T`, `T::Mask`, arrays of them, such structs). The
/// list must name every field: the struct literals it builds do not compile otherwise.
macro_rules! lanewise {
    ($name:ident { $($field:ident),+ $(,)? }) => {
        impl<T: $crate::simd::Real> $crate::simd::Lanewise for $name<T> {
            type One = $name<f64>;
            #[inline]
            fn gather(one: impl Fn(usize) -> $name<f64>) -> $name<T> {
                $name {
                    $($field: $crate::simd::Lanewise::gather(|i| one(i).$field),)+
                }
            }
            #[inline]
            fn lane(&self, i: usize) -> $name<f64> {
                $name {
                    $($field: $crate::simd::Lanewise::lane(&self.$field, i),)+
                }
            }
        }
    };
}
pub(crate) use lanewise;

/// 1.5 · 2^52: x + M − M rounds x to an integer (ties to even) for |x| < 2^51, and the
/// low bits of x + M are that integer's.
const ROUND_MAGIC: f64 = 6_755_399_441_055_744.0;

/// The scalar of the generic physics (see the module's documentation).
pub trait Real:
    Copy
    + Add<Output = Self>
    + Sub<Output = Self>
    + Mul<Output = Self>
    + Div<Output = Self>
    + Neg<Output = Self>
    + AddAssign
    + SubAssign
    + MulAssign
    + std::fmt::Debug
    + Send
    + Sync
    + 'static
    + Lanewise<One = f64>
{
    type Mask: Mask + Lanewise<One = bool>;
    /// How many robots one value holds.
    const LANES: usize;

    fn splat(x: f64) -> Self;
    /// Lane `i`.
    fn lane(self, i: usize) -> f64;
    /// Lane i = `f(i)`.
    fn from_fn(f: impl FnMut(usize) -> f64) -> Self;

    fn abs(self) -> Self;
    fn sqrt(self) -> Self;
    /// `self` with the sign bit of `sign`.
    fn copysign(self, sign: Self) -> Self;
    /// `self` with its sign bit flipped where `m`.
    fn flip_sign(self, m: Self::Mask) -> Self;
    /// Lane-wise `if m { a } else { b }`.
    fn select(m: Self::Mask, a: Self, b: Self) -> Self;

    fn lt(self, o: Self) -> Self::Mask;
    fn gt(self, o: Self) -> Self::Mask;
    fn ge(self, o: Self) -> Self::Mask;
    fn eq(self, o: Self) -> Self::Mask;
    fn ne(self, o: Self) -> Self::Mask;
    fn is_finite(self) -> Self::Mask;
    /// The sign bit is set (−0.0 included).
    fn is_sign_negative(self) -> Self::Mask;

    /// The nearest integer (ties to even), for |x| < 2^51.
    fn round_small(self) -> Self;
    /// Bits 0 and 1 of an integer-valued x with |x| < 2^51 (two's complement).
    fn low_bits(self) -> (Self::Mask, Self::Mask);
    /// 2^n for an integer-valued n in [−1022, 1023].
    fn pow2(n: Self) -> Self;

    /// `f64::clamp`'s semantics lane-wise (NaN passes through): lo if x < lo, hi if x > hi.
    #[inline(always)]
    fn clamp(self, lo: Self, hi: Self) -> Self {
        let x = Self::select(self.lt(lo), lo, self);
        Self::select(x.gt(hi), hi, x)
    }
}

impl Mask for bool {
    #[inline(always)]
    fn any(self) -> bool {
        self
    }
    #[inline(always)]
    fn all(self) -> bool {
        self
    }
    #[inline(always)]
    fn bit(self, _i: usize) -> bool {
        self
    }
    #[inline(always)]
    fn splat_bool(b: bool) -> bool {
        b
    }
    #[inline(always)]
    fn from_bits_fn(mut f: impl FnMut(usize) -> bool) -> bool {
        f(0)
    }
}

const SIGN: u64 = 1 << 63;
const EXP_MASK: u64 = 0x7ff << 52;

impl Real for f64 {
    type Mask = bool;
    const LANES: usize = 1;

    #[inline(always)]
    fn splat(x: f64) -> f64 {
        x
    }
    #[inline(always)]
    fn lane(self, _i: usize) -> f64 {
        self
    }
    #[inline(always)]
    fn from_fn(mut f: impl FnMut(usize) -> f64) -> f64 {
        f(0)
    }
    #[inline(always)]
    fn abs(self) -> f64 {
        f64::abs(self)
    }
    #[inline(always)]
    fn sqrt(self) -> f64 {
        f64::sqrt(self)
    }
    #[inline(always)]
    fn copysign(self, sign: f64) -> f64 {
        f64::copysign(self, sign)
    }
    #[inline(always)]
    fn flip_sign(self, m: bool) -> f64 {
        f64::from_bits(self.to_bits() ^ if m { SIGN } else { 0 })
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
    fn lt(self, o: f64) -> bool {
        self < o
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
    fn ne(self, o: f64) -> bool {
        self != o
    }
    #[inline(always)]
    fn is_finite(self) -> bool {
        f64::is_finite(self)
    }
    #[inline(always)]
    fn is_sign_negative(self) -> bool {
        f64::is_sign_negative(self)
    }
    #[inline(always)]
    fn round_small(self) -> f64 {
        (self + ROUND_MAGIC) - ROUND_MAGIC
    }
    #[inline(always)]
    fn low_bits(self) -> (bool, bool) {
        let b = (self + ROUND_MAGIC).to_bits();
        (b & 1 != 0, b & 2 != 0)
    }
    #[inline(always)]
    fn pow2(n: f64) -> f64 {
        let k = (n + ROUND_MAGIC)
            .to_bits()
            .wrapping_sub(ROUND_MAGIC.to_bits());
        f64::from_bits(k.wrapping_add(1023) << 52)
    }
}

/// `L` `f64` lanes (see the module's documentation).
#[derive(Debug, Clone, Copy, PartialEq)]
#[repr(C, align(32))]
pub struct Lanes<const L: usize>(pub [f64; L]);

/// A mask of [`Lanes`]: each lane all ones (true) or all zeros.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(C, align(32))]
pub struct MaskLanes<const L: usize>(pub [u64; L]);

/// Four lanes: one AVX2 register.
pub type F64x4 = Lanes<4>;
/// The mask of [`F64x4`].
pub type M64x4 = MaskLanes<4>;
/// The most lanes a [`Real`] the kernel steps holds (arrays of per-lane values are
/// this long).
pub const MAX_LANES: usize = 4;

macro_rules! binop {
    ($Tr:ident, $m:ident, $TrA:ident, $ma:ident, $op:tt) => {
        impl<const L: usize> $Tr for Lanes<L> {
            type Output = Lanes<L>;
            #[inline(always)]
            fn $m(self, o: Lanes<L>) -> Lanes<L> {
                let (a, b) = (self.0, o.0);
                Lanes(std::array::from_fn(|i| a[i] $op b[i]))
            }
        }
        impl<const L: usize> $TrA for Lanes<L> {
            #[inline(always)]
            fn $ma(&mut self, o: Lanes<L>) {
                *self = *self $op o;
            }
        }
    };
}
binop!(Add, add, AddAssign, add_assign, +);
binop!(Sub, sub, SubAssign, sub_assign, -);
binop!(Mul, mul, MulAssign, mul_assign, *);

impl<const L: usize> Div for Lanes<L> {
    type Output = Lanes<L>;
    #[inline(always)]
    fn div(self, o: Lanes<L>) -> Lanes<L> {
        let (a, b) = (self.0, o.0);
        Lanes(std::array::from_fn(|i| a[i] / b[i]))
    }
}

impl<const L: usize> Neg for Lanes<L> {
    type Output = Lanes<L>;
    #[inline(always)]
    fn neg(self) -> Lanes<L> {
        let a = self.bits();
        Lanes::from_bits(std::array::from_fn(|i| a[i] ^ SIGN))
    }
}

/// All ones for true.
#[inline(always)]
fn ones(b: bool) -> u64 {
    if b {
        u64::MAX
    } else {
        0
    }
}

impl<const L: usize> Lanes<L> {
    #[inline(always)]
    fn bits(self) -> [u64; L] {
        let a = self.0;
        std::array::from_fn(|i| a[i].to_bits())
    }
    #[inline(always)]
    fn from_bits(b: [u64; L]) -> Lanes<L> {
        Lanes(std::array::from_fn(|i| f64::from_bits(b[i])))
    }
    #[inline(always)]
    fn cmp(self, o: Lanes<L>, f: impl Fn(f64, f64) -> bool) -> MaskLanes<L> {
        let (a, b) = (self.0, o.0);
        MaskLanes(std::array::from_fn(|i| ones(f(a[i], b[i]))))
    }
}

impl<const L: usize> BitAnd for MaskLanes<L> {
    type Output = MaskLanes<L>;
    #[inline(always)]
    fn bitand(self, o: MaskLanes<L>) -> MaskLanes<L> {
        let (a, b) = (self.0, o.0);
        MaskLanes(std::array::from_fn(|i| a[i] & b[i]))
    }
}

impl<const L: usize> BitOr for MaskLanes<L> {
    type Output = MaskLanes<L>;
    #[inline(always)]
    fn bitor(self, o: MaskLanes<L>) -> MaskLanes<L> {
        let (a, b) = (self.0, o.0);
        MaskLanes(std::array::from_fn(|i| a[i] | b[i]))
    }
}

impl<const L: usize> Not for MaskLanes<L> {
    type Output = MaskLanes<L>;
    #[inline(always)]
    fn not(self) -> MaskLanes<L> {
        let a = self.0;
        MaskLanes(std::array::from_fn(|i| !a[i]))
    }
}

impl<const L: usize> Mask for MaskLanes<L> {
    #[inline(always)]
    fn any(self) -> bool {
        self.0.iter().fold(0, |m, b| m | b) != 0
    }
    #[inline(always)]
    fn all(self) -> bool {
        self.0.iter().fold(u64::MAX, |m, b| m & b) == u64::MAX
    }
    #[inline(always)]
    fn bit(self, i: usize) -> bool {
        self.0[i] != 0
    }
    #[inline(always)]
    fn splat_bool(b: bool) -> MaskLanes<L> {
        MaskLanes([ones(b); L])
    }
    #[inline(always)]
    fn from_bits_fn(mut f: impl FnMut(usize) -> bool) -> MaskLanes<L> {
        MaskLanes(std::array::from_fn(|i| ones(f(i))))
    }
}

impl<const L: usize> Lanewise for Lanes<L> {
    type One = f64;
    #[inline(always)]
    fn gather(one: impl Fn(usize) -> f64) -> Lanes<L> {
        Lanes(std::array::from_fn(one))
    }
    #[inline(always)]
    fn lane(&self, i: usize) -> f64 {
        self.0[i]
    }
}

impl<const L: usize> Lanewise for MaskLanes<L> {
    type One = bool;
    #[inline(always)]
    fn gather(one: impl Fn(usize) -> bool) -> MaskLanes<L> {
        <MaskLanes<L> as Mask>::from_bits_fn(one)
    }
    #[inline(always)]
    fn lane(&self, i: usize) -> bool {
        self.bit(i)
    }
}

impl<const L: usize> Real for Lanes<L> {
    type Mask = MaskLanes<L>;
    const LANES: usize = L;

    #[inline(always)]
    fn splat(x: f64) -> Lanes<L> {
        Lanes([x; L])
    }
    #[inline(always)]
    fn lane(self, i: usize) -> f64 {
        self.0[i]
    }
    #[inline(always)]
    fn from_fn(f: impl FnMut(usize) -> f64) -> Lanes<L> {
        Lanes(std::array::from_fn(f))
    }
    #[inline(always)]
    fn abs(self) -> Lanes<L> {
        let b = self.bits();
        Lanes::from_bits(std::array::from_fn(|i| b[i] & !SIGN))
    }
    #[inline(always)]
    fn sqrt(self) -> Lanes<L> {
        let a = self.0;
        Lanes(std::array::from_fn(|i| a[i].sqrt()))
    }
    #[inline(always)]
    fn copysign(self, sign: Lanes<L>) -> Lanes<L> {
        let (a, s) = (self.bits(), sign.bits());
        Lanes::from_bits(std::array::from_fn(|i| (a[i] & !SIGN) | (s[i] & SIGN)))
    }
    #[inline(always)]
    fn flip_sign(self, m: MaskLanes<L>) -> Lanes<L> {
        let (a, m) = (self.bits(), m.0);
        Lanes::from_bits(std::array::from_fn(|i| a[i] ^ (m[i] & SIGN)))
    }
    #[inline(always)]
    fn select(m: MaskLanes<L>, a: Lanes<L>, b: Lanes<L>) -> Lanes<L> {
        let (m, a, b) = (m.0, a.bits(), b.bits());
        Lanes::from_bits(std::array::from_fn(|i| (m[i] & a[i]) | (!m[i] & b[i])))
    }
    #[inline(always)]
    fn lt(self, o: Lanes<L>) -> MaskLanes<L> {
        self.cmp(o, |a, b| a < b)
    }
    #[inline(always)]
    fn gt(self, o: Lanes<L>) -> MaskLanes<L> {
        self.cmp(o, |a, b| a > b)
    }
    #[inline(always)]
    fn ge(self, o: Lanes<L>) -> MaskLanes<L> {
        self.cmp(o, |a, b| a >= b)
    }
    #[inline(always)]
    fn eq(self, o: Lanes<L>) -> MaskLanes<L> {
        self.cmp(o, |a, b| a == b)
    }
    #[inline(always)]
    fn ne(self, o: Lanes<L>) -> MaskLanes<L> {
        self.cmp(o, |a, b| a != b)
    }
    #[inline(always)]
    fn is_finite(self) -> MaskLanes<L> {
        let b = self.bits();
        MaskLanes(std::array::from_fn(|i| ones(b[i] & EXP_MASK != EXP_MASK)))
    }
    #[inline(always)]
    fn is_sign_negative(self) -> MaskLanes<L> {
        let b = self.bits();
        MaskLanes(std::array::from_fn(|i| ones(b[i] & SIGN != 0)))
    }
    #[inline(always)]
    fn round_small(self) -> Lanes<L> {
        let m = Lanes::splat(ROUND_MAGIC);
        (self + m) - m
    }
    #[inline(always)]
    fn low_bits(self) -> (MaskLanes<L>, MaskLanes<L>) {
        let b = (self + Lanes::splat(ROUND_MAGIC)).bits();
        (
            MaskLanes(std::array::from_fn(|i| ones(b[i] & 1 != 0))),
            MaskLanes(std::array::from_fn(|i| ones(b[i] & 2 != 0))),
        )
    }
    #[inline(always)]
    fn pow2(n: Lanes<L>) -> Lanes<L> {
        let b = (n + Lanes::splat(ROUND_MAGIC)).bits();
        let m = ROUND_MAGIC.to_bits();
        Lanes::from_bits(std::array::from_fn(|i| {
            b[i].wrapping_sub(m).wrapping_add(1023) << 52
        }))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lane_operations_are_the_scalar_ones() {
        let xs: [f64; 4] = [0.3, -1.7, 2.5e3, -0.0];
        let ys = [1.1, 0.2, -7.0, 3.0];
        let (x, y) = (Lanes(xs), Lanes(ys));
        for i in 0..4 {
            assert_eq!((x + y).0[i], xs[i] + ys[i]);
            assert_eq!((x * y).0[i], xs[i] * ys[i]);
            assert_eq!((x / y).0[i], xs[i] / ys[i]);
            assert_eq!((-x).0[i].to_bits(), (-xs[i]).to_bits());
            assert_eq!(x.abs().0[i], xs[i].abs());
            assert_eq!(x.copysign(y).0[i], xs[i].copysign(ys[i]));
            assert_eq!(x.lt(y).bit(i), xs[i] < ys[i]);
            assert_eq!(x.round_small().0[i], Real::round_small(xs[i]));
        }
        assert_eq!(Real::round_small(2.5), 2.0);
        assert_eq!(Real::round_small(-3.5), -4.0);
        assert_eq!(Real::low_bits(-3.0), (true, false)); // −3 = …1101
        assert_eq!(Real::low_bits(6.0), (false, true));
        assert_eq!(<f64 as Real>::pow2(-3.0), 0.125);
        assert_eq!(
            <F64x4 as Real>::pow2(Lanes([0.0, 1.0, 10.0, -1022.0])).0[3],
            2f64.powi(-1022)
        );
        assert!(!Lanes([1.0, f64::NAN, f64::INFINITY, 0.0])
            .is_finite()
            .bit(1));
        assert!(Lanes([1.0, f64::NAN, f64::INFINITY, 0.0])
            .is_finite()
            .bit(3));
    }

    #[test]
    fn clamp_and_select_follow_f64() {
        for (x, lo, hi) in [(0.5, 0.0, 1.0), (-2.0, -1.0, 1.0), (3.0, -1.0, 1.0)] {
            assert_eq!(Real::clamp(x, lo, hi), f64::clamp(x, lo, hi));
            let v = Real::clamp(F64x4::splat(x), F64x4::splat(lo), F64x4::splat(hi));
            assert_eq!(v.0[2], f64::clamp(x, lo, hi));
        }
        assert!(Real::clamp(f64::NAN, 0.0, 1.0).is_nan());
        let m = M64x4::from_bits_fn(|i| i % 2 == 0);
        assert!(m.bit(0) && !m.bit(1) && m.bit(2) && !m.bit(3));
        assert!(m.any() && !m.all() && (m | !m).all());
        let s = F64x4::select(m, F64x4::splat(1.0), F64x4::splat(2.0));
        assert_eq!(s.0, [1.0, 2.0, 1.0, 2.0]);
    }
}
