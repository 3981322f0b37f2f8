//! Reference trajectories with analytic feed-forward (docs/model.md §3).
//!
//! Every path is given as (x_r(t), y_r(t)) with its first three time derivatives;
//! θ_r, v_r, w_r, v̇_r and ẇ_r follow from them in closed form ([`RefPoint::from_path`]).
//! The rounded square is a line-and-arc path at constant speed, handled on its own.

use std::f64::consts::{FRAC_PI_2, PI};

use serde::{Deserialize, Serialize};

use crate::elementary::Elementary;
use crate::error::{require_finite, require_positive, DdmrError, Result};
use crate::simd::{lanewise, Lanewise, Mask, Real, MAX_LANES};

/// The reference at one instant: pose and the feed-forward the controllers use
/// (`T = f64`), or one per SIMD lane.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct RefPoint<T = f64> {
    pub x: T,
    pub y: T,
    /// Heading θ_r \[rad\] (continuous along the path where the path allows).
    pub theta: T,
    /// cos θ_r and sin θ_r, kept so that the control loop needs no trigonometry of θ_r.
    pub cos_theta: T,
    pub sin_theta: T,
    /// Linear speed v_r [m/s].
    pub v: T,
    /// Angular speed w_r [rad/s].
    pub w: T,
    /// v̇_r [m/s²].
    pub v_dot: T,
    /// ẇ_r [rad/s²].
    pub w_dot: T,
}

lanewise!(RefPoint {
    x,
    y,
    theta,
    cos_theta,
    sin_theta,
    v,
    w,
    v_dot,
    w_dot
});

/// θ_r as the reference kind provides it, for a loop that needs the angle only now and
/// then (metrics, info) and otherwise cos θ_r, sin θ_r: the `atan2` of a path's
/// direction is paid on demand, not at every evaluation. Per lane: θ_r = `angle` where
/// `is_angle`, else atan2(`dy`, `dx`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Heading<T: Real = f64> {
    angle: T,
    dy: T,
    dx: T,
    is_angle: T::Mask,
}

lanewise!(Heading {
    angle,
    dy,
    dx,
    is_angle
});

impl<T: Real> Heading<T> {
    #[inline(always)]
    fn angle(a: T) -> Heading<T> {
        Heading {
            angle: a,
            dy: T::splat(0.0),
            dx: T::splat(1.0),
            is_angle: T::Mask::splat_bool(true),
        }
    }

    #[inline(always)]
    fn direction(dy: T, dx: T) -> Heading<T> {
        Heading {
            angle: T::splat(0.0),
            dy,
            dx,
            is_angle: T::Mask::splat_bool(false),
        }
    }

    /// θ_r [rad] of lane `i`, exactly as [`Reference::eval`] gives it.
    #[inline]
    pub(crate) fn theta_lane(&self, i: usize) -> f64 {
        if self.is_angle.bit(i) {
            self.angle.lane(i)
        } else {
            self.dy.lane(i).atan2(self.dx.lane(i))
        }
    }
}

impl Default for Heading {
    fn default() -> Self {
        Heading::angle(0.0)
    }
}

impl Heading {
    /// θ_r [rad], exactly as [`Reference::eval`] gives it.
    #[inline]
    pub(crate) fn theta(&self) -> f64 {
        self.theta_lane(0)
    }
}

/// Where the reference's sin and cos come from: libm for [`Reference::eval`] (the
/// scenario draws start from `eval(0)`, and the frozen suites pin them), the lanes'
/// polynomials ([`Elementary::sin_cos`], [`Poly`]) inside the closed loop, so that the single
/// env and the SIMD batch evaluate the reference to the same bits.
pub(crate) trait Trig<T> {
    fn sin_cos(x: T) -> (T, T);
    fn sin(x: T) -> T;
}

/// libm's `sincos` and `sin`.
pub(crate) struct Libm;

