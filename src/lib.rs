//! # ddmr: fault-tolerant trajectory tracking of a differential-drive robot
//!
//! The closed loop of "Adaptive sliding mode based fault tolerant control of wheeled
//! mobile robots" as specified in `docs/model.md`: the robot (Table 1, eq. 44), its
//! actuator faults (eq. 11-12 and more), disturbances, the kinematic backstepping
//! controller (eq. 45-46), the ASMC (eq. 65-76), SMC and PID velocity loops and the
//! NN gain tuner (eq. 47-63), integrated with RK4.
//!
//! ```
//! use ddmr::{GainSource, Sim, SimConfig, ScenarioSource, Scenario};
//! let cfg = SimConfig { gain_source: GainSource::Fixed, ..SimConfig::default() };
//! let mut sim = Sim::new(cfg).unwrap();
//! sim.reset(0, &ScenarioSource::Fixed(Scenario::paper()), None).unwrap();
//! let m = sim.run_episode(&[0.0, 0.0, 0.0]).unwrap();
//! assert!(m.rmse_x < 1.0 && m.rmse_y < 1.0);
//! ```

// Index loops mirror the paper's subscripts (W_il, V_lj, e_i) in the NN tuner and the
// per-channel laws; iterator chains would hide the equations.
#![allow(clippy::needless_range_loop)]
// `!(x > 0.0)` is meant: it also rejects NaN, which `x <= 0.0` would let through.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

pub mod batch;
pub mod control;
pub mod diagnostics;
pub mod disturbance;
pub mod elementary;
pub mod env;
pub mod error;
pub mod fault;
pub mod info;
pub mod integrate;
pub mod interrupt;
mod math;
pub mod metrics;
pub mod params;
pub mod plan;
pub mod plant;
mod pool;
pub mod reference;
pub mod rng;
pub mod scenario;
pub mod sim;
pub mod simd;
pub mod state;

#[cfg(feature = "python")]
mod python;

pub use control::kinematic::Gains;
pub use control::{InnerController, VelocityFeedback};
pub use env::Env;
pub use error::{DdmrError, Result};
pub use fault::{Fault, FaultKind};
pub use metrics::EpisodeMetrics;
pub use params::RobotParams;
pub use reference::{RefPoint, Reference};
pub use scenario::{Scenario, ScenarioSource};
pub use sim::{ActionMode, GainSource, RewardConfig, RewardMode, Sim, SimConfig, StepOut};
