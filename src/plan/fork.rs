//! Forking an episode: K copies of one env's complete state (plant, filters, adaptive
//! estimates, NN tuner, the scenario with its fault and disturbance, the noise streams,
//! the metrics so far) stepped together by the batch kernel, each under its own
//! actions. A copy stepped with the actions the original takes reproduces the original
//! bit for bit (`tests/planner.rs`), so a rollout of a fork *is* the episode's future
//! under those actions.

use crate::env::Env;
use crate::error::{require_len, DdmrError, Result};
use crate::sim::ExoTable;

/// Robots stepped together by the kernel ([`Env::step4`]).
const GROUP: usize = 4;

/// K copies of one env.
#[derive(Debug, Clone)]
pub struct Fork {
    envs: Vec<Env>,
    /// Copy i's episode has ended (diverged or truncated): it is no longer stepped.
    done: Vec<bool>,
    action_dim: usize,
    /// The copies' exogenous signals, computed once per control period for all.
    exo: ExoTable,
}

impl Fork {
    /// `k` copies of `root` (k ≥ 1).
    pub fn new(root: &Env, k: usize) -> Result<Fork> {
        if k == 0 {
            return Err(DdmrError::argument("k", "a fork needs at least one copy"));
        }
        Ok(Fork {
            envs: vec![root.clone(); k],
            done: vec![Fork::ended(root); k],
            action_dim: root.sim().config().action_dim(),
            exo: ExoTable::new(),
        })
    }

    fn ended(env: &Env) -> bool {
        env.sim().diverged() || env.sim().remaining_control_steps() == 0
    }

    /// Every copy set back to `root` (which must have the copies' configuration).
    pub fn reset_from(&mut self, root: &Env) {
        let done = Fork::ended(root);
        for (e, d) in self.envs.iter_mut().zip(self.done.iter_mut()) {
            e.clone_from(root);
            *d = done;
        }
    }

    pub fn len(&self) -> usize {
        self.envs.len()
    }
    pub fn is_empty(&self) -> bool {
        self.envs.is_empty()
    }
    pub fn env(&self, i: usize) -> &Env {
        &self.envs[i]
    }
    /// Whether copy i's episode has ended.
    pub fn done(&self, i: usize) -> bool {
        self.done[i]
    }
    /// Whether every copy's episode has ended.
    pub fn all_done(&self) -> bool {
        self.done.iter().all(|d| *d)
    }

    /// One control step of every copy whose episode goes on, copy i under
    /// `actions[i·d..(i+1)·d]` (K × action_dim values): four copies at a time in SIMD
    /// lanes, the rest one by one (the same numbers either way).
    pub fn step(&mut self, actions: &[f64]) -> Result<()> {
        let d = self.action_dim;
        require_len("actions", actions, self.envs.len() * d)?;
        let act = |i: usize| &actions[i * d..(i + 1) * d];
        let mut group = [0usize; GROUP];
        let mut n = 0;
        for i in 0..self.envs.len() {
            if self.done[i] {
                continue;
            }
            group[n] = i;
            n += 1;
            if n == GROUP {
                let envs = self
                    .envs
                    .get_disjoint_mut(group)
                    .map_err(|_| DdmrError::argument("group", "distinct copies"))?;
                let out = Env::step4(envs, group.map(act), &mut self.exo)?;
                for (k, &j) in group.iter().enumerate() {
                    self.done[j] = out[k].terminated || out[k].truncated;
                }
                n = 0;
            }
        }
        for &j in &group[..n] {
            let out = self.envs[j].step(act(j))?;
            self.done[j] = out.terminated || out.truncated;
        }
        Ok(())
    }
}
