//! One closed loop (docs/model.md, docs/env.md): plant + faults + disturbances + the paper's
//! control stack, stepped at the agent's control period with RK4 underneath.
//!
//! - `config`: the configuration ([`SimConfig`]) and the step counts it implies;
//! - `closed_loop`: the continuous state (indices [`X`] … [`N`]) and the loop's
//!   right-hand side;
//! - `sensors`: what the controllers measure;
//! - `reward`: the reward terms and their sums over a control period;
//! - `observation`: the agent's observation;
//! - `lanes`: a control period's physics steps, for one robot or four in SIMD lanes;
//! - here: [`Sim`], the episode (what `reset` fixes) and the state that steps.
//!
//! The hot path (`lanes::control_period`) allocates nothing and dispatches on plain enums.

mod closed_loop;
mod config;
mod exo_table;
mod lanes;
mod observation;
mod reward;
mod sensors;

use std::sync::LazyLock;

use serde::{Deserialize, Serialize};

pub use closed_loop::{LoopOutputs, ALP, GAM, IEV, IEW, N, TH, V, W, X, XF1, XF2, Y};
pub use config::{ActionMode, GainSource, RewardConfig, RewardMode, SimConfig};
pub use observation::{OBS_CLIP, OBS_NAMES_GAINS, OBS_NAMES_TORQUES, PREVIEW};
pub use reward::{RewardTerms, StepOut};

use crate::control::kinematic::{tracking_error, Gains};
use crate::control::nn_tuner::NnTuner;
use crate::diagnostics::{History, PeriodAcc};
use crate::disturbance::SensorNoise;
use crate::elementary::Elementary;
use crate::error::{DdmrError, Result};
use crate::fault::FaultEffect;
use crate::metrics::{EpisodeMetrics, MetricsAcc};
use crate::plant::PlantConsts;
use crate::reference::{RefPoint, Reference};
use crate::rng::{stream, STREAM_NN, STREAM_SCENARIO};
use crate::scenario::{InitialStateOverride, Scenario, ScenarioSource};
use crate::simd::MAX_LANES;
use closed_loop::{Exogenous, ExogenousParams, LoopConstants, StepInputs};
use config::Periods;
pub use exo_table::ExoTable;
pub use lanes::kernel_target;
use lanes::{Lane, LaneEnd};
use reward::RewardAcc;
use sensors::{SensorModel, Sensors};

/// How many groups [`Sim::kernel_group`] tells apart (the kinds of reference formula).
pub const KERNEL_GROUPS: usize = 6;

/// What the accessors read before the first reset: the paper's scenario.
static NO_EPISODE_SCENARIO: LazyLock<Scenario> = LazyLock::new(Scenario::paper);

/// What `reset` fixes for one episode.
#[derive(Debug, Clone, Serialize, Deserialize)]
struct Episode {
    /// The drawn (and validated) scenario.
    scenario: Scenario,
    /// The closed loop's constants under this scenario (rebuilt from the config and the
    /// scenario on restore).
    #[serde(skip)]
    closed_loop: LoopConstants,
    /// The sensor filter's per-step coefficients α, `None` without a filter.
    filter_alpha: Option<[f64; 5]>,
    /// What the exogenous signals are made of (rebuilt from the scenario on restore).
    #[serde(skip)]
    exo_params: ExogenousParams,
}

impl Episode {
    fn new(cfg: &SimConfig, scenario: Scenario) -> Episode {
        Episode {
            closed_loop: LoopConstants::new(cfg, &scenario),
            filter_alpha: match &scenario.sensor_noise {
                Some(SensorNoise {
                    filter: Some(f), ..
                }) => Some(f.alphas(cfg.physics_dt)),
                _ => None,
            },
            exo_params: ExogenousParams::new(&scenario),
            scenario,
        }
    }

    /// The sensors of this episode.
    #[inline]
    fn sensor_model(&self) -> SensorModel<f64> {
        SensorModel::new(
            self.scenario.sensor_noise.as_ref(),
            self.filter_alpha.as_ref(),
        )
    }

    /// The fault's onset [s], `None` without a fault.
    #[inline]
    fn onset(&self) -> Option<f64> {
        self.scenario.fault.as_ref().map(|f| f.onset)
    }
}

