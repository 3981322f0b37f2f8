//! Python values to and from the core's serde types without JSON text: a dict, list,
//! number, string, bool or None becomes a `serde_json::Value` tree here (refusing NaN and
//! inf with the field's path, which JSON could not carry and `Value` would turn into
//! null), and the core parses that tree with its usual explained errors
//! (`Scenario::from_value`); a serde struct goes back as a dict through pythonize.

use pyo3::exceptions::PyRuntimeError;
use pyo3::prelude::*;
use pyo3::types::{PyBool, PyDict, PyFloat, PyInt, PyList, PyMapping, PyString, PyTuple};
use serde::Serialize;
use serde_json::{Map, Number, Value};

use crate::error::{from_value_explained, DdmrError, Result, SerdeProblem};
use crate::scenario::{InitialStateOverride, Scenario, ScenarioSource};
use crate::sim::SimConfig;

/// What is wrong with the Python value at a path: the path (`a.b[2]`) and the reason.
pub struct Unusable {
    pub path: String,
    pub value: String,
    pub reason: &'static str,
}

fn join(path: &str, key: &str) -> String {
    if path.is_empty() {
        key.to_string()
    } else {
        format!("{path}.{key}")
    }
}

/// `obj` as a `Value`: dicts with string keys, lists and tuples, bools, ints, finite
/// floats (a NumPy float64 is one), strings and None; anything else is [`Unusable`].
pub fn to_value(obj: &Bound<'_, PyAny>, path: &str) -> std::result::Result<Value, Unusable> {
    let unusable = |reason| Unusable {
        path: if path.is_empty() {
            "value".into()
        } else {
            path.to_string()
        },
        value: obj
            .repr()
            .map(|r| r.to_string())
            .unwrap_or_else(|_| "?".into()),
        reason,
    };
    if obj.is_none() {
        Ok(Value::Null)
    } else if obj.is_instance_of::<PyBool>() {
        Ok(Value::Bool(
            obj.extract().map_err(|_| unusable("is not a bool"))?,
        ))
    } else if obj.is_instance_of::<PyInt>() {
        if let Ok(i) = obj.extract::<i64>() {
            Ok(Value::Number(i.into()))
        } else {
            let u: u64 = obj.extract().map_err(|_| unusable("is out of range"))?;
            Ok(Value::Number(u.into()))
        }
    } else if obj.is_instance_of::<PyFloat>() {
        let f: f64 = obj.extract().map_err(|_| unusable("is not a number"))?;
        Number::from_f64(f)
            .map(Value::Number)
            .ok_or_else(|| unusable("must be finite"))
    } else if let Ok(s) = obj.cast::<PyString>() {
        Ok(Value::String(
            s.to_cow()
                .map_err(|_| unusable("is not UTF-8"))?
                .into_owned(),
        ))
    } else if let Ok(d) = obj.cast::<PyMapping>() {
        // A dict, or any registered Mapping (a MappingProxyType, a frozen mapping).
        let items = d
            .items()
            .map_err(|_| unusable("is a mapping without items"))?;
        let mut m = Map::new();
        for kv in items.iter() {
            let (k, v): (Bound<'_, PyAny>, Bound<'_, PyAny>) = kv
                .extract()
                .map_err(|_| unusable("is a mapping without items"))?;
            let key = k
                .cast::<PyString>()
                .map_err(|_| unusable("has a key that is not a string"))?
                .to_cow()
                .map_err(|_| unusable("has a key that is not UTF-8"))?
                .into_owned();
            let item = to_value(&v, &join(path, &key))?;
            m.insert(key, item);
        }
        Ok(Value::Object(m))
    } else if obj.is_instance_of::<PyList>() || obj.is_instance_of::<PyTuple>() {
        let mut out = Vec::new();
        for (i, v) in obj
            .try_iter()
            .map_err(|_| unusable("is not a list"))?
            .enumerate()
        {
            let v = v.map_err(|_| unusable("is not a list"))?;
            out.push(to_value(&v, &format!("{path}[{i}]"))?);
        }
        Ok(Value::Array(out))
    } else {
        Err(unusable("is not a number, string, bool, list or dict"))
    }
}

