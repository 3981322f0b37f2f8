//! Additive disturbances on the control signals and sensor noise (MODEL.md §7).

use serde::{Deserialize, Serialize};

use crate::error::{require_finite, require_non_negative, Result};
use crate::math;

/// Δ_i(t) = amplitude_i · sin(frequency_i · t + phase_i), added to u_i (i = 1, 2).
/// The paper's Δ1 = 0.25 sin 3t, Δ2 = 0.75 cos 2t is amplitude (0.25, 0.75),
/// frequency (3, 2) rad/s, phase (0, π/2).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Disturbance {
    /// Amplitudes on (u1, u2) [N m].
    pub amplitude: [f64; 2],
    /// Angular frequencies [rad/s].
    pub frequency: [f64; 2],
    /// Phases [rad].
    pub phase: [f64; 2],
}

impl Disturbance {
    pub fn paper() -> Self {
        Disturbance {
            amplitude: [0.25, 0.75],
            frequency: [3.0, 2.0],
            phase: [0.0, std::f64::consts::FRAC_PI_2],
        }
    }

    pub fn validate(&self) -> Result<()> {
        for i in 0..2 {
            require_finite(&format!("disturbance.amplitude[{i}]"), self.amplitude[i])?;
            require_finite(&format!("disturbance.frequency[{i}]"), self.frequency[i])?;
            require_finite(&format!("disturbance.phase[{i}]"), self.phase[i])?;
        }
        Ok(())
    }

    /// (Δ1, Δ2) at time t.
    #[inline(always)]
    pub fn at(&self, t: f64) -> [f64; 2] {
        [
            self.amplitude[0] * math::sin(self.frequency[0] * t + self.phase[0]),
            self.amplitude[1] * math::sin(self.frequency[1] * t + self.phase[1]),
        ]
    }
}

/// Standard deviations of the white Gaussian noise on what the controllers and the
/// agent measure. A fresh sample is drawn every physics step and held over it.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, Default)]
#[serde(deny_unknown_fields, default)]
pub struct SensorNoise {
    /// On x and y [m].
    pub position: f64,
    /// On θ [rad].
    pub heading: f64,
    /// On v [m/s].
    pub velocity: f64,
    /// On w [rad/s].
    pub angular_velocity: f64,
}

impl SensorNoise {
    pub fn validate(&self) -> Result<()> {
        require_non_negative("sensor_noise.position", self.position)?;
        require_non_negative("sensor_noise.heading", self.heading)?;
        require_non_negative("sensor_noise.velocity", self.velocity)?;
        require_non_negative("sensor_noise.angular_velocity", self.angular_velocity)
    }

    pub fn is_zero(&self) -> bool {
        self.position == 0.0
            && self.heading == 0.0
            && self.velocity == 0.0
            && self.angular_velocity == 0.0
    }
}
