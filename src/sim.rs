//! One closed loop (MODEL.md, ENV.md): plant + faults + disturbances + the paper's
//! control stack, stepped at the agent's control period with RK4 underneath.
//!
//! The hot path (`physics_step`) allocates nothing and dispatches on plain enums.

use serde::{Deserialize, Serialize};

use crate::control::asmc::{self, AdaptBounds, AsmcConfig};
use crate::control::kinematic::{
    command, command_rate, tracking_error, tracking_error_sc, Gains, TrackingError,
};
use crate::control::nn_tuner::{NnTuner, NnTunerConfig};
use crate::control::pid::{self, PidConfig};
use crate::control::smc::smc_law;
use crate::control::{InnerController, VelocityFeedback};
use crate::diagnostics::{history_names, Frame, History, PeriodAcc, FAULT_NAMES, FRAME_LEN};
use crate::disturbance::SensorNoise;
use crate::error::{require_non_negative, require_positive, steps_per, DdmrError, Result};
use crate::fault::{Fault, FaultEffect};
use crate::integrate::{self, rk4};
use crate::math;
use crate::metrics::{EpisodeMetrics, MetricsAcc};
use crate::plant::{actuate, dynamics, wheel_torques, wheel_velocities, PlantConsts, U2Gain};
use crate::reference::{Heading, RefPoint, Reference};
use crate::rng::{normal, stream, STREAM_NN, STREAM_NOISE, STREAM_SCENARIO};
use crate::scenario::{InitialStateOverride, Scenario, ScenarioSource};
use rand_chacha::ChaCha8Rng;

/// What the agent's action sets (ENV.md "Actions").
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum ActionMode {
    /// a ∈ [−1, 1]³, K = K0 ⊙ 10^a.
    #[default]
    Gains,
    /// a ∈ [−1, 1]², (τ_R, τ_L) = a · max_torque; no velocity controller.
    Torques,
}

/// Where the kinematic gains come from (ENV.md `gain_source`).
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

/// Reward weights (ENV.md "Reward").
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
    /// RK4 step [s] (0.001).
    pub physics_dt: f64,
    /// Seconds between agent actions (0.05); a whole multiple of `physics_dt`.
    pub control_period: f64,
    /// Horizon [s] (20).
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
    /// How u2 enters ẇ (MODEL.md §7 switch).
    pub u2_gain: U2Gain,
    /// What the ASMC and SMC loops feed back: the dynamic model's velocities or those of
    /// the faulty wheels (MODEL.md §6 switch); the PID always the dynamic model's.
    pub velocity_feedback: VelocityFeedback,
    /// Torques-mode action scale τ_max [N m] (10).
    pub max_torque: f64,
    pub reward: RewardConfig,
    /// Position error [m] beyond which the episode terminates as diverged (5).
    pub divergence_bound: f64,
    /// Metric sample period [s] (0.01, Table 3's sampling).
    pub metric_period: f64,
    /// Recovery band [m] of the recovery-time metric (0.1).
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
            divergence_bound: 5.0,
            metric_period: 0.01,
            recovery_band: 0.1,
            obs_history: 0,
            observe_fault: false,
        }
    }
}

/// Step counts derived from a validated [`SimConfig`].
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
struct Periods {
    per_control: usize,
    per_metric: usize,
    per_nn: usize,
    control_steps: u64,
}

impl SimConfig {
    /// Checks every field; the error names the first bad one.
    pub fn validate(&self) -> Result<()> {
        self.periods().map(|_| ())
    }

