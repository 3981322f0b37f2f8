//! `ddmr_env._core.plan_episode`: one suite episode under a planner (`crate::plan`),
//! run entirely in Rust with the GIL released.

use numpy::PyArray1;
use pyo3::exceptions::PyInterruptedError;
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyString};

use super::errors::{guard, guard_polling};
use super::sim::{metrics_dict, parse_config};
use crate::env::Env;
use crate::error::{from_json_explained, from_value_explained, DdmrError, Result, SerdeProblem};
use crate::plan::{plan_episode as run_planner, PlannerConfig, PlannerKind};

/// PlannerConfig from a dict of its fields or a JSON string (unknown fields rejected;
/// validated against the episode).
pub fn parse_planner(obj: &Bound<'_, PyAny>) -> Result<PlannerConfig> {
    if let Ok(s) = obj.cast::<PyString>() {
        let json = s
            .to_cow()
            .map_err(|_| DdmrError::config("planner", "?", "is not UTF-8"))?;
        return from_json_explained(Some("planner"), &json).map_err(SerdeProblem::into_config);
    }
    let doc = super::convert::to_value(obj, "planner")
        .map_err(|u| DdmrError::config(&u.path, u.value, u.reason))?;
    from_value_explained(Some("planner"), doc).map_err(SerdeProblem::into_config)
}

/// Runs one episode (`config` a dict of SimConfig fields or its JSON, `scenario` a name
/// or a scenario dict, `seed`) under the planner `planner` ("oracle" or "mppi") with
/// settings `planner_config` (a dict of PlannerConfig fields or its JSON).
/// Returns the episode's metrics dict plus `actions` (the applied actions, flattened,
/// steps × action_dim), `baseline_steps` (control steps whose applied action was the
/// baseline's) and, for the oracle in gains mode with hindsight, `hindsight_score` and
/// `hindsight_action` (the best constant gain of the hindsight grid: its whole-episode
/// score, which the episode's never exceeds, and its action; `None` otherwise).
/// Ctrl-C stops it before a control step (KeyboardInterrupt). So does `cancel`, a
/// callable polled as often, by returning true (InterruptedError): how a thread other
/// than the main one, where Python runs no signal handler, is stopped.
#[pyfunction]
#[pyo3(signature = (config, scenario, seed, planner, planner_config = None, cancel = None))]
pub fn plan_episode<'py>(
    py: Python<'py>,
    config: &Bound<'py, PyAny>,
    scenario: &Bound<'py, PyAny>,
    seed: u64,
    planner: &str,
    planner_config: Option<&Bound<'py, PyAny>>,
    cancel: Option<Py<PyAny>>,
) -> PyResult<Bound<'py, PyDict>> {
    let (cfg, source, kind, pc) = guard(|| {
        Ok((
            parse_config(config)?,
            super::convert::scenario_source(scenario)?,
            PlannerKind::from_name(planner)?,
            match planner_config {
                Some(p) => parse_planner(p)?,
                None => PlannerConfig::default(),
            },
        ))
    })?;
    let poll = |py: Python<'_>| {
        py.check_signals()?;
        match &cancel {
            Some(c) if c.bind(py).call0()?.is_truthy()? => Err(PyInterruptedError::new_err(
                "plan_episode was cancelled: its `cancel` returned true",
            )),
            _ => Ok(()),
        }
    };
    let out = py.detach(|| {
        guard_polling(poll, |check| {
            let mut env = Env::new(cfg, source)?;
            env.reset(seed, None, None)?;
            run_planner(&mut env, kind, &pc, seed, check)
        })
    })?;
    let d = metrics_dict(py, &out.metrics)?;
    d.set_item("actions", PyArray1::from_vec(py, out.actions))?;
    d.set_item("baseline_steps", out.baseline_steps)?;
    let (grid_score, grid_action) = match out.hindsight {
        Some((s, a)) => (Some(s), Some(a.to_vec())),
        None => (None, None),
    };
    d.set_item("hindsight_score", grid_score)?;
    d.set_item("hindsight_action", grid_action)?;
    Ok(d)
}
