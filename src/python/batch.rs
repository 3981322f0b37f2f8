//! `ddmr_env._core.Batch`: N closed loops stepped in one call, writing into NumPy
//! buffers that the caller allocated once.
//!
//! A step over many envs releases the GIL, so a second Python thread can call the same
//! batch meanwhile: the batch sits behind a lock that such a call finds taken, and it
//! raises an error that says so (instead of pyo3's bare "Already borrowed"). The buffers
//! are borrowed only once the lock is held, for the same reason.

use std::sync::{Mutex, MutexGuard, TryLockError};

use numpy::{
    PyArray1, PyArray2, PyArrayMethods, PyReadonlyArray1, PyReadonlyArray2, PyReadwriteArray1,
    PyReadwriteArray2,
};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::PyDict;

use super::convert;
use super::errors::{busy_err, guard, guard_interruptible};
use super::sim::{metrics_dict, parse_config};
use crate::batch::{AutoresetMode, Batch, BatchOut, PARALLEL_MIN_ENVS};
use crate::error::DdmrError;

/// N independent closed loops with autoreset (see `ddmr_env.DDMRFaultVectorEnv`).
///
/// Batch(config, scenario, num_envs, autoreset_mode="next_step",
///       max_episode_steps=None, num_threads=0): `config` as for `Sim`
///
/// One thread at a time: a call while another thread's call on the same batch runs
/// raises RuntimeError. Its worker threads are started again in a forked child.
#[pyclass(name = "Batch", module = "ddmr_env._core", frozen)]
pub struct PyBatch {
    b: Mutex<Batch>,
}

fn slice_err(name: &str) -> PyErr {
    PyValueError::new_err(format!("`{name}` must be a C-contiguous NumPy array"))
}

/// A buffer to write into, borrowed from NumPy (an error naming it if it is in use).
fn rw1<'py, T: numpy::Element>(
    a: &Bound<'py, PyArray1<T>>,
    name: &str,
) -> PyResult<PyReadwriteArray1<'py, T>> {
    a.try_readwrite().map_err(|e| buffer_err(name, e))
}

/// See [`rw1`].
fn rw2<'py, T: numpy::Element>(
    a: &Bound<'py, PyArray2<T>>,
    name: &str,
) -> PyResult<PyReadwriteArray2<'py, T>> {
    a.try_readwrite().map_err(|e| buffer_err(name, e))
}

fn buffer_err(name: &str, e: numpy::BorrowError) -> PyErr {
    PyValueError::new_err(format!(
        "`{name}` cannot be written: {e} (a buffer is not shared between concurrent calls)"
    ))
}

impl PyBatch {
    /// The batch, or the error of a call from a second thread while one runs.
    fn batch(&self) -> PyResult<MutexGuard<'_, Batch>> {
        match self.b.try_lock() {
            Ok(b) => Ok(b),
            Err(TryLockError::WouldBlock) => Err(busy_err("vector env (ddmr_env._core.Batch)")),
            // A panic is caught inside every call (`guard`), so the lock is never
            // poisoned by one; if it were, the batch is still whole memory.
            Err(TryLockError::Poisoned(p)) => Ok(p.into_inner()),
        }
    }

    fn wrap(b: Batch) -> PyBatch {
        PyBatch { b: Mutex::new(b) }
    }
}

#[pymethods]
impl PyBatch {
    #[new]
    #[pyo3(signature = (config, scenario, num_envs, autoreset_mode = "next_step", max_episode_steps = None, num_threads = 0))]
    fn new(
        config: &Bound<'_, PyAny>,
        scenario: &Bound<'_, PyAny>,
        num_envs: usize,
        autoreset_mode: &str,
        max_episode_steps: Option<u64>,
        num_threads: usize,
    ) -> PyResult<Self> {
        guard(|| {
            let cfg = parse_config(config)?;
            let source = convert::scenario_source(scenario)?;
            let mode = AutoresetMode::from_name(autoreset_mode).ok_or_else(|| {
                let names: Vec<&str> = AutoresetMode::ALL.iter().map(|m| m.name()).collect();
                DdmrError::choice("autoreset_mode", autoreset_mode, &names)
            })?;
            let b = Batch::new(cfg, source, num_envs, mode, max_episode_steps, num_threads)?;
            Ok(PyBatch::wrap(b))
        })
    }

