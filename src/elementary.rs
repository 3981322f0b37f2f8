//! sin, cos and exp written once over [`Real`]: the closed loop's elementary functions,
//! for one robot (`f64`) and for robots in SIMD lanes alike, so that both give the same
//! bits and the batch kernel's run-time dispatch (AVX2, AVX, SSE2) compiles them with
//! the rest of the kernel instead of calling libm once per lane.
//!
//! Textbook methods (Cody & Waite's argument reduction, Muller, "Elementary Functions",
//! ch. 11): the argument is reduced by a three-part constant (π/2, or ln 2 in two parts)
//! and the function evaluated by a polynomial on the reduced interval (Estrin's scheme),
//! with no table and no branch. sin and cos use the classical minimax coefficients on [−π/4, π/4] (as in
//! Cephes' `sin.c`); exp the Taylor series to degree 13 on |r| ≤ ln 2 / 2. Accuracy
//! against libm (tested below): sin and cos within 2.3e-16 absolute for |x| ≤ 1e5 (θ of a
//! robot that spins for hours), exp within 2 ulp on |x| ≤ 40 (tanh needs |x| ≤ 38.2).

// The constants keep the digits of their published form (they round to the same f64).
#![allow(clippy::excessive_precision)]

use crate::simd::Real;

/// π/2 in three parts whose products with the quadrant are exact for |q| < 2^20.
const PIO2_1: f64 = 1.570_796_251_296_997_070_31;
const PIO2_2: f64 = 7.549_789_415_861_596_353_36e-8;
const PIO2_3: f64 = 5.390_302_858_158_119_052_90e-15;
const TWO_OVER_PI: f64 = std::f64::consts::FRAC_2_PI;

/// sin r ≈ r + r³ S(r²) on [−π/4, π/4].
const SIN: [f64; 6] = [
    -1.666_666_666_666_663_072_95e-1,
    8.333_333_333_322_118_588_78e-3,
    -1.984_126_982_958_953_859_96e-4,
    2.755_731_362_138_572_452_13e-6,
    -2.505_074_776_285_780_728_66e-8,
    1.589_623_015_765_465_680_60e-10,
];
/// cos r ≈ 1 − r²/2 + r⁴ C(r²) on [−π/4, π/4].
const COS: [f64; 6] = [
    4.166_666_666_666_659_292_18e-2,
    -1.388_888_888_887_305_641_16e-3,
    2.480_158_728_885_170_453_48e-5,
    -2.755_731_417_929_673_881_12e-7,
    2.087_570_084_197_473_167_78e-9,
    -1.135_853_652_138_768_173_00e-11,
];

/// Beyond this |x| the quadrant is no longer exact: (sin, cos) = (0, 1) there, as in
/// other vector libraries (a robot whose heading got there has long diverged).
const SIN_COS_MAX: f64 = 1e15;

/// p(x) = c[0] + c[1] x + … (at most 12 coefficients) by Estrin's scheme: pairs
/// c[2i] + c[2i+1] x, then pairs of those with x², x⁴, …: log₂ n multiply-add levels
/// instead of Horner's n, a shorter dependency chain on the loop's critical path (each
/// RK4 stage waits for tanh's exp).
#[inline(always)]
fn poly<T: Real>(x: T, c: &[f64]) -> T {
    debug_assert!(!c.is_empty() && c.len() <= 12);
    let mut n = c.len();
    let mut v: [T; 12] = std::array::from_fn(|i| T::splat(if i < n { c[i] } else { 0.0 }));
    let mut xp = x;
    while n > 1 {
        let m = n.div_ceil(2);
        for i in 0..m {
            v[i] = if 2 * i + 1 < n {
                v[2 * i] + v[2 * i + 1] * xp
            } else {
                v[2 * i]
            };
        }
        n = m;
        xp = xp * xp;
    }
    v[0]
}

/// sin, cos and exp as methods of every [`Real`] (`x.sin_cos()`, `x.exp()` on a generic
/// `T: Real` or on lanes), with the trait in scope: `use crate::elementary::Elementary`.
/// Kept apart from [`Real`] so that `simd` does not depend on this module. On a concrete
/// `f64`, `x.exp()` is still `f64::exp` (an inherent method comes first): the physics calls
/// these through a generic `T` or the functions below.
pub trait Elementary: Real {
    /// sin x, cos x ([`sin_cos`]).
    fn sin_cos(self) -> (Self, Self);
    /// sin x (the sine of [`sin_cos`]).
    fn sin(self) -> Self;
    /// e^x ([`exp`]).
    fn exp(self) -> Self;
}

impl<T: Real> Elementary for T {
    #[inline(always)]
    fn sin_cos(self) -> (T, T) {
        sin_cos(self)
    }
    #[inline(always)]
    fn sin(self) -> T {
        sin_cos(self).0
    }
    #[inline(always)]
    fn exp(self) -> T {
        exp(self)
    }
}

/// (sin x, cos x); NaN for infinite or NaN x.
#[inline(always)]
pub fn sin_cos<T: Real>(x: T) -> (T, T) {
    let k = T::splat;
    let xa = x.abs();
    let big = xa.ge(k(SIN_COS_MAX));
    let xr = T::select(big, k(0.0), xa);
    let q = (xr * k(TWO_OVER_PI)).round_small();
    let r = ((xr - q * k(PIO2_1)) - q * k(PIO2_2)) - q * k(PIO2_3);
    let r2 = r * r;
    let s = r + r * r2 * poly(r2, &SIN);
    let c = (k(1.0) - k(0.5) * r2) + r2 * r2 * poly(r2, &COS);
    // Quadrant q mod 4: sin x = (s, c, −s, −c)[q], cos x = (c, −s, −c, s)[q].
    let (odd, two) = q.low_bits();
    let sin_abs = T::select(odd, c, s);
    let cos_q = T::select(odd, s, c);
    let neg_x = x.is_sign_negative();
    let sin = sin_abs.flip_sign((two & !neg_x) | (!two & neg_x));
    let cos = cos_q.flip_sign((odd & !two) | (!odd & two));
    let finite = x.is_finite();
    let nan = k(f64::NAN);
    (T::select(finite, sin, nan), T::select(finite, cos, nan))
}

