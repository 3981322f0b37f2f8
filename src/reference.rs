//! Reference trajectories with analytic feed-forward (MODEL.md §3).
//!
//! Every path is given as (x_r(t), y_r(t)) with its first three time derivatives;
//! θ_r, v_r, w_r, v̇_r and ẇ_r follow from them in closed form ([`RefPoint::from_path`]).
//! The rounded square is a line-and-arc path at constant speed, handled on its own.

use std::f64::consts::{FRAC_PI_2, PI};

use serde::{Deserialize, Serialize};

use crate::error::{require_finite, require_positive, DdmrError, Result};

/// The reference at one instant: pose and the feed-forward the controllers use.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct RefPoint {
    pub x: f64,
    pub y: f64,
    /// Heading θ_r [rad] (continuous along the path where the path allows).
    pub theta: f64,
    /// cos θ_r and sin θ_r, kept so that the control loop needs no trigonometry of θ_r.
    pub cos_theta: f64,
    pub sin_theta: f64,
    /// Linear speed v_r [m/s].
    pub v: f64,
    /// Angular speed w_r [rad/s].
    pub w: f64,
    /// v̇_r [m/s²].
    pub v_dot: f64,
    /// ẇ_r [rad/s²].
    pub w_dot: f64,
}

/// θ_r as the reference kind provides it, for a loop that needs the angle only now and
/// then (metrics, info) and otherwise cos θ_r, sin θ_r: the `atan2` of a path's
/// direction is paid on demand, not at every evaluation ([`Reference::eval_deferred`]).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub(crate) enum Heading {
    /// θ_r itself.
    Angle(f64),
    /// θ_r = atan2(ẏ_r, ẋ_r).
    Direction { dy: f64, dx: f64 },
}

impl Default for Heading {
    fn default() -> Self {
        Heading::Angle(0.0)
    }
}

impl Heading {
    /// θ_r [rad], exactly as [`Reference::eval`] gives it.
    #[inline]
    pub(crate) fn theta(&self) -> f64 {
        match *self {
            Heading::Angle(a) => a,
            Heading::Direction { dy, dx } => dy.atan2(dx),
        }
    }
}

impl RefPoint {
    /// Unicycle feed-forward of a planar path from its derivatives:
    /// v = |ṗ|, θ = atan2(ẏ, ẋ), w = (ẋÿ − ẏẍ)/v², v̇ = (ẋẍ + ẏÿ)/v,
    /// ẇ = [(ẋ y⃛ − ẏ x⃛) v² − 2 (ẋÿ − ẏẍ)(ẋẍ + ẏÿ)] / v⁴.
    /// For x = t, y = sin t this is exactly MODEL.md §3's consistent reading.
    #[inline]
    pub fn from_path(p: [f64; 2], d1: [f64; 2], d2: [f64; 2], d3: [f64; 2]) -> RefPoint {
        resolve(path_point(p, d1, d2, d3))
    }
}

/// [`RefPoint::from_path`] with θ_r deferred (`theta` left at 0).
#[inline(always)]
fn path_point(p: [f64; 2], d1: [f64; 2], d2: [f64; 2], d3: [f64; 2]) -> (RefPoint, Heading) {
    let v2 = d1[0] * d1[0] + d1[1] * d1[1];
    let v = v2.sqrt();
    let cross = d1[0] * d2[1] - d1[1] * d2[0];
    let dot = d1[0] * d2[0] + d1[1] * d2[1];
    let cross_dot = d1[0] * d3[1] - d1[1] * d3[0];
    let point = RefPoint {
        x: p[0],
        y: p[1],
        theta: 0.0,
        cos_theta: d1[0] / v,
        sin_theta: d1[1] / v,
        v,
        w: cross / v2,
        v_dot: dot / v,
        w_dot: (cross_dot * v2 - 2.0 * cross * dot) / (v2 * v2),
    };
    (
        point,
        Heading::Direction {
            dy: d1[1],
            dx: d1[0],
        },
    )
}

