//! `ddmr_env._core.Batch`: N closed loops stepped in one call, writing into NumPy
//! buffers that the caller allocated once.

use numpy::{PyReadonlyArray1, PyReadonlyArray2, PyReadwriteArray1, PyReadwriteArray2};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::PyDict;

use super::errors::guard;
use super::sim::{metrics_dict, parse_config};
use crate::batch::{AutoresetMode, Batch, BatchOut, PARALLEL_MIN_ENVS};
use crate::error::DdmrError;
use crate::scenario::ScenarioSource;

/// N independent closed loops with autoreset (see `ddmr_env.DDMRFaultVectorEnv`).
///
/// Batch(config_json, scenario, num_envs, autoreset_mode="next_step",
///       max_episode_steps=None, num_threads=0)
#[pyclass(name = "Batch", module = "ddmr_env._core")]
pub struct PyBatch {
    b: Batch,
}

fn slice_err(name: &str) -> PyErr {
    PyValueError::new_err(format!("`{name}` must be a C-contiguous NumPy array"))
}

#[pymethods]
impl PyBatch {
    #[new]
    #[pyo3(signature = (config_json, scenario, num_envs, autoreset_mode = "next_step", max_episode_steps = None, num_threads = 0))]
    fn new(
        config_json: &str,
        scenario: &str,
        num_envs: usize,
        autoreset_mode: &str,
        max_episode_steps: Option<u64>,
        num_threads: usize,
    ) -> PyResult<Self> {
        guard(|| {
            let cfg = parse_config(config_json)?;
            let source = ScenarioSource::parse(scenario)?;
            let mode = match autoreset_mode {
                "next_step" => AutoresetMode::NextStep,
                "same_step" => AutoresetMode::SameStep,
                other => {
                    return Err(DdmrError::config(
                        "autoreset_mode",
                        format!("{other:?}"),
                        "allowed: \"next_step\", \"same_step\"",
                    ))
                }
            };
            let b = Batch::new(cfg, source, num_envs, mode, max_episode_steps, num_threads)?;
            Ok(PyBatch { b })
        })
    }

    /// Resets every env: `seeds[i]` seeds env i. Writes obs (N, D) and, if given,
    /// info (N, INFO_WIDTH) (the layout of `INFO_SCHEMA`).
    #[pyo3(signature = (seeds, obs, info = None))]
    fn reset_all(
        &mut self,
        seeds: PyReadonlyArray1<'_, u64>,
        mut obs: PyReadwriteArray2<'_, f32>,
        info: Option<PyReadwriteArray2<'_, f64>>,
    ) -> PyResult<()> {
        let seeds = seeds.as_slice().map_err(|_| slice_err("seeds"))?;
        let obs = obs.as_slice_mut().map_err(|_| slice_err("obs"))?;
        let mut info = info;
        let info_s: &mut [f64] = match info.as_mut() {
            Some(a) => a.as_slice_mut().map_err(|_| slice_err("info"))?,
            None => &mut [],
        };
        guard(|| self.b.reset_all(seeds, obs, info_s))
    }

    /// Resets env `i` with `seed` into the rows `obs_row` (D,) and `info_row`.
    #[pyo3(signature = (i, seed, obs_row, info_row = None))]
    fn reset_one(
        &mut self,
        i: usize,
        seed: u64,
        mut obs_row: PyReadwriteArray1<'_, f32>,
        info_row: Option<PyReadwriteArray1<'_, f64>>,
    ) -> PyResult<()> {
        let obs = obs_row.as_slice_mut().map_err(|_| slice_err("obs_row"))?;
        let mut info_row = info_row;
        let info_s: &mut [f64] = match info_row.as_mut() {
            Some(a) => a.as_slice_mut().map_err(|_| slice_err("info_row"))?,
            None => &mut [],
        };
        guard(|| self.b.reset_one(i, seed, obs, info_s))
    }