/// What changes as the loop runs: the continuous state and everything else stepped
/// with it.
#[derive(Debug, Clone, Serialize, Deserialize)]
struct Run {
    /// The continuous state (indices [`X`] … [`XF2`]).
    state: [f64; N],
    /// Physics steps taken this episode.
    physics_steps: u64,
    /// Control steps taken this episode.
    control_steps: u64,
    /// The kinematic gains in use.
    gains: Gains,
    /// The NN gain tuner (gain_source = nn_tuner with a classical loop).
    nn_tuner: Option<NnTuner>,
    sensors: Sensors,
    /// The exogenous signals at the current time (a function of the scenario and the
    /// time: recomputed on restore).
    #[serde(skip)]
    exo_now: Exogenous,
    /// sin θ, cos θ of the current state[TH]: the reward's and the next step's first
    /// stage (recomputed on restore).
    #[serde(skip)]
    trig: (f64, f64),
    /// The loop's algebraic outputs at the start of the last physics step.
    outputs: LoopOutputs,
    /// The last clipped action (zero-padded to 3).
    last_action: [f64; 3],
    /// The agent's torques (torques mode).
    tau_agent: [f64; 2],
    /// The current control period's sums for its diagnostic frame.
    period: PeriodAcc,
    /// The last `obs_history` diagnostic frames.
    history: History,
    fault_active: bool,
    diverged: bool,
    metrics: MetricsAcc,
    /// The score's terms (position, chattering, effort, divergence) after the last step
    /// over the full episode's duration: the score reward's previous value.
    #[serde(default)]
    score_parts: [f64; 4],
}

impl Run {
    /// The state of a Sim that has never been reset: at rest at the origin, gains K0.
    fn idle(k0: Gains) -> Run {
        Run {
            state: [0.0; N],
            physics_steps: 0,
            control_steps: 0,
            gains: k0,
            nn_tuner: None,
            sensors: Sensors::new(0),
            exo_now: Exogenous::default(),
            trig: (0.0, 1.0),
            outputs: LoopOutputs::default(),
            last_action: [0.0; 3],
            tau_agent: [0.0; 2],
            period: PeriodAcc::default(),
            history: History::default(),
            fault_active: false,
            diverged: false,
            metrics: MetricsAcc::default(),
            score_parts: [0.0; 4],
        }
    }

    /// The start of episode `ep` with `seed` (the NN tuner's weights from stream 1,
    /// sensor noise from stream 2), its outputs at t = 0 and the first metric sample;
    /// the diagnostic period and history are the caller's.
    fn start(cfg: &SimConfig, k0: Gains, k_start: Gains, ep: &Episode, seed: u64) -> Run {
        let (g0, a0) = cfg.asmc.initial_estimates();
        let s = &ep.scenario.initial_state;
        let mut state = [0.0; N];
        state[X] = s.x;
        state[Y] = s.y;
        state[TH] = s.theta;
        state[V] = s.v;
        state[W] = s.w;
        state[GAM] = g0;
        state[ALP] = a0;
        let mut run = Run {
            state,
            gains: match cfg.gain_source {
                GainSource::Agent => k0,
                GainSource::Fixed | GainSource::NnTuner => k_start,
            },
            nn_tuner: match cfg.gain_source {
                GainSource::NnTuner if cfg.classical() => {
                    Some(NnTuner::new(&cfg.nn_tuner, &mut stream(seed, STREAM_NN)))
                }
                _ => None,
            },
            sensors: Sensors::new(seed),
            exo_now: ep.exo_params.at(0.0),
            // Everything else starts as in a Sim that was never reset.
            ..Run::idle(k0)
        };
        // The first measurement starts the sensors' filter.
        let noise = run.sensors.draw(ep.scenario.sensor_noise.as_ref());
        let mut filtered = run.sensors.filtered();
        let error = ep
            .sensor_model()
            .measure(&noise, &run.state, &mut filtered, true);
        run.sensors.set(error, filtered);
        // Outputs at t = 0 (for info and the first observation).
        let held = StepInputs::new(
            run.gains,
            FaultEffect::HEALTHY,
            run.tau_agent,
            run.sensors.error,
        );
        run.trig = Elementary::sin_cos(run.state[TH]);
        run.outputs = ep
            .closed_loop
            .rhs(
                &ep.closed_loop.lanes(),
                &run.exo_now,
                &run.state,
                run.trig,
                &held,
            )
            .1;
        run.sample_metrics(cfg, ep.onset());
        run.score_parts = run
            .metrics
            .score_parts(cfg.episode_seconds, 0.0, 0.0, false);
        run
    }

    /// Current time [s].
    #[inline]
    fn time(&self, physics_dt: f64) -> f64 {
        self.physics_steps as f64 * physics_dt
    }

