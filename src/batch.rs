//! N closed loops stepped together (docs/env.md "Vector environments"): each with its own
//! scenario draw and seed, autoreset in Rust, outputs written into caller-provided
//! buffers (no allocation per step), in parallel with rayon for large N (on pools that
//! survive a fork, `crate::pool`). A step over many envs runs in rounds, with the
//! caller's [`Check`] between them, so that it can be stopped part-way.

use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use crate::env::Env;
use crate::error::{require_index, require_len, DdmrError, Result};
use crate::info::INFO_WIDTH;
use crate::interrupt::{never, Check};
use crate::pool::Pool;
use crate::scenario::ScenarioSource;
use crate::sim::{ExoTable, Sim, SimConfig, StepOut, KERNEL_GROUPS};
use crate::state;

/// When a finished sub-environment starts its next episode (Gymnasium's modes).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum AutoresetMode {
    /// Gymnasium's default: the step after the last one returns the reset observation
    /// with reward 0 and terminated = truncated = false, ignoring the action.
    #[default]
    NextStep,
    /// The last step already returns the reset observation; the final one is written to
    /// `final_obs` (SB3's `terminal_observation`).
    SameStep,
}

impl AutoresetMode {
    /// Both modes (`_core.AUTORESET_MODES`).
    pub const ALL: [AutoresetMode; 2] = [AutoresetMode::NextStep, AutoresetMode::SameStep];

    /// Gymnasium's name of the mode (its serde name).
    pub fn name(&self) -> &'static str {
        match self {
            AutoresetMode::NextStep => "next_step",
            AutoresetMode::SameStep => "same_step",
        }
    }

    /// The mode named `name`, if any.
    pub fn from_name(name: &str) -> Option<AutoresetMode> {
        AutoresetMode::ALL.into_iter().find(|m| m.name() == name)
    }
}

/// Output buffers of one batch step, each of length N (or N × width).
pub struct BatchOut<'a> {
    pub obs: &'a mut [f32],
    pub reward: &'a mut [f64],
    pub terminated: &'a mut [bool],
    pub truncated: &'a mut [bool],
    /// Set for each env that was reset during this call (its seed was consumed).
    pub reset: &'a mut [bool],
    /// SameStep mode: the final observation of envs that finished this step.
    pub final_obs: &'a mut [f32],
    /// N × [`INFO_WIDTH`] (the layout of [`crate::info::INFO_FIELDS`]), or empty to skip
    /// the info rows. In SameStep mode the row of an env
    /// that finished holds the reset's info, as Gymnasium's.
    pub info: &'a mut [f64],
    /// SameStep mode, with `info` non-empty: the final step's info of envs that finished.
    pub final_info: &'a mut [f64],
}

/// The most envs one batch holds (about 3 KB of state each): more raises a ValueError
/// naming the limit instead of exhausting memory.
pub const MAX_ENVS: usize = 1 << 20;

/// Below this many envs a step runs on the calling thread.
pub const PARALLEL_MIN_ENVS: usize = 4;

/// Physics steps (summed over the envs) of one round of a batch step: the caller's check
/// runs between rounds. At 0.2-0.8 µs per env and physics step (a loaded 2-core VM) a
/// round takes 15-50 ms on one thread; at the default 50 physics steps per control step,
/// a step of up to 1308 envs is one round, with no check at all.
pub const ROUND_PHYSICS_STEPS: usize = 1 << 16;

/// One sub-environment: the same [`Env`] as the single env's.
#[derive(Debug, Clone, Serialize, Deserialize)]
struct Slot {
    env: Env,
    /// NextStep mode: the previous step ended the episode.
    pending_reset: bool,
}

impl Slot {
    /// Control steps in the current episode.
    fn steps(&self) -> u64 {
        self.env.sim().control_steps_taken()
    }
}

/// N independent closed loops with autoreset.
#[derive(Debug, Serialize, Deserialize)]
pub struct Batch {
    slots: Vec<Slot>,
    mode: AutoresetMode,
    /// Truncate after this many control steps (the single env's TimeLimit).
    max_episode_steps: u64,
    obs_dim: usize,
    action_dim: usize,
    #[serde(skip)]
    pool: Pool,
    threads: usize,
    /// The last step was interrupted part-way: no step until the next `reset_all`.
    #[serde(default)]
    interrupted: bool,
}

