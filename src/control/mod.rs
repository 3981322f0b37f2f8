//! The paper's control stack: the kinematic backstepping controller (eq. 45-46),
//! the velocity loops (ASMC eq. 65-76, SMC, PID eq. 77) and the NN gain tuner
//! (eq. 47-63).
//!
//! A velocity loop is one file beside this one (its config, its law and an
//! `impl VelocityLoop`) and one line of the `velocity_loops!` list below; a config of its
//! own is also a field of `SimConfig` (docs/layout.md "Adding a velocity loop").

pub mod asmc;
pub mod kinematic;
pub mod nn_tuner;
pub mod pid;
pub mod smc;

use serde::{Deserialize, Serialize};

use crate::simd::Real;
use asmc::AsmcConfig;
use pid::PidConfig;

/// The two states of the continuous state a velocity loop may integrate besides
/// ∫e_v, ∫e_w (docs/model.md §2): which pair it owns.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LoopStates {
    /// (γ̂, α̂): the ASMC's estimates, which start at the nominal model's γ̂(0), α̂(0).
    Estimates,
    /// (x_f1, x_f2): the PID's derivative filters, which start at 0.
    Filters,
}

/// What a velocity loop reads at one right-hand-side evaluation (built by the closed
/// loop, `sim/closed_loop.rs`).
#[derive(Debug, Clone, Copy)]
pub struct LoopInput<T> {
    /// e_v = v_c − v_m, e_w = w_c − w_m (eq. 64).
    pub error: [T; 2],
    /// ∫e_v, ∫e_w: the continuous state's integrals, which every loop may read.
    pub integral: [T; 2],
    /// The pair of states the loop owns ([`VelocityLoop::STATES`]).
    pub own: [T; 2],
    /// (v̇_c, ẇ_c), the kinematic command's rate; zeros for a loop that does not use it
    /// ([`VelocityLoop::USES_COMMAND_RATE`]).
    pub command_rate: [T; 2],
}

/// The configuration sections a velocity loop may build itself from (the `SimConfig`
/// fields of the same names).
#[derive(Debug, Clone, Copy)]
pub struct LoopConfigs<'a> {
    pub asmc: &'a AsmcConfig,
    pub pid: &'a PidConfig,
}

/// A velocity loop: the wheel-torque law under the kinematic controller (docs/model.md
/// §6), built once per episode from the config and evaluated at every RK4 stage.
pub trait VelocityLoop: Copy + std::fmt::Debug {
    /// The pair of states it integrates.
    const STATES: LoopStates;
    /// Whether `velocity_feedback = "wheels"` applies to it (the sliding-mode loops), or
    /// it always feeds back the dynamic model's velocities (the PID).
    const WHEEL_FEEDBACK: bool;
    /// Whether it reads [`LoopInput::command_rate`] (the sliding-mode loops' φ, eq. 69),
    /// which is computed only for a loop that does.
    const USES_COMMAND_RATE: bool;

    /// Its constants under `cfg`.
    fn new(cfg: &LoopConfigs) -> Self;

    /// (u1, u2) of eq. 37's input (the wheel torques are `plant::wheel_torques(u)`) and
    /// the derivatives of its own two states.
    fn torques<T: Real>(&self, input: &LoopInput<T>) -> ([T; 2], [T; 2]);
}

/// Code generic over the velocity loop ([`Law::with`] runs it with the episode's): the
/// closed loop's right-hand side calls the loop through it, so that the loop's
/// constants (`STATES`, `USES_COMMAND_RATE`) are known where its code is compiled.
pub trait WithLoop {
    type Out;
    fn run<L: VelocityLoop>(self, law: &L) -> Self::Out;
}

/// Declares [`InnerController`] (the config's name of each loop), [`InnerController::ALL`]
/// and the [`Law`] that dispatches to each loop's [`VelocityLoop`].
macro_rules! velocity_loops {
    ($($(#[$doc:meta])* $variant:ident = $name:literal => $law:ty,)+) => {
        /// Which velocity loop sits under the kinematic controller (docs/model.md §6).
        #[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
        pub enum InnerController {
            $($(#[$doc])* #[serde(rename = $name)] $variant,)+
        }

        impl InnerController {
            /// Every velocity loop, in docs/model.md §6's order (`_core.INNER_CONTROLLERS`,
            /// which the Python CLIs take their choices from).
            pub const ALL: &'static [InnerController] = &[$(InnerController::$variant),+];

            /// The config's name of the loop (its serde name).
            pub fn name(&self) -> &'static str {
                match self {
                    $(InnerController::$variant => $name,)+
                }
            }

            /// This loop's constants under `cfg`.
            pub fn law(&self, cfg: &LoopConfigs) -> Law {
                match self {
                    $(InnerController::$variant => Law::$variant(<$law>::new(cfg)),)+
                }
            }
        }

        /// One episode's velocity loop with its constants.
        #[derive(Debug, Clone, Copy)]
        pub enum Law {
            $($variant($law),)+
        }

        impl Law {
            /// Whether `velocity_feedback = "wheels"` applies to the loop.
            pub fn wheel_feedback(&self) -> bool {
                match self {
                    $(Law::$variant(_) => <$law as VelocityLoop>::WHEEL_FEEDBACK,)+
                }
            }

            /// `f` run with this episode's loop: the one `match` on the loop, outside
            /// the code generic over it.
            #[inline(always)]
            pub fn with<F: WithLoop>(&self, f: F) -> F::Out {
                match self {
                    $(Law::$variant(l) => f.run(l),)+
                }
            }
        }
    };
}

velocity_loops! {
    /// Adaptive sliding mode (eq. 65-76).
    Asmc = "asmc" => asmc::Asmc,
    /// The same law with γ̂, α̂ frozen at their initial values.
    Smc = "smc" => smc::Smc,
    /// Two parallel-form PIDs with filtered derivative (eq. 77, Table 2).
    Pid = "pid" => pid::Pid,
}

impl Default for InnerController {
    /// The paper's: the ASMC.
    fn default() -> Self {
        InnerController::Asmc
    }
}

/// What the ASMC and SMC velocity loops feed back as (v_m, w_m) (docs/model.md §6 switch).
/// The PID always feeds back the dynamic model's velocities: "unlike ASMC, the PID
/// controller generates the control signal without using wheel angular velocities".
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum VelocityFeedback {
    /// The body velocities (v, w) of the dynamic model (eq. 44): a kinematic LOE stays
    /// invisible to every velocity loop.
    #[default]
    Dynamic,
    /// The body velocities reconstructed from the faulty wheel speeds of the kinematic
    /// model (eq. 11-12): v_k = (R/2)(k_R φ̇_R + k_L φ̇_L), w_k = (R/2L)(k_R φ̇_R − k_L φ̇_L),
    /// the paper's block diagram ("wheel angular velocities from the kinematic model").
    Wheels,
}

#[cfg(test)]
mod tests {
    use super::InnerController;

    #[test]
    fn every_loop_is_listed_under_its_serde_name() {
        for &c in InnerController::ALL {
            let serde_name = serde_json::to_value(c).expect("serialises");
            assert_eq!(serde_name, c.name());
            let back: InnerController =
                serde_json::from_value(serde_json::json!(c.name())).expect("parses");
            assert_eq!(back, c);
        }
    }
}
