//! Kinematic backstepping controller (paper eq. 45-46; docs/model.md §5).

use serde::{Deserialize, Serialize};

use crate::math;
use crate::reference::RefPoint;
use crate::simd::{lanewise, Real};

/// Kinematic gains K = (Kx, Ky, Kθ) (one robot's, or one per lane).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Gains<T = f64> {
    pub kx: T,
    pub ky: T,
    pub kth: T,
}

lanewise!(Gains { kx, ky, kth });

impl Gains {
    /// Table 1's initial gains K0 = (2, 150, 5).
    pub const PAPER: Gains = Gains {
        kx: 2.0,
        ky: 150.0,
        kth: 5.0,
    };

    pub fn as_array(&self) -> [f64; 3] {
        [self.kx, self.ky, self.kth]
    }

    pub fn from_array(a: [f64; 3]) -> Gains {
        Gains {
            kx: a[0],
            ky: a[1],
            kth: a[2],
        }
    }

    /// K = K0 ⊙ 10^a: the gains-mode action map of docs/env.md (a = 0 is K0).
    #[inline]
    pub fn from_action(k0: &Gains, a: [f64; 3]) -> Gains {
        Gains {
            kx: k0.kx * 10f64.powf(a[0]),
            ky: k0.ky * 10f64.powf(a[1]),
            kth: k0.kth * 10f64.powf(a[2]),
        }
    }

    /// Inverse of [`Gains::from_action`]: a = log10(K / K0).
    pub fn to_action(&self, k0: &Gains) -> [f64; 3] {
        [
            (self.kx / k0.kx).log10(),
            (self.ky / k0.ky).log10(),
            (self.kth / k0.kth).log10(),
        ]
    }
}

/// Wraps an angle into (−π, π].
#[inline]
pub fn wrap_angle(a: f64) -> f64 {
    use std::f64::consts::PI;
    let mut r = a.rem_euclid(2.0 * PI);
    if r > PI {
        r -= 2.0 * PI;
    }
    r
}

/// Tracking error in the robot frame (eq. 45), with the sin/cos of the measured θ
/// kept for the derivative.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct TrackingError<T = f64> {
    pub xe: T,
    pub ye: T,
    /// sin θ_e and cos θ_e of θ_e = θ_r − θ (no angle needed in the loop; see [`TrackingError::the`]).
    pub sin_the: T,
    pub cos_the: T,
    /// sin θ, cos θ of the measured heading.
    pub s: T,
    pub c: T,
}

impl TrackingError {
    /// θ_e wrapped into (−π, π] (up to the sign of an exact ±π).
    #[inline]
    pub fn the(&self) -> f64 {
        self.sin_the.atan2(self.cos_the)
    }
}

/// Eq. 45: e_p = Rot(θ) (q_r − q).
#[inline]
pub fn tracking_error(x: f64, y: f64, theta: f64, r: &RefPoint) -> TrackingError {
    let (s, c) = math::sin_cos(theta);
    tracking_error_sc(x, y, s, c, r)
}

/// Eq. 45 with sin θ, cos θ given; sin θ_e, cos θ_e by the angle-difference identities.
#[inline(always)]
pub fn tracking_error_sc<T: Real>(x: T, y: T, s: T, c: T, r: &RefPoint<T>) -> TrackingError<T> {
    let dx = r.x - x;
    let dy = r.y - y;
    TrackingError {
        xe: c * dx + s * dy,
        ye: -s * dx + c * dy,
        sin_the: r.sin_theta * c - r.cos_theta * s,
        cos_the: r.cos_theta * c + r.sin_theta * s,
        s,
        c,
    }
}

/// Eq. 46: v_c = v_r cos θ_e + Kx x_e, w_c = w_r + v_r (Ky y_e + Kθ sin θ_e).
#[inline(always)]
pub fn command<T: Real>(e: &TrackingError<T>, r: &RefPoint<T>, k: &Gains<T>) -> (T, T) {
    (
        r.v * e.cos_the + k.kx * e.xe,
        r.w + r.v * (k.ky * e.ye + k.kth * e.sin_the),
    )
}

/// Exact time derivative of eq. 46 along the closed loop with K held (docs/model.md §5).
/// `pose_dot` = (ẋ, ẏ, θ̇) of the (faulty) kinematics.
#[inline(always)]
pub fn command_rate<T: Real>(
    e: &TrackingError<T>,
    r: &RefPoint<T>,
    k: &Gains<T>,
    pose_dot: [T; 3],
) -> (T, T) {
    let (xr_dot, yr_dot) = (r.v * r.cos_theta, r.v * r.sin_theta);
    let dxd = xr_dot - pose_dot[0];
    let dyd = yr_dot - pose_dot[1];
    let th_dot = pose_dot[2];
    let xe_dot = th_dot * e.ye + e.c * dxd + e.s * dyd;
    let ye_dot = -th_dot * e.xe - e.s * dxd + e.c * dyd;
    let the_dot = r.w - th_dot;
    let vc_dot = r.v_dot * e.cos_the - r.v * e.sin_the * the_dot + k.kx * xe_dot;
    let wc_dot = r.w_dot
        + r.v_dot * (k.ky * e.ye + k.kth * e.sin_the)
        + r.v * (k.ky * ye_dot + k.kth * e.cos_the * the_dot);
    (vc_dot, wc_dot)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn wrap_is_into_half_open_interval() {
        use std::f64::consts::PI;
        assert!((wrap_angle(PI) - PI).abs() < 1e-12);
        assert!((wrap_angle(-PI) - PI).abs() < 1e-12);
        assert!((wrap_angle(3.0 * PI / 2.0) + PI / 2.0).abs() < 1e-12);
        assert!(wrap_angle(0.1).abs() - 0.1 < 1e-15);
    }

    #[test]
    fn command_rate_matches_finite_difference_of_command() {
        // Drive pose and reference along straight-line motions and compare d/dt of eq. 46.
        let k = Gains::PAPER;
        let pose = |t: f64| (0.1 + 0.3 * t, -0.2 + 0.1 * t, 0.2 + 0.4 * t);
        let pose_dot = [0.3, 0.1, 0.4];
        let refp = |t: f64| crate::reference::Reference::paper().eval(t);
        let f = |t: f64| {
            let (x, y, th) = pose(t);
            let r = refp(t);
            command(&tracking_error(x, y, th, &r), &r, &k)
        };
        let t = 0.7;
        let h = 1e-6;
        let (vp, wp) = f(t + h);
        let (vm, wm) = f(t - h);
        let (x, y, th) = pose(t);
        let r = refp(t);
        let (vd, wd) = command_rate(&tracking_error(x, y, th, &r), &r, &k, pose_dot);
        assert!(((vp - vm) / (2.0 * h) - vd).abs() < 1e-5);
        assert!(((wp - wm) / (2.0 * h) - wd).abs() < 1e-3 * wd.abs().max(1.0));
    }
}
