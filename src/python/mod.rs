//! The only place that knows pyo3: the `ddmr_env._core` extension module.
//! Classes wrap the Python-free core; every error goes through `errors.rs`.

mod batch;
mod convert;
mod errors;
mod info;
mod plan;
mod sim;

use pyo3::prelude::*;

use crate::error::Result;
use crate::scenario::{Scenario, ScenarioSource};
use crate::sim::SimConfig;
use errors::guard;

/// JSON of a preset scenario (`paper`, `nominal`, `paper_torque_loe`).
#[pyfunction]
fn preset_json(name: &str) -> PyResult<String> {
    guard(|| Ok(Scenario::preset(name)?.to_json()))
}

/// JSON of one draw of a sampler (`random`, `ood`, `broad`, `torque`) for `seed` (what
/// `reset(seed)` uses).
#[pyfunction]
fn sample_scenario_json(kind: &str, seed: u64) -> PyResult<String> {
    guard(|| Ok(sampled(kind, seed)?.to_json()))
}

/// The draw of sampler (or preset) `kind` for `seed`, from the scenario stream a reset
/// with that seed uses.
fn sampled(kind: &str, seed: u64) -> Result<Scenario> {
    let mut rng = crate::rng::stream(seed, crate::rng::STREAM_SCENARIO);
    Ok(ScenarioSource::from_name(kind)?.draw(&mut rng))
}

/// Parses, validates and re-serialises a scenario JSON (canonical form).
#[pyfunction]
fn normalize_scenario_json(json: &str) -> PyResult<String> {
    guard(|| Ok(Scenario::from_json(json)?.to_json()))
}

/// `base` (scenario JSON) with the fields of `overrides` (a JSON object) replaced.
#[pyfunction]
fn scenario_with_overrides(base: &str, overrides: &str) -> PyResult<String> {
    guard(|| {
        Ok(Scenario::from_json(base)?
            .with_overrides(overrides)?
            .to_json())
    })
}

/// A preset scenario (`paper`, `nominal`, `paper_torque_loe`) as a dict.
#[pyfunction]
fn preset<'py>(py: Python<'py>, name: &str) -> PyResult<Bound<'py, PyAny>> {
    let sc = guard(|| Scenario::preset(name))?;
    convert::to_py(py, &sc)
}

/// One draw of a sampler for `seed`, as a dict (what `reset(seed)` uses).
#[pyfunction]
fn sample_scenario<'py>(py: Python<'py>, kind: &str, seed: u64) -> PyResult<Bound<'py, PyAny>> {
    let sc = guard(|| sampled(kind, seed))?;
    convert::to_py(py, &sc)
}

/// A complete scenario dict validated and with every default filled in (canonical form).
#[pyfunction]
fn normalize_scenario<'py>(
    py: Python<'py>,
    scenario: &Bound<'py, PyAny>,
) -> PyResult<Bound<'py, PyAny>> {
    let sc = guard(|| convert::scenario(scenario))?;
    convert::to_py(py, &sc)
}

/// `base` (a preset name or a complete scenario dict) with the fields of the dict
/// `overrides` replaced, as a dict (nested dicts merge; a `kind` change replaces).
#[pyfunction]
fn override_scenario<'py>(
    py: Python<'py>,
    base: &Bound<'py, PyAny>,
    overrides: &Bound<'py, PyAny>,
) -> PyResult<Bound<'py, PyAny>> {
    let sc = guard(|| {
        let base = match convert::scenario_source(base)? {
            ScenarioSource::Fixed(s) => s,
            other => {
                return Err(crate::error::DdmrError::InvalidScenario(format!(
                    "overrides need a fixed base scenario, not the sampler {:?}",
                    other.sampler_name().unwrap_or("?")
                )))
            }
        };
        base.with_overrides_value(&convert::overrides(overrides)?)
    })?;
    convert::to_py(py, &sc)
}

/// JSON of the default simulation configuration (every kwarg the core understands).
#[pyfunction]
fn default_config_json() -> String {
    serde_json::to_string(&SimConfig::default()).expect("config serialises")
}

/// The default simulation configuration as a dict (every kwarg the core understands).
#[pyfunction]
fn default_config(py: Python<'_>) -> PyResult<Bound<'_, PyAny>> {
    convert::to_py(py, &SimConfig::default())
}

/// Validates a configuration (a dict of SimConfig fields or its JSON) and returns it in
/// canonical form, as JSON.
#[pyfunction]
fn normalize_config_json(config: &Bound<'_, PyAny>) -> PyResult<String> {
    guard(|| {
        let cfg = sim::parse_config(config)?;
        Ok(serde_json::to_string(&cfg).expect("config serialises"))
    })
}

/// Validates a configuration (a dict of SimConfig fields, the ones left out at their
/// defaults, or its JSON) and returns the whole of it as a dict (what `Sim.config()`
/// of a Sim built from it returns): the check `ddmr_env.EnvConfig` makes at construction.
#[pyfunction]
fn normalize_config<'py>(
    py: Python<'py>,
    config: &Bound<'py, PyAny>,
) -> PyResult<Bound<'py, PyAny>> {
    let cfg = guard(|| sim::parse_config(config))?;
    convert::to_py(py, &cfg)
}

