//! Per-episode metrics (ENV.md "Baselines and evaluation"), accumulated online by the
//! simulation at no allocation.

use serde::{Deserialize, Serialize};

/// The episode score (docs/env.md "Score"), a cost: lower is better. One number that
/// says "A beats B", combining accuracy, smoothness, effort and failure:
///
/// score = rmse_position / 0.1 m + chattering / 1000 N m/s
///         + (effort / duration) / 50 N² m² + 10 · diverged.
///
/// Each scale is what one unit of score buys: 0.1 m of position RMSE, 1000 N m/s of
/// torque total variation (kHz switching of a few N m), a mean squared torque of
/// 50 N² m² (5 N m on each wheel all the time); a divergence costs as much as 1 m of
/// RMSE. Fixed constants (score version 1), not configuration, so that every published
/// score means the same thing.
pub mod score {
    /// Position RMSE per unit of score [m].
    pub const POSITION: f64 = 0.1;
    /// Chattering per unit of score [N m/s].
    pub const CHATTERING: f64 = 1000.0;
    /// Mean squared wheel torque (effort / duration) per unit of score [N² m²].
    pub const EFFORT_RATE: f64 = 50.0;
    /// Score added by a divergence.
    pub const DIVERGENCE: f64 = 10.0;
    /// Version of this definition (bump it when a constant changes).
    pub const VERSION: u32 = 1;

    /// The score of one episode's metrics.
    pub fn of(
        rmse_position: f64,
        chattering: f64,
        effort: f64,
        duration: f64,
        diverged: bool,
    ) -> f64 {
        let effort_rate = if duration > 0.0 {
            effort / duration
        } else {
            0.0
        };
        rmse_position / POSITION
            + chattering / CHATTERING
            + effort_rate / EFFORT_RATE
            + if diverged { DIVERGENCE } else { 0.0 }
    }
}

/// The per-episode numbers of ENV.md. Times in s, distances in m, angles in rad.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct EpisodeMetrics {
    /// RMSE of x_r − x over the 10 ms samples including t = 0 (Table 3, "X").
    pub rmse_x: f64,
    /// RMSE of y_r − y (Table 3, "Y").
    pub rmse_y: f64,
    /// RMSE of the position error √((x_r−x)² + (y_r−y)²).
    pub rmse_position: f64,
    /// RMSE of θ_e.
    pub rmse_heading: f64,
    pub max_position_error: f64,
    /// Position RMSE over the samples at t ≥ fault onset (NaN without a fault in the run).
    pub post_fault_rmse: f64,
    /// Time from the onset to the last sample whose position error exceeds
    /// `recovery_band`; 0 if none does; censored at the end of the run if the error is
    /// still above the band there (NaN without a fault in the run).
    pub recovery_time: f64,
    /// ∫ (τ_R² + τ_L²) dt [N² m² s] of the applied wheel torques.
    pub effort: f64,
    /// Total variation of the applied torques per second, Σ|Δτ_R| + |Δτ_L| over the
    /// physics steps divided by the duration [N m/s].
    pub chattering: f64,
    /// Fraction of physics steps in which a commanded wheel torque was at or beyond the
    /// scenario's torque limit (0 without a limit).
    pub saturation: f64,
    /// The episode score ([`score`]): a cost, lower is better.
    pub score: f64,
    /// Sum of the rewards.
    pub episode_return: f64,
    pub diverged: bool,
    /// Simulated time [s].
    pub duration: f64,
}

/// Running sums behind [`EpisodeMetrics`].
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct MetricsAcc {
    n: u64,
    sx: f64,
    sy: f64,
    sth: f64,
    max_pos: f64,
    n_post: u64,
    s_post: f64,
    last_exceed: Option<f64>,
    last_sample_exceeds: bool,
    effort: f64,
    tv: f64,
    prev_tau: Option<[f64; 2]>,
    n_steps: u64,
    n_saturated: u64,
    pub ret: f64,
}

impl MetricsAcc {
    /// A 10 ms sample of the inertial errors (ex, ey), heading error and time.
    #[inline]
    pub fn sample(&mut self, t: f64, ex: f64, ey: f64, the: f64, onset: Option<f64>, band: f64) {
        self.n += 1;
        self.sx += ex * ex;
        self.sy += ey * ey;
        self.sth += the * the;
        let pos2 = ex * ex + ey * ey;
        let pos = pos2.sqrt();
        self.max_pos = self.max_pos.max(pos);
        if let Some(t0) = onset {
            if t >= t0 {
                self.n_post += 1;
                self.s_post += pos2;
                self.last_sample_exceeds = pos > band;
                if pos > band {
                    self.last_exceed = Some(t);
                }
            }
        }
    }

    /// One physics step's applied torques, held over `dt`, and whether a commanded
    /// torque was at its limit. Returns the step's torque variation |Δτ_R| + |Δτ_L|.
    #[inline]
    pub fn torque(&mut self, tau: [f64; 2], dt: f64, saturated: bool) -> f64 {
        self.effort += (tau[0] * tau[0] + tau[1] * tau[1]) * dt;
        let dtv = match self.prev_tau {
            Some(p) => (tau[0] - p[0]).abs() + (tau[1] - p[1]).abs(),
            None => 0.0,
        };
        self.tv += dtv;
        self.prev_tau = Some(tau);
        self.n_steps += 1;
        self.n_saturated += saturated as u64;
        dtv
    }

    pub fn finish(&self, duration: f64, onset: Option<f64>, diverged: bool) -> EpisodeMetrics {
        let n = self.n.max(1) as f64;
        let (post, rec) = match onset {
            Some(t0) if self.n_post > 0 => {
                let rec = if self.last_sample_exceeds {
                    duration - t0
                } else {
                    self.last_exceed.map_or(0.0, |t| t - t0)
                };
                ((self.s_post / self.n_post as f64).sqrt(), rec)
            }
            _ => (f64::NAN, f64::NAN),
        };
        let rmse_position = ((self.sx + self.sy) / n).sqrt();
        let chattering = if duration > 0.0 {
            self.tv / duration
        } else {
            0.0
        };
        EpisodeMetrics {
            rmse_x: (self.sx / n).sqrt(),
            rmse_y: (self.sy / n).sqrt(),
            rmse_position,
            rmse_heading: (self.sth / n).sqrt(),
            max_position_error: self.max_pos,
            post_fault_rmse: post,
            recovery_time: rec,
            effort: self.effort,
            chattering,
            saturation: self.n_saturated as f64 / self.n_steps.max(1) as f64,
            score: score::of(rmse_position, chattering, self.effort, duration, diverged),
            episode_return: self.ret,
            diverged,
            duration,
        }
    }
}
