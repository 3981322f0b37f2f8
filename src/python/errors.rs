//! Every Rust error becomes a Python exception here, and only here; and a long call's
//! check for Ctrl-C (`crate::interrupt`) polls Python's signal handlers here.

use std::panic::{catch_unwind, AssertUnwindSafe};
use std::time::{Duration, Instant};

use pyo3::exceptions::{PyKeyboardInterrupt, PyMemoryError, PyRuntimeError, PyValueError};
use pyo3::{PyErr, Python};

use crate::error::DdmrError;
use crate::interrupt::{Check, Interrupted};

impl From<DdmrError> for PyErr {
    fn from(e: DdmrError) -> PyErr {
        match e {
            DdmrError::InvalidConfig { .. }
            | DdmrError::InvalidAction(_)
            | DdmrError::InvalidScenario(_)
            | DdmrError::InvalidArgument { .. }
            | DdmrError::InvalidState(_) => PyValueError::new_err(e.to_string()),
            DdmrError::NotReset | DdmrError::StepInterrupted => {
                PyRuntimeError::new_err(e.to_string())
            }
            DdmrError::OutOfMemory(_) => PyMemoryError::new_err(e.to_string()),
            // Only when no signal handler's exception is at hand (see `guard_interruptible`).
            DdmrError::Interrupted => PyKeyboardInterrupt::new_err(e.to_string()),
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

/// How often a long call polls Python's signal handlers: well inside the 0.5 s a Ctrl-C
/// should take, and rare enough that a call without the GIL seldom waits for it.
const SIGNAL_POLL: Duration = Duration::from_millis(20);

/// [`guard`] for a long core call: `f` gets a check that runs Python's signal handlers
/// (attaching to the interpreter for the moment if the call released it) at most every
/// [`SIGNAL_POLL`]. An exception one raises (KeyboardInterrupt for Ctrl-C) stops the call,
/// and it is what this returns. In a thread other than the main one the handlers do not
/// run (Python runs them in the main thread only).
pub fn guard_interruptible<T>(
    f: impl FnOnce(&mut Check<'_>) -> Result<T, DdmrError>,
) -> Result<T, PyErr> {
    guard_polling(|py| py.check_signals(), f)
}

/// [`guard_interruptible`] with `poll` in place of the signal handlers: an error it
/// returns stops the call and is what this returns.
pub fn guard_polling<T>(
    mut poll: impl FnMut(Python<'_>) -> Result<(), PyErr>,
    f: impl FnOnce(&mut Check<'_>) -> Result<T, DdmrError>,
) -> Result<T, PyErr> {
    let mut raised: Option<PyErr> = None;
    let out = {
        let mut last = Instant::now();
        let mut check = || {
            if last.elapsed() < SIGNAL_POLL {
                return Ok(());
            }
            last = Instant::now();
            // (An interpreter shutting down cannot be attached to: the call goes on.)
            Python::try_attach(&mut poll)
                .unwrap_or(Ok(()))
                .map_err(|e| {
                    raised = Some(e);
                    Interrupted
                })
        };
        guard(|| f(&mut check))
    };
    match raised {
        Some(e) if out.is_err() => Err(e),
        _ => out,
    }
}

/// The error of a second thread that calls an env while another thread's call on it is
/// running (the call released the GIL).
pub fn busy_err(what: &str) -> PyErr {
    PyRuntimeError::new_err(format!(
        "this {what} is in use by another thread: an env is not shared between threads. \
         Give each thread its own env, or step many envs from one thread with one vector \
         env, which uses threads of its own (DDMRFaultVectorEnv(num_envs, num_threads=k))"
    ))
}
