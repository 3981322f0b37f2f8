//! `ddmr_env._core.Sim`: one closed loop driven from Python.

use numpy::{PyArray1, PyReadonlyArray1};
use pyo3::prelude::*;
use pyo3::types::PyDict;

use super::convert;
use super::errors::{guard, guard_interruptible};
use super::info::info_dict;
use crate::env::Env;
use crate::error::Result;
use crate::metrics::{EpisodeMetrics, MetricValue};
use crate::scenario::{InitialStateOverride, ScenarioSource};
use crate::sim::SimConfig;

/// SimConfig from a dict of its fields (`ddmr_env.EnvConfig.core`: no JSON text) or,
/// as before, a JSON string; unknown fields rejected, then validated.
pub fn parse_config(obj: &Bound<'_, PyAny>) -> Result<SimConfig> {
    convert::config(obj)
}

/// What `Sim.step` returns: (observation, reward, terminated, truncated, info).
type StepTuple<'py> = (
    Bound<'py, PyArray1<f32>>,
    f64,
    bool,
    bool,
    Bound<'py, PyDict>,
);

/// One closed loop (plant, faults, controllers) of the ddmr core.
///
/// Sim(config=None, scenario="paper"): `config` is a dict of SimConfig fields
/// (action_mode, inner_controller, gain_source, physics_dt, control_period, ...; those
/// left out at their defaults, `ddmr_env.EnvConfig.core`) or their JSON text;
/// `scenario` is a preset or sampler name ("paper", "random", ...; default "paper") or a
/// complete scenario dict.
#[pyclass(name = "Sim", module = "ddmr_env._core")]
pub struct PySim {
    /// The same env type as every slot of a `Batch`.
    env: Env,
    /// The observation buffer (allocated once).
    obs: Vec<f32>,
}

pub fn metrics_dict<'py>(py: Python<'py>, m: &EpisodeMetrics) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    for (name, value) in m.entries() {
        match value {
            MetricValue::Number(x) => d.set_item(name, x)?,
            MetricValue::Flag(b) => d.set_item(name, b)?,
        }
    }
    Ok(d)
}

impl PySim {
    fn wrap(env: Env) -> PySim {
        let n = env.sim().observation_dim();
        PySim {
            env,
            obs: vec![0.0; n],
        }
    }

    /// The inverse of `get_state` ([`Env::from_state`]: the format check, old layouts).
    fn restore(state: &str) -> Result<PySim> {
        Ok(PySim::wrap(Env::from_state(state)?))
    }

    fn obs_array<'py>(&mut self, py: Python<'py>) -> Bound<'py, PyArray1<f32>> {
        self.env.observe(&mut self.obs);
        PyArray1::from_slice(py, &self.obs)
    }
}

#[pymethods]
impl PySim {
    #[new]
    #[pyo3(signature = (config = None, scenario = None))]
    fn new(
        config: Option<&Bound<'_, PyAny>>,
        scenario: Option<&Bound<'_, PyAny>>,
    ) -> PyResult<Self> {
        guard(|| {
            let cfg = match config {
                Some(c) => parse_config(c)?,
                None => SimConfig::default(),
            };
            let source = match scenario {
                Some(s) => convert::scenario_source(s)?,
                None => ScenarioSource::from_name("paper")?,
            };
            Ok(PySim::wrap(Env::new(cfg, source)?))
        })
    }

    /// Replaces the scenario source used by the next `reset`.
    fn set_scenario(&mut self, scenario: &Bound<'_, PyAny>) -> PyResult<()> {
        guard(|| {
            self.env.set_source(convert::scenario_source(scenario)?);
            Ok(())
        })
    }

