//! The crate's one error type. The Python bindings map it to exceptions in one place
//! (`src/python/errors.rs`), so every message here is written for a user to read.

use thiserror::Error;

/// Everything that can go wrong when configuring or driving a simulation.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum DdmrError {
    /// A configuration field has a value that is not allowed.
    #[error("invalid configuration: `{field}` = {value}: {reason}")]
    InvalidConfig {
        field: String,
        value: String,
        reason: String,
    },
    /// An action handed to `step` is unusable (wrong length, NaN, infinite).
    #[error("invalid action: {0}")]
    InvalidAction(String),
    /// A scenario (JSON or preset name) could not be understood.
    #[error("invalid scenario: {0}")]
    InvalidScenario(String),
    /// `step` was called before `reset`.
    #[error("the simulation must be reset before it is stepped")]
    NotReset,
    /// A caller-provided buffer, index or seed list does not fit the simulation.
    #[error("invalid argument `{name}`: {reason}")]
    InvalidArgument { name: String, reason: String },
    /// A saved state (pickle) could not be restored.
    #[error("invalid saved state: {0}")]
    InvalidState(String),
    /// Memory for the requested number of environments could not be allocated.
    #[error("out of memory: {0}")]
    OutOfMemory(String),
    /// A long call was stopped by its caller's check ([`crate::interrupt::Check`]).
    #[error("interrupted")]
    Interrupted,
    /// A batch step was interrupted part-way: some envs stepped, others did not.
    #[error(
        "the last step of this batch was interrupted part-way (some envs stepped, the others \
         not): reset it before stepping it again"
    )]
    StepInterrupted,
}

impl From<crate::interrupt::Interrupted> for DdmrError {
    fn from(_: crate::interrupt::Interrupted) -> Self {
        DdmrError::Interrupted
    }
}

impl DdmrError {
    /// Shorthand for [`DdmrError::InvalidConfig`].
    pub fn config(field: &str, value: impl std::fmt::Display, reason: impl Into<String>) -> Self {
        DdmrError::InvalidConfig {
            field: field.to_string(),
            value: value.to_string(),
            reason: reason.into(),
        }
    }
}

impl DdmrError {
    /// Shorthand for [`DdmrError::InvalidArgument`].
    pub fn argument(name: &str, reason: impl Into<String>) -> Self {
        DdmrError::InvalidArgument {
            name: name.to_string(),
            reason: reason.into(),
        }
    }
}

/// Fails with [`DdmrError::InvalidArgument`] unless `buf` (named `name`) holds exactly
/// `want` values.
pub fn require_len<T>(name: &str, buf: &[T], want: usize) -> Result<()> {
    if buf.len() == want {
        Ok(())
    } else {
        Err(DdmrError::argument(
            name,
            format!("needs {want} values, got {}", buf.len()),
        ))
    }
}

/// Fails with [`DdmrError::InvalidArgument`] unless `i < n` (env index `name`).
pub fn require_index(name: &str, i: usize, n: usize) -> Result<()> {
    if i < n {
        Ok(())
    } else {
        Err(DdmrError::argument(
            name,
            format!("env index {i} out of range for {n} envs"),
        ))
    }
}

/// The largest magnitude any number of a scenario or a configuration may have. Far
/// beyond anything physical, it keeps every product the loop forms (gains × speeds ×
/// errors, squares) finite, so a validated input can never turn an observation into
/// NaN through inf − inf.
pub const MAGNITUDE_LIMIT: f64 = 1e6;

/// Fails with [`DdmrError::InvalidConfig`] naming the first number in `v` (a serialised
/// scenario or config; `what` names it) whose magnitude exceeds [`MAGNITUDE_LIMIT`].
pub fn require_magnitudes(what: &str, v: &serde_json::Value) -> Result<()> {
    fn walk(v: &serde_json::Value, path: &mut String) -> Option<(String, f64)> {
        match v {
            serde_json::Value::Number(n) => {
                let x = n.as_f64().unwrap_or(f64::INFINITY);
                (x.abs() > MAGNITUDE_LIMIT).then(|| (path.clone(), x))
            }
            serde_json::Value::Array(a) => a.iter().enumerate().find_map(|(i, c)| {
                let len = path.len();
                path.push_str(&format!("[{i}]"));
                let r = walk(c, path);
                path.truncate(len);
                r
            }),
            serde_json::Value::Object(m) => m.iter().find_map(|(k, c)| {
                let len = path.len();
                if !path.is_empty() {
                    path.push('.');
                }
                path.push_str(k);
                let r = walk(c, path);
                path.truncate(len);
                r
            }),
            _ => None,
        }
    }
    match walk(v, &mut String::new()) {
        None => Ok(()),
        Some((path, x)) => Err(DdmrError::config(
            &format!("{what}.{path}"),
            x,
            format!("magnitude must be at most {MAGNITUDE_LIMIT:e}"),
        )),
    }
}

pub type Result<T> = std::result::Result<T, DdmrError>;

/// The smallest value a field that must be positive may take. Such fields are scales
/// and denominators (masses, lengths, speeds, periods, gains): below this their
/// reciprocals overflow the products the loop forms.
pub const POSITIVE_MIN: f64 = 1e-9;

/// Fails with a [`DdmrError::InvalidConfig`] unless `value` is finite and at least
/// [`POSITIVE_MIN`].
pub(crate) fn require_positive(field: &str, value: f64) -> Result<()> {
    if value.is_finite() && value >= POSITIVE_MIN {
        Ok(())
    } else {
        Err(DdmrError::config(
            field,
            value,
            format!("must be a finite number > 0 (at least {POSITIVE_MIN:e})"),
        ))
    }
}

/// Fails unless `value` is finite and >= 0.
pub(crate) fn require_non_negative(field: &str, value: f64) -> Result<()> {
    if value.is_finite() && value >= 0.0 {
        Ok(())
    } else {
        Err(DdmrError::config(
            field,
            value,
            "must be a finite number >= 0",
        ))
    }
}

/// Fails unless `value` is finite.
pub(crate) fn require_finite(field: &str, value: f64) -> Result<()> {
    if value.is_finite() {
        Ok(())
    } else {
        Err(DdmrError::config(field, value, "must be finite"))
    }
}

/// Fails unless `lo <= value <= hi`.
pub(crate) fn require_range(field: &str, value: f64, lo: f64, hi: f64) -> Result<()> {
    if value.is_finite() && value >= lo && value <= hi {
        Ok(())
    } else {
        Err(DdmrError::config(
            field,
            value,
            format!("must lie in [{lo}, {hi}]"),
        ))
    }
}

/// `period / dt` as an integer, or an error naming `field` if `dt` (named `dt_name`)
/// does not divide it.
pub(crate) fn steps_per(field: &str, period: f64, dt_name: &str, dt: f64) -> Result<usize> {
    let ratio = period / dt;
    let n = ratio.round();
    if n < 1.0 || (ratio - n).abs() > 1e-6 * n.max(1.0) {
        return Err(DdmrError::config(
            field,
            period,
            format!("must be a positive whole multiple of {dt_name} = {dt} s"),
        ));
    }
    Ok(n as usize)
}