impl Batch {
    /// `n` loops with config `cfg`; `threads` = 0 uses the process's shared pool (all
    /// cores), 1 steps serially on the calling thread, k > 1 a pool of k threads of its
    /// own (`crate::pool`: both are started again in a forked child).
    pub fn new(
        cfg: SimConfig,
        source: ScenarioSource,
        n: usize,
        mode: AutoresetMode,
        max_episode_steps: Option<u64>,
        threads: usize,
    ) -> Result<Batch> {
        if n == 0 {
            return Err(DdmrError::config("num_envs", 0, "must be at least 1"));
        }
        if n > MAX_ENVS {
            return Err(DdmrError::config(
                "num_envs",
                n,
                format!("at most {MAX_ENVS} envs per batch"),
            ));
        }
        let env = Env::new(cfg, source)?;
        let horizon = env.sim().control_steps_per_episode();
        let max_steps = match max_episode_steps {
            Some(0) => {
                return Err(DdmrError::config(
                    "max_episode_steps",
                    0,
                    "must be at least 1",
                ))
            }
            Some(m) => m.min(horizon),
            None => horizon,
        };
        let obs_dim = env.sim().observation_dim();
        let action_dim = cfg.action_dim();
        let slot = Slot {
            env,
            pending_reset: false,
        };
        let mut slots = Vec::new();
        slots.try_reserve_exact(n).map_err(|_| {
            DdmrError::OutOfMemory(format!(
                "{n} envs need {} MB of state",
                (n * std::mem::size_of::<Slot>()) >> 20
            ))
        })?;
        slots.resize(n, slot);
        let mut b = Batch {
            slots,
            mode,
            max_episode_steps: max_steps,
            obs_dim,
            action_dim,
            pool: Pool::default(),
            threads,
            interrupted: false,
        };
        b.pool = Pool::new(threads)?;
        Ok(b)
    }

    pub fn num_envs(&self) -> usize {
        self.slots.len()
    }
    pub fn obs_dim(&self) -> usize {
        self.obs_dim
    }
    pub fn action_dim(&self) -> usize {
        self.action_dim
    }
    pub fn mode(&self) -> AutoresetMode {
        self.mode
    }
    pub fn max_episode_steps(&self) -> u64 {
        self.max_episode_steps
    }
    /// Env `i`'s loop; panics if `i` is out of range (see [`Batch::try_env`]).
    pub fn sim(&self, i: usize) -> &Sim {
        self.slots[i].env.sim()
    }

    /// Env `i`, or an error naming the index.
    pub fn try_env(&self, i: usize) -> Result<&Env> {
        require_index("i", i, self.num_envs())?;
        Ok(&self.slots[i].env)
    }

    /// Resets env `i` with `seed`, writing its observation (and info row, if `info` is
    /// non-empty) into the given rows.
    pub fn reset_one(
        &mut self,
        i: usize,
        seed: u64,
        obs: &mut [f32],
        info: &mut [f64],
    ) -> Result<()> {
        require_index("i", i, self.num_envs())?;
        require_len("obs_row", obs, self.obs_dim)?;
        if !info.is_empty() {
            require_len("info_row", info, INFO_WIDTH)?;
        }
        let slot = &mut self.slots[i];
        slot.reset(seed)?;
        slot.env.observe(obs);
        if !info.is_empty() {
            slot.env.write_info(info);
        }
        Ok(())
    }

    /// Resets every env; `seeds[i]` seeds env i.
    pub fn reset_all(&mut self, seeds: &[u64], obs: &mut [f32], info: &mut [f64]) -> Result<()> {
        self.reset_all_checked(seeds, obs, info, &mut never)
    }

