//! What the controllers and the agent measure (docs/model.md "Sensors"): the truth plus
//! sensor noise, optionally through a first-order low-pass filter, held over each
//! physics step as a measurement error (measured − true).

use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use super::closed_loop::{N, TH, V, W, X, Y};
use crate::disturbance::SensorNoise;
use crate::rng::{normal, stream, STREAM_NOISE};
use crate::simd::{lanewise, Mask, Real};

/// The sensors' state: their noise stream, the held measurement error and the filter's
/// state. The filter's coefficients are the episode's (`Episode::filter_alpha`).
#[derive(Debug, Clone, Serialize, Deserialize)]
pub(super) struct Sensors {
    /// Sensor noise (stream 2 of the episode's seed).
    rng: ChaCha8Rng,
    /// Measurement error (measured − true) on (x, y, θ, v, w), held over a physics step.
    pub(super) error: [f64; 5],
    /// The filtered measurements (x, y, θ, v, w) when the sensors filter.
    filtered: [f64; 5],
}

impl Sensors {
    /// Sensors with noise stream 2 of `seed`, no error yet.
    pub(super) fn new(seed: u64) -> Sensors {
        Sensors {
            rng: stream(seed, STREAM_NOISE),
            error: [0.0; 5],
            filtered: [0.0; 5],
        }
    }

    /// This physics step's noise sample on (x, y, θ, v, w): zeros without noise (no
    /// draw then).
    #[inline]
    pub(super) fn draw(&mut self, noise: Option<&SensorNoise>) -> [f64; 5] {
        let mut out = [0.0; 5];
        if let Some(s) = noise {
            if !s.is_zero() {
                let sd = [
                    s.position,
                    s.position,
                    s.heading,
                    s.velocity,
                    s.angular_velocity,
                ];
                for i in 0..5 {
                    out[i] = sd[i] * normal(&mut self.rng);
                }
            }
        }
        out
    }

    /// The filter's state (x, y, θ, v, w).
    pub(super) fn filtered(&self) -> [f64; 5] {
        self.filtered
    }

    /// Sets the held error and the filter's state.
    pub(super) fn set(&mut self, error: [f64; 5], filtered: [f64; 5]) {
        self.error = error;
        self.filtered = filtered;
    }

    /// Measured pose (x, y, θ) of `truth`: the truth plus the held error.
    #[inline]
    pub(super) fn pose(&self, truth: &[f64; N]) -> [f64; 3] {
        [
            truth[X] + self.error[0],
            truth[Y] + self.error[1],
            truth[TH] + self.error[2],
        ]
    }

    /// Measured velocities (v, w) of `truth`.
    #[inline]
    pub(super) fn velocity(&self, truth: &[f64; N]) -> (f64, f64) {
        (truth[V] + self.error[3], truth[W] + self.error[4])
    }
}

/// What the sensors of a robot (or of each lane) are: noisy or exact, filtered or not,
/// and the filter's per-step coefficients (docs/model.md "Sensors").
#[derive(Debug, Clone, Copy)]
pub(super) struct SensorModel<T: Real> {
    noisy: T::Mask,
    filtering: T::Mask,
    alpha: [T; 5],
}

lanewise!(SensorModel {
    noisy,
    filtering,
    alpha
});

impl SensorModel<f64> {
    /// The sensors of an episode with `noise` and filter coefficients `filter_alpha`.
    pub(super) fn new(noise: Option<&SensorNoise>, filter_alpha: Option<&[f64; 5]>) -> Self {
        SensorModel {
            noisy: noise.is_some(),
            filtering: filter_alpha.is_some(),
            alpha: filter_alpha.copied().unwrap_or([0.0; 5]),
        }
    }
}

impl<T: Real> SensorModel<T> {
    /// Any lane draws noise.
    pub(super) fn any_noisy(&self) -> bool {
        self.noisy.any()
    }

    /// Lane `i` draws noise.
    pub(super) fn noisy(&self, i: usize) -> bool {
        self.noisy.bit(i)
    }

    /// The measurement error (measured − true) of `truth` with this step's `noise`
    /// (docs/model.md "Sensors"): raw = true + noise; through the low-pass filter (state
    /// `filtered`, started at the first raw sample when `first`) where the sensors
    /// filter; zero without noise.
    #[inline(always)]
    pub(super) fn measure(
        &self,
        noise: &[T; 5],
        truth: &[T; N],
        filtered: &mut [T; 5],
        first: bool,
    ) -> [T; 5] {
        let zero = T::splat(0.0);
        let mut error = [zero; 5];
        let keep = self.noisy & self.filtering;
        // truth[X..=W] are the five measured signals, in this order.
        for i in 0..5 {
            let raw = truth[i] + noise[i];
            let f = if first {
                raw
            } else {
                filtered[i] + self.alpha[i] * (raw - filtered[i])
            };
            error[i] = T::select(
                self.noisy,
                T::select(self.filtering, f - truth[i], noise[i]),
                zero,
            );
            filtered[i] = T::select(keep, f, filtered[i]);
        }
        error
    }
}
