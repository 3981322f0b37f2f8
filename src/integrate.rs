//! Classical fixed-step fourth-order Runge-Kutta (docs/model.md §9), generic over the
//! scalar ([`Real`]: one robot, or one per SIMD lane).

use crate::simd::Real;

/// A right-hand side ẏ = f(y) as RK4 evaluates it over one step. `STAGE` is 0 at
/// (t, y), 1 and 2 at t + h/2, 3 at t + h, so that implementations can reuse exogenous
/// signals evaluated at the three distinct times (they know t themselves); being a
/// method with the stage as a constant, it inlines into the step with the stage folded
/// (a closure's body need not).
pub trait Stages<T: Real, const N: usize> {
    fn eval<const STAGE: usize>(&mut self, y: &[T; N]) -> [T; N];
}

/// One RK4 step of ẏ = f(y) from y with step h.
#[inline(always)]
pub fn rk4<T: Real, const N: usize, S: Stages<T, N>>(f: &mut S, y: &[T; N], h: f64) -> [T; N] {
    let half_h = T::splat(0.5 * h);
    let hh = T::splat(h);
    let two = T::splat(2.0);
    let k1 = f.eval::<0>(y);
    let mut tmp = *y;
    for i in 0..N {
        tmp[i] = y[i] + half_h * k1[i];
    }
    let k2 = f.eval::<1>(&tmp);
    for i in 0..N {
        tmp[i] = y[i] + half_h * k2[i];
    }
    let k3 = f.eval::<2>(&tmp);
    for i in 0..N {
        tmp[i] = y[i] + hh * k3[i];
    }
    let k4 = f.eval::<3>(&tmp);
    let mut out = *y;
    let h6 = T::splat(h / 6.0);
    for i in 0..N {
        out[i] = y[i] + h6 * (k1[i] + two * k2[i] + two * k3[i] + k4[i]);
    }
    out
}

/// [`rk4`] of ẏ = f(stage, t, y) given as a closure (f64), from (t, y) with step h.
#[inline(always)]
pub fn rk4_step<const N: usize, F>(f: F, t: f64, y: &[f64; N], h: f64) -> [f64; N]
where
    F: FnMut(usize, f64, &[f64; N]) -> [f64; N],
{
    struct ByIndex<F> {
        f: F,
        t: f64,
        h: f64,
    }
    impl<const N: usize, F: FnMut(usize, f64, &[f64; N]) -> [f64; N]> Stages<f64, N> for ByIndex<F> {
        #[inline(always)]
        fn eval<const STAGE: usize>(&mut self, y: &[f64; N]) -> [f64; N] {
            let t = match STAGE {
                0 => self.t,
                1 | 2 => self.t + 0.5 * self.h,
                _ => self.t + self.h,
            };
            (self.f)(STAGE, t, y)
        }
    }
    rk4(&mut ByIndex { f, t, h }, y, h)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn exact_for_cubic_in_time() {
        // ẏ = 3t² has y = t³: RK4 (Simpson in t) is exact.
        let y = rk4_step(|_, t, _y: &[f64; 1]| [3.0 * t * t], 0.5, &[0.125], 0.1);
        assert!((y[0] - 0.6f64.powi(3)).abs() < 1e-14);
    }
}
