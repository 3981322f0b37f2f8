//! Planners (docs/env.md "Planners"): what any controller could still win on an
//! episode, and a fair model-predictive baseline.
//!
//! - `fork`: K copies of one env's complete state stepped by the batch kernel;
//! - `mppi`: the sampling-based receding-horizon optimiser, and the two planners it
//!   drives: `oracle` (privileged: plans on the forked true simulator) and `mppi`
//!   (fair: plans on the nominal, fault-free model from the measured state).

mod fork;
mod mppi;

pub use fork::Fork;
pub use mppi::{
    baseline_sequence, plan_episode, PlannedEpisode, PlannerConfig, PlannerKind, MAX_ITERATIONS,
    MAX_SAMPLES, STREAM_PLANNER,
};