/// Control steps of a whole episode under a configuration (a dict of SimConfig fields or
/// its JSON; episode_seconds / control_period, as a Sim counts them), without a Sim.
#[pyfunction]
fn control_steps(config: &Bound<'_, PyAny>) -> PyResult<u64> {
    guard(|| sim::parse_config(config)?.control_steps_per_episode())
}

/// The candidate `word` was probably meant to be (a near miss: the same up to case, a
/// small edit distance, or one containing the other), or None. The one matcher behind
/// every "did you mean" of the package's errors.
#[pyfunction]
fn did_you_mean(word: &str, candidates: Vec<String>) -> Option<String> {
    let c: Vec<&str> = candidates.iter().map(String::as_str).collect();
    crate::error::did_you_mean(word, &c).map(str::to_string)
}

#[pymodule]
fn _core(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<sim::PySim>()?;
    m.add_class::<batch::PyBatch>()?;
    m.add_function(wrap_pyfunction!(preset_json, m)?)?;
    m.add_function(wrap_pyfunction!(sample_scenario_json, m)?)?;
    m.add_function(wrap_pyfunction!(normalize_scenario_json, m)?)?;
    m.add_function(wrap_pyfunction!(scenario_with_overrides, m)?)?;
    m.add_function(wrap_pyfunction!(preset, m)?)?;
    m.add_function(wrap_pyfunction!(sample_scenario, m)?)?;
    m.add_function(wrap_pyfunction!(normalize_scenario, m)?)?;
    m.add_function(wrap_pyfunction!(override_scenario, m)?)?;
    m.add_function(wrap_pyfunction!(default_config_json, m)?)?;
    m.add_function(wrap_pyfunction!(default_config, m)?)?;
    m.add_function(wrap_pyfunction!(normalize_config_json, m)?)?;
    m.add_function(wrap_pyfunction!(normalize_config, m)?)?;
    m.add_function(wrap_pyfunction!(did_you_mean, m)?)?;
    m.add_function(wrap_pyfunction!(control_steps, m)?)?;
    m.add_function(wrap_pyfunction!(plan::plan_episode, m)?)?;
    m.add(
        "PLANNERS",
        crate::plan::PlannerKind::ALL.map(|k| k.name()).to_vec(),
    )?;
    m.add(
        "PLANNER_DEFAULTS",
        serde_json::to_string(&crate::plan::PlannerConfig::default()).expect("serialises"),
    )?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    // The episode score's definition (crate::metrics::score), for reports and docs.
    let score = pyo3::types::PyDict::new(m.py());
    score.set_item("version", crate::metrics::score::VERSION)?;
    score.set_item("position", crate::metrics::score::POSITION)?;
    score.set_item("chattering", crate::metrics::score::CHATTERING)?;
    score.set_item("effort_rate", crate::metrics::score::EFFORT_RATE)?;
    score.set_item("divergence", crate::metrics::score::DIVERGENCE)?;
    m.add("SCORE", score)?;
    // One source of truth for the names and limits the Python side needs.
    // The info's layout (crate::info): one (key, width, type) per field, the column
    // names of a row, its width, and the fault kinds a "fault_kind" column indexes.
    m.add("INFO_SCHEMA", info::schema())?;
    m.add("INFO_NAMES", crate::info::column_names())?;
    m.add("INFO_WIDTH", crate::info::INFO_WIDTH)?;
    m.add(
        "FAULT_KINDS",
        crate::info::FAULT_KINDS
            .iter()
            .map(|k| k.name())
            .collect::<Vec<_>>(),
    )?;
    m.add_function(wrap_pyfunction!(info::py_info_dict, m)?)?;
    m.add_function(wrap_pyfunction!(info::info_dicts, m)?)?;
    m.add("PRESETS", crate::scenario::PRESETS.to_vec())?;
    // The core's gain sources (the Python baselines "tuned" and "nn_tuner_tuned" resolve
    // to two of them).
    m.add(
        "GAIN_SOURCES",
        crate::sim::GainSource::ALL.map(|g| g.name()).to_vec(),
    )?;
    m.add("SAMPLERS", crate::scenario::SAMPLERS.to_vec())?;
    // The names of Sim.metrics()'s keys, the velocity loops and the vector env's
    // autoreset modes, each from its Rust declaration.
    m.add("METRICS", crate::metrics::EpisodeMetrics::names())?;
    m.add(
        "INNER_CONTROLLERS",
        crate::control::InnerController::ALL
            .iter()
            .map(|c| c.name())
            .collect::<Vec<_>>(),
    )?;
    m.add(
        "AUTORESET_MODES",
        crate::batch::AutoresetMode::ALL.map(|a| a.name()).to_vec(),
    )?;
    m.add("MAX_ENVS", crate::batch::MAX_ENVS)?;
    m.add("MAGNITUDE_LIMIT", crate::error::MAGNITUDE_LIMIT)?;
    m.add("OBS_CLIP", crate::sim::OBS_CLIP)?;
    m.add("BATCH_KERNEL_TARGET", crate::sim::kernel_target())?;
    Ok(())
}
