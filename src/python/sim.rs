//! `ddmr_env._core.Sim`: one closed loop driven from Python.

use numpy::{PyArray1, PyReadonlyArray1};
use pyo3::prelude::*;
use pyo3::types::PyDict;

use super::errors::guard;
use crate::error::{DdmrError, Result};
use crate::metrics::EpisodeMetrics;
use crate::scenario::{InitialStateOverride, ScenarioSource};
use crate::sim::{Sim, SimConfig, StepOut};

/// SimConfig from JSON (unknown fields rejected, then validated).
pub fn parse_config(json: &str) -> Result<SimConfig> {
    let de = &mut serde_json::Deserializer::from_str(json);
    let cfg: SimConfig = serde_path_to_error::deserialize(de).map_err(|e| {
        let path = e.path().to_string();
        DdmrError::InvalidConfig {
            // The field the error is in ("." when it is the object itself).
            field: if path == "." { "config".into() } else { path },
            value: json.chars().take(200).collect(),
            reason: e.into_inner().to_string(),
        }
    })?;
    cfg.validate()?;
    Ok(cfg)
}

/// One closed loop (plant, faults, controllers) of the ddmr core.
///
/// Sim(config_json="{}", scenario="paper"): `config_json` holds SimConfig fields
/// (action_mode, inner_controller, gain_source, physics_dt, control_period, ...);
/// `scenario` is "random", "ood", "paper", "nominal" or a scenario JSON object.
#[pyclass(name = "Sim", module = "ddmr_env._core")]
pub struct PySim {
    sim: Sim,
    source: ScenarioSource,
    source_spec: String,
    last: StepOut,
    obs: Vec<f32>,
}

pub fn metrics_dict<'py>(py: Python<'py>, m: &EpisodeMetrics) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("rmse_x", m.rmse_x)?;
    d.set_item("rmse_y", m.rmse_y)?;
    d.set_item("rmse_position", m.rmse_position)?;
    d.set_item("rmse_heading", m.rmse_heading)?;
    d.set_item("max_position_error", m.max_position_error)?;
    d.set_item("post_fault_rmse", m.post_fault_rmse)?;
    d.set_item("recovery_time", m.recovery_time)?;
    d.set_item("effort", m.effort)?;
    d.set_item("chattering", m.chattering)?;
    d.set_item("saturation", m.saturation)?;
    d.set_item("score", m.score)?;
    d.set_item("return", m.episode_return)?;
    d.set_item("diverged", m.diverged)?;
    d.set_item("duration", m.duration)?;
    Ok(d)
}

impl PySim {
    /// The inverse of `get_state`. States saved before 0.2.1 hold the Sim as a JSON
    /// string inside the JSON; they are read too.
    fn restore(state: &str) -> Result<PySim> {
        let bad = |m: String| DdmrError::InvalidState(m);
        let v: serde_json::Value = serde_json::from_str(state).map_err(|e| bad(e.to_string()))?;
        let sim: Sim = match &v["sim"] {
            serde_json::Value::String(s) => Sim::from_json(s)?,
            serde_json::Value::Null => return Err(bad("no `sim` field".into())),
            other => serde_json::from_value(other.clone()).map_err(|e| bad(format!("sim: {e}")))?,
        };
        let spec = v["source"]
            .as_str()
            .ok_or_else(|| bad("no `source` field".into()))?
            .to_string();
        let last: StepOut =
            serde_json::from_value(v["last"].clone()).map_err(|e| bad(format!("last: {e}")))?;
        let source = ScenarioSource::parse(&spec)?;
        let n = sim.observation_dim();
        Ok(PySim {
            sim,
            source,
            source_spec: spec,
            last,
            obs: vec![0.0; n],
        })
    }

    fn obs_array<'py>(&mut self, py: Python<'py>) -> Bound<'py, PyArray1<f32>> {
        self.sim.observe(&mut self.obs);
        PyArray1::from_slice(py, &self.obs)
    }
}

#[pymethods]
impl PySim {
    #[new]
    #[pyo3(signature = (config_json = "{}", scenario = "paper"))]
    fn new(config_json: &str, scenario: &str) -> PyResult<Self> {
        guard(|| {
            let cfg = parse_config(config_json)?;
            let source = ScenarioSource::parse(scenario)?;
            let sim = Sim::new(cfg)?;
            let n = sim.observation_dim();
            Ok(PySim {
                sim,
                source,
                source_spec: scenario.to_string(),
                last: StepOut::default(),
                obs: vec![0.0; n],
            })
        })
    }

    /// Replaces the scenario source used by the next `reset`.
    fn set_scenario(&mut self, scenario: &str) -> PyResult<()> {
        guard(|| {
            self.source = ScenarioSource::parse(scenario)?;
            self.source_spec = scenario.to_string();
            Ok(())
        })
    }