    /// Starts an episode; returns (observation, info). `initial_state`: a dict of some of
    /// x, y, theta, v, w; `scenario` (a name or a complete scenario dict) replaces the
    /// source for this episode only. Neither goes through JSON text.
    #[pyo3(signature = (seed, initial_state = None, scenario = None))]
    fn reset<'py>(
        &mut self,
        py: Python<'py>,
        seed: u64,
        initial_state: Option<&Bound<'py, PyAny>>,
        scenario: Option<&Bound<'py, PyAny>>,
    ) -> PyResult<(Bound<'py, PyArray1<f32>>, Bound<'py, PyDict>)> {
        guard(|| {
            let init: Option<InitialStateOverride> =
                initial_state.map(convert::initial_state).transpose()?;
            let once = scenario.map(convert::scenario_source).transpose()?;
            self.env.reset(seed, once.as_ref(), init.as_ref())
        })?;
        let obs = self.obs_array(py);
        Ok((obs, self.info(py)?))
    }

    /// One control step: (observation, reward, terminated, truncated, info).
    fn step<'py>(
        &mut self,
        py: Python<'py>,
        action: PyReadonlyArray1<'py, f64>,
    ) -> PyResult<StepTuple<'py>> {
        let a = action.as_slice()?;
        let out = guard(|| self.env.step(a))?;
        let obs = self.obs_array(py);
        Ok((
            obs,
            out.reward,
            out.terminated,
            out.truncated,
            self.info(py)?,
        ))
    }

    /// Runs to the end of the episode under a constant action; returns the metrics.
    /// Ctrl-C stops it after a whole control step (KeyboardInterrupt); `reset` starts
    /// the next episode as usual.
    fn run_episode<'py>(
        &mut self,
        py: Python<'py>,
        action: Vec<f64>,
    ) -> PyResult<Bound<'py, PyDict>> {
        let m = guard_interruptible(|check| self.env.run_episode_checked(&action, check))?;
        metrics_dict(py, &m)
    }

    /// The info dict of docs/env.md for the current state (the schema `INFO_SCHEMA`).
    fn info<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        info_dict(py, &self.env.info_row())
    }

    /// The info as one row of `INFO_WIDTH` floats (the layout of the vector envs' rows).
    fn info_row<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        PyArray1::from_slice(py, &self.env.info_row())
    }

    /// Per-episode metrics so far (docs/env.md).
    fn metrics<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        metrics_dict(py, &self.env.sim().metrics())
    }

    /// The episode's scenario as JSON (after any random draw).
    fn scenario_json(&self) -> String {
        self.env.sim().scenario().to_json()
    }

    /// The episode's scenario as a dict (after any random draw).
    fn scenario<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        convert::to_py(py, self.env.sim().scenario())
    }

    /// The configuration as a dict (every field, defaults filled in).
    fn config<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        convert::to_py(py, self.env.sim().config())
    }

    /// The continuous state (x, y, θ, v, w, ∫e_v, ∫e_w, γ̂, α̂, x_f1, x_f2).
    fn state(&self) -> Vec<f64> {
        self.env.sim().state().to_vec()
    }

    /// The reference (x_r, y_r, θ_r) at time t [s].
    fn reference_at(&self, t: f64) -> (f64, f64, f64) {
        let r = self.env.sim().reference().eval(t);
        (r.x, r.y, r.theta)
    }

    fn kinetic_energy(&self) -> f64 {
        self.env.sim().kinetic_energy()
    }

    #[getter]
    fn time(&self) -> f64 {
        self.env.sim().time()
    }

    #[getter]
    fn observation_names(&self) -> Vec<String> {
        self.env.sim().observation_names()
    }

    #[getter]
    fn observation_dim(&self) -> usize {
        self.env.sim().observation_dim()
    }

    #[getter]
    fn action_dim(&self) -> usize {
        self.env.sim().config().action_dim()
    }

    #[getter]
    fn control_steps_per_episode(&self) -> u64 {
        self.env.sim().control_steps_per_episode()
    }

    #[getter]
    fn config_json(&self) -> String {
        serde_json::to_string(self.env.sim().config()).expect("config serialises")
    }

    /// Everything, as JSON: restoring it continues the same trajectory bitwise.
    fn get_state(&self) -> String {
        self.env.to_state()
    }

    /// Replaces this simulation by one saved with `get_state`.
    fn set_state(&mut self, state: &str) -> PyResult<()> {
        *self = guard(|| PySim::restore(state))?;
        Ok(())
    }

    /// A simulation restored from `get_state` (what unpickling calls).
    #[staticmethod]
    fn from_state(state: &str) -> PyResult<Self> {
        guard(|| PySim::restore(state))
    }

    fn __reduce__<'py>(slf: &Bound<'py, Self>) -> PyResult<(Bound<'py, PyAny>, (String,))> {
        let from_state = slf.get_type().getattr("from_state")?;
        Ok((from_state, (slf.borrow().get_state(),)))
    }

    fn __getstate__(&self) -> String {
        self.get_state()
    }

    fn __setstate__(&mut self, state: &str) -> PyResult<()> {
        self.set_state(state)
    }
}
