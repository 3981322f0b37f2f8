//! What the controllers and the agent measure (MODEL.md "Sensors"): the truth plus
//! sensor noise, optionally through a first-order low-pass filter, held over each
//! physics step as a measurement error (measured − true).

use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use super::closed_loop::{N, TH, V, W, X, Y};
use crate::disturbance::SensorNoise;
use crate::rng::{normal, stream, STREAM_NOISE};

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

    /// Draws this step's sensor noise and updates the measurement error of `truth`
    /// (MODEL.md "Sensors"): raw = true + noise; through the low-pass filter with
    /// per-step coefficients `filter_alpha` if there is one (started at the first raw
    /// sample when `first`).
    #[inline]
    pub(super) fn measure(
        &mut self,
        noise: Option<&SensorNoise>,
        filter_alpha: Option<&[f64; 5]>,
        truth: &[f64; N],
        first: bool,
    ) {
        let Some(s) = noise else {
            self.error = [0.0; 5];
            return;
        };
        let mut noise = [0.0; 5];
        if !s.is_zero() {
            let sd = [
                s.position,
                s.position,
                s.heading,
                s.velocity,
                s.angular_velocity,
            ];
            for i in 0..5 {
                noise[i] = sd[i] * normal(&mut self.rng);
            }
        }
        match filter_alpha {
            None => self.error = noise,
            Some(alpha) => {
                // truth[X..=W] are the five measured signals, in this order.
                for i in 0..5 {
                    let raw = truth[i] + noise[i];
                    if first {
                        self.filtered[i] = raw;
                    } else {
                        self.filtered[i] += alpha[i] * (raw - self.filtered[i]);
                    }
                    self.error[i] = self.filtered[i] - truth[i];
                }
            }
        }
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
