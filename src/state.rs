//! The saved-state format: what `_core.Sim.get_state` and `_core.Batch.get_state` write
//! (pickling, `copy.deepcopy`) carries a `"format"` number, and a reader checks it before
//! it reads anything else (docs/env.md "Errors").
//!
//! - Format 1: every state written before the field existed (it has no `"format"`).
//!   Such a state is read as it was before: a `Sim`'s `{"env": ...}`, or 0.2's
//!   `{"sim", "source", "last"}` (the Sim possibly as a JSON string); a `Batch`'s
//!   layout without the field. A format-1 state whose layout does not parse is refused
//!   with an error that says it is format 1 and this version writes format 2.
//! - Format 2: the layouts above (a `Sim`'s `{"env": ...}` only) with `"format": 2`.
//!
//! A format this version does not know (0, or newer than [`STATE_FORMAT`]) is refused
//! with an error naming the format found and the one expected.

use serde_json::Value;

use crate::error::{DdmrError, Result};

/// The format `get_state` writes.
pub const STATE_FORMAT: u64 = 2;

/// The format of a state that has no `"format"` field: every state saved before it.
pub const UNVERSIONED_FORMAT: u64 = 1;

/// The field's key in the state's top-level object.
pub const FORMAT_KEY: &str = "format";

/// `state` (a JSON object) with `"format": STATE_FORMAT` added.
pub fn stamp(mut state: Value) -> Value {
    if let Value::Object(m) = &mut state {
        m.insert(FORMAT_KEY.to_string(), Value::from(STATE_FORMAT));
    }
    state
}

/// Parses a saved state of `what` ("sim", "batch") and takes its format field out: the
/// state without the field and its format ([`UNVERSIONED_FORMAT`] when absent), or an
/// error for a document that is not a JSON object or a format this version cannot read.
pub fn open(state: &str, what: &str) -> Result<(Value, u64)> {
    let bad = |m: String| DdmrError::InvalidState(format!("{what}: {m}"));
    let mut v: Value = serde_json::from_str(state).map_err(|e| bad(e.to_string()))?;
    let Value::Object(m) = &mut v else {
        return Err(bad("the state is not a JSON object".into()));
    };
    let format = match m.remove(FORMAT_KEY) {
        None => UNVERSIONED_FORMAT,
        Some(f) => f.as_u64().ok_or_else(|| {
            bad(format!(
                "`{FORMAT_KEY}` = {f} is not a format number (this version reads formats \
                 {UNVERSIONED_FORMAT} to {STATE_FORMAT})"
            ))
        })?,
    };
    if format > STATE_FORMAT {
        return Err(bad(format!(
            "state format {format} is newer than this version of ddmr reads (format \
             {STATE_FORMAT}): restore it with the version that saved it"
        )));
    }
    if format < UNVERSIONED_FORMAT {
        return Err(bad(format!(
            "state format {format} does not exist (this version reads formats \
             {UNVERSIONED_FORMAT} to {STATE_FORMAT})"
        )));
    }
    Ok((v, format))
}

/// The error of a state whose layout does not parse: for a format-1 state it says so
/// (it was saved by an older version whose layout this one no longer reads).
pub fn unreadable(what: &str, format: u64, e: impl std::fmt::Display) -> DdmrError {
    if format == STATE_FORMAT {
        DdmrError::InvalidState(format!("{what}: {e}"))
    } else {
        DdmrError::InvalidState(format!(
            "{what}: a state of format {format} (no `{FORMAT_KEY}` field: saved by an older \
             version) whose layout this version does not read (it writes format \
             {STATE_FORMAT}): {e}"
        ))
    }
}