impl Trig<f64> for Libm {
    #[inline(always)]
    fn sin_cos(x: f64) -> (f64, f64) {
        libm_sin_cos(x)
    }
    #[inline(always)]
    fn sin(x: f64) -> f64 {
        x.sin()
    }
}

/// [`Real`]'s polynomials (the loop's).
pub(crate) struct Poly;

impl<T: Real> Trig<T> for Poly {
    #[inline(always)]
    fn sin_cos(x: T) -> (T, T) {
        x.sin_cos()
    }
    #[inline(always)]
    fn sin(x: T) -> T {
        x.sin()
    }
}

impl RefPoint {
    /// Unicycle feed-forward of a planar path from its derivatives:
    /// v = |ṗ|, θ = atan2(ẏ, ẋ), w = (ẋÿ − ẏẍ)/v², v̇ = (ẋẍ + ẏÿ)/v,
    /// ẇ = [(ẋ y⃛ − ẏ x⃛) v² − 2 (ẋÿ − ẏẍ)(ẋẍ + ẏÿ)] / v⁴.
    /// For x = t, y = sin t this is exactly docs/model.md §3's consistent reading.
    #[inline]
    pub fn from_path(p: [f64; 2], d1: [f64; 2], d2: [f64; 2], d3: [f64; 2]) -> RefPoint {
        resolve(path_point(p, d1, d2, d3))
    }
}

/// [`RefPoint::from_path`] with θ_r deferred (`theta` left at 0).
#[inline(always)]
fn path_point<T: Real>(p: [T; 2], d1: [T; 2], d2: [T; 2], d3: [T; 2]) -> (RefPoint<T>, Heading<T>) {
    let v2 = d1[0] * d1[0] + d1[1] * d1[1];
    let v = v2.sqrt();
    let cross = d1[0] * d2[1] - d1[1] * d2[0];
    let dot = d1[0] * d2[0] + d1[1] * d2[1];
    let cross_dot = d1[0] * d3[1] - d1[1] * d3[0];
    let point = RefPoint {
        x: p[0],
        y: p[1],
        theta: T::splat(0.0),
        cos_theta: d1[0] / v,
        sin_theta: d1[1] / v,
        v,
        w: cross / v2,
        v_dot: dot / v,
        w_dot: (cross_dot * v2 - T::splat(2.0) * cross * dot) / (v2 * v2),
    };
    (point, Heading::direction(d1[1], d1[0]))
}

/// The point with its θ_r filled in.
#[inline(always)]
fn resolve((mut point, heading): (RefPoint, Heading)) -> RefPoint {
    point.theta = heading.theta();
    point
}

/// Which formula a [`Reference`] evaluates (a literal sinusoid is its own).
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
pub(crate) enum RefKind {
    Sinusoid,
    SinusoidLiteral,
    Circle,
    FigureEight,
    Lemniscate,
    RoundedSquare,
}

/// A reference's parameters as numbers of its kind, with what is constant along the
/// path computed once; for lanes of one kind, one value per lane.
/// Sinusoid: (amplitude, ω, speed, φ, sin φ); circle: (radius, speed, φ, ω = speed/radius,
/// sin φ, cos φ); figure-eight, lemniscate: (size, ω, φ); rounded square: (side, corner
/// radius, speed, phase).
#[derive(Debug, Clone, Copy)]
pub(crate) struct RefParams<T> {
    pub(crate) kind: RefKind,
    p: [T; 6],
}

impl RefParams<f64> {
    /// The kind and the numbers' bit patterns: equal for parameters that evaluate to
    /// the same bits at every time.
    pub(crate) fn bits(&self) -> (RefKind, [u64; 6]) {
        (self.kind, self.p.map(f64::to_bits))
    }
}

impl<T: Real> RefParams<T> {
    /// Lane i holds `lanes(i)`, all of kind `kind`.
    #[inline]
    pub(crate) fn gather(kind: RefKind, lanes: impl Fn(usize) -> RefParams<f64>) -> RefParams<T> {
        RefParams {
            kind,
            p: Lanewise::gather(|i| lanes(i).p),
        }
    }

