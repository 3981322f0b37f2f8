//! The loop's configuration: everything that is not the scenario (docs/env.md kwargs),
//! checked once, and the step counts it implies.

use serde::{Deserialize, Serialize};

use crate::control::asmc::AsmcConfig;
use crate::control::kinematic::Gains;
use crate::control::nn_tuner::NnTunerConfig;
use crate::control::pid::PidConfig;
use crate::control::{InnerController, LoopConfigs, VelocityFeedback};
use crate::error::{
    from_json_explained, from_value_explained, quoted_list, require_magnitudes,
    require_non_negative, require_positive, steps_per, variant_names, DdmrError, Result,
    SerdeProblem,
};
use crate::plant::U2Gain;

/// What the agent's action sets (docs/env.md "Actions").
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum ActionMode {
    /// a ∈ [−1, 1]³, K = K0 ⊙ 10^a.
    #[default]
    Gains,
    /// a ∈ [−1, 1]², (τ_R, τ_L) = a · max_torque; no velocity controller.
    Torques,
}

/// Where the kinematic gains come from (docs/env.md `gain_source`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum GainSource {
    /// From the action.
    #[default]
    Agent,
    /// K0 always; the action is validated and ignored.
    Fixed,
    /// The paper's NN tuner; the action is validated and ignored.
    NnTuner,
}

impl GainSource {
    /// Every gain source, in the order the docs list them.
    pub const ALL: [GainSource; 3] = [GainSource::Agent, GainSource::Fixed, GainSource::NnTuner];

    /// The name the config JSON uses.
    pub fn name(&self) -> &'static str {
        match self {
            GainSource::Agent => "agent",
            GainSource::Fixed => "fixed",
            GainSource::NnTuner => "nn_tuner",
        }
    }
}

/// What the per-step reward is (docs/env.md "Reward").
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum RewardMode {
    /// The shaped tracking reward of [`RewardConfig`]'s weights.
    #[default]
    Shaped,
    /// Minus the step's increment of the episode score's terms: the undiscounted return
    /// is minus the episode's score plus the score of the reset state.
    Score,
}

/// Reward weights (docs/env.md "Reward").
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RewardConfig {
    /// Weight of the heading term (1 − cos θ_e) (0.1).
    pub w_theta: f64,
    /// Weight of the torque term (τ_R² + τ_L²)/(2 τ_ref²) (0.01).
    pub w_tau: f64,
    /// Torque scale τ_ref [N m] (10).
    pub tau_ref: f64,
    /// Weight of the action-change term ‖a_t − a_{t−1}‖² (0.01).
    pub w_delta: f64,
    /// Weight of the torque-rate (chattering) term: the torques' total variation over
    /// the control period, Σ(|Δτ_R| + |Δτ_L|) / (τ_ref · control_period) [1/s] (1e-4).
    pub w_rate: f64,
}

impl Default for RewardConfig {
    fn default() -> Self {
        RewardConfig {
            w_theta: 0.1,
            w_tau: 0.01,
            tau_ref: 10.0,
            w_delta: 0.01,
            w_rate: 1e-4,
        }
    }
}

/// Everything about the loop that is not the scenario. JSON field names are the
/// env's kwargs.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SimConfig {
    pub action_mode: ActionMode,
    pub inner_controller: InnerController,
    pub gain_source: GainSource,
    /// RK4 step \[s\] (0.001).
    pub physics_dt: f64,
    /// Seconds between agent actions (0.05); a whole multiple of `physics_dt`.
    pub control_period: f64,
    /// Horizon \[s\] (20).
    pub episode_seconds: f64,
    /// Nominal kinematic gains K0 = (Kx, Ky, Kθ) (Table 1: 2, 150, 5): a = 0 of the
    /// gains action, and the baselines' gains unless `fixed_gains` is set.
    pub k0: [f64; 3],
    /// Constant gains of `gain_source = "fixed"` and the NN tuner's starting gains (its
    /// steps and bounds then scale with them instead of K0); `None`: K0.
    pub fixed_gains: Option<[f64; 3]>,
    pub asmc: AsmcConfig,
    pub pid: PidConfig,
    pub nn_tuner: NnTunerConfig,
    /// How u2 enters ẇ (docs/model.md §7 switch).
    pub u2_gain: U2Gain,
    /// What the ASMC and SMC loops feed back: the dynamic model's velocities or those of
    /// the faulty wheels (docs/model.md §6 switch); the PID always the dynamic model's.
    pub velocity_feedback: VelocityFeedback,
    /// Torques-mode action scale τ_max [N m] (10).
    pub max_torque: f64,
    /// The shaped reward's weights; the JSON key is the env's kwarg, `reward_weights`
    /// (`reward`, its old name, is read too: older configs and saved states).
    #[serde(rename = "reward_weights", alias = "reward")]
    pub reward: RewardConfig,
    /// The shaped reward, or minus the score's increments (`RewardMode`).
    pub reward_mode: RewardMode,
    /// Position error \[m\] beyond which the episode terminates as diverged (5).
    pub divergence_bound: f64,
    /// Metric sample period \[s\] (0.01, Table 3's sampling).
    pub metric_period: f64,
    /// Recovery band \[m\] of the recovery-time metric (0.1).
    pub recovery_band: f64,
    /// Diagnostic frames appended to the observation: the current control step's and
    /// the previous `obs_history − 1` ones (0: none; at most 16; `diagnostics.rs`).
    pub obs_history: usize,
    /// Privileged: append the fault's k_R, k_L and whether it is active (for
    /// teacher-student and asymmetric actor-critic work; never a fair comparison).
    pub observe_fault: bool,
}

