//! Per-episode metrics (docs/env.md "Baselines and evaluation"), accumulated online by the
//! simulation at no allocation.

use serde::{Deserialize, Serialize};

use crate::simd::{lanewise, Mask, Real};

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
    /// Position RMSE per unit of score \[m\].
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
        let [p, c, e, d] = parts(rmse_position, chattering, effort, duration, diverged);
        p + c + e + d
    }

    /// The score's four terms (position, chattering, effort, divergence); `of` is their
    /// sum in this order.
    pub fn parts(
        rmse_position: f64,
        chattering: f64,
        effort: f64,
        duration: f64,
        diverged: bool,
    ) -> [f64; 4] {
        let effort_rate = if duration > 0.0 {
            effort / duration
        } else {
            0.0
        };
        [
            rmse_position / POSITION,
            chattering / CHATTERING,
            effort_rate / EFFORT_RATE,
            if diverged { DIVERGENCE } else { 0.0 },
        ]
    }
}

/// The per-episode numbers of docs/env.md. Times in s, distances in m, angles in rad.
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
    /// Simulated time \[s\].
    pub duration: f64,
}

/// One metric's value as Python gets it: a float, or `diverged`'s bool.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum MetricValue {
    Number(f64),
    Flag(bool),
}

impl EpisodeMetrics {
    /// Every metric by the name Python reads it under (`Sim.metrics()`, `_core.METRICS`),
    /// in docs/env.md's order: the one list the bindings, the stubs' test and
    /// `ddmr_env` read (`episode_return` is `"return"` there). A field left out here
    /// fails the unit test below, which counts the struct's serde fields.
    pub fn entries(&self) -> [(&'static str, MetricValue); 14] {
        use MetricValue::{Flag, Number};
        [
            ("rmse_x", Number(self.rmse_x)),
            ("rmse_y", Number(self.rmse_y)),
            ("rmse_position", Number(self.rmse_position)),
            ("rmse_heading", Number(self.rmse_heading)),
            ("max_position_error", Number(self.max_position_error)),
            ("post_fault_rmse", Number(self.post_fault_rmse)),
            ("recovery_time", Number(self.recovery_time)),
            ("effort", Number(self.effort)),
            ("chattering", Number(self.chattering)),
            ("saturation", Number(self.saturation)),
            ("score", Number(self.score)),
            ("return", Number(self.episode_return)),
            ("diverged", Flag(self.diverged)),
            ("duration", Number(self.duration)),
        ]
    }

    /// The names of [`EpisodeMetrics::entries`], in order.
    pub fn names() -> Vec<&'static str> {
        let zero = EpisodeMetrics {
            rmse_x: 0.0,
            rmse_y: 0.0,
            rmse_position: 0.0,
            rmse_heading: 0.0,
            max_position_error: 0.0,
            post_fault_rmse: 0.0,
            recovery_time: 0.0,
            effort: 0.0,
            chattering: 0.0,
            saturation: 0.0,
            score: 0.0,
            episode_return: 0.0,
            diverged: false,
            duration: 0.0,
        };
        zero.entries().iter().map(|(k, _)| *k).collect()
    }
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
    /// The per-physics-step sums (stepped in SIMD lanes by the batch).
    pub(crate) torque: TorqueSums,
    pub ret: f64,
}

/// The torque sums behind effort, chattering and saturation, added every physics
/// step: one robot's (`T = f64`), or one per lane.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(bound(
    serialize = "T: Serialize, T::Mask: Serialize",
    deserialize = "T: Deserialize<'de>, T::Mask: Deserialize<'de>"
))]
pub(crate) struct TorqueSums<T: Real = f64> {
    /// ∫ (τ_R² + τ_L²) dt.
    effort: T,
    /// Σ |Δτ_R| + |Δτ_L|.
    tv: T,
    /// The last step's applied torques, if there was one (`has_prev`).
    prev_tau: [T; 2],
    has_prev: T::Mask,
    /// Physics steps, and those with a commanded torque at the limit (exact integers).
    n_steps: T,
    n_saturated: T,
}

lanewise!(TorqueSums {
    effort,
    tv,
    prev_tau,
    has_prev,
    n_steps,
    n_saturated
});