    /// The reference at time `t`, θ_r deferred, with `M`'s sin and cos.
    #[inline(always)]
    pub(crate) fn eval<M: Trig<T>>(&self, t: T) -> (RefPoint<T>, Heading<T>) {
        let p = &self.p;
        match self.kind {
            RefKind::Sinusoid => sinusoid::<T, M>(p[0], p[1], p[2], p[3], p[4], t),
            RefKind::SinusoidLiteral => sinusoid_literal::<T, M>(p[0], p[1], p[2], p[3], p[4], t),
            RefKind::Circle => circle::<T, M>(p[0], p[1], p[2], p[3], p[4], p[5], t),
            RefKind::FigureEight => figure_eight::<T, M>(p[0], p[1], p[1] * t + p[2]),
            RefKind::Lemniscate => lemniscate::<T, M>(p[0], p[1], p[1] * t + p[2]),
            RefKind::RoundedSquare => {
                // Line and arc: a branch on the segment, so one lane at a time.
                let mut pt = [RefPoint::default(); MAX_LANES];
                let mut hd = [Heading::default(); MAX_LANES];
                for i in 0..T::LANES {
                    let s = p[2].lane(i) * t.lane(i) + p[3].lane(i);
                    (pt[i], hd[i]) =
                        rounded_square::<Lane0<T, M>>(p[0].lane(i), p[1].lane(i), p[2].lane(i), s);
                }
                (RefPoint::gather(|i| pt[i]), Heading::gather(|i| hd[i]))
            }
        }
    }
}

/// The scalar [`Trig`] of a lane [`Trig`]: lane 0 of a splat (the same bits as any lane).
struct Lane0<T, M>(std::marker::PhantomData<(T, M)>);

impl<T: Real, M: Trig<T>> Trig<f64> for Lane0<T, M> {
    #[inline(always)]
    fn sin_cos(x: f64) -> (f64, f64) {
        let (s, c) = M::sin_cos(T::splat(x));
        (s.lane(0), c.lane(0))
    }
    #[inline(always)]
    fn sin(x: f64) -> f64 {
        M::sin(T::splat(x)).lane(0)
    }
}

/// A reference trajectory. JSON: `{"kind": "sinusoid", ...fields}`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum Reference {
    /// x_r = speed·t, y_r = amplitude·sin(omega·t + phase) − amplitude·sin(phase).
    /// The paper's path is amplitude = omega = speed = 1, phase = 0.
    Sinusoid {
        /// Lateral amplitude \[m\].
        amplitude: f64,
        /// Angular frequency of the lateral motion [rad/s].
        omega: f64,
        /// Forward speed along x [m/s].
        speed: f64,
        /// Phase \[rad\].
        phase: f64,
        /// `true` keeps Table 1's printed feed-forward θ_r = 0, v_r = 0.06 m/s, w_r = 0
        /// (which contradicts the path); `false` derives it from the path (docs/model.md §3).
        #[serde(default)]
        literal: bool,
    },
    /// Circle of `radius` \[m\] at `speed` [m/s], counter-clockwise, starting at the
    /// origin heading +x when phase = 0.
    Circle { radius: f64, speed: f64, phase: f64 },
    /// Gerono figure-eight: x = size·sin(ωt+φ), y = (size/2)·sin(2(ωt+φ)); `omega` [rad/s].
    FigureEight { size: f64, omega: f64, phase: f64 },
    /// Bernoulli lemniscate: x = size·cos s/(1+sin²s), y = size·sin s cos s/(1+sin²s),
    /// s = ωt + φ; `omega` [rad/s].
    Lemniscate { size: f64, omega: f64, phase: f64 },
    /// Square of `side` \[m\] with corners rounded to `corner_radius` \[m\], driven
    /// counter-clockwise at constant `speed` [m/s] from the middle of the bottom edge
    /// (the origin). `phase` \[m\] is a head start along the path. w_r jumps between
    /// 0 and speed/corner_radius at the joins (ẇ_r = 0 almost everywhere).
    RoundedSquare {
        side: f64,
        corner_radius: f64,
        speed: f64,
        phase: f64,
    },
}

