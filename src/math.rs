//! The hot path's elementary functions in one place.
//!
//! [`sin_cos`] is the platform's libm (Rust's `f64` methods), for what runs
//! outside the closed loop's right-hand side (the NN tuner's samples, metrics). The loop
//! itself takes its elementary functions from [`Real`] (`crate::simd`). `tanh` is
//! computed through one `exp` as 1 − 2/(e^{2|x|} + 1): about three times faster than
//! libm's `tanh`, absolute error below 3e-16 (tested), and it sits on the ASMC's critical
//! path (eq. 71, 76), eight times per RK4 step.

/// Beyond this |x|, tanh x rounds to ±1 in f64.
const TANH_SAT: f64 = 19.1;

use crate::elementary::Elementary;
use crate::simd::Real;

/// sin x and cos x (one libm `sincos`).
#[inline(always)]
pub fn sin_cos(x: f64) -> (f64, f64) {
    x.sin_cos()
}

/// tanh(x) = 1 − 2/(e^{2|x|} + 1), signed; exactly ±1 beyond |x| = 19.1. Generic over
/// [`Real`] (e^x from [`Elementary::exp`]: the lanes' polynomial for `f64` too).
#[inline(always)]
pub fn tanh<T: Real>(x: T) -> T {
    let k = T::splat;
    let a = x.abs();
    let t = k(1.0) - k(2.0) / ((k(2.0) * a).exp() + k(1.0));
    T::select(a.gt(k(TANH_SAT)), k(1.0), t).copysign(x)
}

/// [`tanh`] of both sliding variables.
#[inline(always)]
pub fn tanh2<T: Real>(x: [T; 2]) -> [T; 2] {
    [tanh(x[0]), tanh(x[1])]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tanh_matches_libm() {
        let mut worst: f64 = 0.0;
        for i in -400_000..=400_000 {
            let x = i as f64 * 1e-4;
            worst = worst.max((tanh(x) - x.tanh()).abs());
        }
        for x in [1e-300, 1e-12, 19.0, 19.2, 25.0, 1e300, f64::INFINITY] {
            worst = worst
                .max((tanh(x) - x.tanh()).abs())
                .max((tanh(-x) - (-x).tanh()).abs());
        }
        assert!(worst < 3e-16, "max |error| = {worst:e}");
        assert_eq!(tanh(0.0), 0.0);
        assert!(tanh(f64::NAN).is_nan());
    }

    #[test]
    fn tanh2_is_two_tanh() {
        let x = [0.37, -2.5];
        assert_eq!(tanh2(x), [tanh(x[0]), tanh(x[1])]);
    }
}
