//! Sliding-mode velocity controller without adaptation (docs/model.md §6, "SMC"):
//! eq. 76 with γ̂ = γ̂(0), α̂ = α̂(0) frozen. It shares every constant with the ASMC.

use super::asmc::{law, AdaptBounds, AsmcConfig, Surfaces};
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