impl Default for Reference {
    fn default() -> Self {
        Reference::paper()
    }
}

impl Reference {
    /// The paper's x_r = t, y_r = sin t, consistent reading.
    pub fn paper() -> Self {
        Reference::Sinusoid {
            amplitude: 1.0,
            omega: 1.0,
            speed: 1.0,
            phase: 0.0,
            literal: false,
        }
    }

    /// Checks the parameters; the error names the bad field.
    pub fn validate(&self) -> Result<()> {
        match *self {
            Reference::Sinusoid {
                amplitude,
                omega,
                speed,
                phase,
                ..
            } => {
                require_finite("reference.amplitude", amplitude)?;
                require_finite("reference.omega", omega)?;
                require_positive("reference.speed", speed)?;
                require_finite("reference.phase", phase)
            }
            Reference::Circle {
                radius,
                speed,
                phase,
            } => {
                require_positive("reference.radius", radius)?;
                require_positive("reference.speed", speed)?;
                require_finite("reference.phase", phase)
            }
            Reference::FigureEight { size, omega, phase }
            | Reference::Lemniscate { size, omega, phase } => {
                require_positive("reference.size", size)?;
                require_positive("reference.omega", omega)?;
                require_finite("reference.phase", phase)
            }
            Reference::RoundedSquare {
                side,
                corner_radius,
                speed,
                phase,
            } => {
                require_positive("reference.side", side)?;
                require_positive("reference.corner_radius", corner_radius)?;
                if 2.0 * corner_radius > side {
                    return Err(DdmrError::config(
                        "reference.corner_radius",
                        corner_radius,
                        format!("must be at most side/2 = {}", side / 2.0),
                    ));
                }
                require_positive("reference.speed", speed)?;
                require_finite("reference.phase", phase)
            }
        }
    }

    /// Short name of the kind, as in JSON.
    pub fn kind_name(&self) -> &'static str {
        match self {
            Reference::Sinusoid { .. } => "sinusoid",
            Reference::Circle { .. } => "circle",
            Reference::FigureEight { .. } => "figure_eight",
            Reference::Lemniscate { .. } => "lemniscate",
            Reference::RoundedSquare { .. } => "rounded_square",
        }
    }

    /// The reference at time `t` \[s\] (libm's sin and cos).
    #[inline]
    pub fn eval(&self, t: f64) -> RefPoint {
        resolve(self.eval_deferred(t))
    }

    /// [`Reference::eval`] with θ_r deferred: `theta` is left at 0 and θ_r returned as
    /// what it is made of.
    #[inline]
    pub(crate) fn eval_deferred(&self, t: f64) -> (RefPoint, Heading) {
        self.params::<Libm>().eval::<Libm>(t)
    }

    /// The parameters as [`RefParams`], the constants along the path computed with `M`.
    #[inline]
    pub(crate) fn params<M: Trig<f64>>(&self) -> RefParams<f64> {
        let (kind, p) = match *self {
            Reference::Sinusoid {
                amplitude,
                omega,
                speed,
                phase,
                literal,
            } => (
                if literal {
                    RefKind::SinusoidLiteral
                } else {
                    RefKind::Sinusoid
                },
                [amplitude, omega, speed, phase, M::sin(phase), 0.0],
            ),
            Reference::Circle {
                radius,
                speed,
                phase,
            } => {
                let (s0, c0) = M::sin_cos(phase);
                (
                    RefKind::Circle,
                    [radius, speed, phase, speed / radius, s0, c0],
                )
            }
            Reference::FigureEight { size, omega, phase } => {
                (RefKind::FigureEight, [size, omega, phase, 0.0, 0.0, 0.0])
            }
            Reference::Lemniscate { size, omega, phase } => {
                (RefKind::Lemniscate, [size, omega, phase, 0.0, 0.0, 0.0])
            }
            Reference::RoundedSquare {
                side,
                corner_radius,
                speed,
                phase,
            } => (
                RefKind::RoundedSquare,
                [side, corner_radius, speed, phase, 0.0, 0.0],
            ),
        };
        RefParams { kind, p }
    }
}