    /// [`Batch::reset_all`], calling `check` after each env; an interrupted reset leaves
    /// the batch to be reset again before it steps.
    pub fn reset_all_checked(
        &mut self,
        seeds: &[u64],
        obs: &mut [f32],
        info: &mut [f64],
        check: &mut Check<'_>,
    ) -> Result<()> {
        let n = self.num_envs();
        require_len("seeds", seeds, n)?;
        require_len("obs", obs, n * self.obs_dim)?;
        if !info.is_empty() {
            require_len("info", info, n * INFO_WIDTH)?;
        }
        let d = self.obs_dim;
        self.interrupted = true;
        for i in 0..n {
            let info_row = if info.is_empty() {
                &mut [][..]
            } else {
                &mut info[i * INFO_WIDTH..(i + 1) * INFO_WIDTH]
            };
            self.reset_one(i, seeds[i], &mut obs[i * d..(i + 1) * d], info_row)?;
            if i + 1 < n {
                check()?;
            }
        }
        self.interrupted = false;
        Ok(())
    }

    /// One control step of every env. `actions` is N × action_dim (row-major);
    /// `next_seeds[i]` seeds env i if it resets during this call.
    pub fn step(&mut self, actions: &[f64], next_seeds: &[u64], out: BatchOut<'_>) -> Result<()> {
        self.step_checked(actions, next_seeds, out, &mut never)
    }

    /// Envs per round of a step: about [`ROUND_PHYSICS_STEPS`] physics steps, in whole
    /// SIMD groups.
    fn round_envs(&self) -> usize {
        let per_env = self.slots[0].env.sim().physics_steps_per_control().max(1);
        (ROUND_PHYSICS_STEPS / per_env).next_multiple_of(GROUP)
    }

    /// [`Batch::step`] in rounds of `Batch::round_envs` envs, calling `check` between
    /// them (the numbers do not depend on the rounds). Interrupted, the step has stepped
    /// the rounds before and not the others, and the batch refuses to step until
    /// [`Batch::reset_all`].
    pub fn step_checked(
        &mut self,
        actions: &[f64],
        next_seeds: &[u64],
        out: BatchOut<'_>,
        check: &mut Check<'_>,
    ) -> Result<()> {
        if self.interrupted {
            return Err(DdmrError::StepInterrupted);
        }
        let n = self.num_envs();
        let (d, a) = (self.obs_dim, self.action_dim);
        let want_info = !out.info.is_empty();
        if actions.len() != n * a {
            return Err(DdmrError::InvalidAction(format!(
                "expected actions of shape ({n}, {a}), got {} values",
                actions.len()
            )));
        }
        if let Some(k) = actions.iter().position(|x| !x.is_finite()) {
            return Err(DdmrError::InvalidAction(format!(
                "action[{}, {}] = {} is not finite",
                k / a,
                k % a,
                actions[k]
            )));
        }
        require_len("next_seeds", next_seeds, n)?;
        require_len("obs", out.obs, n * d)?;
        require_len("reward", out.reward, n)?;
        require_len("terminated", out.terminated, n)?;
        require_len("truncated", out.truncated, n)?;
        require_len("reset", out.reset, n)?;
        require_len("final_obs", out.final_obs, n * d)?;
        if want_info {
            require_len("info", out.info, n * INFO_WIDTH)?;
            require_len("final_info", out.final_info, n * INFO_WIDTH)?;
        }
        let ctx = StepCtx {
            mode: self.mode,
            max_steps: self.max_episode_steps,
        };
        let iw = if want_info { INFO_WIDTH } else { 0 };
        let BatchOut {
            mut obs,
            mut reward,
            mut terminated,
            mut truncated,
            mut reset,
            mut final_obs,
            mut info,
            mut final_info,
        } = out;
        let serial = self.threads == 1 || n < PARALLEL_MIN_ENVS;
        let dims = RowWidths {
            action: a,
            obs: d,
            info: iw,
        };
        let round = self.round_envs();
        let (mut actions, mut next_seeds) = (actions, next_seeds);
        let mut slots = &mut self.slots[..];
        while !slots.is_empty() {
            let k = round.min(slots.len());
            let (now, later) = std::mem::take(&mut slots).split_at_mut(k);
            slots = later;
            let io = ChunkIo {
                actions: split(&mut actions, k * a),
                seeds: split(&mut next_seeds, k),
                obs: split_mut(&mut obs, k * d),
                reward: split_mut(&mut reward, k),
                terminated: split_mut(&mut terminated, k),
                truncated: split_mut(&mut truncated, k),
                reset: split_mut(&mut reset, k),
                final_obs: split_mut(&mut final_obs, k * d),
                info: split_mut(&mut info, k * iw),
                final_info: split_mut(&mut final_info, k * iw),
            };
            let stepped = if serial {
                ctx.step_chunk(now, dims, io)
            } else {
                self.pool
                    .install(self.threads, || ctx.step_parallel(now, dims, io))?
            };
            stepped?;
            if !slots.is_empty() && check().is_err() {
                self.interrupted = true;
                return Err(DdmrError::Interrupted);
            }
        }
        Ok(())
    }