    fn periods(&self) -> Result<Periods> {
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
        for (i, k) in self.k0.iter().enumerate() {
            require_positive(&format!("k0[{i}]"), *k)?;
        }
        self.asmc.validate()?;
        self.pid.validate()?;
        self.nn_tuner.validate()?;
        require_positive("max_torque", self.max_torque)?;
        require_non_negative("reward.w_theta", self.reward.w_theta)?;
        require_non_negative("reward.w_tau", self.reward.w_tau)?;
        require_positive("reward.tau_ref", self.reward.tau_ref)?;
        require_non_negative("reward.w_delta", self.reward.w_delta)?;
        require_non_negative("reward.w_rate", self.reward.w_rate)?;
        if let Some(g) = self.fixed_gains {
            for (i, k) in g.iter().enumerate() {
                require_positive(&format!("fixed_gains[{i}]"), *k)?;
            }
            if !matches!(self.gain_source, GainSource::Fixed | GainSource::NnTuner) {
                return Err(DdmrError::config(
                    "fixed_gains",
                    format!("{g:?}"),
                    "is used only with gain_source \"fixed\" (the gains) or \"nn_tuner\" (its start)",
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

    /// Whether the paper's controllers close the loop (else the agent's torques do).
    pub fn classical(&self) -> bool {
        self.action_mode == ActionMode::Gains || self.gain_source != GainSource::Agent
    }
}

// Indices of the continuous state (MODEL.md §2). ∫e_v, ∫e_w serve both the ASMC's
// PI surface and the PID's integrators: the same integral.
pub const X: usize = 0;
pub const Y: usize = 1;
pub const TH: usize = 2;
pub const V: usize = 3;
pub const W: usize = 4;
pub const IEV: usize = 5;
pub const IEW: usize = 6;
pub const GAM: usize = 7;
pub const ALP: usize = 8;
pub const XF1: usize = 9;
pub const XF2: usize = 10;
/// Length of the continuous state.
pub const N: usize = 11;

/// Exogenous signals at one instant (cached: RK4 needs three distinct times per step,
/// and the end of one step is the start of the next).
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
struct Exo {
    /// The reference with `theta` not filled in: the loop needs only cos θ_r, sin θ_r.
    r: RefPoint,
    /// θ_r, resolved where the angle is needed (metrics, [`Sim::reference_point`]).
    heading: Heading,
    d: [f64; 2],
}

/// What is held constant over one physics step.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Held {
    k: Gains,
    fault: FaultEffect,
    tau_agent: [f64; 2],
    /// Measurement error (measured − true) on (x, y, θ, v, w): the noise sample, or
    /// the filtered measurement's offset from the true state.
    meas_err: [f64; 5],
    /// sin, cos of the heading error: the measured heading's sin/cos follow from the
    /// true one's by angle addition, one sincos per step instead of one per stage.
    meas_err_trig: (f64, f64),
}

/// Algebraic outputs of the loop at one evaluation.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct LoopOutputs {
    /// Applied wheel torques (τ_R, τ_L) [N m], disturbance included.
    pub tau: [f64; 2],
    /// Kinematic command (v_c, w_c).
    pub vc: f64,
    pub wc: f64,
    /// A commanded wheel torque was at or beyond the torque limit.
    pub saturated: bool,
    /// Commanded wheel torques after the limit, before any actuator fault [N m].
    pub tau_cmd: [f64; 2],
}

/// The constant part of the loop for one episode.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
struct Loop {
    plant: PlantConsts,
    inner: InnerController,
    classical: bool,
    asmc: AsmcConfig,
    bounds: AdaptBounds,
    gamma0: f64,
    alpha0: f64,
    pid: PidConfig,
    limit: f64,
    /// The sliding-mode loops feed back the faulty wheels' velocities (eq. 11-12).
    #[serde(default)]
    wheel_feedback: bool,
}

impl Loop {
    /// The closed loop's right-hand side (MODEL.md §4-7); `(s, c)` = sin, cos of y[TH].
    #[inline(always)]
    fn rhs(
        &self,
        exo: &Exo,
        y: &[f64; N],
        (s, c): (f64, f64),
        h: &Held,
    ) -> ([f64; N], LoopOutputs) {
        let mut dy = [0.0; N];
        // Faulty kinematics of the true state (eq. 11-12): ẋ = v_k cos θ, ẏ = v_k sin θ, θ̇ = w_k.
        let [vk, wk] = wheel_velocities(&self.plant, y[V], y[W], h.fault.kin);
        let pose_dot = [vk * c, vk * s, wk];
        dy[X] = pose_dot[0];
        dy[Y] = pose_dot[1];
        dy[TH] = pose_dot[2];
        let mut out = LoopOutputs::default();
        let tau_cmd = if self.classical {
            let xm = y[X] + h.meas_err[0];
            let ym = y[Y] + h.meas_err[1];
            // Healthy wheels: exactly the dynamic model's (v_k differs from v by rounding).
            let (vf, wf) = if self.wheel_feedback && h.fault.kin != [1.0, 1.0] {
                (vk, wk)
            } else {
                (y[V], y[W])
            };
            let vm = vf + h.meas_err[3];
            let wm = wf + h.meas_err[4];
            let e = if h.meas_err[2] == 0.0 {
                tracking_error_sc(xm, ym, s, c, &exo.r)
            } else {
                let (sn, cn) = h.meas_err_trig;
                tracking_error_sc(xm, ym, s * cn + c * sn, c * cn - s * sn, &exo.r)
            };
            let (vc, wc) = command(&e, &exo.r, &h.k); // eq. 46
            out.vc = vc;
            out.wc = wc;
            let ev = vc - vm; // eq. 64
            let ew = wc - wm;
            dy[IEV] = ev;
            dy[IEW] = ew;
            let u = match self.inner {
                InnerController::Asmc | InnerController::Smc => {
                    let (vcd, wcd) = command_rate(&e, &exo.r, &h.k, pose_dot);
                    let s = asmc::surfaces(&self.asmc, [ev, ew], [y[IEV], y[IEW]], vcd, wcd);
                    if self.inner == InnerController::Asmc {
                        let a = asmc::adaptation(&self.asmc, &self.bounds, &s, y[GAM], y[ALP]);
                        dy[GAM] = a[0];
                        dy[ALP] = a[1];
                        asmc::law(&self.asmc, &self.bounds, &s, y[GAM], y[ALP]) // eq. 76
                    } else {
                        smc_law(&self.asmc, &self.bounds, &s, self.gamma0, self.alpha0)
                    }
                }
                InnerController::Pid => {
                    let (u1, d1) = pid::channel(&self.pid.linear, ev, y[IEV], y[XF1]);
                    let (u2, d2) = pid::channel(&self.pid.angular, ew, y[IEW], y[XF2]);
                    dy[XF1] = d1;
                    dy[XF2] = d2;
                    [u1, u2]
                }
            };
            wheel_torques(u) // eq. 37
        } else {
            h.tau_agent
        };
        out.saturated = tau_cmd[0].abs() >= self.limit || tau_cmd[1].abs() >= self.limit;
        out.tau_cmd = [
            tau_cmd[0].clamp(-self.limit, self.limit),
            tau_cmd[1].clamp(-self.limit, self.limit),
        ];
        let (ua, tau) = actuate(tau_cmd, self.limit, &h.fault, exo.d);
        let acc = dynamics(&self.plant, y[V], y[W], ua); // eq. 44
        dy[V] = acc[0];
        dy[W] = acc[1];
        out.tau = tau;
        (dy, out)
    }
}

/// One physics step's right-hand side for [`rk4`]: the loop with what is held over the
/// step, the exogenous signals at t, t + h/2 and t + h, and sin, cos θ at t.
///
/// The signals at t + h/2 and t + h are evaluated after the first and the second stage:
/// they do not depend on the state, so the processor overlaps them with the stages'
/// dependency chains instead of running them up front.
struct StepRhs<'a> {
    lp: &'a Loop,
    scenario: &'a Scenario,
    held: Held,
    /// t + h/2 and t + h.
    t_half: f64,
    t1: f64,
    exo: [Exo; 3],
    /// sin θ, cos θ at t.
    trig0: (f64, f64),
    /// Algebraic outputs of the first stage (those at t).
    out0: LoopOutputs,
}

impl integrate::Stages<N> for StepRhs<'_> {
    #[inline(always)]
    fn eval<const STAGE: usize>(&mut self, _t: f64, y: &[f64; N]) -> [f64; N] {
        let (exo, trig) = match STAGE {
            0 => (&self.exo[0], self.trig0),
            1 | 2 => (&self.exo[1], math::sin_cos(y[TH])),
            _ => (&self.exo[2], math::sin_cos(y[TH])),
        };
        let (dy, out) = self.lp.rhs(exo, y, trig, &self.held);
        match STAGE {
            0 => {
                self.out0 = out;
                self.exo[1] = exo_at(self.scenario, self.t_half);
            }
            1 => self.exo[2] = exo_at(self.scenario, self.t1),
            _ => {}
        }
        dy
    }
}

/// The exogenous signals of `sc` at time t.
#[inline(always)]
fn exo_at(sc: &Scenario, t: f64) -> Exo {
    let (r, heading) = sc.reference.eval_deferred(t);
    Exo {
        r,
        heading,
        d: match &sc.disturbance {
            Some(d) => d.at(t),
            None => [0.0; 2],
        },
    }
}

/// The reward of one control step, by term; `total` is their sum in this order.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct RewardTerms {
    /// −mean[(x_r − x)² + (y_r − y)²]
    pub position: f64,
    /// −w_θ mean[1 − cos θ_e]
    pub heading: f64,
    /// −w_τ mean[(τ_R² + τ_L²) / (2 τ_ref²)]
    pub torque: f64,
    /// −w_Δ ‖a_t − a_{t−1}‖² (0 when the action is ignored)
    pub smoothness: f64,
    /// −w_rate Σ(|Δτ_R| + |Δτ_L|) / (τ_ref · control_period) over the period's physics steps
    pub torque_rate: f64,
    /// −(remaining steps) × (bound² + 2 w_θ) on divergence, else 0.
    pub divergence: f64,
}

