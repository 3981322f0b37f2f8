//! Classical fixed-step fourth-order Runge-Kutta (MODEL.md §9).

/// One RK4 step of ẏ = f(stage, t, y) from (t, y) with step h.
///
/// `f` receives the stage index 0..4 (0: (t, y); 1, 2: t + h/2; 3: t + h) so that
/// callers can reuse exogenous signals evaluated at the three distinct times.
#[inline(always)]
pub fn rk4_step<const N: usize, F>(mut f: F, t: f64, y: &[f64; N], h: f64) -> [f64; N]
where
    F: FnMut(usize, f64, &[f64; N]) -> [f64; N],
{
    let k1 = f(0, t, y);
    let mut tmp = [0.0; N];
    for i in 0..N {
        tmp[i] = y[i] + 0.5 * h * k1[i];
    }
    let k2 = f(1, t + 0.5 * h, &tmp);
    for i in 0..N {
        tmp[i] = y[i] + 0.5 * h * k2[i];
    }
    let k3 = f(2, t + 0.5 * h, &tmp);
    for i in 0..N {
        tmp[i] = y[i] + h * k3[i];
    }
    let k4 = f(3, t + h, &tmp);
    let mut out = [0.0; N];
    for i in 0..N {
        out[i] = y[i] + h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
    }
    out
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