/// x = speed·t, y = a (sin(ωt + φ) − sin φ).
#[inline(always)]
fn sinusoid<T: Real, M: Trig<T>>(
    a: T,
    om: T,
    speed: T,
    phase: T,
    sin_phase: T,
    t: T,
) -> (RefPoint<T>, Heading<T>) {
    let x = speed * t;
    let (s, c) = M::sin_cos(om * t + phase);
    let y = a * (s - sin_phase);
    path_point(
        [x, y],
        [speed, a * om * c],
        [T::splat(0.0), -a * om * om * s],
        [T::splat(0.0), -a * om * om * om * c],
    )
}

/// Table 1 as printed: θ_r = 0, v_r = 0.06, w_r = 0 (docs/model.md §3 switch), on the path
/// of [`sinusoid`].
#[inline(always)]
fn sinusoid_literal<T: Real, M: Trig<T>>(
    a: T,
    om: T,
    speed: T,
    phase: T,
    sin_phase: T,
    t: T,
) -> (RefPoint<T>, Heading<T>) {
    let zero = T::splat(0.0);
    let point = RefPoint {
        x: speed * t,
        y: a * (M::sin(om * t + phase) - sin_phase),
        theta: zero,
        cos_theta: T::splat(1.0),
        sin_theta: zero,
        v: T::splat(0.06),
        w: zero,
        v_dot: zero,
        w_dot: zero,
    };
    (point, Heading::angle(zero))
}

/// (sin x, cos x) as libm gives them, in one call. Out of line, so that inlining cannot
/// split it into separate `sin` and `cos` calls (the compiler fuses the two into one
/// `sincos` only when they share a block).
#[inline(never)]
fn libm_sin_cos(x: f64) -> (f64, f64) {
    x.sin_cos()
}

/// Circle of radius r at `speed` (ω = speed/r), in closed form: constant speed and
/// curvature; (s0, c0) = sin, cos of the phase.
#[inline(always)]
fn circle<T: Real, M: Trig<T>>(
    r: T,
    speed: T,
    phase: T,
    om: T,
    s0: T,
    c0: T,
    t: T,
) -> (RefPoint<T>, Heading<T>) {
    let ang = om * t + phase;
    let (s, c) = M::sin_cos(ang);
    let zero = T::splat(0.0);
    let point = RefPoint {
        x: r * (s - s0),
        y: r * (c0 - c),
        theta: ang,
        cos_theta: c,
        sin_theta: s,
        v: speed,
        w: om,
        v_dot: zero,
        w_dot: zero,
    };
    (point, Heading::angle(ang))
}

/// Gerono figure-eight x = a sin u, y = (a/2) sin 2u at u = ωt + φ.
#[inline(always)]
fn figure_eight<T: Real, M: Trig<T>>(a: T, om: T, u: T) -> (RefPoint<T>, Heading<T>) {
    let k = T::splat;
    let (s, c) = M::sin_cos(u);
    let (s2, c2) = M::sin_cos(k(2.0) * u);
    let h = k(0.5) * a;
    path_point(
        [a * s, h * s2],
        [a * om * c, k(2.0) * h * om * c2],
        [-a * om * om * s, -k(4.0) * h * om * om * s2],
        [-a * om * om * om * c, -k(8.0) * h * om * om * om * c2],
    )
}