impl RewardTerms {
    pub fn total(&self) -> f64 {
        self.position
            + self.heading
            + self.torque
            + self.smoothness
            + self.torque_rate
            + self.divergence
    }
}

/// Result of one control step.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct StepOut {
    pub reward: f64,
    pub terms: RewardTerms,
    /// Diverged (position error beyond the bound, or a non-finite state).
    pub terminated: bool,
    /// The horizon was reached.
    pub truncated: bool,
}

/// Observation layout in gains mode (ENV.md "Observations").
pub const OBS_NAMES_GAINS: [&str; 20] = [
    "x_e",
    "y_e",
    "sin_theta_e",
    "cos_theta_e",
    "v",
    "w",
    "v_r",
    "w_r",
    "e_v",
    "e_w",
    "gain_x",
    "gain_y",
    "gain_theta",
    "preview_x_0.25s",
    "preview_y_0.25s",
    "preview_x_0.5s",
    "preview_y_0.5s",
    "preview_x_1s",
    "preview_y_1s",
    "time_fraction",
];
/// Observation layout in torques mode.
pub const OBS_NAMES_TORQUES: [&str; 19] = [
    "x_e",
    "y_e",
    "sin_theta_e",
    "cos_theta_e",
    "v",
    "w",
    "v_r",
    "w_r",
    "e_v",
    "e_w",
    "tau_cmd_R",
    "tau_cmd_L",
    "preview_x_0.25s",
    "preview_y_0.25s",
    "preview_x_0.5s",
    "preview_y_0.5s",
    "preview_x_1s",
    "preview_y_1s",
    "time_fraction",
];
/// Reference preview horizons [s].
pub const PREVIEW: [f64; 3] = [0.25, 0.5, 1.0];
/// Observations are clipped into ±OBS_CLIP.
pub const OBS_CLIP: f32 = 10.0;
/// Scales: positions [m], speeds [m/s], angular speeds [rad/s], preview [m].
const POS_SCALE: f64 = 1.0;
const V_SCALE: f64 = 1.0;
const W_SCALE: f64 = 2.0;
const PREVIEW_SCALE: f64 = 2.0;