    /// Everything, as JSON (pickling), with the saved-state format ([`crate::state`]).
    pub fn to_json(&self) -> String {
        state::stamp(serde_json::to_value(self).expect("a Batch always serialises")).to_string()
    }

    /// Restores a batch saved by [`Batch::to_json`]. A state without a format (format 1:
    /// saved before the field) is read if its layout is this format's; any other format
    /// is refused ([`crate::state::open`]).
    pub fn from_json(s: &str) -> Result<Batch> {
        let (v, format) = state::open(s, "batch")?;
        let mut b: Batch =
            serde_json::from_value(v).map_err(|e| state::unreadable("batch", format, e))?;
        if b.slots.is_empty() || b.slots.len() > MAX_ENVS {
            return Err(DdmrError::InvalidState(format!(
                "batch: {} envs (1 to {MAX_ENVS})",
                b.slots.len()
            )));
        }
        for slot in &mut b.slots {
            slot.env.after_restore()?;
        }
        b.pool = Pool::new(b.threads)?;
        Ok(b)
    }
}

#[derive(Clone, Copy)]
struct StepCtx {
    mode: AutoresetMode,
    max_steps: u64,
}

struct EnvOut<'a> {
    obs: &'a mut [f32],
    reward: &'a mut f64,
    terminated: &'a mut bool,
    truncated: &'a mut bool,
    reset: &'a mut bool,
    final_obs: &'a mut [f32],
    info: &'a mut [f64],
    final_info: &'a mut [f64],
}

impl Slot {
    /// A new episode from the env's own scenario source.
    #[inline]
    fn reset(&mut self, seed: u64) -> Result<()> {
        self.pending_reset = false;
        self.env.reset(seed, None, None)
    }
}

impl StepCtx {
    /// The envs of `slots` split into chunks stepped in parallel on the current rayon
    /// pool (each chunk as [`StepCtx::step_chunk`]).
    fn step_parallel(&self, slots: &mut [Slot], dims: RowWidths, io: ChunkIo<'_>) -> Result<()> {
        let RowWidths {
            action: a,
            obs: d,
            info: iw,
        } = dims;
        let ChunkIo {
            actions,
            seeds,
            obs,
            reward,
            terminated,
            truncated,
            reset,
            final_obs,
            info,
            final_info,
        } = io;
        // One chunk of envs per task; chunks large enough to amortise scheduling.
        let threads = rayon::current_num_threads().max(1);
        // Whole SIMD groups per chunk (a chunk of fewer than four envs has no group).
        let chunk = slots.len().div_ceil(threads * 4).next_multiple_of(GROUP);
        let n_chunks = slots.len().div_ceil(chunk);
        let (info_chunks, final_chunks): (Vec<&mut [f64]>, Vec<&mut [f64]>) = if iw > 0 {
            (
                info.chunks_mut(chunk * iw).collect(),
                final_info.chunks_mut(chunk * iw).collect(),
            )
        } else {
            (
                (0..n_chunks).map(|_| &mut [][..]).collect(),
                (0..n_chunks).map(|_| &mut [][..]).collect(),
            )
        };
        slots
            .par_chunks_mut(chunk)
            .zip(actions.par_chunks(chunk * a))
            .zip(seeds.par_chunks(chunk))
            .zip(obs.par_chunks_mut(chunk * d))
            .zip(reward.par_chunks_mut(chunk))
            .zip(terminated.par_chunks_mut(chunk))
            .zip(truncated.par_chunks_mut(chunk))
            .zip(reset.par_chunks_mut(chunk))
            .zip(final_obs.par_chunks_mut(chunk * d))
            .zip(
                info_chunks
                    .into_par_iter()
                    .zip(final_chunks.into_par_iter()),
            )
            .try_for_each(
                |(((((((((sl, ac), sd), ob), rw), te), tr), rs), fo), (inf, fin))| {
                    self.step_chunk(
                        sl,
                        dims,
                        ChunkIo {
                            actions: ac,
                            seeds: sd,
                            obs: ob,
                            reward: rw,
                            terminated: te,
                            truncated: tr,
                            reset: rs,
                            final_obs: fo,
                            info: inf,
                            final_info: fin,
                        },
                    )
                },
            )
    }

