//! The exogenous signals of one control period, computed once and shared by every group
//! of robots that needs the same ones (the batch's kernel, [`super::Sim::step4`]).
//!
//! The reference and the disturbance (docs/model.md §3, §7) depend on time and on the
//! scenario's parameters only, not on the state. Robots with bitwise-equal parameters
//! that start a period at the same physics step need bitwise-equal signals at every RK4
//! node: the paper scenario in every env of a vector env, a sweep over initial poses or
//! faults on one reference. The table evaluates them once per period, in `f64`, at the
//! times the lanes would use (t_n + h/2 and t_{n+1}, with the same operations: `f64` and
//! every lane of a vector give the same bits), and the lanes read them splatted instead
//! of evaluating them four robots at a time. Per robot and physics step that saves two
//! evaluations of the reference (one sin/cos pair, one square root, divisions) and of
//! the two disturbance sines. The numbers are the same with or without the table.

use super::closed_loop::{Exogenous, ExogenousParams};

/// Which signals a table holds: the parameters' bit patterns, the first physics step,
/// the number of steps and the step length's bits.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
struct Key {
    params: ExoKey,
    start: u64,
    steps: usize,
    dt: u64,
}

/// The bit patterns of an [`ExogenousParams`] (reference kind and numbers, disturbance).
pub(super) type ExoKey = (u8, [u64; 12]);

/// One control period's exogenous signals at t_n + h/2 and t_{n+1} for n = start,
/// start + 1, …; reused while the key matches (a vector env steps the groups of one
/// chunk with one table, a planner's fork its copies with one).
#[derive(Debug, Clone, Default)]
pub struct ExoTable {
    key: Option<Key>,
    half: Vec<Exogenous>,
    end: Vec<Exogenous>,
}

impl ExoTable {
    /// An empty table (filled the first time a period reads it).
    pub fn new() -> ExoTable {
        ExoTable::default()
    }

    /// The signals of `params` over `steps` physics steps of length `dt` from physics
    /// step `start`: (at t_n + h/2, at t_{n+1}) for each step n, computed unless the
    /// table already holds them. `None` for parameters without a key (lanes of
    /// several reference kinds).
    pub(super) fn signals(
        &mut self,
        params: &ExogenousParams,
        start: u64,
        steps: usize,
        dt: f64,
    ) -> Option<(&[Exogenous], &[Exogenous])> {
        let key = Key {
            params: params.key()?,
            start,
            steps,
            dt: dt.to_bits(),
        };
        if self.key != Some(key) {
            self.half.clear();
            self.end.clear();
            for n in start..start + steps as u64 {
                // The lanes' arithmetic: t0 = n·dt, t0 + dt/2, (n + 1)·dt.
                let t0 = n as f64 * dt;
                self.half.push(params.at(t0 + 0.5 * dt));
                self.end.push(params.at((n + 1) as f64 * dt));
            }
            self.key = Some(key);
        }
        Some((&self.half, &self.end))
    }
}