impl Default for SimConfig {
    fn default() -> Self {
        SimConfig {
            action_mode: ActionMode::Gains,
            inner_controller: InnerController::Asmc,
            gain_source: GainSource::Agent,
            physics_dt: 0.001,
            control_period: 0.05,
            episode_seconds: 20.0,
            k0: Gains::PAPER.as_array(),
            fixed_gains: None,
            asmc: AsmcConfig::default(),
            pid: PidConfig::default(),
            nn_tuner: NnTunerConfig::default(),
            u2_gain: U2Gain::LOverR,
            velocity_feedback: VelocityFeedback::Dynamic,
            max_torque: 10.0,
            reward: RewardConfig::default(),
            reward_mode: RewardMode::Shaped,
            divergence_bound: 5.0,
            metric_period: 0.01,
            recovery_band: 0.1,
            obs_history: 0,
            observe_fault: false,
        }
    }
}

/// The most physics steps one control step may take (a 1 s control period at 1 µs).
pub const MAX_PHYSICS_STEPS_PER_CONTROL: usize = 1_000_000;
/// The most control steps one episode may have.
pub const MAX_CONTROL_STEPS: u64 = 10_000_000;

/// Step counts derived from a validated [`SimConfig`].
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub(super) struct Periods {
    pub(super) per_control: usize,
    pub(super) per_metric: usize,
    pub(super) per_nn: usize,
    pub(super) control_steps: u64,
}

impl SimConfig {
    /// Parses a config from JSON (keys: the env's kwargs; unknown keys rejected with the
    /// allowed ones and a "did you mean") and validates it.
    pub fn from_json(json: &str) -> Result<SimConfig> {
        SimConfig::checked(from_json_explained(None, json))
    }

    /// [`SimConfig::from_json`] for a document already parsed (what a Python dict
    /// becomes at the boundary, without JSON text).
    pub fn from_value(doc: serde_json::Value) -> Result<SimConfig> {
        SimConfig::checked(from_value_explained(None, doc))
    }

    fn checked(parsed: std::result::Result<SimConfig, SerdeProblem>) -> Result<SimConfig> {
        let cfg: SimConfig = parsed.map_err(|mut p| {
            // A choice given something that is not a name at all (null, a number): say
            // which names it takes, as for a misspelt one.
            let names = match p.field.as_str() {
                "action_mode" => variant_names::<ActionMode>(),
                "inner_controller" => variant_names::<InnerController>(),
                "gain_source" => variant_names::<GainSource>(),
                "reward_mode" => variant_names::<RewardMode>(),
                "u2_gain" => variant_names::<U2Gain>(),
                "velocity_feedback" => variant_names::<VelocityFeedback>(),
                _ => Vec::new(),
            };
            if !names.is_empty() && !p.reason.starts_with("not one of") {
                let names: Vec<&str> = names.iter().map(String::as_str).collect();
                p.reason = format!("not one of {}", quoted_list(&names));
            }
            p.into_config()
        })?;
        cfg.validate()?;
        Ok(cfg)
    }

    /// Checks every field; the error names the first bad one.
    pub fn validate(&self) -> Result<()> {
        self.periods().map(|_| ())
    }