/// One closed loop. `reset` then `step` repeatedly.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Sim {
    cfg: SimConfig,
    periods: Periods,
    k0: Gains,
    scenario: Scenario,
    lp: Loop,
    y: [f64; N],
    /// Physics steps taken this episode.
    n: u64,
    /// Control steps taken this episode.
    ctrl: u64,
    k: Gains,
    nn: Option<NnTuner>,
    noise_rng: ChaCha8Rng,
    /// Measurement error (measured − true) on (x, y, θ, v, w), held over a physics step.
    meas_err: [f64; 5],
    /// The filtered measurements (x, y, θ, v, w) when the sensors filter.
    filtered: [f64; 5],
    /// The filter's per-step coefficients α, `None` without a filter.
    filter_alpha: Option<[f64; 5]>,
    exo: Exo,
    /// sin θ, cos θ of the current y[TH]: the reward's and the next step's first stage.
    trig: (f64, f64),
    out: LoopOutputs,
    last_action: [f64; 3],
    tau_agent: [f64; 2],
    /// Torque variation accumulated over the current control period (reward).
    tv_period: f64,
    /// The baselines' gains: `fixed_gains`, else K0.
    k_start: Gains,
    /// The current control period's sums for its diagnostic frame.
    period: PeriodAcc,
    /// The last `obs_history` diagnostic frames.
    history: History,
    fault_active: bool,
    diverged: bool,
    ready: bool,
    metrics: MetricsAcc,
}

impl Sim {
    /// A simulation with a validated configuration (not yet reset).
    pub fn new(cfg: SimConfig) -> Result<Sim> {
        let periods = cfg.periods()?;
        let scenario = Scenario::paper();
        let k0 = Gains::from_array(cfg.k0);
        let lp = Self::make_loop(&cfg, &scenario);
        Ok(Sim {
            cfg,
            periods,
            k0,
            scenario,
            lp,
            y: [0.0; N],
            n: 0,
            ctrl: 0,
            k: k0,
            nn: None,
            noise_rng: stream(0, STREAM_NOISE),
            meas_err: [0.0; 5],
            filtered: [0.0; 5],
            filter_alpha: None,
            exo: Exo::default(),
            trig: (0.0, 1.0),
            out: LoopOutputs::default(),
            last_action: [0.0; 3],
            tau_agent: [0.0; 2],
            tv_period: 0.0,
            k_start: cfg.fixed_gains.map_or(k0, Gains::from_array),
            period: PeriodAcc::default(),
            history: History::default(),
            fault_active: false,
            diverged: false,
            ready: false,
            metrics: MetricsAcc::default(),
        })
    }

    fn make_loop(cfg: &SimConfig, sc: &Scenario) -> Loop {
        let (gamma0, alpha0) = cfg.asmc.initial_estimates();
        Loop {
            plant: PlantConsts::new(&sc.params, cfg.u2_gain),
            inner: cfg.inner_controller,
            classical: cfg.classical(),
            asmc: cfg.asmc,
            bounds: cfg.asmc.bounds(),
            gamma0,
            alpha0,
            pid: cfg.pid,
            // f64::MAX, not infinity: the state must serialise to JSON (pickling).
            limit: sc.torque_limit.unwrap_or(f64::MAX),
            wheel_feedback: cfg.velocity_feedback == VelocityFeedback::Wheels
                && cfg.inner_controller != InnerController::Pid,
        }
    }

    pub fn config(&self) -> &SimConfig {
        &self.cfg
    }

