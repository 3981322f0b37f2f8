//! Stopping a long call part-way (Ctrl-C in Python) without the core knowing Python.
//!
//! The loops that can run for seconds (a whole episode, a batch step over many robots,
//! a planned episode) take a [`Check`]: a closure they call between units of work (a
//! control step, a round of envs). It returns `Err(Interrupted)` to stop the call, which
//! then returns [`DdmrError::Interrupted`](crate::DdmrError::Interrupted). The Python
//! bindings pass one that polls Python's signal handlers; Rust callers that never stop
//! pass [`never()`].

/// The caller asked a long call to stop.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Interrupted;

/// What a long call asks between units of work: go on (`Ok`) or stop (`Err`).
pub type Check<'a> = dyn FnMut() -> Result<(), Interrupted> + 'a;

/// A check that never stops (for calls that run to the end).
pub fn never() -> Result<(), Interrupted> {
    Ok(())
}
