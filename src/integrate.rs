//! Classical fixed-step fourth-order Runge-Kutta (MODEL.md §9).

/// A right-hand side ẏ = f(t, y) as RK4 evaluates it. `STAGE` is 0 at (t, y), 1 and 2
/// at t + h/2, 3 at t + h, so that implementations can reuse exogenous signals
/// evaluated at the three distinct times; being a method with the stage as a
/// constant, it inlines into the step with the stage folded (a closure's body need not).
pub trait Stages<const N: usize> {
    fn eval<const STAGE: usize>(&mut self, t: f64, y: &[f64; N]) -> [f64; N];
}

/// One RK4 step of ẏ = f(t, y) from (t, y) with step h.
#[inline(always)]
pub fn rk4<const N: usize, S: Stages<N>>(f: &mut S, t: f64, y: &[f64; N], h: f64) -> [f64; N] {
    let k1 = f.eval::<0>(t, y);
    let mut tmp = [0.0; N];
    for i in 0..N {
        tmp[i] = y[i] + 0.5 * h * k1[i];
    }
    let k2 = f.eval::<1>(t + 0.5 * h, &tmp);
    for i in 0..N {
        tmp[i] = y[i] + 0.5 * h * k2[i];
    }
    let k3 = f.eval::<2>(t + 0.5 * h, &tmp);
    for i in 0..N {
        tmp[i] = y[i] + h * k3[i];
    }
    let k4 = f.eval::<3>(t + h, &tmp);
    let mut out = [0.0; N];
    for i in 0..N {
        out[i] = y[i] + h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
    }
    out
}

/// [`rk4`] with the right-hand side as a closure ẏ = f(stage, t, y).
#[inline(always)]
pub fn rk4_step<const N: usize, F>(f: F, t: f64, y: &[f64; N], h: f64) -> [f64; N]
where
    F: FnMut(usize, f64, &[f64; N]) -> [f64; N],
{
    struct ByIndex<F>(F);
    impl<const N: usize, F: FnMut(usize, f64, &[f64; N]) -> [f64; N]> Stages<N> for ByIndex<F> {
        #[inline(always)]
        fn eval<const STAGE: usize>(&mut self, t: f64, y: &[f64; N]) -> [f64; N] {
            (self.0)(STAGE, t, y)
        }
    }
    rk4(&mut ByIndex(f), t, y, h)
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