    /// Starts an episode: the scenario is `source` drawn with `seed` (stream 0), the NN
    /// tuner's weights come from stream 1, sensor noise from stream 2.
    pub fn reset(
        &mut self,
        seed: u64,
        source: &ScenarioSource,
        init: Option<&InitialStateOverride>,
    ) -> Result<()> {
        let mut sc = source.draw(&mut stream(seed, STREAM_SCENARIO));
        if let Some(o) = init {
            o.apply(&mut sc.initial_state);
        }
        // A rejected reset leaves no usable episode behind.
        self.ready = false;
        sc.validate()?;
        self.scenario = sc;
        self.lp = Self::make_loop(&self.cfg, &sc);
        let (g0, a0) = self.cfg.asmc.initial_estimates();
        let s = &sc.initial_state;
        self.y = [0.0; N];
        self.y[X] = s.x;
        self.y[Y] = s.y;
        self.y[TH] = s.theta;
        self.y[V] = s.v;
        self.y[W] = s.w;
        self.y[GAM] = g0;
        self.y[ALP] = a0;
        self.n = 0;
        self.ctrl = 0;
        self.k = match self.cfg.gain_source {
            GainSource::Agent => self.k0,
            GainSource::Fixed | GainSource::NnTuner => self.k_start,
        };
        self.tv_period = 0.0;
        self.nn = match self.cfg.gain_source {
            GainSource::NnTuner if self.cfg.classical() => Some(NnTuner::new(
                &self.cfg.nn_tuner,
                &mut stream(seed, STREAM_NN),
            )),
            _ => None,
        };
        self.noise_rng = stream(seed, STREAM_NOISE);
        self.filter_alpha = match &self.scenario.sensor_noise {
            Some(SensorNoise {
                filter: Some(f), ..
            }) => Some(f.alphas(self.cfg.physics_dt)),
            _ => None,
        };
        self.measure(true);
        self.exo = exo_at(&self.scenario, 0.0);
        self.last_action = [0.0; 3];
        self.tau_agent = [0.0; 2];
        self.fault_active = false;
        self.diverged = false;
        self.metrics = MetricsAcc::default();
        // Outputs at t = 0 (for info and the first observation).
        let held = self.held();
        self.trig = math::sin_cos(self.y[TH]);
        self.out = self.lp.rhs(&self.exo, &self.y, self.trig, &held).1;
        self.sample_metrics();
        let pose = self.measured_pose();
        self.period = PeriodAcc::start(pose);
        self.history = History::filled(self.cfg.obs_history, self.frame(pose));
        self.ready = true;
        Ok(())
    }

    /// Draws this step's sensor noise and updates the measurement error (MODEL.md
    /// "Sensors"): raw = true + noise; through the low-pass filter if there is one
    /// (started at the first raw sample when `first`).
    #[inline]
    fn measure(&mut self, first: bool) {
        let Some(s) = &self.scenario.sensor_noise else {
            self.meas_err = [0.0; 5];
            return;
        };
        let mut noise = [0.0; 5];
        if !s.is_zero() {
            let sd = [
                s.position,
                s.position,
                s.heading,
                s.velocity,
                s.angular_velocity,
            ];
            for i in 0..5 {
                noise[i] = sd[i] * normal(&mut self.noise_rng);
            }
        }
        match self.filter_alpha {
            None => self.meas_err = noise,
            Some(alpha) => {
                // y[X..=W] are the five measured signals, in this order.
                for i in 0..5 {
                    let raw = self.y[i] + noise[i];
                    if first {
                        self.filtered[i] = raw;
                    } else {
                        self.filtered[i] += alpha[i] * (raw - self.filtered[i]);
                    }
                    self.meas_err[i] = self.filtered[i] - self.y[i];
                }
            }
        }
    }

    #[inline]
    fn held(&self) -> Held {
        Held {
            k: self.k,
            fault: FaultEffect::of(self.scenario.fault.as_ref(), self.fault_active),
            tau_agent: self.tau_agent,
            meas_err: self.meas_err,
            meas_err_trig: if self.meas_err[2] == 0.0 {
                (0.0, 1.0)
            } else {
                math::sin_cos(self.meas_err[2])
            },
        }
    }

    /// Current time [s].
    #[inline]
    pub fn time(&self) -> f64 {
        self.n as f64 * self.cfg.physics_dt
    }

    fn onset(&self) -> Option<f64> {
        self.scenario.fault.as_ref().map(|f| f.onset)
    }

    #[inline]
    fn sample_metrics(&mut self) {
        let r = &self.exo.r;
        let ex = r.x - self.y[X];
        let ey = r.y - self.y[Y];
        let the = crate::control::kinematic::wrap_angle(self.exo.heading.theta() - self.y[TH]);
        let onset = self.onset();
        self.metrics
            .sample(self.time(), ex, ey, the, onset, self.cfg.recovery_band);
    }

    /// Measured tracking error and pose (what the controllers see).
    #[inline]
    fn measured_error(&self) -> (TrackingError, [f64; 3]) {
        let pose = [
            self.y[X] + self.meas_err[0],
            self.y[Y] + self.meas_err[1],
            self.y[TH] + self.meas_err[2],
        ];
        (tracking_error(pose[0], pose[1], pose[2], &self.exo.r), pose)
    }