/// Bernoulli lemniscate x = a cos s / (1 + sin² s), y = a sin s cos s / (1 + sin² s),
/// s = ω t + φ, differentiated in closed form with respect to s and scaled by ω^k.
#[inline(always)]
fn lemniscate<T: Real, M: Trig<T>>(a: T, om: T, s: T) -> (RefPoint<T>, Heading<T>) {
    let k = T::splat;
    // Write x = a·f(s), y = a·g(s) with f = c/q, g = sc/q, q = 1 + s².
    let (sn, cs) = M::sin_cos(s);
    let q = k(1.0) + sn * sn;
    // Derivatives of q: q' = 2 sn cs = sin 2s, q'' = 2 cos 2s, q''' = −4 sin 2s.
    let (s2, c2) = M::sin_cos(k(2.0) * s);
    let q1 = s2;
    let q2 = k(2.0) * c2;
    let q3 = -k(4.0) * s2;
    // Numerators: nf = cos s, ng = sin s cos s = ½ sin 2s.
    let nf = [cs, -sn, -cs, sn];
    let ng = [k(0.5) * s2, c2, -k(2.0) * s2, -k(4.0) * c2];
    // Quotient rule up to third order for n/q.
    let quot = |n: [T; 4]| -> [T; 4] {
        let r0 = n[0] / q;
        let r1 = (n[1] - r0 * q1) / q;
        let r2 = (n[2] - k(2.0) * r1 * q1 - r0 * q2) / q;
        let r3 = (n[3] - k(3.0) * r2 * q1 - k(3.0) * r1 * q2 - r0 * q3) / q;
        [r0, r1, r2, r3]
    };
    let f = quot(nf);
    let g = quot(ng);
    let (o1, o2, o3) = (om, om * om, om * om * om);
    path_point(
        [a * f[0], a * g[0]],
        [a * o1 * f[1], a * o1 * g[1]],
        [a * o2 * f[2], a * o2 * g[2]],
        [a * o3 * f[3], a * o3 * g[3]],
    )
}