/// The point with its θ_r filled in.
#[inline(always)]
fn resolve((mut point, heading): (RefPoint, Heading)) -> RefPoint {
    point.theta = heading.theta();
    point
}

/// A reference trajectory. JSON: `{"kind": "sinusoid", ...fields}`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum Reference {
    /// x_r = speed·t, y_r = amplitude·sin(omega·t + phase) − amplitude·sin(phase).
    /// The paper's path is amplitude = omega = speed = 1, phase = 0.
    Sinusoid {
        /// Lateral amplitude [m].
        amplitude: f64,
        /// Angular frequency of the lateral motion [rad/s].
        omega: f64,
        /// Forward speed along x [m/s].
        speed: f64,
        /// Phase [rad].
        phase: f64,
        /// `true` keeps Table 1's printed feed-forward θ_r = 0, v_r = 0.06 m/s, w_r = 0
        /// (which contradicts the path); `false` derives it from the path (MODEL.md §3).
        #[serde(default)]
        literal: bool,
    },
    /// Circle of `radius` [m] at `speed` [m/s], counter-clockwise, starting at the
    /// origin heading +x when phase = 0.
    Circle { radius: f64, speed: f64, phase: f64 },
    /// Gerono figure-eight: x = size·sin(ωt+φ), y = (size/2)·sin(2(ωt+φ)); `omega` [rad/s].
    FigureEight { size: f64, omega: f64, phase: f64 },
    /// Bernoulli lemniscate: x = size·cos s/(1+sin²s), y = size·sin s cos s/(1+sin²s),
    /// s = ωt + φ; `omega` [rad/s].
    Lemniscate { size: f64, omega: f64, phase: f64 },
    /// Square of `side` [m] with corners rounded to `corner_radius` [m], driven
    /// counter-clockwise at constant `speed` [m/s] from the middle of the bottom edge
    /// (the origin). `phase` [m] is a head start along the path. w_r jumps between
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

    /// The reference at time `t` [s].
    #[inline]
    pub fn eval(&self, t: f64) -> RefPoint {
        resolve(self.eval_deferred(t))
    }

    /// [`Reference::eval`] with θ_r deferred: `theta` is left at 0 and θ_r returned as
    /// what it is made of. The cheap kinds inline into the caller's loop; the others
    /// are calls.
    #[inline(always)]
    pub(crate) fn eval_deferred(&self, t: f64) -> (RefPoint, Heading) {
        match *self {
            Reference::Sinusoid {
                amplitude,
                omega,
                speed,
                phase,
                literal,
            } => sinusoid(amplitude, omega, speed, phase, literal, t),
            Reference::Circle {
                radius,
                speed,
                phase,
            } => circle(radius, speed, phase, t),
            Reference::FigureEight { size, omega, phase } => {
                figure_eight(size, omega, omega * t + phase)
            }
            Reference::Lemniscate { size, omega, phase } => {
                lemniscate(size, omega, omega * t + phase)
            }
            Reference::RoundedSquare {
                side,
                corner_radius,
                speed,
                phase,
            } => rounded_square(side, corner_radius, speed, speed * t + phase),
        }
    }
}

/// x = speed·t, y = a (sin(ωt + φ) − sin φ); Table 1's printed feed-forward if `literal`.
#[inline(always)]
fn sinusoid(a: f64, om: f64, speed: f64, phase: f64, literal: bool, t: f64) -> (RefPoint, Heading) {
    let x = speed * t;
    if literal {
        // Table 1 as printed: θ_r = 0, v_r = 0.06, w_r = 0 (MODEL.md §3 switch).
        let point = RefPoint {
            x,
            y: a * ((om * t + phase).sin() - phase.sin()),
            theta: 0.0,
            cos_theta: 1.0,
            sin_theta: 0.0,
            v: 0.06,
            w: 0.0,
            v_dot: 0.0,
            w_dot: 0.0,
        };
        return (point, Heading::Angle(0.0));
    }
    let (s, c) = sin_cos(om * t + phase);
    let y = a * (s - phase.sin());
    path_point(
        [x, y],
        [speed, a * om * c],
        [0.0, -a * om * om * s],
        [0.0, -a * om * om * om * c],
    )
}