    /// The envs of one chunk: pending resets first, then the physics in groups of four
    /// robots that evaluate the same kind of reference (SIMD lanes, [`Sim::step4`]), the
    /// rest one by one (the same numbers either way), then each env's outputs.
    fn step_chunk(&self, slots: &mut [Slot], dims: RowWidths, mut io: ChunkIo<'_>) -> Result<()> {
        let (actions, seeds) = (io.actions, io.seeds);
        let a = dims.action;
        let action = |i: usize| &actions[i * a..(i + 1) * a];
        // The groups' shared exogenous signals (the same numbers without).
        let mut table = ExoTable::new();
        // Up to three envs waiting per reference kind; a fourth fills the group.
        let mut waiting = [[0usize; GROUP - 1]; KERNEL_GROUPS];
        let mut n_waiting = [0usize; KERNEL_GROUPS];
        for i in 0..slots.len() {
            if self.pending(&mut slots[i], seeds[i], io.env(i, dims))? {
                continue;
            }
            let g = slots[i].env.sim().kernel_group();
            if n_waiting[g] < GROUP - 1 {
                waiting[g][n_waiting[g]] = i;
                n_waiting[g] += 1;
                continue;
            }
            n_waiting[g] = 0;
            let idx: [usize; GROUP] =
                std::array::from_fn(|k| if k < GROUP - 1 { waiting[g][k] } else { i });
            self.step_group(idx, slots, &mut table, &action, &mut io, dims)?;
        }
        // The rest: mixed groups of four, then one by one.
        let mut rest = [0usize; GROUP];
        let mut n_rest = 0;
        for g in 0..KERNEL_GROUPS {
            for &i in &waiting[g][..n_waiting[g]] {
                rest[n_rest] = i;
                n_rest += 1;
                if n_rest == GROUP {
                    self.step_group(rest, slots, &mut table, &action, &mut io, dims)?;
                    n_rest = 0;
                }
            }
        }
        for &i in &rest[..n_rest] {
            let r = slots[i].env.step(action(i))?;
            self.finish(&mut slots[i], r, seeds[i], io.env(i, dims))?;
        }
        Ok(())
    }

