//! The info dict of docs/env.md, built from one info row by the schema of `crate::info`:
//! the single env's `info`, and SB3's per-env infos from the vector env's rows.

use numpy::{PyReadonlyArray1, PyReadonlyArray2};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList, PyTuple};

use crate::info::{InfoField, InfoType, FAULT_KINDS, INFO_FIELDS, INFO_WIDTH};

/// One field's value from its columns.
fn value<'py>(py: Python<'py>, f: &InfoField, cols: &[f64]) -> PyResult<Bound<'py, PyAny>> {
    let x = cols[0];
    Ok(match f.ty {
        InfoType::Float if f.width == 1 => x.into_pyobject(py)?.into_any(),
        InfoType::Float => PyTuple::new(py, cols)?.into_any(),
        InfoType::Bool if f.width == 1 => (x > 0.5).into_pyobject(py)?.to_owned().into_any(),
        InfoType::Bool => PyTuple::new(py, cols.iter().map(|c| *c > 0.5))?.into_any(),
        InfoType::OptionalFloat if x.is_nan() => py.None().into_bound(py),
        InfoType::OptionalFloat => x.into_pyobject(py)?.into_any(),
        InfoType::FaultKind => match FAULT_KINDS.get(x as usize) {
            Some(k) if !x.is_nan() => k.name().into_pyobject(py)?.into_any(),
            _ => py.None().into_bound(py),
        },
    })
}

/// The info dict of one row (length [`INFO_WIDTH`]): keys in schema order, the
/// grouped ones (`fault`, `params`, `reward_terms`) in nested dicts.
pub fn info_dict<'py>(py: Python<'py>, row: &[f64]) -> PyResult<Bound<'py, PyDict>> {
    if row.len() != INFO_WIDTH {
        return Err(PyValueError::new_err(format!(
            "an info row has {INFO_WIDTH} values, got {}",
            row.len()
        )));
    }
    let d = PyDict::new(py);
    let mut group: Option<(&str, Bound<'py, PyDict>)> = None;
    let mut col = 0;
    for f in &INFO_FIELDS {
        let v = value(py, f, &row[col..col + f.width])?;
        col += f.width;
        match f.group {
            None => d.set_item(f.name, v)?,
            Some(g) => {
                if group.as_ref().is_none_or(|(name, _)| *name != g) {
                    let inner = PyDict::new(py);
                    d.set_item(g, &inner)?;
                    group = Some((g, inner));
                }
                if let Some((_, inner)) = &group {
                    inner.set_item(f.name, v)?;
                }
            }
        }
    }
    Ok(d)
}

/// The info dict of one row (what `Sim.info` returns), for rows a vector env wrote.
#[pyfunction(name = "info_dict")]
pub fn py_info_dict<'py>(
    py: Python<'py>,
    row: PyReadonlyArray1<'py, f64>,
) -> PyResult<Bound<'py, PyDict>> {
    let v: Vec<f64> = row.as_array().iter().copied().collect();
    info_dict(py, &v)
}

/// One info dict per row of an (N, INFO_WIDTH) array.
#[pyfunction]
pub fn info_dicts<'py>(
    py: Python<'py>,
    rows: PyReadonlyArray2<'py, f64>,
) -> PyResult<Bound<'py, PyList>> {
    let a = rows.as_array();
    if a.ncols() != INFO_WIDTH {
        return Err(PyValueError::new_err(format!(
            "info rows have {INFO_WIDTH} columns, got {}",
            a.ncols()
        )));
    }
    let out = PyList::empty(py);
    let mut row = [0.0; INFO_WIDTH];
    for r in a.rows() {
        for (dst, src) in row.iter_mut().zip(r.iter()) {
            *dst = *src;
        }
        out.append(info_dict(py, &row)?)?;
    }
    Ok(out)
}

/// `INFO_SCHEMA`: one (key, width, type) per field, `key` dotted for the nested ones
/// (`"fault.k_R"`), `type` one of "float", "bool", "optional_float", "fault_kind".
pub fn schema() -> Vec<(String, usize, &'static str)> {
    INFO_FIELDS
        .iter()
        .map(|f| (f.key(), f.width, f.ty.name()))
        .collect()
}