fn scenario_value(obj: &Bound<'_, PyAny>) -> Result<Value> {
    to_value(obj, "scenario").map_err(|u| {
        DdmrError::InvalidScenario(format!("`{}` = {}: {}", u.path, u.value, u.reason))
    })
}

/// A SimConfig from a dict of its fields (through a `Value` tree, no JSON text) or from
/// a JSON string (the older form, kept for scripts and the Rust examples' files).
pub fn config(obj: &Bound<'_, PyAny>) -> Result<SimConfig> {
    if let Ok(s) = obj.cast::<PyString>() {
        let json = s
            .to_cow()
            .map_err(|_| DdmrError::config("config", "?", "is not UTF-8"))?;
        return SimConfig::from_json(&json);
    }
    let doc = to_value(obj, "").map_err(|u| DdmrError::config(&u.path, u.value, u.reason))?;
    SimConfig::from_value(doc)
}

/// A scenario source from a name (or a scenario JSON string, as before) or a dict of a
/// complete scenario.
pub fn scenario_source(obj: &Bound<'_, PyAny>) -> Result<ScenarioSource> {
    ScenarioSource::from_value(scenario_value(obj)?)
}

/// A complete scenario from a dict (every field the core requires).
pub fn scenario(obj: &Bound<'_, PyAny>) -> Result<Scenario> {
    Scenario::from_value(scenario_value(obj)?)
}

/// Scenario overrides: a dict of the fields to replace.
pub fn overrides(obj: &Bound<'_, PyAny>) -> Result<Value> {
    scenario_value(obj)
}

/// The `initial_state` reset option from a dict of x, y, theta, v, w.
pub fn initial_state(obj: &Bound<'_, PyAny>) -> Result<InitialStateOverride> {
    const WHAT: &str = "options[\"initial_state\"]";
    let doc = to_value(obj, WHAT).map_err(|u| DdmrError::config(&u.path, u.value, u.reason))?;
    from_value_explained(Some(WHAT), doc).map_err(SerdeProblem::into_config)
}

/// A serde value as the Python object pythonize makes of it, with its tuples (what
/// pythonize makes of fixed-size arrays) turned into lists: structs become dicts in
/// field order, so the result equals, key order included, what `json.loads` of the
/// core's JSON gives (a `serde_json::Value` tree would sort the keys).
pub fn to_py<'py, T: Serialize>(py: Python<'py>, v: &T) -> PyResult<Bound<'py, PyAny>> {
    let obj = pythonize::pythonize(py, v).map_err(|e| {
        PyRuntimeError::new_err(format!(
            "internal error in the ddmr core (please report): {e}"
        ))
    })?;
    lists_for_tuples(&obj)
}

fn lists_for_tuples<'py>(obj: &Bound<'py, PyAny>) -> PyResult<Bound<'py, PyAny>> {
    if let Ok(t) = obj.cast::<PyTuple>() {
        let items = t
            .iter()
            .map(|x| lists_for_tuples(&x))
            .collect::<PyResult<Vec<_>>>()?;
        Ok(PyList::new(obj.py(), items)?.into_any())
    } else if let Ok(l) = obj.cast::<PyList>() {
        for i in 0..l.len() {
            let x = l.get_item(i)?;
            l.set_item(i, lists_for_tuples(&x)?)?;
        }
        Ok(obj.clone())
    } else if let Ok(d) = obj.cast::<PyDict>() {
        let items: Vec<_> = d.iter().collect();
        for (k, x) in items {
            d.set_item(k, lists_for_tuples(&x)?)?;
        }
        Ok(obj.clone())
    } else {
        Ok(obj.clone())
    }
}
