//! The paper's control stack: the kinematic backstepping controller (eq. 45-46),
//! the velocity loops (ASMC eq. 65-76, SMC, PID eq. 77) and the NN gain tuner
//! (eq. 47-63).

pub mod asmc;
pub mod kinematic;
pub mod nn_tuner;
pub mod pid;
pub mod smc;

use serde::{Deserialize, Serialize};

/// Which velocity loop sits under the kinematic controller (docs/model.md §6).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum InnerController {
    /// Adaptive sliding mode (eq. 65-76).
    #[default]
    Asmc,
    /// The same law with γ̂, α̂ frozen at their initial values.
    Smc,
    /// Two parallel-form PIDs with filtered derivative (eq. 77, Table 2).
    Pid,
}

impl InnerController {
    /// Every velocity loop, in docs/model.md §6's order (`_core.INNER_CONTROLLERS`, which
    /// the Python CLIs take their choices from).
    pub const ALL: [InnerController; 3] = [
        InnerController::Asmc,
        InnerController::Smc,
        InnerController::Pid,
    ];

    /// The config's name of the loop (its serde name).
    pub fn name(&self) -> &'static str {
        match self {
            InnerController::Asmc => "asmc",
            InnerController::Smc => "smc",
            InnerController::Pid => "pid",
        }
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
        for c in InnerController::ALL {
            let serde_name = serde_json::to_value(c).expect("serialises");
            assert_eq!(serde_name, c.name());
            let back: InnerController =
                serde_json::from_value(serde_json::json!(c.name())).expect("parses");
            assert_eq!(back, c);
        }
    }
}
