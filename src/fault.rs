//! Actuator faults (docs/model.md §4, paper eq. 11-12) and the kinds beyond the paper.

use serde::{Deserialize, Serialize};

use crate::error::{require_non_negative, require_range, DdmrError, Result};
use crate::simd::Real;

/// Which physical effect the fault has.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum FaultKind {
    /// The paper's loss of effectiveness: the wheel speeds are scaled by k_R, k_L
    /// in the kinematic model only (eq. 11-12); the dynamic (v, w) does not see it.
    KinematicLoe,
    /// Classical actuator LOE: applied torque = k · commanded torque.
    TorqueLoe,
    /// A constant torque offset [N m] added to each wheel (`bias_R`, `bias_L`).
    Bias,
    /// One wheel's torque forced to zero (`stuck_wheel`).
    Stuck,
}

impl FaultKind {
    pub fn name(&self) -> &'static str {
        match self {
            FaultKind::KinematicLoe => "kinematic_loe",
            FaultKind::TorqueLoe => "torque_loe",
            FaultKind::Bias => "bias",
            FaultKind::Stuck => "stuck",
        }
    }
}

/// A wheel.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Wheel {
    Right,
    Left,
}

/// One actuator fault, active from `onset` to the end of the episode.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Fault {
    pub kind: FaultKind,
    /// Right-wheel effectiveness k_R in [0, 1] (LOE kinds; 1 = healthy). Paper: 0.5.
    #[serde(rename = "k_R", default = "one")]
    pub k_r: f64,
    /// Left-wheel effectiveness k_L in [0, 1]. Paper: 0.5.
    #[serde(rename = "k_L", default = "one")]
    pub k_l: f64,
    /// Onset time t_fault [s]. Paper: 6.
    pub onset: f64,
    /// Right-wheel torque offset [N m] (kind `bias`).
    #[serde(rename = "bias_R", default)]
    pub bias_r: f64,
    /// Left-wheel torque offset [N m] (kind `bias`).
    #[serde(rename = "bias_L", default)]
    pub bias_l: f64,
    /// The wheel whose torque is zero (kind `stuck`).
    #[serde(default = "right")]
    pub stuck_wheel: Wheel,
}

fn one() -> f64 {
    1.0
}
fn right() -> Wheel {
    Wheel::Right
}

impl Fault {
    /// Per-wheel effectiveness (k_R, k_L) as the privileged observation reports it: the
    /// LOE factors, 0 for a stuck wheel and 1 for the other, 1 for a bias fault.
    pub fn effectiveness(&self) -> [f64; 2] {
        match self.kind {
            FaultKind::KinematicLoe | FaultKind::TorqueLoe => [self.k_r, self.k_l],
            FaultKind::Stuck => match self.stuck_wheel {
                Wheel::Right => [0.0, 1.0],
                Wheel::Left => [1.0, 0.0],
            },
            FaultKind::Bias => [1.0, 1.0],
        }
    }

    /// The paper's fault: 50 % kinematic LOE on both wheels from 6 s.
    pub fn paper() -> Self {
        Fault {
            kind: FaultKind::KinematicLoe,
            k_r: 0.5,
            k_l: 0.5,
            onset: 6.0,
            bias_r: 0.0,
            bias_l: 0.0,
            stuck_wheel: Wheel::Right,
        }
    }

    pub fn validate(&self) -> Result<()> {
        require_range("fault.k_R", self.k_r, 0.0, 1.0)?;
        require_range("fault.k_L", self.k_l, 0.0, 1.0)?;
        require_non_negative("fault.onset", self.onset)?;
        if !self.bias_r.is_finite() {
            return Err(DdmrError::config(
                "fault.bias_R",
                self.bias_r,
                "must be finite",
            ));
        }
        if !self.bias_l.is_finite() {
            return Err(DdmrError::config(
                "fault.bias_L",
                self.bias_l,
                "must be finite",
            ));
        }
        Ok(())
    }
}

/// What the plant's right-hand side needs to know of the fault during one physics
/// step (the fault flag is held over the step, docs/model.md §9). Copy, no branches on
/// strings: built once per step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FaultEffect<T = f64> {
    /// Kinematic wheel-speed factors (eq. 11).
    pub kin: [T; 2],
    /// Torque factors (right, left).
    pub torque_gain: [T; 2],
    /// Torque offsets (right, left) [N m].
    pub torque_bias: [T; 2],
}

impl<T: Real> FaultEffect<T> {
    /// Lane i holds `lanes(i)`.
    #[inline]
    pub fn gather(lanes: impl Fn(usize) -> FaultEffect) -> FaultEffect<T> {
        let two = |f: &dyn Fn(&FaultEffect) -> [f64; 2]| {
            [
                T::from_fn(|i| f(&lanes(i))[0]),
                T::from_fn(|i| f(&lanes(i))[1]),
            ]
        };
        FaultEffect {
            kin: two(&|e| e.kin),
            torque_gain: two(&|e| e.torque_gain),
            torque_bias: two(&|e| e.torque_bias),
        }
    }
}

impl FaultEffect {
    pub const HEALTHY: FaultEffect = FaultEffect {
        kin: [1.0, 1.0],
        torque_gain: [1.0, 1.0],
        torque_bias: [0.0, 0.0],
    };

    /// The effect of `fault` if `active`, else healthy.
    pub fn of(fault: Option<&Fault>, active: bool) -> FaultEffect {
        let Some(f) = fault else {
            return FaultEffect::HEALTHY;
        };
        if !active {
            return FaultEffect::HEALTHY;
        }
        let mut e = FaultEffect::HEALTHY;
        match f.kind {
            FaultKind::KinematicLoe => e.kin = [f.k_r, f.k_l],
            FaultKind::TorqueLoe => e.torque_gain = [f.k_r, f.k_l],
            FaultKind::Bias => e.torque_bias = [f.bias_r, f.bias_l],
            FaultKind::Stuck => match f.stuck_wheel {
                Wheel::Right => e.torque_gain = [0.0, 1.0],
                Wheel::Left => e.torque_gain = [1.0, 0.0],
            },
        }
        e
    }
}