/// ln 2 in two parts (the first with trailing zeros: q · LN2_HI is exact).
const LN2_HI: f64 = 0.693_145_751_953_125;
const LN2_LO: f64 = 1.428_606_820_309_417_232_12e-6;
const LOG2_E: f64 = std::f64::consts::LOG2_E;
/// 1/k! for k = 2 … 13.
const EXP_TAYLOR: [f64; 12] = [
    1.0 / 2.0,
    1.0 / 6.0,
    1.0 / 24.0,
    1.0 / 120.0,
    1.0 / 720.0,
    1.0 / 5040.0,
    1.0 / 40320.0,
    1.0 / 362880.0,
    1.0 / 3628800.0,
    1.0 / 39916800.0,
    1.0 / 479001600.0,
    1.0 / 6227020800.0,
];
/// e^x overflows beyond this; below `EXP_MIN` it is taken as 0 (no subnormals).
const EXP_MAX: f64 = 709.782_712_893_384;
const EXP_MIN: f64 = -708.0;

/// e^x; +∞ above 709.78, 0 below −708, NaN for NaN.
#[inline(always)]
pub fn exp<T: Real>(x: T) -> T {
    let k = T::splat;
    let xc = Real::clamp(x, k(EXP_MIN), k(EXP_MAX));
    let q = (xc * k(LOG2_E)).round_small();
    let r = (xc - q * k(LN2_HI)) - q * k(LN2_LO);
    let p = k(1.0) + r + r * r * poly(r, &EXP_TAYLOR);
    // 2^q in two halves: q can reach 1024 at the top of the range.
    let h = (q * k(0.5)).round_small();
    let y = p * T::pow2(h) * T::pow2(q - h);
    let y = T::select(x.gt(k(EXP_MAX)), k(f64::INFINITY), y);
    T::select(x.lt(k(EXP_MIN)), k(0.0), y)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::simd::{F64x4, Lanes};

    fn inputs() -> Vec<f64> {
        let mut xs: Vec<f64> = (-200_000..=200_000).map(|i| i as f64 * 1.37e-3).collect();
        xs.extend((0..20_000).map(|i| 1e5 * ((i as f64) * 0.618).sin()));
        xs.extend([0.0, -0.0, 1e-300, -1e-300, 1e-9, 1e5, -1e5, 1e-3]);
        xs.extend((-8..=8).map(|k| k as f64 * std::f64::consts::FRAC_PI_4));
        xs
    }

    #[test]
    fn sin_cos_match_libm() {
        let mut worst: f64 = 0.0;
        for x in inputs() {
            let (s, c) = sin_cos(x);
            let (ls, lc) = x.sin_cos();
            worst = worst.max((s - ls).abs()).max((c - lc).abs());
        }
        assert!(worst <= 2.3e-16, "max |sin, cos − libm| = {worst:e}");
        assert_eq!(sin_cos(0.0), (0.0, 1.0));
        assert_eq!(sin_cos(-0.0).0.to_bits(), (-0.0f64).to_bits());
        assert!(sin_cos(f64::NAN).0.is_nan() && sin_cos(f64::INFINITY).1.is_nan());
        assert_eq!(sin_cos(1e300), (0.0, 1.0));
    }

    #[test]
    fn exp_matches_libm() {
        let mut worst: f64 = 0.0;
        for i in -400_000..=400_000 {
            let x = i as f64 * 1e-4;
            let (e, l) = (exp(x), x.exp());
            worst = worst.max((e - l).abs() / (l * f64::EPSILON));
        }
        assert!(worst <= 2.0, "exp: {worst} ulp");
        for x in [-700.0, -300.0, 300.0, 700.0, 709.7] {
            let (e, l) = (exp(x), f64::exp(x));
            assert!(
                (e - l).abs() <= 4.0 * f64::EPSILON * l,
                "exp({x}) = {e} vs {l}"
            );
        }
        assert_eq!(exp(0.0), 1.0);
        assert_eq!(exp(-1e3), 0.0);
        assert_eq!(exp(1e3), f64::INFINITY);
        assert_eq!(exp(f64::INFINITY), f64::INFINITY);
        assert_eq!(exp(f64::NEG_INFINITY), 0.0);
        assert!(exp(f64::NAN).is_nan());
    }

    #[test]
    fn lanes_equal_the_scalar_bit_for_bit() {
        let xs = inputs();
        for c in xs.chunks_exact(4) {
            let v = Lanes([c[0], c[1], c[2], c[3]]);
            let (s, co) = sin_cos(v);
            let e = exp(v * F64x4::splat(3e-4));
            for i in 0..4 {
                let (ss, cs) = sin_cos(c[i]);
                assert_eq!(s.0[i].to_bits(), ss.to_bits(), "sin {}", c[i]);
                assert_eq!(co.0[i].to_bits(), cs.to_bits(), "cos {}", c[i]);
                assert_eq!(e.0[i].to_bits(), exp(c[i] * 3e-4).to_bits());
            }
        }
    }
}