impl<T: Real> TorqueSums<T> {
    /// One physics step's applied torques, held over `dt`, and whether a commanded
    /// torque was at its limit, in every lane (a lane that left the period is not read
    /// again). Returns the step's torque variation |Δτ_R| + |Δτ_L|.
    #[inline(always)]
    pub(crate) fn add(&mut self, tau: [T; 2], dt: f64, saturated: T::Mask) -> T {
        let zero = T::splat(0.0);
        let one = T::splat(1.0);
        let dtv = T::select(
            self.has_prev,
            (tau[0] - self.prev_tau[0]).abs() + (tau[1] - self.prev_tau[1]).abs(),
            zero,
        );
        self.effort += (tau[0] * tau[0] + tau[1] * tau[1]) * T::splat(dt);
        self.tv += dtv;
        self.prev_tau = tau;
        self.has_prev = T::Mask::splat_bool(true);
        self.n_steps += one;
        self.n_saturated = T::select(saturated, self.n_saturated + one, self.n_saturated);
        dtv
    }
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

    /// The score if the run so far were followed by `tail_samples` more samples of
    /// squared position error `tail_pos2` and ended at `duration` (the planners' cost,
    /// [`crate::sim::Sim::projected_score`]).
    pub fn projected_score(
        &self,
        duration: f64,
        tail_samples: f64,
        tail_pos2: f64,
        diverged: bool,
    ) -> f64 {
        let [p, c, e, d] = self.score_parts(duration, tail_samples, tail_pos2, diverged);
        p + c + e + d
    }

    /// The terms of [`MetricsAcc::projected_score`] ([`score::parts`]). With no tail
    /// and `duration` the time run, they are those of [`MetricsAcc::finish`]'s score.
    pub fn score_parts(
        &self,
        duration: f64,
        tail_samples: f64,
        tail_pos2: f64,
        diverged: bool,
    ) -> [f64; 4] {
        let n = (self.n as f64 + tail_samples).max(1.0);
        let rmse = ((self.sx + self.sy + tail_samples * tail_pos2) / n).sqrt();
        let chattering = if duration > 0.0 {
            self.torque.tv / duration
        } else {
            0.0
        };
        score::parts(rmse, chattering, self.torque.effort, duration, diverged)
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
            self.torque.tv / duration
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
            effort: self.torque.effort,
            chattering,
            saturation: self.torque.n_saturated / self.torque.n_steps.max(1.0),
            score: score::of(
                rmse_position,
                chattering,
                self.torque.effort,
                duration,
                diverged,
            ),
            episode_return: self.ret,
            diverged,
            duration,
        }
    }
}

#[cfg(test)]
mod entries_tests {
    use super::*;

    #[test]
    fn entries_name_every_field_once() {
        let names = EpisodeMetrics::names();
        let zero: EpisodeMetrics = serde_json::from_value(serde_json::json!({
            "rmse_x": 1.0, "rmse_y": 2.0, "rmse_position": 3.0, "rmse_heading": 4.0,
            "max_position_error": 5.0, "post_fault_rmse": 6.0, "recovery_time": 7.0,
            "effort": 8.0, "chattering": 9.0, "saturation": 10.0, "score": 11.0,
            "episode_return": 12.0, "diverged": true, "duration": 13.0
        }))
        .expect("every field given");
        let fields = serde_json::to_value(zero).expect("serialises");
        let fields = fields.as_object().expect("a struct");
        assert_eq!(
            names.len(),
            fields.len(),
            "a metric is missing from entries()"
        );
        let mut unique = names.clone();
        unique.sort_unstable();
        unique.dedup();
        assert_eq!(unique.len(), names.len(), "a metric is named twice");
        // Each entry reads its own field: the values are 1..=13 and the flag, once each.
        let mut numbers: Vec<f64> = zero
            .entries()
            .iter()
            .filter_map(|(_, v)| match v {
                MetricValue::Number(x) => Some(*x),
                MetricValue::Flag(_) => None,
            })
            .collect();
        numbers.sort_by(f64::total_cmp);
        assert_eq!(numbers, (1..=13).map(f64::from).collect::<Vec<_>>());
        assert!(zero
            .entries()
            .contains(&("diverged", MetricValue::Flag(true))));
    }
}