    /// Steps envs `idx` together in SIMD lanes ([`Env::step4`]) and writes their outputs.
    fn step_group<'x>(
        &self,
        idx: [usize; GROUP],
        slots: &mut [Slot],
        table: &mut ExoTable,
        action: &impl Fn(usize) -> &'x [f64],
        io: &mut ChunkIo<'_>,
        dims: RowWidths,
    ) -> Result<()> {
        let group = slots
            .get_disjoint_mut(idx)
            .map_err(|_| DdmrError::argument("idx", "distinct envs"))?;
        let r = Env::step4(group.map(|s| &mut s.env), idx.map(action), table)?;
        for (k, &i) in idx.iter().enumerate() {
            let seed = io.seeds[i];
            self.finish(&mut slots[i], r[k], seed, io.env(i, dims))?;
        }
        Ok(())
    }

    /// NextStep mode: a slot whose last step ended its episode resets now (reward 0,
    /// the reset observation, the action ignored). Returns whether it did.
    fn pending(&self, slot: &mut Slot, seed: u64, o: EnvOut<'_>) -> Result<bool> {
        *o.reset = false;
        if !(self.mode == AutoresetMode::NextStep && slot.pending_reset) {
            return Ok(false);
        }
        slot.reset(seed)?;
        *o.reset = true;
        *o.reward = 0.0;
        *o.terminated = false;
        *o.truncated = false;
        slot.env.observe(o.obs);
        if !o.info.is_empty() {
            slot.env.write_info(o.info);
        }
        Ok(true)
    }

    /// What follows a slot's step `r`: its outputs, and its reset in SameStep mode.
    fn finish(&self, slot: &mut Slot, r: StepOut, seed: u64, o: EnvOut<'_>) -> Result<()> {
        let truncated = !r.terminated && (r.truncated || slot.steps() >= self.max_steps);
        *o.reward = r.reward;
        *o.terminated = r.terminated;
        *o.truncated = truncated;
        let done = r.terminated || truncated;
        match self.mode {
            AutoresetMode::NextStep => {
                if !o.info.is_empty() {
                    slot.env.write_info(o.info);
                }
                slot.env.observe(o.obs);
                slot.pending_reset = done;
            }
            AutoresetMode::SameStep => {
                if done {
                    slot.env.observe(o.final_obs);
                    if !o.info.is_empty() {
                        slot.env.write_info(o.final_info);
                    }
                    slot.reset(seed)?;
                    *o.reset = true;
                }
                if !o.info.is_empty() {
                    slot.env.write_info(o.info);
                }
                slot.env.observe(o.obs);
            }
        }
        Ok(())
    }
}

/// Robots stepped together by the kernel (one vector of four lanes; why not eight:
/// docs/speed.md).
const GROUP: usize = 4;

/// Row widths of a step's buffers: action, observation, info (0: no info).
#[derive(Clone, Copy)]
struct RowWidths {
    action: usize,
    obs: usize,
    info: usize,
}

impl ChunkIo<'_> {
    /// Env `i`'s rows.
    fn env(&mut self, i: usize, dims: RowWidths) -> EnvOut<'_> {
        let RowWidths {
            obs: d, info: iw, ..
        } = dims;
        EnvOut {
            obs: &mut self.obs[i * d..(i + 1) * d],
            reward: &mut self.reward[i],
            terminated: &mut self.terminated[i],
            truncated: &mut self.truncated[i],
            reset: &mut self.reset[i],
            final_obs: &mut self.final_obs[i * d..(i + 1) * d],
            info: if iw > 0 {
                &mut self.info[i * iw..(i + 1) * iw]
            } else {
                &mut []
            },
            final_info: if iw > 0 {
                &mut self.final_info[i * iw..(i + 1) * iw]
            } else {
                &mut []
            },
        }
    }
}

/// One chunk's rows of a step's buffers.
struct ChunkIo<'a> {
    actions: &'a [f64],
    seeds: &'a [u64],
    obs: &'a mut [f32],
    reward: &'a mut [f64],
    terminated: &'a mut [bool],
    truncated: &'a mut [bool],
    reset: &'a mut [bool],
    final_obs: &'a mut [f32],
    info: &'a mut [f64],
    final_info: &'a mut [f64],
}

/// The first `k` values of `*rest`, leaving the others in `*rest`.
fn split<'a, T>(rest: &mut &'a [T], k: usize) -> &'a [T] {
    let (now, later) = rest.split_at(k);
    *rest = later;
    now
}

/// The first `k` values of `*rest`, leaving the others in `*rest`.
fn split_mut<'a, T>(rest: &mut &'a mut [T], k: usize) -> &'a mut [T] {
    let (now, later) = std::mem::take(rest).split_at_mut(k);
    *rest = later;
    now
}

#[cfg(test)]
mod mode_tests {
    use super::AutoresetMode;

    #[test]
    fn modes_are_named_by_serde_and_found_by_name() {
        for m in AutoresetMode::ALL {
            assert_eq!(serde_json::to_value(m).expect("serialises"), m.name());
            assert_eq!(AutoresetMode::from_name(m.name()), Some(m));
        }
        assert_eq!(AutoresetMode::from_name("NextStep"), None);
    }
}