    /// One control step of every env, in place. The GIL is released for N >= 4.
    #[allow(clippy::too_many_arguments)]
    #[pyo3(signature = (actions, next_seeds, obs, reward, terminated, truncated, reset, final_obs, info = None, final_info = None))]
    fn step(
        &mut self,
        py: Python<'_>,
        actions: PyReadonlyArray2<'_, f64>,
        next_seeds: PyReadonlyArray1<'_, u64>,
        mut obs: PyReadwriteArray2<'_, f32>,
        mut reward: PyReadwriteArray1<'_, f64>,
        mut terminated: PyReadwriteArray1<'_, bool>,
        mut truncated: PyReadwriteArray1<'_, bool>,
        mut reset: PyReadwriteArray1<'_, bool>,
        mut final_obs: PyReadwriteArray2<'_, f32>,
        info: Option<PyReadwriteArray2<'_, f64>>,
        final_info: Option<PyReadwriteArray2<'_, f64>>,
    ) -> PyResult<()> {
        let actions = actions.as_slice().map_err(|_| slice_err("actions"))?;
        let next_seeds = next_seeds.as_slice().map_err(|_| slice_err("next_seeds"))?;
        let mut info = info;
        let mut final_info = final_info;
        let out = BatchOut {
            obs: obs.as_slice_mut().map_err(|_| slice_err("obs"))?,
            reward: reward.as_slice_mut().map_err(|_| slice_err("reward"))?,
            terminated: terminated
                .as_slice_mut()
                .map_err(|_| slice_err("terminated"))?,
            truncated: truncated
                .as_slice_mut()
                .map_err(|_| slice_err("truncated"))?,
            reset: reset.as_slice_mut().map_err(|_| slice_err("reset"))?,
            final_obs: final_obs
                .as_slice_mut()
                .map_err(|_| slice_err("final_obs"))?,
            info: match info.as_mut() {
                Some(a) => a.as_slice_mut().map_err(|_| slice_err("info"))?,
                None => &mut [],
            },
            final_info: match final_info.as_mut() {
                Some(a) => a.as_slice_mut().map_err(|_| slice_err("final_info"))?,
                None => &mut [],
            },
        };
        let b = &mut self.b;
        if b.num_envs() >= PARALLEL_MIN_ENVS {
            py.detach(|| guard(|| b.step(actions, next_seeds, out)))
        } else {
            guard(|| b.step(actions, next_seeds, out))
        }
    }

    /// Metrics of env `i`'s current episode.
    fn metrics<'py>(&self, py: Python<'py>, i: usize) -> PyResult<Bound<'py, PyDict>> {
        let m = guard(|| Ok(self.b.try_env(i)?.sim().metrics()))?;
        metrics_dict(py, &m)
    }

    /// Env `i`'s current scenario as JSON.
    fn scenario_json(&self, i: usize) -> PyResult<String> {
        guard(|| Ok(self.b.try_env(i)?.sim().scenario().to_json()))
    }

    /// The reference (x_r, y_r, θ_r) of env `i`'s episode at time t [s].
    fn reference_at(&self, i: usize, t: f64) -> PyResult<(f64, f64, f64)> {
        let r = guard(|| Ok(self.b.try_env(i)?.sim().reference().eval(t)))?;
        Ok((r.x, r.y, r.theta))
    }

    #[getter]
    fn num_envs(&self) -> usize {
        self.b.num_envs()
    }
    #[getter]
    fn observation_dim(&self) -> usize {
        self.b.obs_dim()
    }
    #[getter]
    fn action_dim(&self) -> usize {
        self.b.action_dim()
    }
    #[getter]
    fn max_episode_steps(&self) -> u64 {
        self.b.max_episode_steps()
    }
    #[getter]
    fn observation_names(&self) -> Vec<String> {
        self.b.sim(0).observation_names()
    }
    #[getter]
    fn autoreset_mode(&self) -> &'static str {
        match self.b.mode() {
            AutoresetMode::NextStep => "next_step",
            AutoresetMode::SameStep => "same_step",
        }
    }

    fn get_state(&self) -> String {
        self.b.to_json()
    }

    fn set_state(&mut self, state: &str) -> PyResult<()> {
        self.b = guard(|| Batch::from_json(state))?;
        Ok(())
    }

    /// A batch restored from `get_state` (what unpickling calls).
    #[staticmethod]
    fn from_state(state: &str) -> PyResult<Self> {
        Ok(PyBatch {
            b: guard(|| Batch::from_json(state))?,
        })
    }

    fn __reduce__<'py>(slf: &Bound<'py, Self>) -> PyResult<(Bound<'py, PyAny>, (String,))> {
        let from_state = slf.get_type().getattr("from_state")?;
        Ok((from_state, (slf.borrow().get_state(),)))
    }
}