    #[inline]
    fn sample_metrics(&mut self, cfg: &SimConfig, onset: Option<f64>) {
        let r = &self.exo_now.r;
        let ex = r.x - self.state[X];
        let ey = r.y - self.state[Y];
        let the =
            crate::control::kinematic::wrap_angle(self.exo_now.heading.theta() - self.state[TH]);
        let t = self.time(cfg.physics_dt);
        self.metrics
            .sample(t, ex, ey, the, onset, cfg.recovery_band);
    }
}

/// One closed loop. `reset` then `step` repeatedly.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Sim {
    cfg: SimConfig,
    periods: Periods,
    /// Nominal gains K0: a = 0 of the gains action.
    k0: Gains,
    /// The baselines' gains: `fixed_gains`, else K0.
    k_start: Gains,
    /// The current episode; `None` before the first reset and after a rejected one.
    episode: Option<Episode>,
    run: Run,
}

impl Sim {
    /// A simulation with a validated configuration (not yet reset).
    pub fn new(cfg: SimConfig) -> Result<Sim> {
        let periods = cfg.periods()?;
        let k0 = Gains::from_array(cfg.k0);
        Ok(Sim {
            cfg,
            periods,
            k0,
            k_start: cfg.fixed_gains.map_or(k0, Gains::from_array),
            episode: None,
            run: Run::idle(k0),
        })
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
        self.episode = None;
        sc.validate()?;
        let ep = Episode::new(&self.cfg, sc);
        self.run = Run::start(&self.cfg, self.k0, self.k_start, &ep, seed);
        self.episode = Some(ep);
        let pose = self.measured_pose();
        self.run.period = PeriodAcc::start(pose);
        self.run.history = History::filled(self.cfg.obs_history, self.frame(pose));
        Ok(())
    }

    /// Advances one control period under `action` (length [`SimConfig::action_dim`],
    /// finite; clipped into [−1, 1]).
    pub fn step(&mut self, action: &[f64]) -> Result<StepOut> {
        let acc = self.begin_step(action)?;
        let Sim {
            cfg,
            periods,
            k_start,
            episode,
            run,
            ..
        } = self;
        let ep = episode.as_ref().ok_or(DdmrError::NotReset)?;
        let [end, ..] = lanes::control_period_x1(cfg, periods, k_start, &mut [Lane { ep, run }]);
        Ok(self.finish_step(acc, end.expect("one robot, one end")))
    }

    /// One control period of four simulations with the same configuration in SIMD
    /// lanes (the batch's kernel): the same numbers as four [`Sim::step`]s. `table`
    /// carries the exogenous signals from one call to the next ([`ExoTable`]): a caller
    /// stepping many groups of robots on one scenario passes the same table to each.
    pub fn step4(
        sims: [&mut Sim; 4],
        actions: [&[f64]; 4],
        table: &mut ExoTable,
    ) -> Result<[StepOut; 4]> {
        Sim::step_lanes(sims, actions, |cfg, periods, k_start, lanes| {
            lanes::control_period_x4(cfg, periods, k_start, lanes, Some(table))
        })
    }