    /// One RK4 step. Returns false if the state went non-finite (then left unchanged).
    #[inline]
    fn physics_step(&mut self) -> bool {
        let dt = self.cfg.physics_dt;
        let t0 = self.time();
        self.fault_active = matches!(self.onset(), Some(t) if t0 >= t);
        if let Some(nn) = self.nn.as_mut() {
            if self.n.is_multiple_of(self.periods.per_nn as u64) {
                let pose = [
                    self.y[X] + self.meas_err[0],
                    self.y[Y] + self.meas_err[1],
                    self.y[TH] + self.meas_err[2],
                ];
                let e = tracking_error(pose[0], pose[1], pose[2], &self.exo.r);
                let (vc, wc) = command(&e, &self.exo.r, &self.k);
                self.k = nn.update(
                    &self.cfg.nn_tuner,
                    &self.k,
                    &self.k_start,
                    vc,
                    wc,
                    pose,
                    &e,
                    self.exo.r.v,
                );
            }
        }
        let t1 = (self.n + 1) as f64 * dt;
        let mut stages = StepRhs {
            lp: &self.lp,
            scenario: &self.scenario,
            held: self.held(),
            t_half: t0 + 0.5 * dt,
            t1,
            exo: [self.exo; 3],
            trig0: self.trig,
            out0: LoopOutputs::default(),
        };
        let y1 = rk4(&mut stages, t0, &self.y, dt);
        let out0 = stages.out0;
        let e1 = stages.exo[2];
        if !y1.iter().all(|v| v.is_finite()) {
            // The step is discarded: state, outputs and metrics stay at the last finite step.
            return false;
        }
        self.out = out0;
        self.tv_period += self.metrics.torque(out0.tau, dt, out0.saturated);
        self.y = y1;
        // Keep the estimates inside their projection bounds (MODEL.md §6).
        let b = &self.lp.bounds;
        self.y[GAM] = self.y[GAM].clamp(b.gamma[0], b.gamma[1]);
        self.y[ALP] = self.y[ALP].clamp(b.alpha[0], b.alpha[1]);
        self.n += 1;
        self.exo = e1;
        self.trig = math::sin_cos(self.y[TH]);
        self.measure(false);
        if self.n.is_multiple_of(self.periods.per_metric as u64) {
            self.sample_metrics();
        }
        true
    }

    /// Advances one control period under `action` (length [`SimConfig::action_dim`],
    /// finite; clipped into [−1, 1]).
    pub fn step(&mut self, action: &[f64]) -> Result<StepOut> {
        if !self.ready {
            return Err(DdmrError::NotReset);
        }
        let dim = self.cfg.action_dim();
        if action.len() != dim {
            return Err(DdmrError::InvalidAction(format!(
                "expected {dim} values for action_mode={:?}, got {}",
                self.cfg.action_mode,
                action.len()
            )));
        }
        if let Some(i) = action.iter().position(|a| !a.is_finite()) {
            return Err(DdmrError::InvalidAction(format!(
                "action[{i}] = {} is not finite",
                action[i]
            )));
        }
        let mut a = [0.0; 3];
        for i in 0..dim {
            a[i] = action[i].clamp(-1.0, 1.0);
        }
        let rw = self.cfg.reward;
        let mut terms = RewardTerms::default();
        if self.cfg.gain_source == GainSource::Agent {
            match self.cfg.action_mode {
                ActionMode::Gains => self.k = Gains::from_action(&self.k0, a),
                ActionMode::Torques => {
                    self.tau_agent = [a[0] * self.cfg.max_torque, a[1] * self.cfg.max_torque]
                }
            }
            let mut d2 = 0.0;
            for i in 0..dim {
                let d = a[i] - self.last_action[i];
                d2 += d * d;
            }
            terms.smoothness = -rw.w_delta * d2;
            self.last_action = a;
        }
        let (mut sp, mut sh, mut st) = (0.0, 0.0, 0.0);
        self.tv_period = 0.0;
        let mut steps = 0usize;
        let mut diverged = false;
        let inv_tau2 = 1.0 / (2.0 * rw.tau_ref * rw.tau_ref);
        for _ in 0..self.periods.per_control {
            if !self.physics_step() {
                diverged = true;
                break;
            }
            steps += 1;
            if !self.history.is_empty() {
                self.period.add(
                    self.out.tau_cmd,
                    self.y[V] + self.meas_err[3],
                    self.y[W] + self.meas_err[4],
                );
            }
            let r = &self.exo.r;
            let ex = r.x - self.y[X];
            let ey = r.y - self.y[Y];
            let pos2 = ex * ex + ey * ey;
            // cos θ_e = cos(θ_r − θ) by the angle-difference identity.
            let (s, c) = self.trig;
            sp += pos2;
            sh += 1.0 - (r.cos_theta * c + r.sin_theta * s);
            st +=
                (self.out.tau[0] * self.out.tau[0] + self.out.tau[1] * self.out.tau[1]) * inv_tau2;
            if pos2 > self.cfg.divergence_bound * self.cfg.divergence_bound {
                diverged = true;
                break;
            }
        }
        self.ctrl += 1;
        if steps > 0 {
            let n = steps as f64;
            terms.position = -sp / n;
            terms.heading = -rw.w_theta * sh / n;
            terms.torque = -rw.w_tau * st / n;
            terms.torque_rate =
                -rw.w_rate * self.tv_period / (rw.tau_ref * self.cfg.control_period);
        }
        if diverged {
            self.diverged = true;
            let remaining = self.periods.control_steps.saturating_sub(self.ctrl) as f64;
            let bound = self.cfg.divergence_bound;
            terms.divergence = -remaining * (bound * bound + 2.0 * rw.w_theta);
        }
        if !self.history.is_empty() {
            let pose = self.measured_pose();
            let f = self.frame(pose);
            self.history.push(f);
            self.period = PeriodAcc::start(pose);
        }
        let reward = terms.total();
        self.metrics.ret += reward;
        Ok(StepOut {
            reward,
            terms,
            terminated: diverged,
            truncated: !diverged && self.ctrl >= self.periods.control_steps,
        })
    }