/// (sin x, cos x) as libm gives them, in one call. The reference keeps libm's values
/// (not [`crate::math`]'s): seeded scenarios start from `eval(0)`, and their draws are
/// pinned. Out of line, so that inlining cannot split it into separate `sin` and `cos`
/// calls (the compiler fuses the two into one `sincos` only when they share a block).
#[inline(never)]
fn sin_cos(x: f64) -> (f64, f64) {
    x.sin_cos()
}

/// Circle of radius r at `speed`, in closed form: constant speed and curvature.
#[inline(always)]
fn circle(r: f64, speed: f64, phase: f64, t: f64) -> (RefPoint, Heading) {
    let om = speed / r;
    let ang = om * t + phase;
    let (s, c) = sin_cos(ang);
    let (s0, c0) = sin_cos(phase);
    let point = RefPoint {
        x: r * (s - s0),
        y: r * (c0 - c),
        theta: ang,
        cos_theta: c,
        sin_theta: s,
        v: speed,
        w: om,
        v_dot: 0.0,
        w_dot: 0.0,
    };
    (point, Heading::Angle(ang))
}

/// Gerono figure-eight x = a sin u, y = (a/2) sin 2u at u = ωt + φ.
#[inline(never)]
fn figure_eight(a: f64, om: f64, u: f64) -> (RefPoint, Heading) {
    let (s, c) = sin_cos(u);
    let (s2, c2) = sin_cos(2.0 * u);
    let h = 0.5 * a;
    path_point(
        [a * s, h * s2],
        [a * om * c, 2.0 * h * om * c2],
        [-a * om * om * s, -4.0 * h * om * om * s2],
        [-a * om * om * om * c, -8.0 * h * om * om * om * c2],
    )
}

/// Bernoulli lemniscate x = a cos s / (1 + sin² s), y = a sin s cos s / (1 + sin² s),
/// s = ω t + φ, differentiated in closed form with respect to s and scaled by ω^k.
#[inline(never)]
fn lemniscate(a: f64, om: f64, s: f64) -> (RefPoint, Heading) {
    // Write x = a·f(s), y = a·g(s) with f = c/q, g = sc/q, q = 1 + s².
    let (sn, cs) = sin_cos(s);
    let q = 1.0 + sn * sn;
    // Derivatives of q: q' = 2 sn cs = sin 2s, q'' = 2 cos 2s, q''' = −4 sin 2s.
    let (s2, c2) = sin_cos(2.0 * s);
    let q1 = s2;
    let q2 = 2.0 * c2;
    let q3 = -4.0 * s2;
    // Numerators: nf = cos s, ng = sin s cos s = ½ sin 2s.
    let nf = [cs, -sn, -cs, sn];
    let ng = [0.5 * s2, c2, -2.0 * s2, -4.0 * c2];
    // Quotient rule up to third order for n/q.
    let quot = |n: [f64; 4]| -> [f64; 4] {
        let r0 = n[0] / q;
        let r1 = (n[1] - r0 * q1) / q;
        let r2 = (n[2] - 2.0 * r1 * q1 - r0 * q2) / q;
        let r3 = (n[3] - 3.0 * r2 * q1 - 3.0 * r1 * q2 - r0 * q3) / q;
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
fn rounded_square(side: f64, r: f64, speed: f64, s: f64) -> (RefPoint, Heading) {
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
        let (sp, cp) = sin_cos(phi);
        (0.5 * straight + r * sp, -h + r * (1.0 - cp), phi, 1.0 / r)
    };
    let rot = i as f64 * FRAC_PI_2;
    let (sr, cr) = sin_cos(rot);
    let (sh, ch) = sin_cos(heading + rot);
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
    (point, Heading::Angle(theta))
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