/// Line-and-arc rounded square, at arc length `s` from the middle of the bottom edge.
#[inline(never)]
fn rounded_square<M: Trig<f64>>(side: f64, r: f64, speed: f64, s: f64) -> (RefPoint, Heading) {
    let straight = side - 2.0 * r;
    let arc = FRAC_PI_2 * r;
    let per_side = straight + arc;
    let perimeter = 4.0 * per_side;
    // Arc length from the start of the bottom straight, which begins at (−straight/2, 0).
    let total = s + 0.5 * straight;
    let laps = (total / perimeter).floor();
    let u = total - laps * perimeter;
    let i = ((u / per_side).floor() as i64).clamp(0, 3);
    let q = u - i as f64 * per_side;
    // Local frame of the bottom side, relative to the square's centre (0, side/2).
    let h = 0.5 * side;
    let (lx, ly, heading, kappa) = if q < straight {
        (-0.5 * straight + q, -h, 0.0, 0.0)
    } else {
        let phi = (q - straight) / r;
        let (sp, cp) = M::sin_cos(phi);
        (0.5 * straight + r * sp, -h + r * (1.0 - cp), phi, 1.0 / r)
    };
    let rot = i as f64 * FRAC_PI_2;
    let (sr, cr) = M::sin_cos(rot);
    let (sh, ch) = M::sin_cos(heading + rot);
    let theta = heading + rot + laps * 2.0 * PI;
    let point = RefPoint {
        x: cr * lx - sr * ly,
        y: h + sr * lx + cr * ly,
        theta,
        cos_theta: ch,
        sin_theta: sh,
        v: speed,
        w: speed * kappa,
        v_dot: 0.0,
        w_dot: 0.0,
    };
    (point, Heading::angle(theta))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Central differences of the pose must match the analytic feed-forward.
    fn check_consistent(r: Reference, t: f64) {
        let h = 1e-5;
        let p = r.eval(t);
        let (pm, pp) = (r.eval(t - h), r.eval(t + h));
        let xd = (pp.x - pm.x) / (2.0 * h);
        let yd = (pp.y - pm.y) / (2.0 * h);
        assert!(
            (p.cos_theta - p.theta.cos()).abs() < 1e-12
                && (p.sin_theta - p.theta.sin()).abs() < 1e-12
        );
        assert!((xd - p.v * p.theta.cos()).abs() < 1e-5, "{r:?} ẋ at {t}");
        assert!((yd - p.v * p.theta.sin()).abs() < 1e-5, "{r:?} ẏ at {t}");
        let mut dth = pp.theta - pm.theta;
        dth = (dth + PI).rem_euclid(2.0 * PI) - PI;
        assert!((dth / (2.0 * h) - p.w).abs() < 1e-4, "{r:?} θ̇ at {t}");
        assert!(
            ((pp.v - pm.v) / (2.0 * h) - p.v_dot).abs() < 1e-4,
            "{r:?} v̇ at {t}"
        );
        assert!(
            ((pp.w - pm.w) / (2.0 * h) - p.w_dot).abs() < 1e-3,
            "{r:?} ẇ at {t}"
        );
    }

    #[test]
    fn feed_forward_is_the_derivative_of_the_path() {
        let refs = [
            Reference::paper(),
            Reference::Sinusoid {
                amplitude: 1.3,
                omega: 0.7,
                speed: 0.8,
                phase: 0.4,
                literal: false,
            },
            Reference::Circle {
                radius: 2.0,
                speed: 0.9,
                phase: 0.3,
            },
            Reference::FigureEight {
                size: 3.0,
                omega: 0.4,
                phase: 0.0,
            },
            Reference::Lemniscate {
                size: 3.0,
                omega: 0.3,
                phase: 0.2,
            },
            Reference::RoundedSquare {
                side: 4.0,
                corner_radius: 0.8,
                speed: 0.7,
                phase: 0.0,
            },
        ];
        for r in refs {
            for k in 0..40 {
                let t = 0.37 + 0.5 * k as f64;
                if let Reference::RoundedSquare { .. } = r {
                    // Skip instants within h of a join, where w_r jumps.
                    let near_join = [-1e-4, 1e-4]
                        .iter()
                        .any(|dt| (r.eval(t + dt).w - r.eval(t).w).abs() > 1e-9);
                    if near_join {
                        continue;
                    }
                }
                check_consistent(r, t);
            }
        }
    }

    #[test]
    fn paper_sinusoid_matches_model_md_closed_form() {
        let r = Reference::paper();
        for k in 0..50 {
            let t = 0.3 * k as f64;
            let p = r.eval(t);
            let (s, c) = t.sin_cos();
            let v = (1.0 + c * c).sqrt();
            assert!((p.theta - c.atan2(1.0)).abs() < 1e-12);
            assert!((p.v - v).abs() < 1e-12);
            assert!((p.w + s / (1.0 + c * c)).abs() < 1e-12);
            assert!((p.v_dot + s * c / v).abs() < 1e-12);
            let wd = -c * (3.0 - c * c) / (1.0 + c * c).powi(2);
            assert!((p.w_dot - wd).abs() < 1e-12);
        }
    }

    #[test]
    fn paths_start_where_documented() {
        let sq = Reference::RoundedSquare {
            side: 4.0,
            corner_radius: 1.0,
            speed: 1.0,
            phase: 0.0,
        }
        .eval(0.0);
        assert!(sq.x.abs() < 1e-12 && sq.y.abs() < 1e-12 && sq.theta.abs() < 1e-12);
        let c = Reference::Circle {
            radius: 2.0,
            speed: 1.0,
            phase: 0.0,
        }
        .eval(0.0);
        assert!(c.x.abs() < 1e-12 && c.y.abs() < 1e-12);
    }
}