    /// Starts an episode; returns (observation, info).
    #[pyo3(signature = (seed, initial_state_json = None))]
    fn reset<'py>(
        &mut self,
        py: Python<'py>,
        seed: u64,
        initial_state_json: Option<&str>,
    ) -> PyResult<(Bound<'py, PyArray1<f32>>, Bound<'py, PyDict>)> {
        guard(|| {
            let init: Option<InitialStateOverride> = match initial_state_json {
                Some(j) => Some(
                    serde_json::from_str(j).map_err(|e| DdmrError::InvalidConfig {
                        field: "options[\"initial_state\"]".into(),
                        value: j.to_string(),
                        reason: format!("{e}; allowed keys: x, y, theta, v, w"),
                    })?,
                ),
                None => None,
            };
            self.sim.reset(seed, &self.source, init.as_ref())?;
            self.last = StepOut::default();
            Ok(())
        })?;
        let obs = self.obs_array(py);
        Ok((obs, self.info(py)?))
    }

    /// One control step: (observation, reward, terminated, truncated, info).
    fn step<'py>(
        &mut self,
        py: Python<'py>,
        action: PyReadonlyArray1<'py, f64>,
    ) -> PyResult<(
        Bound<'py, PyArray1<f32>>,
        f64,
        bool,
        bool,
        Bound<'py, PyDict>,
    )> {
        let a = action.as_slice()?;
        let out = guard(|| self.sim.step(a))?;
        self.last = out;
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
    fn run_episode<'py>(
        &mut self,
        py: Python<'py>,
        action: Vec<f64>,
    ) -> PyResult<Bound<'py, PyDict>> {
        let m = guard(|| self.sim.run_episode(&action))?;
        metrics_dict(py, &m)
    }

    /// The info dict of ENV.md for the current state.
    fn info<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let s = &self.sim;
        let d = PyDict::new(py);
        d.set_item("t", s.time())?;
        let p = s.pose();
        d.set_item("pose", (p[0], p[1], p[2]))?;
        let r = s.reference_point();
        d.set_item("ref_pose", (r.x, r.y, r.theta))?;
        let e = s.errors();
        d.set_item("errors", (e[0], e[1], e[2]))?;
        let v = s.velocity();
        d.set_item("velocity", (v[0], v[1]))?;
        let k = s.gains();
        d.set_item("gains", (k.kx, k.ky, k.kth))?;
        let tau = s.torques();
        d.set_item("torques", (tau[0], tau[1]))?;
        let f = PyDict::new(py);
        match &s.scenario().fault {
            Some(fl) => {
                f.set_item("kind", fl.kind.name())?;
                f.set_item("k_R", fl.k_r)?;
                f.set_item("k_L", fl.k_l)?;
                f.set_item("onset", fl.onset)?;
            }
            None => {
                f.set_item("kind", py.None())?;
                f.set_item("k_R", 1.0)?;
                f.set_item("k_L", 1.0)?;
                f.set_item("onset", py.None())?;
            }
        }
        f.set_item("active", s.fault_active())?;
        d.set_item("fault", f)?;
        let pr = PyDict::new(py);
        let params = &s.scenario().params;
        pr.set_item("m0", params.m0())?;
        pr.set_item("I0", params.i0())?;
        d.set_item("params", pr)?;
        let t = &self.last.terms;
        let rt = PyDict::new(py);
        rt.set_item("position", t.position)?;
        rt.set_item("heading", t.heading)?;
        rt.set_item("torque", t.torque)?;
        rt.set_item("smoothness", t.smoothness)?;
        rt.set_item("torque_rate", t.torque_rate)?;
        rt.set_item("divergence", t.divergence)?;
        d.set_item("reward_terms", rt)?;
        d.set_item("diverged", s.diverged())?;
        Ok(d)
    }

    /// Per-episode metrics so far (ENV.md).
    fn metrics<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        metrics_dict(py, &self.sim.metrics())
    }

    /// The episode's scenario as JSON (after any random draw).
    fn scenario_json(&self) -> String {
        self.sim.scenario().to_json()
    }

    /// The continuous state (x, y, θ, v, w, ∫e_v, ∫e_w, γ̂, α̂, x_f1, x_f2).
    fn state(&self) -> Vec<f64> {
        self.sim.state().to_vec()
    }

    /// The reference (x_r, y_r, θ_r) at time t [s].
    fn reference_at(&self, t: f64) -> (f64, f64, f64) {
        let r = self.sim.reference().eval(t);
        (r.x, r.y, r.theta)
    }

    fn kinetic_energy(&self) -> f64 {
        self.sim.kinetic_energy()
    }

    #[getter]
    fn time(&self) -> f64 {
        self.sim.time()
    }

    #[getter]
    fn observation_names(&self) -> Vec<String> {
        self.sim.observation_names()
    }

    #[getter]
    fn observation_dim(&self) -> usize {
        self.sim.observation_dim()
    }

    #[getter]
    fn action_dim(&self) -> usize {
        self.sim.config().action_dim()
    }

    #[getter]
    fn control_steps_per_episode(&self) -> u64 {
        self.sim.control_steps_per_episode()
    }

    #[getter]
    fn config_json(&self) -> String {
        serde_json::to_string(self.sim.config()).expect("config serialises")
    }

    #[getter]
    fn scenario_spec(&self) -> String {
        self.source_spec.clone()
    }

    /// Everything, as JSON: restoring it continues the same trajectory bitwise.
    fn get_state(&self) -> String {
        serde_json::json!({
            "sim": self.sim,
            "source": self.source_spec,
            "last": self.last,
        })
        .to_string()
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
