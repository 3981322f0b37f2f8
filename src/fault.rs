//! Actuator faults (docs/model.md §4, paper eq. 11-12) and the kinds beyond the paper.

use serde::{Deserialize, Serialize};

use rand::Rng;

use crate::error::{require_non_negative, require_range, DdmrError, Result};
use crate::rng::{index, uniform};
use crate::simd::{lanewise, Real};

/// Declares [`FaultKind`], its names and [`FaultKind::ALL`] from one list, so that a kind
/// cannot be left out of the list that the info's `fault.kind` index, Python's
/// `_core.FAULT_KINDS` and the tests read. Everything else about a kind is a `match` in
/// this file (its effect, its effectiveness, the wheels it touches, how a sampler draws
/// it), which the compiler makes exhaustive: docs/layout.md "Adding a fault kind".
macro_rules! fault_kinds {
    ($($(#[$doc:meta])* $variant:ident = $name:literal,)+) => {
        /// Which physical effect the fault has.
        #[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
        pub enum FaultKind {
            $($(#[$doc])* #[serde(rename = $name)] $variant,)+
        }

        impl FaultKind {
            /// Every kind, in the order of the info's `fault.kind` index.
            pub const ALL: &'static [FaultKind] = &[$(FaultKind::$variant),+];

            /// The kind's name in JSON, the info and `_core.FAULT_KINDS`.
            pub fn name(&self) -> &'static str {
                match self {
                    $(FaultKind::$variant => $name,)+
                }
            }
        }
    };
}

fault_kinds! {
    /// The paper's loss of effectiveness: the wheel speeds are scaled by k_R, k_L
    /// in the kinematic model only (eq. 11-12); the dynamic (v, w) does not see it.
    KinematicLoe = "kinematic_loe",
    /// Classical actuator LOE: applied torque = k · commanded torque.
    TorqueLoe = "torque_loe",
    /// A constant torque offset [N m] added to each wheel (`bias_R`, `bias_L`).
    Bias = "bias",
    /// One wheel's torque forced to zero (`stuck_wheel`).
    Stuck = "stuck",
}

impl FaultKind {
    /// The kind's position in [`FaultKind::ALL`] (the info's `fault.kind` column).
    pub fn index(&self) -> usize {
        FaultKind::ALL
            .iter()
            .position(|k| k == self)
            .expect("fault_kinds! lists every kind in ALL")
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
    /// Onset time t_fault \[s\]. Paper: 6.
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

    /// Which wheels (right, left) the fault touches once active: the info's
    /// `fault.wheels`, the wheels the renderer marks. Exactly those whose
    /// [`FaultEffect`] differs from the healthy one (a test checks it for every kind).
    pub fn wheels(&self) -> [bool; 2] {
        match self.kind {
            FaultKind::KinematicLoe | FaultKind::TorqueLoe => [self.k_r != 1.0, self.k_l != 1.0],
            FaultKind::Bias => [self.bias_r != 0.0, self.bias_l != 0.0],
            FaultKind::Stuck => [
                self.stuck_wheel == Wheel::Right,
                self.stuck_wheel == Wheel::Left,
            ],
        }
    }

    /// A fault of `kind` from `onset` on, as the samplers draw it (docs/env.md
    /// "Scenarios"): LOE kinds draw k_R, k_L ~ U[k_lo, k_hi]; `stuck` draws the wheel;
    /// `bias` draws bias_R, bias_L ~ U[−2, 2] N m (in this order; the order is part of
    /// the samplers' contract).
    pub fn draw<R: Rng + ?Sized>(rng: &mut R, kind: FaultKind, onset: f64, k: [f64; 2]) -> Fault {
        let mut f = Fault {
            kind,
            onset,
            ..Fault::HEALTHY
        };
        match kind {
            FaultKind::KinematicLoe | FaultKind::TorqueLoe => {
                f.k_r = uniform(rng, k[0], k[1]);
                f.k_l = uniform(rng, k[0], k[1]);
            }
            FaultKind::Stuck => {
                if index(rng, 2) != 0 {
                    f.stuck_wheel = Wheel::Left;
                }
            }
            FaultKind::Bias => {
                f.bias_r = uniform(rng, -2.0, 2.0);
                f.bias_l = uniform(rng, -2.0, 2.0);
            }
        }
        f
    }

    /// Every parameter at its serde default (healthy factors, no bias, the right
    /// wheel): the base [`Fault::draw`] fills in.
    const HEALTHY: Fault = Fault {
        kind: FaultKind::KinematicLoe,
        k_r: 1.0,
        k_l: 1.0,
        onset: 0.0,
        bias_r: 0.0,
        bias_l: 0.0,
        stuck_wheel: Wheel::Right,
    };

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

lanewise!(FaultEffect {
    kin,
    torque_gain,
    torque_bias
});

impl<T: Real> FaultEffect<T> {
    /// This effect in the lanes of `on` (the fault active), healthy in the others.
    #[inline(always)]
    pub fn held(&self, on: T::Mask) -> FaultEffect<T> {
        let (h1, h0) = (T::splat(1.0), T::splat(0.0));
        FaultEffect {
            kin: [
                T::select(on, self.kin[0], h1),
                T::select(on, self.kin[1], h1),
            ],
            torque_gain: [
                T::select(on, self.torque_gain[0], h1),
                T::select(on, self.torque_gain[1], h1),
            ],
            torque_bias: [
                T::select(on, self.torque_bias[0], h0),
                T::select(on, self.torque_bias[1], h0),
            ],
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rng::stream;

    /// What a sampler draws of every kind, with the LOE range of `ood` and of `random`.
    fn draws() -> Vec<Fault> {
        let mut rng = stream(7, 0);
        let mut out = Vec::new();
        for &kind in FaultKind::ALL {
            for k in [[0.1, 0.3], [0.3, 0.9]] {
                for _ in 0..8 {
                    out.push(Fault::draw(&mut rng, kind, 3.0, k));
                }
            }
        }
        out
    }

    #[test]
    fn every_kind_has_one_name_that_serde_reads_back() {
        for (i, &kind) in FaultKind::ALL.iter().enumerate() {
            let json = serde_json::to_string(&kind).unwrap();
            assert_eq!(json, format!("\"{}\"", kind.name()));
            assert_eq!(serde_json::from_str::<FaultKind>(&json).unwrap(), kind);
            assert_eq!(kind.index(), i);
        }
    }

    #[test]
    fn every_drawn_fault_is_valid_and_of_its_kind() {
        for f in draws() {
            f.validate().unwrap();
            assert_eq!(f.onset, 3.0);
            let json = serde_json::to_string(&f).unwrap();
            assert_eq!(serde_json::from_str::<Fault>(&json).unwrap(), f);
        }
    }

    /// The wheels a fault touches are exactly those whose physical effect differs from
    /// the healthy wheel's, and an active fault of any kind touches at least one.
    #[test]
    fn the_touched_wheels_are_those_the_effect_changes() {
        for f in draws() {
            let e = FaultEffect::of(Some(&f), true);
            let h = FaultEffect::HEALTHY;
            let changed = |i: usize| {
                e.kin[i] != h.kin[i]
                    || e.torque_gain[i] != h.torque_gain[i]
                    || e.torque_bias[i] != h.torque_bias[i]
            };
            assert_eq!(f.wheels(), [changed(0), changed(1)], "{f:?}");
            assert!(f.wheels().iter().any(|&w| w), "{f:?} touches no wheel");
            assert_eq!(FaultEffect::of(Some(&f), false), h);
        }
    }
}
