//! Adaptive sliding-mode velocity controller (paper eq. 65-76; docs/model.md §6).

use serde::{Deserialize, Serialize};

use super::{LoopConfigs, LoopInput, LoopStates, VelocityLoop};
use crate::error::{require_positive, DdmrError, Result};
use crate::math;
use crate::params::RobotParams;
use crate::simd::Real;

/// Sign of the adaptive law (docs/model.md §6 switch).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum AdaptationSign {
    /// γ̂̇ = Proj(+a s1 φ1): the sign the Lyapunov argument of eq. 88 needs.
    #[default]
    Lyapunov,
    /// γ̂̇ = Proj(−a s1 φ1) as printed in eq. 73 and 90.
    Printed,
}

/// ASMC constants (Table 1 and docs/model.md §6). Also used by SMC with adaptation off.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct AsmcConfig {
    /// PI sliding surface coefficient β [1/s] (Table 1: 5).
    pub beta: f64,
    /// Feedback gains K1, K2 [1/s] (Table 1: 0.171).
    pub k1: f64,
    pub k2: f64,
    /// Boundary-layer width ε of tanh(s/ε) (Table 1: 0.05).
    pub eps: f64,
    /// Adaptation rates a, b (Table 1: 0.5).
    pub a: f64,
    pub b: f64,
    /// Robustness gains η1 [m/s²], η2 [rad/s²] (not given by the paper: 4).
    pub eta1: f64,
    pub eta2: f64,
    /// Projection bounds on m0 \[kg\]; γ ∈ m0_bounds · R (simulation section: 17.51-37.51).
    pub m0_bounds: [f64; 2],
    /// Projection bounds on I0 [kg m²]; α ∈ I0_bounds · R / L (0.57-4.57).
    pub i0_bounds: [f64; 2],
    /// The controller's model of the robot: γ̂(0) = m0 R, α̂(0) = I0 R / L. Paper's by
    /// default, whatever the scenario's true parameters are.
    pub nominal: RobotParams,
    pub adaptation_sign: AdaptationSign,
}

impl Default for AsmcConfig {
    fn default() -> Self {
        AsmcConfig {
            beta: 5.0,
            k1: 0.171,
            k2: 0.171,
            eps: 0.05,
            a: 0.5,
            b: 0.5,
            eta1: 4.0,
            eta2: 4.0,
            m0_bounds: [17.51, 37.51],
            i0_bounds: [0.57, 4.57],
            nominal: RobotParams::default(),
            adaptation_sign: AdaptationSign::Lyapunov,
        }
    }
}

/// Bounds on the adaptive estimates, precomputed once per episode.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct AdaptBounds {
    pub gamma: [f64; 2],
    pub alpha: [f64; 2],
}

impl AsmcConfig {
    pub fn validate(&self) -> Result<()> {
        require_positive("asmc.beta", self.beta)?;
        require_positive("asmc.k1", self.k1)?;
        require_positive("asmc.k2", self.k2)?;
        require_positive("asmc.eps", self.eps)?;
        require_positive("asmc.a", self.a)?;
        require_positive("asmc.b", self.b)?;
        require_positive("asmc.eta1", self.eta1)?;
        require_positive("asmc.eta2", self.eta2)?;
        for (name, b) in [
            ("asmc.m0_bounds", self.m0_bounds),
            ("asmc.i0_bounds", self.i0_bounds),
        ] {
            if !(b[0] > 0.0 && b[1] >= b[0] && b[1].is_finite()) {
                return Err(DdmrError::config(
                    name,
                    format!("{b:?}"),
                    "must be [lo, hi] with 0 < lo <= hi",
                ));
            }
        }
        self.nominal.validate().map_err(|e| match e {
            DdmrError::InvalidConfig {
                field,
                value,
                reason,
            } => DdmrError::InvalidConfig {
                field: format!("asmc.nominal.{}", field.trim_start_matches("params.")),
                value,
                reason,
            },
            other => other,
        })
    }

    /// Projection bounds in γ, α units (eq. 75 with the simulation section's ranges).
    pub fn bounds(&self) -> AdaptBounds {
        let p = &self.nominal;
        AdaptBounds {
            gamma: [self.m0_bounds[0] * p.r, self.m0_bounds[1] * p.r],
            alpha: [self.i0_bounds[0] * p.r / p.l, self.i0_bounds[1] * p.r / p.l],
        }
    }

    /// Initial estimates γ̂(0) = m0 R, α̂(0) = I0 R / L of the nominal model (docs/model.md §2).
    pub fn initial_estimates(&self) -> (f64, f64) {
        let p = &self.nominal;
        (p.m0() * p.r, p.i0() * p.r / p.l)
    }
}

/// The sliding variables of one evaluation.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Surfaces<T = f64> {
    pub s1: T,
    pub s2: T,
    pub phi1: T,
    pub phi2: T,
}

