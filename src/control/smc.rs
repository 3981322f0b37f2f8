//! Sliding-mode velocity controller without adaptation (docs/model.md §6, "SMC"):
//! eq. 76 with γ̂ = γ̂(0), α̂ = α̂(0) frozen. It shares every constant with the ASMC.

use super::asmc::{law, surfaces, AdaptBounds, AsmcConfig, Surfaces};
use super::{LoopConfigs, LoopInput, LoopStates, VelocityLoop};
use crate::simd::Real;

/// Eq. 76 with the nominal model's fixed γ = m0 R, α = I0 R / L.
#[inline(always)]
pub fn smc_law<T: Real>(
    cfg: &AsmcConfig,
    b: &AdaptBounds,
    s: &Surfaces<T>,
    gamma0: f64,
    alpha0: f64,
) -> [T; 2] {
    law(cfg, b, s, T::splat(gamma0), T::splat(alpha0))
}

/// The SMC velocity loop of one episode: the ASMC's surfaces and law with the estimates
/// held at the nominal model's (γ̂, α̂ stay at γ̂(0), α̂(0): zero derivatives).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Smc {
    pub cfg: AsmcConfig,
    pub bounds: AdaptBounds,
    pub gamma0: f64,
    pub alpha0: f64,
}

impl VelocityLoop for Smc {
    const STATES: LoopStates = LoopStates::Estimates;
    const WHEEL_FEEDBACK: bool = true;
    const USES_COMMAND_RATE: bool = true;

    fn new(cfg: &LoopConfigs) -> Smc {
        let (gamma0, alpha0) = cfg.asmc.initial_estimates();
        Smc {
            cfg: *cfg.asmc,
            bounds: cfg.asmc.bounds(),
            gamma0,
            alpha0,
        }
    }

    #[inline(always)]
    fn torques<T: Real>(&self, x: &LoopInput<T>) -> ([T; 2], [T; 2]) {
        let [vcd, wcd] = x.command_rate;
        let s = surfaces(&self.cfg, x.error, x.integral, vcd, wcd);
        let u = smc_law(&self.cfg, &self.bounds, &s, self.gamma0, self.alpha0);
        (u, [T::splat(0.0); 2])
    }
}