    /// Resets every env: `seeds[i]` seeds env i. Writes obs (N, D) and, if given,
    /// info (N, INFO_WIDTH) (the layout of `INFO_SCHEMA`). Ctrl-C stops it part-way;
    /// the batch then steps only after a whole `reset_all`.
    #[pyo3(signature = (seeds, obs, info = None))]
    fn reset_all(
        &self,
        seeds: PyReadonlyArray1<'_, u64>,
        obs: &Bound<'_, PyArray2<f32>>,
        info: Option<&Bound<'_, PyArray2<f64>>>,
    ) -> PyResult<()> {
        let mut b = self.batch()?;
        let seeds = seeds.as_slice().map_err(|_| slice_err("seeds"))?;
        let mut obs = rw2(obs, "obs")?;
        let obs = obs.as_slice_mut().map_err(|_| slice_err("obs"))?;
        let mut info = info.map(|a| rw2(a, "info")).transpose()?;
        let info_s: &mut [f64] = match info.as_mut() {
            Some(a) => a.as_slice_mut().map_err(|_| slice_err("info"))?,
            None => &mut [],
        };
        guard_interruptible(|check| b.reset_all_checked(seeds, obs, info_s, check))
    }

    /// Resets env `i` with `seed` into the rows `obs_row` (D,) and `info_row`.
    #[pyo3(signature = (i, seed, obs_row, info_row = None))]
    fn reset_one(
        &self,
        i: usize,
        seed: u64,
        obs_row: &Bound<'_, PyArray1<f32>>,
        info_row: Option<&Bound<'_, PyArray1<f64>>>,
    ) -> PyResult<()> {
        let mut b = self.batch()?;
        let mut obs_row = rw1(obs_row, "obs_row")?;
        let obs = obs_row.as_slice_mut().map_err(|_| slice_err("obs_row"))?;
        let mut info_row = info_row.map(|a| rw1(a, "info_row")).transpose()?;
        let info_s: &mut [f64] = match info_row.as_mut() {
            Some(a) => a.as_slice_mut().map_err(|_| slice_err("info_row"))?,
            None => &mut [],
        };
        guard(|| b.reset_one(i, seed, obs, info_s))
    }

    /// One control step of every env, in place. The GIL is released for N >= 4. A step
    /// over many envs runs in rounds and Ctrl-C stops it between two (KeyboardInterrupt);
    /// the batch then steps only after `reset_all`.
    #[allow(clippy::too_many_arguments)]
    #[pyo3(signature = (actions, next_seeds, obs, reward, terminated, truncated, reset, final_obs, info = None, final_info = None))]
    fn step(
        &self,
        py: Python<'_>,
        actions: PyReadonlyArray2<'_, f64>,
        next_seeds: PyReadonlyArray1<'_, u64>,
        obs: &Bound<'_, PyArray2<f32>>,
        reward: &Bound<'_, PyArray1<f64>>,
        terminated: &Bound<'_, PyArray1<bool>>,
        truncated: &Bound<'_, PyArray1<bool>>,
        reset: &Bound<'_, PyArray1<bool>>,
        final_obs: &Bound<'_, PyArray2<f32>>,
        info: Option<&Bound<'_, PyArray2<f64>>>,
        final_info: Option<&Bound<'_, PyArray2<f64>>>,
    ) -> PyResult<()> {
        let mut guard_b = self.batch()?;
        let (mut obs, mut reward) = (rw2(obs, "obs")?, rw1(reward, "reward")?);
        let mut terminated = rw1(terminated, "terminated")?;
        let mut truncated = rw1(truncated, "truncated")?;
        let mut reset = rw1(reset, "reset")?;
        let mut final_obs = rw2(final_obs, "final_obs")?;
        let actions = actions.as_slice().map_err(|_| slice_err("actions"))?;
        let next_seeds = next_seeds.as_slice().map_err(|_| slice_err("next_seeds"))?;
        let mut info = info.map(|a| rw2(a, "info")).transpose()?;
        let mut final_info = final_info.map(|a| rw2(a, "final_info")).transpose()?;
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
        let b: &mut Batch = &mut guard_b;
        if b.num_envs() >= PARALLEL_MIN_ENVS {
            py.detach(|| {
                guard_interruptible(|check| b.step_checked(actions, next_seeds, out, check))
            })
        } else {
            guard(|| b.step(actions, next_seeds, out))
        }
    }