    fn step_lanes<const L: usize>(
        mut sims: [&mut Sim; L],
        actions: [&[f64]; L],
        kernel: impl FnOnce(
            &SimConfig,
            &Periods,
            &Gains,
            &mut [Lane<'_>; L],
        ) -> [Option<LaneEnd>; MAX_LANES],
    ) -> Result<[StepOut; L]> {
        let mut acc = [None; L];
        for i in 0..L {
            acc[i] = Some(sims[i].begin_step(actions[i])?);
        }
        let (cfg, periods, k_start) = (sims[0].cfg, sims[0].periods, sims[0].k_start);
        if sims.iter().any(|s| s.cfg != cfg) {
            return Err(DdmrError::argument(
                "sims",
                "the simulations stepped together must share one configuration",
            ));
        }
        let ends = {
            let mut it = sims.iter_mut().map(|s| {
                let Sim { episode, run, .. } = &mut **s;
                Lane {
                    ep: episode.as_ref().expect("begin_step checked the reset"),
                    run,
                }
            });
            let mut ls: [Lane<'_>; L] = std::array::from_fn(|_| it.next().expect("L sims"));
            kernel(&cfg, &periods, &k_start, &mut ls)
        };
        let mut i = 0;
        Ok(sims.map(|s| {
            let out = s.finish_step(acc[i].expect("begun"), ends[i].expect("one end per robot"));
            i += 1;
            out
        }))
    }

    /// The action's part of a step: checked, clipped into [−1, 1] and applied (gains or
    /// torques, when the agent acts), and the smoothness term.
    fn begin_step(&mut self, action: &[f64]) -> Result<RewardAcc> {
        let Sim {
            cfg,
            k0,
            episode,
            run,
            ..
        } = self;
        if episode.is_none() {
            return Err(DdmrError::NotReset);
        }
        let a = clip_action(cfg, action)?;
        let mut acc = RewardAcc::new(cfg.reward);
        if cfg.gain_source == GainSource::Agent {
            match cfg.action_mode {
                ActionMode::Gains => run.gains = Gains::from_action(k0, a),
                ActionMode::Torques => {
                    run.tau_agent = [a[0] * cfg.max_torque, a[1] * cfg.max_torque]
                }
            }
            acc.action_change(&a, &run.last_action, cfg.action_dim());
            run.last_action = a;
        }
        Ok(acc)
    }

    /// The end of a step after its physics steps `end`: the reward, the terminal
    /// penalty, truncation and the diagnostic history.
    fn finish_step(&mut self, mut acc: RewardAcc, end: LaneEnd) -> StepOut {
        acc.sums = end.sums;
        let diverged = end.diverged;
        let (cfg, periods) = (&self.cfg, &self.periods);
        let run = &mut self.run;
        run.control_steps += 1;
        let mut terms = acc.terms(cfg.control_period);
        if diverged {
            run.diverged = true;
            let remaining = periods.control_steps.saturating_sub(run.control_steps);
            terms.divergence = acc.divergence(remaining, cfg.divergence_bound);
        }
        let truncated = !diverged && run.control_steps >= periods.control_steps;
        if !self.run.history.is_empty() {
            let pose = self.measured_pose();
            let f = self.frame(pose);
            self.run.history.push(f);
            self.run.period = PeriodAcc::start(pose);
        }
        if self.cfg.reward_mode == RewardMode::Score {
            // The episode's own score at its end (duration = the time run), else the
            // score so far over the whole episode's duration: the increments telescope
            // to the final score minus the reset state's.
            let end = diverged || truncated;
            let duration = if end {
                self.run.time(self.cfg.physics_dt)
            } else {
                self.cfg.episode_seconds
            };
            let now = self
                .run
                .metrics
                .score_parts(duration, 0.0, 0.0, self.run.diverged);
            let d = |k: usize| -(now[k] - self.run.score_parts[k]);
            terms = RewardTerms {
                position: d(0),
                torque_rate: d(1),
                torque: d(2),
                divergence: d(3),
                ..RewardTerms::default()
            };
            self.run.score_parts = now;
        }
        let total = terms.total();
        self.run.metrics.ret += total;
        StepOut {
            reward: total,
            terms,
            terminated: diverged,
            truncated,
        }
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
        let t = self.time();
        let onset = self.scenario().fault.as_ref().map(|f| f.onset);
        self.run
            .metrics
            .finish(t, onset.filter(|o| *o <= t), self.run.diverged)
    }

    // --- read access for info dicts, metrics and tests -------------------------------

    /// Current time \[s\].
    #[inline]
    pub fn time(&self) -> f64 {
        self.run.time(self.cfg.physics_dt)
    }

    /// Which group of the batch kernel this Sim's episode steps in (`< KERNEL_GROUPS`):
    /// robots of one group evaluate their reference with the same formula, so four of
    /// them fill one SIMD vector.
    pub fn kernel_group(&self) -> usize {
        match &self.episode {
            Some(ep) => ep.exo_params.kind() as usize,
            None => 0,
        }
    }

    /// The episode's scenario (before the first reset: the paper's).
    pub fn scenario(&self) -> &Scenario {
        match &self.episode {
            Some(ep) => &ep.scenario,
            None => &NO_EPISODE_SCENARIO,
        }
    }
    /// The full continuous state (indices X, Y, TH, V, W, IEV, IEW, GAM, ALP, XF1, XF2).
    pub fn state(&self) -> &[f64; N] {
        &self.run.state
    }
    pub fn pose(&self) -> [f64; 3] {
        let y = &self.run.state;
        [y[X], y[Y], y[TH]]
    }
    pub fn velocity(&self) -> [f64; 2] {
        let y = &self.run.state;
        [y[V], y[W]]
    }
    pub fn reference_point(&self) -> RefPoint {
        let exo = &self.run.exo_now;
        RefPoint {
            theta: exo.heading.theta(),
            ..exo.r
        }
    }
    pub fn reference(&self) -> &Reference {
        &self.scenario().reference
    }
    /// True (noise-free) tracking error (x_e, y_e, θ_e) of eq. 45.
    pub fn errors(&self) -> [f64; 3] {
        let y = &self.run.state;
        let e = tracking_error(y[X], y[Y], y[TH], &self.run.exo_now.r);
        [e.xe, e.ye, e.the()]
    }
    pub fn gains(&self) -> Gains {
        self.run.gains
    }
    /// Applied wheel torques at the start of the last physics step.
    pub fn torques(&self) -> [f64; 2] {
        self.run.outputs.tau
    }
    /// What the sensors report minus the truth on (x, y, θ, v, w), held over the
    /// current physics step: the noise sample, or the filtered measurement's offset.
    pub fn measurement_error(&self) -> [f64; 5] {
        self.run.sensors.error
    }
    pub fn fault_active(&self) -> bool {
        self.run.fault_active
    }
    pub fn diverged(&self) -> bool {
        self.run.diverged
    }
    pub fn control_steps_taken(&self) -> u64 {
        self.run.control_steps
    }
    pub fn control_steps_per_episode(&self) -> u64 {
        self.periods.control_steps
    }
    /// Physics steps per control step (control_period / physics_dt).
    pub fn physics_steps_per_control(&self) -> usize {
        self.periods.per_control
    }
    /// The whole simulation state as JSON (bitwise round trip): pickling.
    pub fn to_json(&self) -> String {
        serde_json::to_string(self).expect("a Sim always serialises")
    }

    /// Restores a simulation saved by [`Sim::to_json`].
    pub fn from_json(s: &str) -> Result<Sim> {
        Sim::from_value(
            serde_json::from_str(s).map_err(|e| DdmrError::InvalidState(format!("sim: {e}")))?,
        )
    }

    /// Restores a simulation from its JSON value, checking what a reset would have: the
    /// config, the episode's scenario and a finite state.
    pub fn from_value(v: serde_json::Value) -> Result<Sim> {
        let mut sim: Sim =
            serde_json::from_value(v).map_err(|e| DdmrError::InvalidState(format!("sim: {e}")))?;
        sim.after_restore()?;
        Ok(sim)
    }

    /// Checks a deserialised simulation as a reset would have (the config, the episode's
    /// scenario, a finite state) and recomputes what its saved state leaves out.
    pub(crate) fn after_restore(&mut self) -> Result<()> {
        let bad = |what: &str, e: DdmrError| DdmrError::InvalidState(format!("{what}: {e}"));
        self.periods = self.cfg.periods().map_err(|e| bad("config", e))?;
        if let Some(ep) = &self.episode {
            ep.scenario.validate().map_err(|e| bad("scenario", e))?;
        }
        self.restore_derived();
        if !self.run.state.iter().all(|x| x.is_finite()) {
            return Err(DdmrError::InvalidState(
                "sim: the state is not finite".into(),
            ));
        }
        Ok(())
    }

    /// Recomputes what a saved state leaves out because it follows from the rest: the
    /// loop's constants, the exogenous signals' parameters and values now, and sin, cos θ.
    fn restore_derived(&mut self) {
        if let Some(ep) = &mut self.episode {
            ep.closed_loop = LoopConstants::new(&self.cfg, &ep.scenario);
            ep.exo_params = ExogenousParams::new(&ep.scenario);
            self.run.exo_now = ep.exo_params.at(self.run.time(self.cfg.physics_dt));
        }
        self.run.trig = Elementary::sin_cos(self.run.state[TH]);
    }

    // --- what the planners (crate::plan) read and build ------------------------------

    /// The episode score ([`crate::metrics::score`]) projected to the end of the episode
    /// from what has run so far: the position error's squares summed so far plus
    /// `tail_samples` more samples at the current position error, the chattering and
    /// effort so far, all over the episode's full duration, and the divergence term.
    /// Every rollout forked from one state shares its past, so comparing this number
    /// between rollouts compares what they add; the tail is the planners' terminal cost.
    pub fn projected_score(&self, tail_samples: f64) -> f64 {
        let [xe, ye, _] = self.errors();
        let duration = self.periods.control_steps as f64 * self.cfg.control_period;
        self.run.metrics.projected_score(
            duration,
            tail_samples,
            xe * xe + ye * ye,
            self.run.diverged,
        )
    }

    /// Metric samples per control step (the planners' terminal cost counts in these).
    pub fn metric_samples_per_control(&self) -> f64 {
        (self.periods.per_control as f64) / (self.periods.per_metric as f64)
    }

    /// Control steps left in the episode.
    pub fn remaining_control_steps(&self) -> u64 {
        self.periods
            .control_steps
            .saturating_sub(self.run.control_steps)
    }

    /// The commanded wheel torques (clipped to the torque limit) at the start of the
    /// last physics step: what a torques-mode action would have to command to apply them.
    pub fn commanded_torques(&self) -> [f64; 2] {
        self.run.outputs.tau_cmd
    }

    /// A copy of this simulation whose world is what a practitioner models: the
    /// nominal robot (Table 1 parameters), no fault, no disturbance, exact sensors, the
    /// same reference, torque limit and controller state (integrators, adaptive
    /// estimates, gains), and as its plant state the *measured* pose and velocities
    /// (truth plus the sensors' current error: the filtered measurement when the
    /// scenario filters). The fair MPPI plans on it (docs/env.md "Planners").
    pub fn nominal_model(&self) -> Result<Sim> {
        let ep = self.episode.as_ref().ok_or(DdmrError::NotReset)?;
        let sc = Scenario {
            params: crate::params::RobotParams::default(),
            fault: None,
            disturbance: None,
            sensor_noise: None,
            ..ep.scenario
        };
        let mut m = self.clone();
        let err = m.run.sensors.error;
        for (k, e) in [X, Y, TH, V, W].into_iter().zip(err) {
            m.run.state[k] += e;
        }
        m.run.sensors.set([0.0; 5], m.run.sensors.filtered());
        m.run.fault_active = false;
        m.episode = Some(Episode::new(&m.cfg, sc));
        m.restore_derived();
        Ok(m)
    }

    /// A copy of this simulation run by the classical stack instead of the agent:
    /// `gain_source = fixed` with `gains`, gains mode, one physics step per control step
    /// (so that its commanded torques can be read at every physics step); the same
    /// world, plant state and random streams. In torques mode the velocity loop's own
    /// states (integrators, adaptive estimates) start from their initial values, since
    /// a torques-mode loop does not run them.
    pub fn classical_twin(&self, gains: [f64; 3]) -> Result<Sim> {
        let ep = self.episode.as_ref().ok_or(DdmrError::NotReset)?;
        let cfg = SimConfig {
            action_mode: ActionMode::Gains,
            gain_source: GainSource::Fixed,
            fixed_gains: Some(gains),
            control_period: self.cfg.physics_dt,
            obs_history: 0,
            observe_fault: false,
            ..self.cfg
        };
        let periods = cfg.periods()?;
        let per = self.periods.per_control as u64;
        let mut run = self.run.clone();
        run.control_steps = self.run.control_steps * per;
        run.gains = Gains::from_array(gains);
        run.history = History::default();
        if !self.cfg.classical() {
            let (g0, a0) = cfg.asmc.initial_estimates();
            run.state[GAM] = g0;
            run.state[ALP] = a0;
            for k in [IEV, IEW, XF1, XF2] {
                run.state[k] = 0.0;
            }
        }
        let mut twin = Sim {
            cfg,
            periods,
            k0: self.k0,
            k_start: Gains::from_array(gains),
            episode: Some(Episode::new(&cfg, ep.scenario)),
            run,
        };
        twin.restore_derived();
        Ok(twin)
    }

    /// Kinetic energy ½ m0 v² + ½ I0 w² of the true robot.
    pub fn kinetic_energy(&self) -> f64 {
        let y = &self.run.state;
        match &self.episode {
            Some(ep) => crate::plant::kinetic_energy(&ep.closed_loop.plant, y[V], y[W]),
            None => {
                let plant = PlantConsts::new(&self.scenario().params, self.cfg.u2_gain);
                crate::plant::kinetic_energy(&plant, y[V], y[W])
            }
        }
    }
}

/// `action` checked (length [`SimConfig::action_dim`], finite), clipped into [−1, 1]
/// and zero-padded to 3.
fn clip_action(cfg: &SimConfig, action: &[f64]) -> Result<[f64; 3]> {
    let dim = cfg.action_dim();
    if action.len() != dim {
        return Err(DdmrError::InvalidAction(format!(
            "expected {dim} values for action_mode={:?}, got {}",
            cfg.action_mode,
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
    Ok(a)
}
