//! Every Rust error becomes a Python exception here, and only here.

use std::panic::{catch_unwind, AssertUnwindSafe};

use pyo3::exceptions::{PyMemoryError, PyRuntimeError, PyValueError};
use pyo3::PyErr;

use crate::error::DdmrError;

impl From<DdmrError> for PyErr {
    fn from(e: DdmrError) -> PyErr {
        match e {
            DdmrError::InvalidConfig { .. }
            | DdmrError::InvalidAction(_)
            | DdmrError::InvalidScenario(_)
            | DdmrError::InvalidArgument { .. }
            | DdmrError::InvalidState(_) => PyValueError::new_err(e.to_string()),
            DdmrError::NotReset => PyRuntimeError::new_err(e.to_string()),
            DdmrError::OutOfMemory(_) => PyMemoryError::new_err(e.to_string()),
        }
    }
}

/// Runs `f`, turning a core error into its exception and a panic (a bug) into a
/// RuntimeError that says so, instead of pyo3's BaseException-derived PanicException.
pub fn guard<T>(f: impl FnOnce() -> Result<T, DdmrError>) -> Result<T, PyErr> {
    match catch_unwind(AssertUnwindSafe(f)) {
        Ok(r) => r.map_err(PyErr::from),
        Err(p) => {
            let msg = p
                .downcast_ref::<&str>()
                .map(|s| s.to_string())
                .or_else(|| p.downcast_ref::<String>().cloned())
                .unwrap_or_else(|| "unknown panic".into());
            Err(PyRuntimeError::new_err(format!(
                "internal error in the ddmr core (please report): {msg}"
            )))
        }
    }
}