    /// Metrics of env `i`'s current episode.
    fn metrics<'py>(&self, py: Python<'py>, i: usize) -> PyResult<Bound<'py, PyDict>> {
        let b = self.batch()?;
        let m = guard(|| Ok(b.try_env(i)?.sim().metrics()))?;
        metrics_dict(py, &m)
    }

    /// Env `i`'s current scenario as JSON.
    fn scenario_json(&self, i: usize) -> PyResult<String> {
        let b = self.batch()?;
        guard(|| Ok(b.try_env(i)?.sim().scenario().to_json()))
    }

    /// The configuration every env shares, as a dict (every field, defaults filled in).
    fn config<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        convert::to_py(py, self.batch()?.sim(0).config())
    }

    /// Env `i`'s current scenario as a dict.
    fn scenario<'py>(&self, py: Python<'py>, i: usize) -> PyResult<Bound<'py, PyAny>> {
        let b = self.batch()?;
        let sc = guard(|| Ok(*b.try_env(i)?.sim().scenario()))?;
        convert::to_py(py, &sc)
    }

    /// The reference (x_r, y_r, θ_r) of env `i`'s episode at time t [s].
    fn reference_at(&self, i: usize, t: f64) -> PyResult<(f64, f64, f64)> {
        let b = self.batch()?;
        let r = guard(|| Ok(b.try_env(i)?.sim().reference().eval(t)))?;
        Ok((r.x, r.y, r.theta))
    }

    #[getter]
    fn num_envs(&self) -> PyResult<usize> {
        Ok(self.batch()?.num_envs())
    }
    #[getter]
    fn observation_dim(&self) -> PyResult<usize> {
        Ok(self.batch()?.obs_dim())
    }
    #[getter]
    fn action_dim(&self) -> PyResult<usize> {
        Ok(self.batch()?.action_dim())
    }
    #[getter]
    fn max_episode_steps(&self) -> PyResult<u64> {
        Ok(self.batch()?.max_episode_steps())
    }
    #[getter]
    fn observation_names(&self) -> PyResult<Vec<String>> {
        Ok(self.batch()?.sim(0).observation_names())
    }
    #[getter]
    fn autoreset_mode(&self) -> PyResult<&'static str> {
        Ok(self.batch()?.mode().name())
    }

    fn get_state(&self) -> PyResult<String> {
        Ok(self.batch()?.to_json())
    }

    fn set_state(&self, state: &str) -> PyResult<()> {
        let restored = guard(|| Batch::from_json(state))?;
        *self.batch()? = restored;
        Ok(())
    }

    /// A batch restored from `get_state` (what unpickling calls).
    #[staticmethod]
    fn from_state(state: &str) -> PyResult<Self> {
        Ok(PyBatch::wrap(guard(|| Batch::from_json(state))?))
    }

    fn __reduce__<'py>(slf: &Bound<'py, Self>) -> PyResult<(Bound<'py, PyAny>, (String,))> {
        let from_state = slf.get_type().getattr("from_state")?;
        Ok((from_state, (slf.get().get_state()?,)))
    }
}