    /// Runs a whole episode from the current state with a constant action and returns
    /// its metrics (the baselines' use: the action is ignored unless gain_source = agent).
    pub fn run_episode(&mut self, action: &[f64]) -> Result<EpisodeMetrics> {
        loop {
            let o = self.step(action)?;
            if o.terminated || o.truncated {
                return Ok(self.metrics());
            }
        }
    }

    /// Metrics of the episode so far.
    pub fn metrics(&self) -> EpisodeMetrics {
        self.metrics.finish(
            self.time(),
            self.onset().filter(|t| *t <= self.time()),
            self.diverged,
        )
    }

    /// Length of the base observation (before the history and the fault channel).
    fn base_dim(&self) -> usize {
        match self.cfg.action_mode {
            ActionMode::Gains => OBS_NAMES_GAINS.len(),
            ActionMode::Torques => OBS_NAMES_TORQUES.len(),
        }
    }

    pub fn observation_dim(&self) -> usize {
        self.base_dim()
            + self.cfg.obs_history * FRAME_LEN
            + if self.cfg.observe_fault {
                FAULT_NAMES.len()
            } else {
                0
            }
    }

    pub fn observation_names(&self) -> Vec<String> {
        let base: &[&str] = match self.cfg.action_mode {
            ActionMode::Gains => &OBS_NAMES_GAINS,
            ActionMode::Torques => &OBS_NAMES_TORQUES,
        };
        let mut names: Vec<String> = base.iter().map(|s| s.to_string()).collect();
        names.extend(history_names(self.cfg.obs_history));
        if self.cfg.observe_fault {
            names.extend(FAULT_NAMES.iter().map(|s| s.to_string()));
        }
        names
    }

    /// Measured pose (x, y, θ): the truth plus the held measurement error.
    fn measured_pose(&self) -> [f64; 3] {
        [
            self.y[X] + self.meas_err[0],
            self.y[Y] + self.meas_err[1],
            self.y[TH] + self.meas_err[2],
        ]
    }

    /// The diagnostic frame now, closing the current period at the measured `pose`.
    fn frame(&self, pose: [f64; 3]) -> Frame {
        let e = tracking_error(pose[0], pose[1], pose[2], &self.exo.r);
        let vm = self.y[V] + self.meas_err[3];
        let wm = self.y[W] + self.meas_err[4];
        let k = if self.lp.classical { self.k } else { self.k0 };
        let (vc, wc) = command(&e, &self.exo.r, &k);
        let p = self
            .period
            .finish(pose, self.cfg.control_period, self.cfg.max_torque);
        let mut f = [0.0; FRAME_LEN];
        f[0] = e.xe / POS_SCALE;
        f[1] = e.ye / POS_SCALE;
        f[2] = e.sin_the;
        f[3] = (vc - vm) / V_SCALE;
        f[4] = (wc - wm) / W_SCALE;
        if self.period.steps == 0 {
            // The episode's first frame: the torques of t = 0, no motion yet.
            f[5] = self.out.tau_cmd[0] / self.cfg.max_torque;
            f[6] = self.out.tau_cmd[1] / self.cfg.max_torque;
        } else {
            f[5..9].copy_from_slice(&p);
        }
        f
    }

