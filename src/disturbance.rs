//! Additive disturbances on the control signals and sensor noise (docs/model.md §7).

use serde::{Deserialize, Serialize};

use crate::elementary::Elementary;
use crate::error::{require_finite, require_non_negative, require_positive, Result};
use crate::simd::Real;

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
    /// Phases \[rad\].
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

    /// (Δ1, Δ2) at time t, as the closed loop evaluates them ([`disturbance_at`]).
    #[inline(always)]
    pub fn at(&self, t: f64) -> [f64; 2] {
        disturbance_at(&[self.amplitude, self.frequency, self.phase], t)
    }
}

/// Δ_i(t) = amplitude_i · sin(frequency_i · t + phase_i) from `[amplitude, frequency,
/// phase]`, for one robot or one per lane (the sine of [`Elementary::sin`]).
#[inline(always)]
pub fn disturbance_at<T: Real>([a, f, ph]: &[[T; 2]; 3], t: T) -> [T; 2] {
    [
        a[0] * (f[0] * t + ph[0]).sin(),
        a[1] * (f[1] * t + ph[1]).sin(),
    ]
}

/// The sensors: standard deviations of the white Gaussian noise on what the controllers
/// and the agent measure, and the low-pass filter that conditions the measurements
/// before anything uses them. A fresh noise sample is drawn every physics step; the
/// filtered measurement is updated once per step and held over it.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SensorNoise {
    /// On x and y \[m\].
    pub position: f64,
    /// On θ \[rad\].
    pub heading: f64,
    /// On v [m/s].
    pub velocity: f64,
    /// On w [rad/s].
    pub angular_velocity: f64,
    /// First-order low-pass filter on the measurements; `None`: raw samples (the noise
    /// reaches the controllers at 1/physics_dt, white). Default [`LowPass::DEFAULT`].
    pub filter: Option<LowPass>,
}

impl Default for SensorNoise {
    fn default() -> Self {
        SensorNoise {
            position: 0.0,
            heading: 0.0,
            velocity: 0.0,
            angular_velocity: 0.0,
            filter: Some(LowPass::DEFAULT),
        }
    }
}

impl SensorNoise {
    pub fn validate(&self) -> Result<()> {
        require_non_negative("sensor_noise.position", self.position)?;
        require_non_negative("sensor_noise.heading", self.heading)?;
        require_non_negative("sensor_noise.velocity", self.velocity)?;
        require_non_negative("sensor_noise.angular_velocity", self.angular_velocity)?;
        if let Some(f) = &self.filter {
            f.validate()?;
        }
        Ok(())
    }

    pub fn is_zero(&self) -> bool {
        self.position == 0.0
            && self.heading == 0.0
            && self.velocity == 0.0
            && self.angular_velocity == 0.0
    }
}

/// First-order low-pass filters, one per measured signal, with cutoffs for the pose
/// (x, y, θ) and for the body velocities (v, w): the discrete filter
/// m_n = m_{n−1} + α (raw_n − m_{n−1}), α = 1 − exp(−2π f_c dt), started at the first
/// raw sample. What a practitioner puts between a noisy sensor and a high-gain loop:
/// without it the white position noise drives Ky·v_r·y_e (eq. 46) and the switching
/// term of eq. 76 at kHz rates (docs/model.md, "Sensors").
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LowPass {
    /// Cutoff of the x, y, θ filters \[Hz\].
    pub pose_hz: f64,
    /// Cutoff of the v, w filters \[Hz\].
    pub velocity_hz: f64,
}

impl LowPass {
    /// The default filter: pose 5 Hz, velocities 20 Hz.
    pub const DEFAULT: LowPass = LowPass {
        pose_hz: 5.0,
        velocity_hz: 20.0,
    };

    pub fn validate(&self) -> Result<()> {
        require_positive("sensor_noise.filter.pose_hz", self.pose_hz)?;
        require_positive("sensor_noise.filter.velocity_hz", self.velocity_hz)
    }

    /// The per-step coefficients α for (x, y, θ, v, w) at step `dt` \[s\].
    pub fn alphas(&self, dt: f64) -> [f64; 5] {
        let a = |f: f64| 1.0 - (-2.0 * std::f64::consts::PI * f * dt).exp();
        let (p, v) = (a(self.pose_hz), a(self.velocity_hz));
        [p, p, p, v, v]
    }
}
