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

impl RefPoint {
    /// Unicycle feed-forward of a planar path from its derivatives:
    /// v = |ṗ|, θ = atan2(ẏ, ẋ), w = (ẋÿ − ẏẍ)/v², v̇ = (ẋẍ + ẏÿ)/v,
    /// ẇ = [(ẋ y⃛ − ẏ x⃛) v² − 2 (ẋÿ − ẏẍ)(ẋẍ + ẏÿ)] / v⁴.
    /// For x = t, y = sin t this is exactly MODEL.md §3's consistent reading.
    #[inline]
    pub fn from_path(p: [f64; 2], d1: [f64; 2], d2: [f64; 2], d3: [f64; 2]) -> RefPoint {
        let v2 = d1[0] * d1[0] + d1[1] * d1[1];
        let v = v2.sqrt();
        let cross = d1[0] * d2[1] - d1[1] * d2[0];
        let dot = d1[0] * d2[0] + d1[1] * d2[1];
        let cross_dot = d1[0] * d3[1] - d1[1] * d3[0];
        RefPoint {
            x: p[0],
            y: p[1],
            theta: d1[1].atan2(d1[0]),
            cos_theta: d1[0] / v,
            sin_theta: d1[1] / v,
            v,
            w: cross / v2,
            v_dot: dot / v,
            w_dot: (cross_dot * v2 - 2.0 * cross * dot) / (v2 * v2),
        }
    }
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
        match *self {
            Reference::Sinusoid {
                amplitude: a,
                omega: om,
                speed,
                phase,
                literal,
            } => {
                let (s, c) = (om * t + phase).sin_cos();
                let x = speed * t;
                let y = a * (s - phase.sin());
                if literal {
                    // Table 1 as printed: θ_r = 0, v_r = 0.06, w_r = 0 (MODEL.md §3 switch).
                    return RefPoint {
                        x,
                        y,
                        theta: 0.0,
                        cos_theta: 1.0,
                        sin_theta: 0.0,
                        v: 0.06,
                        w: 0.0,
                        v_dot: 0.0,
                        w_dot: 0.0,
                    };
                }
                RefPoint::from_path(
                    [x, y],
                    [speed, a * om * c],
                    [0.0, -a * om * om * s],
                    [0.0, -a * om * om * om * c],
                )
            }
            Reference::Circle {
                radius: r,
                speed,
                phase,
            } => {
                // Closed form: constant speed and curvature.
                let om = speed / r;
                let ang = om * t + phase;
                let (s, c) = ang.sin_cos();
                let (s0, c0) = phase.sin_cos();
                RefPoint {
                    x: r * (s - s0),
                    y: r * (c0 - c),
                    theta: ang,
                    cos_theta: c,
                    sin_theta: s,
                    v: speed,
                    w: om,
                    v_dot: 0.0,
                    w_dot: 0.0,
                }
            }
            Reference::FigureEight {
                size: a,
                omega: om,
                phase,
            } => {
                let u = om * t + phase;
                let (s, c) = u.sin_cos();
                let (s2, c2) = (2.0 * u).sin_cos();
                let h = 0.5 * a;
                RefPoint::from_path(
                    [a * s, h * s2],
                    [a * om * c, 2.0 * h * om * c2],
                    [-a * om * om * s, -4.0 * h * om * om * s2],
                    [-a * om * om * om * c, -8.0 * h * om * om * om * c2],
                )
            }
            Reference::Lemniscate {
                size: a,
                omega: om,
                phase,
            } => lemniscate(a, om, om * t + phase),
            Reference::RoundedSquare {
                side,
                corner_radius,
                speed,
                phase,
            } => rounded_square(side, corner_radius, speed, speed * t + phase),
        }
    }
}

/// Bernoulli lemniscate x = a cos s / (1 + sin² s), y = a sin s cos s / (1 + sin² s),
/// s = ω t + φ, differentiated in closed form with respect to s and scaled by ω^k.
fn lemniscate(a: f64, om: f64, s: f64) -> RefPoint {
    // Write x = a·f(s), y = a·g(s) with f = c/q, g = sc/q, q = 1 + s².
    let (sn, cs) = s.sin_cos();
    let q = 1.0 + sn * sn;
    // Derivatives of q: q' = 2 sn cs = sin 2s, q'' = 2 cos 2s, q''' = −4 sin 2s.
    let (s2, c2) = (2.0 * s).sin_cos();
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
    RefPoint::from_path(
        [a * f[0], a * g[0]],
        [a * o1 * f[1], a * o1 * g[1]],
        [a * o2 * f[2], a * o2 * g[2]],
        [a * o3 * f[3], a * o3 * g[3]],
    )
}

/// Line-and-arc rounded square, at arc length `s` from the middle of the bottom edge.
fn rounded_square(side: f64, r: f64, speed: f64, s: f64) -> RefPoint {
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
        let (sp, cp) = phi.sin_cos();
        (0.5 * straight + r * sp, -h + r * (1.0 - cp), phi, 1.0 / r)
    };
    let rot = i as f64 * FRAC_PI_2;
    let (sr, cr) = rot.sin_cos();
    let (sh, ch) = (heading + rot).sin_cos();
    RefPoint {
        x: cr * lx - sr * ly,
        y: h + sr * lx + cr * ly,
        theta: heading + rot + laps * 2.0 * PI,
        cos_theta: ch,
        sin_theta: sh,
        v: speed,
        w: speed * kappa,
        v_dot: 0.0,
        w_dot: 0.0,
    }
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
