//! The reward (docs/env.md "Reward"): its terms, the result of one control step, and the
//! running sums over a control period's physics steps (beside [`MetricsAcc`], which
//! keeps the episode's).
//!
//! [`MetricsAcc`]: crate::metrics::MetricsAcc

use serde::{Deserialize, Serialize};

use super::closed_loop::{N, X, Y};
use super::config::RewardConfig;
use crate::reference::RefPoint;
use crate::simd::{lanewise, Real};

/// The reward of one control step, by term; `total` is their sum in this order.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct RewardTerms {
    /// −mean[(x_r − x)² + (y_r − y)²]
    pub position: f64,
    /// −w_θ mean[1 − cos θ_e]
    pub heading: f64,
    /// −w_τ mean[(τ_R² + τ_L²) / (2 τ_ref²)]
    pub torque: f64,
    /// −w_Δ ‖a_t − a_{t−1}‖² (0 when the action is ignored)
    pub smoothness: f64,
    /// −w_rate Σ(|Δτ_R| + |Δτ_L|) / (τ_ref · control_period) over the period's physics steps
    pub torque_rate: f64,
    /// −(remaining steps) × (bound² + 2 w_θ) on divergence, else 0.
    pub divergence: f64,
}

impl RewardTerms {
    pub fn total(&self) -> f64 {
        self.position
            + self.heading
            + self.torque
            + self.smoothness
            + self.torque_rate
            + self.divergence
    }
}

/// Result of one control step.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct StepOut {
    pub reward: f64,
    pub terms: RewardTerms,
    /// Diverged (position error beyond the bound, or a non-finite state).
    pub terminated: bool,
    /// The horizon was reached.
    pub truncated: bool,
}

/// One control period's reward, accumulated over its physics steps.
#[derive(Debug, Clone, Copy)]
pub(super) struct RewardAcc {
    rw: RewardConfig,
    /// −w_Δ ‖a_t − a_{t−1}‖² (0 unless [`RewardAcc::action_change`] is called).
    smoothness: f64,
    /// The physics steps' sums.
    pub(super) sums: RewardSums,
}

/// The per-physics-step sums of a control period's reward: one robot's (`T = f64`) or
/// one per lane.
#[derive(Debug, Clone, Copy)]
pub(super) struct RewardSums<T: Real = f64> {
    /// Σ (x_r − x)² + (y_r − y)².
    position: T,
    /// Σ 1 − cos θ_e.
    heading: T,
    /// Σ (τ_R² + τ_L²) / (2 τ_ref²).
    torque: T,
    /// Σ |Δτ_R| + |Δτ_L|.
    torque_variation: T,
    /// Physics steps summed (an exact integer).
    steps: T,
}

lanewise!(RewardSums {
    position,
    heading,
    torque,
    torque_variation,
    steps
});

impl<T: Real> RewardSums<T> {
    pub(super) fn zero() -> RewardSums<T> {
        let z = T::splat(0.0);
        RewardSums {
            position: z,
            heading: z,
            torque: z,
            torque_variation: z,
            steps: z,
        }
    }

    /// Adds one physics step ending at `state` (sin, cos of its heading `trig`), with
    /// reference `r`, applied torques `tau` and torque variation `torque_variation`;
    /// `inv_tau2` = 1 / (2 τ_ref²). Returns the squared position error (the divergence
    /// check's).
    #[inline(always)]
    pub(super) fn add(
        &mut self,
        r: &RefPoint<T>,
        state: &[T; N],
        (s, c): (T, T),
        tau: [T; 2],
        torque_variation: T,
        inv_tau2: f64,
    ) -> T {
        self.steps += T::splat(1.0);
        self.torque_variation += torque_variation;
        let ex = r.x - state[X];
        let ey = r.y - state[Y];
        let pos2 = ex * ex + ey * ey;
        self.position += pos2;
        // cos θ_e = cos(θ_r − θ) by the angle-difference identity.
        self.heading += T::splat(1.0) - (r.cos_theta * c + r.sin_theta * s);
        self.torque += (tau[0] * tau[0] + tau[1] * tau[1]) * T::splat(inv_tau2);
        pos2
    }

    /// Physics steps summed.
    pub(super) fn steps(&self) -> f64 {
        self.steps.lane(0)
    }
}

impl RewardAcc {
    pub(super) fn new(rw: RewardConfig) -> RewardAcc {
        RewardAcc {
            rw,
            smoothness: 0.0,
            sums: RewardSums::zero(),
        }
    }

    /// 1 / (2 τ_ref²) of the torque term.
    pub(super) fn inv_tau2(rw: &RewardConfig) -> f64 {
        1.0 / (2.0 * rw.tau_ref * rw.tau_ref)
    }

    /// The action-change term of the clipped action `a` after `prev` (their first
    /// `dim` entries).
    pub(super) fn action_change(&mut self, a: &[f64; 3], prev: &[f64; 3], dim: usize) {
        let mut d2 = 0.0;
        for i in 0..dim {
            let d = a[i] - prev[i];
            d2 += d * d;
        }
        self.smoothness = -self.rw.w_delta * d2;
    }

    /// The period's terms: means over its physics steps (0 when none was taken), the
    /// torque rate per second, no divergence term.
    pub(super) fn terms(&self, control_period: f64) -> RewardTerms {
        let rw = &self.rw;
        let s = &self.sums;
        let mut terms = RewardTerms {
            smoothness: self.smoothness,
            ..RewardTerms::default()
        };
        if s.steps > 0.0 {
            let n = s.steps;
            terms.position = -s.position / n;
            terms.heading = -rw.w_theta * s.heading / n;
            terms.torque = -rw.w_tau * s.torque / n;
            terms.torque_rate = -rw.w_rate * s.torque_variation / (rw.tau_ref * control_period);
        }
        terms
    }

    /// The terminal penalty on divergence with `remaining` control steps left and
    /// position bound `bound`: every remaining step charged the bound's position term
    /// and the worst heading term.
    pub(super) fn divergence(&self, remaining: u64, bound: f64) -> f64 {
        -(remaining as f64) * (bound * bound + 2.0 * self.rw.w_theta)
    }
}