    /// Writes the observation (layout [`OBS_NAMES_GAINS`] / [`OBS_NAMES_TORQUES`]) into
    /// `out`, which must have length [`Sim::observation_dim`].
    pub fn observe(&self, out: &mut [f32]) {
        let (e, pose) = self.measured_error();
        let r = &self.exo.r;
        let vm = self.y[V] + self.meas_err[3];
        let wm = self.y[W] + self.meas_err[4];
        let k = if self.lp.classical { self.k } else { self.k0 };
        let (vc, wc) = command(&e, r, &k);
        let mut o = [0.0f64; 20];
        o[0] = e.xe / POS_SCALE;
        o[1] = e.ye / POS_SCALE;
        o[2] = e.sin_the;
        o[3] = e.cos_the;
        o[4] = vm / V_SCALE;
        o[5] = wm / W_SCALE;
        o[6] = r.v / V_SCALE;
        o[7] = r.w / W_SCALE;
        o[8] = (vc - vm) / V_SCALE;
        o[9] = (wc - wm) / W_SCALE;
        let mut j;
        match self.cfg.action_mode {
            ActionMode::Gains => {
                let a = self.k.to_action(&self.k0);
                o[10..13].copy_from_slice(&a);
                j = 13;
            }
            ActionMode::Torques => {
                // Commanded (after the limit), never the applied torques: those would
                // reveal a torque fault the robot cannot measure.
                o[10] = self.out.tau_cmd[0] / self.cfg.max_torque;
                o[11] = self.out.tau_cmd[1] / self.cfg.max_torque;
                j = 12;
            }
        }
        let t = self.time();
        for tau in PREVIEW {
            // Only the position is needed: θ_r stays deferred.
            let p = self.scenario.reference.eval_deferred(t + tau).0;
            let dx = p.x - pose[0];
            let dy = p.y - pose[1];
            o[j] = (e.c * dx + e.s * dy) / PREVIEW_SCALE;
            o[j + 1] = (-e.s * dx + e.c * dy) / PREVIEW_SCALE;
            j += 2;
        }
        o[j] = t / self.cfg.episode_seconds;
        j += 1;
        debug_assert_eq!(j, self.base_dim());
        debug_assert_eq!(out.len(), self.observation_dim());
        let mut k = j;
        for h in 0..self.history.len() {
            for v in self.history.ago(h) {
                out[k] = (*v as f32).clamp(-OBS_CLIP, OBS_CLIP);
                k += 1;
            }
        }
        if self.cfg.observe_fault {
            let [kr, kl] = self
                .scenario
                .fault
                .as_ref()
                .map_or([1.0, 1.0], Fault::effectiveness);
            out[k] = kr as f32;
            out[k + 1] = kl as f32;
            out[k + 2] = self.fault_active as u8 as f32;
        }
        for i in 0..j {
            out[i] = (o[i] as f32).clamp(-OBS_CLIP, OBS_CLIP);
        }
    }

    // --- read access for info dicts, metrics and tests -------------------------------

    pub fn scenario(&self) -> &Scenario {
        &self.scenario
    }
    /// The full continuous state (indices X, Y, TH, V, W, IEV, IEW, GAM, ALP, XF1, XF2).
    pub fn state(&self) -> &[f64; N] {
        &self.y
    }
    pub fn pose(&self) -> [f64; 3] {
        [self.y[X], self.y[Y], self.y[TH]]
    }
    pub fn velocity(&self) -> [f64; 2] {
        [self.y[V], self.y[W]]
    }
    pub fn reference_point(&self) -> RefPoint {
        RefPoint {
            theta: self.exo.heading.theta(),
            ..self.exo.r
        }
    }
    pub fn reference(&self) -> &Reference {
        &self.scenario.reference
    }
    /// True (noise-free) tracking error (x_e, y_e, θ_e) of eq. 45.
    pub fn errors(&self) -> [f64; 3] {
        let e = tracking_error(self.y[X], self.y[Y], self.y[TH], &self.exo.r);
        [e.xe, e.ye, e.the()]
    }
    pub fn gains(&self) -> Gains {
        self.k
    }
    /// Applied wheel torques at the start of the last physics step.
    pub fn torques(&self) -> [f64; 2] {
        self.out.tau
    }
    pub fn outputs(&self) -> LoopOutputs {
        self.out
    }
    /// What the sensors report minus the truth on (x, y, θ, v, w), held over the
    /// current physics step: the noise sample, or the filtered measurement's offset.
    pub fn measurement_error(&self) -> [f64; 5] {
        self.meas_err
    }
    pub fn fault_active(&self) -> bool {
        self.fault_active
    }
    pub fn diverged(&self) -> bool {
        self.diverged
    }
    pub fn control_steps_taken(&self) -> u64 {
        self.ctrl
    }
    pub fn control_steps_per_episode(&self) -> u64 {
        self.periods.control_steps
    }
    pub fn physics_steps_per_control(&self) -> usize {
        self.periods.per_control
    }
    /// The whole simulation state as JSON (bitwise round trip): pickling.
    pub fn to_json(&self) -> String {
        serde_json::to_string(self).expect("a Sim always serialises")
    }

    /// Restores a simulation saved by [`Sim::to_json`].
    pub fn from_json(s: &str) -> Result<Sim> {
        serde_json::from_str(s)
            .map_err(|e| DdmrError::InvalidScenario(format!("bad saved state: {e}")))
    }

    /// Kinetic energy ½ m0 v² + ½ I0 w² of the true robot.
    pub fn kinetic_energy(&self) -> f64 {
        crate::plant::kinetic_energy(&self.lp.plant, self.y[V], self.y[W])
    }
}
