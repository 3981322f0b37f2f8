//! PID velocity controller (paper eq. 77, Table 2; docs/model.md §6): MATLAB's parallel
//! form with a filtered derivative, one loop per channel.

use serde::{Deserialize, Serialize};

use super::{LoopConfigs, LoopInput, LoopStates, VelocityLoop};
use crate::error::{require_finite, require_positive, Result};
use crate::simd::Real;

/// One channel: u = Kp e + Ki ∫e + Kd N (e − x_f), ẋ_f = N (e − x_f).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PidGains {
    pub kp: f64,
    pub ki: f64,
    pub kd: f64,
    /// Derivative filter coefficient N [1/s].
    pub n: f64,
}

/// Both channels: 1 on e_v → u1, 2 on e_w → u2.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PidConfig {
    pub linear: PidGains,
    pub angular: PidGains,
}

impl Default for PidConfig {
    /// Table 2.
    fn default() -> Self {
        PidConfig {
            linear: PidGains {
                kp: 77.18,
                ki: 35.64,
                kd: -0.01,
                n: 54.8,
            },
            angular: PidGains {
                kp: 5.32,
                ki: 21.86,
                kd: -0.06,
                n: 77.51,
            },
        }
    }
}

impl PidConfig {
    pub fn validate(&self) -> Result<()> {
        for (ch, g) in [("pid.linear", &self.linear), ("pid.angular", &self.angular)] {
            require_finite(&format!("{ch}.kp"), g.kp)?;
            require_finite(&format!("{ch}.ki"), g.ki)?;
            require_finite(&format!("{ch}.kd"), g.kd)?;
            require_positive(&format!("{ch}.n"), g.n)?;
        }
        Ok(())
    }
}

/// Output and filter-state derivative of one channel.
#[inline(always)]
pub fn channel<T: Real>(g: &PidGains, e: T, integral: T, xf: T) -> (T, T) {
    let k = T::splat;
    let d = k(g.n) * (e - xf);
    (k(g.kp) * e + k(g.ki) * integral + k(g.kd) * d, d)
}

/// The PID velocity loop of one episode: one [`channel`] per velocity, its derivative
/// filters its own states. It feeds back the dynamic model's velocities: "unlike ASMC,
/// the PID controller generates the control signal without using wheel angular
/// velocities".
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Pid {
    pub cfg: PidConfig,
}

impl VelocityLoop for Pid {
    const STATES: LoopStates = LoopStates::Filters;
    const WHEEL_FEEDBACK: bool = false;
    const USES_COMMAND_RATE: bool = false;

    fn new(cfg: &LoopConfigs) -> Pid {
        Pid { cfg: *cfg.pid }
    }

    #[inline(always)]
    fn torques<T: Real>(&self, x: &LoopInput<T>) -> ([T; 2], [T; 2]) {
        let (u1, d1) = channel(&self.cfg.linear, x.error[0], x.integral[0], x.own[0]);
        let (u2, d2) = channel(&self.cfg.angular, x.error[1], x.integral[1], x.own[1]);
        ([u1, u2], [d1, d2])
    }
}