/// s = e + β ∫e (eq. 65); φ1 = v̇_c + β e_v, φ2 = ẇ_c + β e_w (eq. 69).
#[inline(always)]
pub fn surfaces<T: Real>(
    cfg: &AsmcConfig,
    e: [T; 2],
    ie: [T; 2],
    vc_dot: T,
    wc_dot: T,
) -> Surfaces<T> {
    let beta = T::splat(cfg.beta);
    Surfaces {
        s1: e[0] + beta * ie[0],
        s2: e[1] + beta * ie[1],
        phi1: vc_dot + beta * e[0],
        phi2: wc_dot + beta * e[1],
    }
}

/// tanh(x) through one `exp` (see `src/math.rs`): the boundary layer's switching function.
pub use crate::math::tanh;

/// Eq. 76: u1 = γ̂ (φ1 + K1 s1 + η1 tanh(s1/ε)), u2 = α̂ (φ2 + K2 s2 + η2 tanh(s2/ε)),
/// with γ̂, α̂ clamped into their bounds.
#[inline(always)]
pub fn law<T: Real>(
    cfg: &AsmcConfig,
    b: &AdaptBounds,
    s: &Surfaces<T>,
    gamma: T,
    alpha: T,
) -> [T; 2] {
    let k = T::splat;
    let g = gamma.clamp(k(b.gamma[0]), k(b.gamma[1]));
    let a = alpha.clamp(k(b.alpha[0]), k(b.alpha[1]));
    let inv_eps = k(1.0 / cfg.eps);
    // s/ε as s · (1/ε): a multiply instead of a division on the loop's critical path.
    let t = math::tanh2([s.s1 * inv_eps, s.s2 * inv_eps]);
    [
        g * (s.phi1 + k(cfg.k1) * s.s1 + k(cfg.eta1) * t[0]),
        a * (s.phi2 + k(cfg.k2) * s.s2 + k(cfg.eta2) * t[1]),
    ]
}

/// Eq. 74: Proj(r) = 0 at the upper bound with r > 0 or at the lower bound with r < 0.
#[inline(always)]
pub fn proj<T: Real>(est: T, lo: T, hi: T, r: T) -> T {
    let zero = T::splat(0.0);
    let stop = (est.ge(hi) & r.gt(zero)) | (lo.ge(est) & zero.gt(r));
    T::select(stop, zero, r)
}

/// Eq. 73 with the sign of docs/model.md §6: (γ̂̇, α̂̇).
#[inline(always)]
pub fn adaptation<T: Real>(
    cfg: &AsmcConfig,
    b: &AdaptBounds,
    s: &Surfaces<T>,
    gamma: T,
    alpha: T,
) -> [T; 2] {
    let k = T::splat;
    let sign = match cfg.adaptation_sign {
        AdaptationSign::Lyapunov => 1.0,
        AdaptationSign::Printed => -1.0,
    };
    [
        proj(
            gamma,
            k(b.gamma[0]),
            k(b.gamma[1]),
            k(sign) * k(cfg.a) * s.s1 * s.phi1,
        ),
        proj(
            alpha,
            k(b.alpha[0]),
            k(b.alpha[1]),
            k(sign) * k(cfg.b) * s.s2 * s.phi2,
        ),
    ]
}

/// The ASMC velocity loop of one episode: eq. 65 surfaces, eq. 73-75 adaptation of
/// (γ̂, α̂) (its own states), eq. 76 torques.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Asmc {
    pub cfg: AsmcConfig,
    pub bounds: AdaptBounds,
}

impl VelocityLoop for Asmc {
    const STATES: LoopStates = LoopStates::Estimates;
    const WHEEL_FEEDBACK: bool = true;
    const USES_COMMAND_RATE: bool = true;

    fn new(cfg: &LoopConfigs) -> Asmc {
        Asmc {
            cfg: *cfg.asmc,
            bounds: cfg.asmc.bounds(),
        }
    }

    #[inline(always)]
    fn torques<T: Real>(&self, x: &LoopInput<T>) -> ([T; 2], [T; 2]) {
        let [vcd, wcd] = x.command_rate;
        let s = surfaces(&self.cfg, x.error, x.integral, vcd, wcd);
        let [gamma, alpha] = x.own;
        let d = adaptation(&self.cfg, &self.bounds, &s, gamma, alpha);
        (law(&self.cfg, &self.bounds, &s, gamma, alpha), d) // eq. 76
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn projection_stops_only_outward_motion() {
        assert_eq!(proj(2.0, 1.0, 2.0, 0.5), 0.0);
        assert_eq!(proj(2.0, 1.0, 2.0, -0.5), -0.5);
        assert_eq!(proj(1.0, 1.0, 2.0, -0.5), 0.0);
        assert_eq!(proj(1.0, 1.0, 2.0, 0.5), 0.5);
        assert_eq!(proj(1.5, 1.0, 2.0, -0.5), -0.5);
    }
}