    /// Control steps of a whole episode, episode_seconds / control_period as the Sim
    /// counts them (the horizon), without building a Sim.
    pub fn control_steps_per_episode(&self) -> Result<u64> {
        Ok(self.periods()?.control_steps)
    }

    pub(super) fn periods(&self) -> Result<Periods> {
        require_magnitudes(
            "config",
            &serde_json::to_value(self).expect("a config always serialises"),
        )?;
        require_positive("physics_dt", self.physics_dt)?;
        require_positive("control_period", self.control_period)?;
        require_positive("episode_seconds", self.episode_seconds)?;
        let dt = self.physics_dt;
        let per_control = steps_per("control_period", self.control_period, "physics_dt", dt)?;
        let per_metric = steps_per("metric_period", self.metric_period, "physics_dt", dt)?;
        let per_nn = steps_per(
            "nn_tuner.sample_time",
            self.nn_tuner.sample_time,
            "physics_dt",
            dt,
        )?;
        let control_steps = steps_per(
            "episode_seconds",
            self.episode_seconds,
            "control_period",
            self.control_period,
        )? as u64;
        // Bounded work per call: no step or episode that would run for hours.
        if per_control > MAX_PHYSICS_STEPS_PER_CONTROL {
            return Err(DdmrError::config(
                "physics_dt",
                dt,
                format!(
                    "control_period / physics_dt = {per_control} physics steps per control step; at most {MAX_PHYSICS_STEPS_PER_CONTROL}"
                ),
            ));
        }
        if control_steps > MAX_CONTROL_STEPS {
            return Err(DdmrError::config(
                "episode_seconds",
                self.episode_seconds,
                format!(
                    "episode_seconds / control_period = {control_steps} control steps; at most {MAX_CONTROL_STEPS}"
                ),
            ));
        }
        for (i, k) in self.k0.iter().enumerate() {
            require_positive(&format!("k0[{i}]"), *k)?;
        }
        self.asmc.validate()?;
        self.pid.validate()?;
        self.nn_tuner.validate()?;
        require_positive("max_torque", self.max_torque)?;
        require_non_negative("reward_weights.w_theta", self.reward.w_theta)?;
        require_non_negative("reward_weights.w_tau", self.reward.w_tau)?;
        require_positive("reward_weights.tau_ref", self.reward.tau_ref)?;
        require_non_negative("reward_weights.w_delta", self.reward.w_delta)?;
        require_non_negative("reward_weights.w_rate", self.reward.w_rate)?;
        if let Some(g) = self.fixed_gains {
            for (i, k) in g.iter().enumerate() {
                require_positive(&format!("fixed_gains[{i}]"), *k)?;
            }
            if !matches!(self.gain_source, GainSource::Fixed | GainSource::NnTuner) {
                return Err(DdmrError::config(
                    "fixed_gains",
                    format!("{g:?}"),
                    format!(
                        "is used only with gain_source \"fixed\" (the gains) or \"nn_tuner\" \
                         (its start), not {:?}",
                        self.gain_source.name()
                    ),
                ));
            }
        }
        require_positive("divergence_bound", self.divergence_bound)?;
        if self.divergence_bound > 1e6 {
            // Its square enters the terminal reward: keep it far from overflow.
            return Err(DdmrError::config(
                "divergence_bound",
                self.divergence_bound,
                "must be at most 1e6 m",
            ));
        }
        require_non_negative("recovery_band", self.recovery_band)?;
        if self.obs_history > crate::diagnostics::MAX_HISTORY {
            return Err(DdmrError::config(
                "obs_history",
                self.obs_history,
                format!("must be at most {}", crate::diagnostics::MAX_HISTORY),
            ));
        }
        Ok(Periods {
            per_control,
            per_metric,
            per_nn,
            control_steps,
        })
    }

    /// Action length: 3 in gains mode, 2 in torques mode.
    pub fn action_dim(&self) -> usize {
        match self.action_mode {
            ActionMode::Gains => 3,
            ActionMode::Torques => 2,
        }
    }

    /// The sections the velocity loops build themselves from.
    pub fn loop_configs(&self) -> LoopConfigs<'_> {
        LoopConfigs {
            asmc: &self.asmc,
            pid: &self.pid,
        }
    }

    /// Whether the paper's controllers close the loop (else the agent's torques do).
    pub fn classical(&self) -> bool {
        self.action_mode == ActionMode::Gains || self.gain_source != GainSource::Agent
    }
}
