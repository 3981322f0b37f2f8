//! The sampling-based receding-horizon optimiser behind both planners: MPPI (Williams
//! et al. 2017, "Information theoretic MPC") with a few CEM-style refinement
//! iterations per control step.
//!
//! Every control step it rolls out, from a fork of the state it plans on, three kinds of
//! action sequences over the horizon: the current plan (the previous step's best plan
//! shifted by one step: the warm start), the baseline's (the tuned classical stack's,
//! see [`baseline_sequence`]) and `samples` perturbations of the plan (Gaussian,
//! AR(1)-correlated along the horizon, clipped into [−1, 1]). Each rollout's cost is the
//! episode score projected to the end of the episode ([`crate::sim::Sim::projected_score`]:
//! the score's own terms, with the final position error held for `terminal_horizons`
//! horizons as the terminal cost). The plan moves to the costs' softmax-weighted mean
//! (temperature relative to the spread of the costs); after the last iteration the step
//! applies the first action of the *cheapest sequence rolled out*, which is never
//! costlier over the window than the baseline's, since the baseline's is always rolled
//! out.
//!
//! The oracle in gains mode adds hindsight, which makes it a bound on whole episodes
//! rather than on windows ([`PlannerConfig::hindsight_grid`]): before the first step it
//! rolls every constant gain of a grid around the baseline's to the episode's end and
//! takes the cheapest as its baseline and first *incumbent*, a plan whose whole-episode
//! score is known (its actions, then the baseline's constant gains to the end). Each
//! step, the cheapest sequences of the window search are rolled to the episode's end the
//! same way, and one replaces the incumbent only if its whole-episode score is lower; the
//! step applies the incumbent's first action and shifts it, the baseline's gains
//! appended, which leaves its whole-episode score unchanged. The episode's score is
//! therefore the last incumbent's, never above the best constant gain of the grid (and
//! the baseline's own gains are the grid's centre).

use rand::Rng;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use super::fork::Fork;
use crate::control::kinematic::Gains;
use crate::env::Env;
use crate::error::{require_non_negative, require_positive, DdmrError, Result};
use crate::interrupt::Check;
use crate::metrics::EpisodeMetrics;
use crate::rng::{normal, stream};
use crate::sim::{ActionMode, Sim};

/// The random stream of the planners' perturbations ([`crate::rng::stream`]).
pub const STREAM_PLANNER: u64 = 3;

/// What a planner plans on (docs/env.md "Planners").
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum PlannerKind {
    /// Privileged, a bound: the forked true simulator, which knows the fault's kind,
    /// size and onset, the disturbance and the future sensor noise.
    Oracle,
    /// Fair, ranked: the nominal fault-free model at the controller's nominal
    /// parameters, no disturbance, started every step from the measured state
    /// ([`Sim::nominal_model`]).
    Mppi,
}

impl PlannerKind {
    pub const ALL: [PlannerKind; 2] = [PlannerKind::Oracle, PlannerKind::Mppi];

    pub fn name(&self) -> &'static str {
        match self {
            PlannerKind::Oracle => "oracle",
            PlannerKind::Mppi => "mppi",
        }
    }

    pub fn from_name(name: &str) -> Result<PlannerKind> {
        PlannerKind::ALL
            .into_iter()
            .find(|k| k.name() == name)
            .ok_or_else(|| {
                DdmrError::config(
                    "planner",
                    format!("{name:?}"),
                    "expected one of `oracle`, `mppi`",
                )
            })
    }

    /// Whether it sees what no deployed controller can (its rows are `[privileged]`).
    pub fn privileged(&self) -> bool {
        *self == PlannerKind::Oracle
    }
}

/// The optimiser's settings (docs/env.md "Planners"); JSON field names are the
/// `planner_*` kwargs of `ddmr_env.evaluate` without the prefix.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PlannerConfig {
    /// Perturbed sequences per iteration (16); each iteration also rolls out the plan
    /// and the baseline's sequence.
    pub samples: usize,
    /// Horizon in control steps (16: 0.8 s at the default control period), cut at the
    /// episode's end.
    pub horizon: usize,
    /// Refinement iterations per control step (3).
    pub iterations: usize,
    /// Standard deviation of the perturbations in action units (0.1: 0.1 decade of
    /// gain, or 0.1 · max_torque).
    pub noise_std: f64,
    /// Correlation of consecutive perturbations along the horizon, in [0, 1) (0.7).
    pub noise_correlation: f64,
    /// The softmax's temperature relative to the iteration's cost spread
    /// (mean − min) (0.2).
    pub temperature: f64,
    /// Terminal cost: the position error at the horizon's end held for this many
    /// horizons' worth of metric samples (1), at most to the episode's end.
    pub terminal_horizons: f64,
    /// Cost per unit of mean squared deviation of a sequence from the baseline's over
    /// the horizon, in score units (0: none). A trust region for a planner whose model
    /// is wrong (the fair MPPI's default is positive, `ddmr_env.planners`).
    pub deviation_cost: f64,
    /// Seed of the perturbations (mixed with the episode's seed).
    pub seed: u64,
    /// The tuned classical stack's constant gains (Kx, Ky, Kθ), whose sequence is
    /// always a candidate; `None`: K0.
    pub baseline_gains: Option<[f64; 3]>,
    /// Hindsight of the oracle in gains mode (ignored by the fair MPPI, which has none,
    /// and in torques mode, which has no constant baseline): points per gain of the grid
    /// of constant gains around the baseline's, `hindsight_span` decades either side
    /// (3: 27 constant gains, each rolled over the whole episode); 0: no hindsight, the
    /// window search alone.
    pub hindsight_grid: usize,
    /// Half-width of the hindsight grid in decades of gain (0.3).
    pub hindsight_span: f64,
    /// With hindsight: control steps between searches (2); in between, the incumbent's
    /// next actions are applied as they stand (each search costs about as much again in
    /// whole-episode rollouts of its challengers).
    pub replan_every: usize,
}

impl Default for PlannerConfig {
    fn default() -> Self {
        PlannerConfig {
            samples: 16,
            horizon: 16,
            iterations: 3,
            noise_std: 0.1,
            noise_correlation: 0.7,
            temperature: 0.2,
            terminal_horizons: 1.0,
            deviation_cost: 0.0,
            seed: 0,
            baseline_gains: None,
            hindsight_grid: 3,
            hindsight_span: 0.3,
            replan_every: 2,
        }
    }
}

/// The most perturbed sequences per iteration (bounded work and memory per call).
pub const MAX_SAMPLES: usize = 4096;
/// The most refinement iterations per control step.
pub const MAX_ITERATIONS: usize = 100;
/// The most hindsight grid points per gain (9³ = 729 whole-episode rollouts).
pub const MAX_HINDSIGHT_GRID: usize = 9;
/// Sequences of each step's window search rolled to the episode's end (one SIMD group).
const FULL_CHECKS: usize = 4;

impl PlannerConfig {
    /// Checks every setting against the episode of `sim`; the error names the first bad
    /// one.
    pub fn validate(&self, sim: &Sim) -> Result<()> {
        let bad = |field: &str, value: String, reason: &str| {
            Err(DdmrError::config(
                &format!("planner.{field}"),
                value,
                reason,
            ))
        };
        if self.samples == 0 || self.samples > MAX_SAMPLES {
            return bad(
                "samples",
                self.samples.to_string(),
                &format!("must be between 1 and {MAX_SAMPLES}"),
            );
        }
        let steps = sim.control_steps_per_episode();
        if self.horizon == 0 || self.horizon as u64 > steps {
            return bad(
                "horizon",
                self.horizon.to_string(),
                &format!("must be between 1 and the episode's {steps} control steps"),
            );
        }
        if self.iterations == 0 || self.iterations > MAX_ITERATIONS {
            return bad(
                "iterations",
                self.iterations.to_string(),
                &format!("must be between 1 and {MAX_ITERATIONS}"),
            );
        }
        require_positive("planner.noise_std", self.noise_std)?;
        if !(self.noise_correlation >= 0.0 && self.noise_correlation < 1.0) {
            return bad(
                "noise_correlation",
                self.noise_correlation.to_string(),
                "must be in [0, 1)",
            );
        }
        require_positive("planner.temperature", self.temperature)?;
        require_non_negative("planner.terminal_horizons", self.terminal_horizons)?;
        require_non_negative("planner.deviation_cost", self.deviation_cost)?;
        if self.hindsight_grid > MAX_HINDSIGHT_GRID {
            return bad(
                "hindsight_grid",
                self.hindsight_grid.to_string(),
                &format!("must be between 0 and {MAX_HINDSIGHT_GRID}"),
            );
        }
        require_non_negative("planner.hindsight_span", self.hindsight_span)?;
        if self.replan_every == 0 || self.replan_every > self.horizon {
            return bad(
                "replan_every",
                self.replan_every.to_string(),
                "must be between 1 and the horizon",
            );
        }
        if let Some(g) = self.baseline_gains {
            if !g.iter().all(|k| *k > 0.0 && k.is_finite()) {
                return bad(
                    "baseline_gains",
                    format!("{g:?}"),
                    "must be three positive, finite gains",
                );
            }
        }
        Ok(())
    }
}

/// A planned episode.
#[derive(Debug, Clone)]
pub struct PlannedEpisode {
    pub metrics: EpisodeMetrics,
    /// The actions applied, control step after control step (steps × action_dim).
    pub actions: Vec<f64>,
    /// Control steps whose applied action was the baseline's.
    pub baseline_steps: u64,
    /// With hindsight ([`PlannerConfig::hindsight_grid`]): the whole-episode score of the
    /// best constant gain of the grid, which the episode's score never exceeds, and that
    /// gain as an action.
    pub hindsight: Option<(f64, [f64; 3])>,
}

/// Runs the episode `env` has been reset to, from its current state to its end, under
/// the planner `kind` with settings `pc`; `seed` is the episode's (the perturbations
/// are drawn from it and `pc.seed`). Deterministic. `check` runs before every control
/// step's planning and every control step of the hindsight's whole-episode rollouts
/// (`crate::interrupt`; `&mut never` to run to the end).
pub fn plan_episode(
    env: &mut Env,
    kind: PlannerKind,
    pc: &PlannerConfig,
    seed: u64,
    check: &mut Check<'_>,
) -> Result<PlannedEpisode> {
    pc.validate(env.sim())?;
    if env.sim().control_steps_taken() > 0 && env.sim().remaining_control_steps() == 0 {
        return Err(DdmrError::argument("env", "its episode has ended"));
    }
    let mut planner = Planner::new(env.sim(), pc, seed);
    if kind == PlannerKind::Oracle
        && env.sim().config().action_mode == ActionMode::Gains
        && pc.hindsight_grid > 0
    {
        planner.hindsight(env, check)?;
    }
    let d = env.sim().config().action_dim();
    let mut actions = Vec::new();
    let mut baseline_steps = 0;
    loop {
        check()?;
        let model = match kind {
            PlannerKind::Oracle => None,
            PlannerKind::Mppi => Some(env.nominal_model()?),
        };
        let (a, from_baseline) = planner.decide(model.as_ref().unwrap_or(env), check)?;
        baseline_steps += from_baseline as u64;
        actions.extend_from_slice(&a[..d]);
        let out = env.step(&a[..d])?;
        if out.terminated || out.truncated {
            break;
        }
    }
    Ok(PlannedEpisode {
        metrics: env.sim().metrics(),
        actions,
        baseline_steps,
        hindsight: planner.incumbent.map(|inc| (inc.grid_score, inc.tail)),
    })
}

/// The final score of every copy of `fork` (already stepped through its first actions)
/// continued under its own constant action from `tails` (`fork.len()` × d) to the
/// episode's end; `check` runs before every control step.
fn finish_episodes(fork: &mut Fork, tails: &[f64], check: &mut Check<'_>) -> Result<Vec<f64>> {
    while !fork.all_done() {
        check()?;
        fork.step(tails)?;
    }
    Ok((0..fork.len())
        .map(|k| fork.env(k).sim().metrics().score)
        .collect())
}

/// The oracle's hindsight: a plan whose whole-episode score is known.
#[derive(Debug, Clone)]
struct Incumbent {
    /// h × d actions, then `tail` to the episode's end.
    seq: Vec<f64>,
    /// The best constant gain of the grid, as an action: the baseline's sequence.
    tail: [f64; 3],
    /// The whole-episode score of `seq` then `tail`.
    score: f64,
    /// The whole-episode score of `tail` alone.
    grid_score: f64,
}

impl Incumbent {
    /// Its first action (and whether it is the baseline's); then the plan shifted by one
    /// step with the baseline's gains appended, which is the same whole episode.
    fn apply(&mut self, d: usize, h: usize) -> ([f64; 3], bool) {
        let mut a = [0.0; 3];
        a[..d].copy_from_slice(&self.seq[..d]);
        self.seq.copy_within(d.., 0);
        let tail = self.tail;
        self.seq[(h - 1) * d..].copy_from_slice(&tail[..d]);
        (a, a == tail)
    }
}

/// The optimiser's state between control steps.
struct Planner {
    pc: PlannerConfig,
    d: usize,
    h: usize,
    /// The plan, h × d (row t: the action t steps ahead).
    mean: Vec<f64>,
    fork: Option<Fork>,
    rng: ChaCha8Rng,
    /// Candidate sequences, (samples + 2) × h × d: the plan, the baseline's, the
    /// perturbations.
    cands: Vec<f64>,
    costs: Vec<f64>,
    /// One step's actions of every candidate, (samples + 2) × d.
    step_actions: Vec<f64>,
    /// The baseline's constant gains.
    gains: Gains,
    first: bool,
    incumbent: Option<Incumbent>,
    /// Control steps decided so far.
    steps: usize,
}

impl Planner {
    fn new(sim: &Sim, pc: &PlannerConfig, seed: u64) -> Planner {
        let d = sim.config().action_dim();
        let h = pc.horizon;
        let m = pc.samples + 2;
        let k0 = Gains::from_array(sim.config().k0);
        Planner {
            pc: *pc,
            d,
            h,
            mean: vec![0.0; h * d],
            fork: None,
            rng: stream(seed ^ pc.seed.rotate_left(32), STREAM_PLANNER),
            cands: vec![0.0; m * h * d],
            costs: vec![0.0; m],
            step_actions: vec![0.0; m * d],
            gains: pc.baseline_gains.map_or(k0, Gains::from_array),
            first: true,
            incumbent: None,
            steps: 0,
        }
    }

    /// Rolls every constant gain of the hindsight grid over the whole episode from
    /// `root` (gains mode) and makes the cheapest the baseline and the incumbent. The grid
    /// is a = a_b + o, o ∈ {−span, …, span}³ (`hindsight_grid` points per gain), a_b the
    /// baseline's action, clipped into [−1, 1]; its centre (o = 0) comes first, so a tie
    /// keeps the baseline's own gains.
    fn hindsight(&mut self, root: &Env, check: &mut Check<'_>) -> Result<()> {
        let (d, n) = (self.d, self.pc.hindsight_grid);
        let k0 = Gains::from_array(root.sim().config().k0);
        let centre = self.gains.to_action(&k0).map(|x| x.clamp(-1.0, 1.0));
        let offset = |i: usize| {
            if n == 1 {
                0.0
            } else {
                -self.pc.hindsight_span + 2.0 * self.pc.hindsight_span * i as f64 / (n - 1) as f64
            }
        };
        let mut grid = vec![centre];
        for i in 0..n * n * n {
            let o = [offset(i / (n * n)), offset(i / n % n), offset(i % n)];
            if o != [0.0; 3] {
                grid.push(std::array::from_fn(|j| (centre[j] + o[j]).clamp(-1.0, 1.0)));
            }
        }
        let tails: Vec<f64> = grid.iter().flat_map(|a| a[..d].to_vec()).collect();
        let mut fork = Fork::new(root, grid.len())?;
        let scores = finish_episodes(&mut fork, &tails, check)?;
        let mut best = 0;
        for (k, s) in scores.iter().enumerate() {
            if *s < scores[best] {
                best = k;
            }
        }
        let tail = grid[best];
        self.incumbent = Some(Incumbent {
            seq: (0..self.h).flat_map(|_| tail[..d].to_vec()).collect(),
            tail,
            score: scores[best],
            grid_score: scores[best],
        });
        Ok(())
    }

    /// The action to apply at `root`'s state (and whether it came from the baseline's
    /// sequence).
    fn decide(&mut self, root: &Env, check: &mut Check<'_>) -> Result<([f64; 3], bool)> {
        let (d, h) = (self.d, self.h);
        let step = self.steps;
        self.steps += 1;
        if let Some(inc) = self.incumbent.as_mut() {
            if !step.is_multiple_of(self.pc.replan_every) {
                return Ok(inc.apply(d, h));
            }
        }
        let m = self.pc.samples + 2;
        let sim = root.sim();
        let remaining = sim.remaining_control_steps() as usize;
        let h_eff = h.min(remaining).max(1);
        let spc = sim.metric_samples_per_control();
        let tail = (self.pc.terminal_horizons * (h * spc as usize) as f64)
            .min(remaining.saturating_sub(h_eff) as f64 * spc);
        let baseline = match &self.incumbent {
            Some(inc) => {
                self.mean.copy_from_slice(&inc.seq);
                (0..h).flat_map(|_| inc.tail[..d].to_vec()).collect()
            }
            None => baseline_sequence(root, &self.gains, h)?,
        };
        if self.first {
            if self.incumbent.is_none() {
                self.mean.copy_from_slice(&baseline);
            }
            self.first = false;
        }
        let mut fork = match self.fork.take() {
            Some(f) => f,
            None => Fork::new(root, m)?,
        };
        let mut best_cost = f64::INFINITY;
        let mut best = self.mean.clone();
        let mut best_is_baseline = false;
        let (sd, rho) = (self.pc.noise_std, self.pc.noise_correlation);
        let innov = (1.0 - rho * rho).sqrt();
        for it in 0..self.pc.iterations {
            // The candidates: the plan, the baseline's, perturbations of the plan.
            self.cands[..h * d].copy_from_slice(&self.mean);
            self.cands[h * d..2 * h * d].copy_from_slice(&baseline);
            for k in 2..m {
                let row = &mut self.cands[k * h * d..(k + 1) * h * d];
                let mut eps = [0.0f64; 3];
                for t in 0..h {
                    for j in 0..d {
                        let z: f64 = normal(&mut self.rng);
                        eps[j] = if t == 0 { z } else { rho * eps[j] + innov * z };
                        row[t * d + j] = (self.mean[t * d + j] + sd * eps[j]).clamp(-1.0, 1.0);
                    }
                }
            }
            fork.reset_from(root);
            for t in 0..h_eff {
                for k in 0..m {
                    let src = &self.cands[k * h * d + t * d..k * h * d + (t + 1) * d];
                    self.step_actions[k * d..(k + 1) * d].copy_from_slice(src);
                }
                fork.step(&self.step_actions)?;
                if fork.all_done() {
                    break;
                }
            }
            for k in 0..m {
                let mut c = fork.env(k).sim().projected_score(tail);
                if self.pc.deviation_cost > 0.0 {
                    let row = &self.cands[k * h * d..k * h * d + h_eff * d];
                    let dev: f64 = row
                        .iter()
                        .zip(&baseline[..h_eff * d])
                        .map(|(a, b)| (a - b) * (a - b))
                        .sum();
                    c += self.pc.deviation_cost * dev / h_eff as f64;
                }
                self.costs[k] = if c.is_finite() { c } else { f64::MAX };
            }
            for k in 0..m {
                if self.costs[k] < best_cost {
                    best_cost = self.costs[k];
                    best.copy_from_slice(&self.cands[k * h * d..(k + 1) * h * d]);
                    best_is_baseline = k == 1;
                }
            }
            if it + 1 < self.pc.iterations {
                self.update_mean(m);
            }
        }
        self.fork = Some(fork);
        let mut a = [0.0; 3];
        if self.incumbent.is_some() {
            self.challenge(root, &best, h_eff, check)?;
            let _ = self.rng.random::<u8>();
            return Ok(self.incumbent.as_mut().expect("set above").apply(d, h));
        }
        // The warm start: the best sequence shifted by one step, its last action held.
        a[..d].copy_from_slice(&best[..d]);
        self.mean[..(h - 1) * d].copy_from_slice(&best[d..]);
        self.mean[(h - 1) * d..].copy_from_slice(&best[(h - 1) * d..]);
        let _ = self.rng.random::<u8>(); // keeps the stream's position tied to the step count
        Ok((a, best_is_baseline))
    }

    /// Rolls up to [`FULL_CHECKS`] distinct challengers over their first `h_eff` steps
    /// and then the incumbent's constant gain to the episode's end: `best`, `best`'s
    /// first `replan_every` and first h_eff/2 steps spliced into the incumbent's plan
    /// (a local change, the rest of the plan kept, so that a long horizon's search still
    /// proposes short moves), then the last iteration's cheapest sequences. The cheapest
    /// challenger replaces the incumbent if its whole-episode score is lower.
    fn challenge(
        &mut self,
        root: &Env,
        best: &[f64],
        h_eff: usize,
        check: &mut Check<'_>,
    ) -> Result<()> {
        let (d, h) = (self.d, self.h);
        let m = self.pc.samples + 2;
        let inc = self.incumbent.as_ref().expect("hindsight");
        let mut order: Vec<usize> = (0..m).collect();
        order.sort_by(|i, j| self.costs[*i].total_cmp(&self.costs[*j]));
        let splice = |k: usize| -> Vec<f64> {
            let mut s = inc.seq.clone();
            s[..k * d].copy_from_slice(&best[..k * d]);
            s
        };
        let r = self.pc.replan_every.min(h_eff);
        let mut pool: Vec<Vec<f64>> = vec![best.to_vec(), splice(r), splice((h_eff / 2).max(r))];
        pool.extend(
            order
                .into_iter()
                .filter(|k| self.costs[*k] < f64::MAX)
                .map(|k| self.cands[k * h * d..(k + 1) * h * d].to_vec()),
        );
        let mut seqs: Vec<Vec<f64>> = Vec::with_capacity(FULL_CHECKS);
        for row in pool {
            if seqs.len() == FULL_CHECKS {
                break;
            }
            if !seqs.contains(&row) && row != inc.seq {
                seqs.push(row);
            }
        }
        if seqs.is_empty() {
            return Ok(());
        }
        let mut fork = Fork::new(root, seqs.len())?;
        let mut step = vec![0.0; seqs.len() * d];
        for t in 0..h_eff {
            for (k, row) in seqs.iter().enumerate() {
                step[k * d..(k + 1) * d].copy_from_slice(&row[t * d..(t + 1) * d]);
            }
            fork.step(&step)?;
        }
        let tails: Vec<f64> = seqs.iter().flat_map(|_| inc.tail[..d].to_vec()).collect();
        let scores = finish_episodes(&mut fork, &tails, check)?;
        let mut winner = None;
        let mut low = inc.score;
        for (k, s) in scores.iter().enumerate() {
            if *s < low {
                low = *s;
                winner = Some(k);
            }
        }
        if let Some(k) = winner {
            let seq = std::mem::take(&mut seqs[k]);
            let inc = self.incumbent.as_mut().expect("hindsight");
            inc.seq = seq;
            inc.score = low;
        }
        Ok(())
    }

    /// The plan ← the candidates' softmax(−cost / λ)-weighted mean, λ = temperature ×
    /// (mean cost − min cost).
    fn update_mean(&mut self, m: usize) {
        let (h, d) = (self.h, self.d);
        let finite: Vec<f64> = self.costs[..m]
            .iter()
            .copied()
            .filter(|c| *c < f64::MAX)
            .collect();
        if finite.is_empty() {
            return;
        }
        let cmin = finite.iter().copied().fold(f64::INFINITY, f64::min);
        let cmean = finite.iter().sum::<f64>() / finite.len() as f64;
        let lambda = self.pc.temperature * (cmean - cmin).max(1e-12);
        let mut wsum = 0.0;
        self.mean.iter_mut().for_each(|x| *x = 0.0);
        for k in 0..m {
            let w = if self.costs[k] < f64::MAX {
                (-(self.costs[k] - cmin) / lambda).exp()
            } else {
                0.0
            };
            wsum += w;
            for (x, c) in self
                .mean
                .iter_mut()
                .zip(&self.cands[k * h * d..(k + 1) * h * d])
            {
                *x += w * c;
            }
        }
        self.mean.iter_mut().for_each(|x| *x /= wsum);
    }
}

/// The tuned classical stack's action sequence over `h` control steps from `root`'s
/// state. Gains mode: its constant gains as the action log10(K / K0) (clipped into
/// [−1, 1]). Torques mode: the torques the classical stack (its velocity loop,
/// restarted, under those gains: [`Sim::classical_twin`]) commands from this state,
/// averaged over each control period, over max_torque (a torques action holds a torque
/// over the period, so this is the closest the action space comes to it).
pub fn baseline_sequence(root: &Env, gains: &Gains, h: usize) -> Result<Vec<f64>> {
    let sim = root.sim();
    let cfg = sim.config();
    match cfg.action_mode {
        ActionMode::Gains => {
            let k0 = Gains::from_array(cfg.k0);
            let a = gains.to_action(&k0).map(|x| x.clamp(-1.0, 1.0));
            Ok((0..h).flat_map(|_| a).collect())
        }
        ActionMode::Torques => {
            let mut twin = sim.classical_twin(gains.as_array())?;
            let per = (cfg.control_period / cfg.physics_dt).round() as usize;
            let mut out = Vec::with_capacity(h * 2);
            let mut last = [0.0; 2];
            let mut ended = false;
            for _ in 0..h {
                if !ended {
                    let mut sum = [0.0; 2];
                    let mut n = 0;
                    for _ in 0..per {
                        let o = twin.step(&[0.0; 3])?;
                        let tau = twin.commanded_torques();
                        sum[0] += tau[0];
                        sum[1] += tau[1];
                        n += 1;
                        if o.terminated || o.truncated {
                            ended = true;
                            break;
                        }
                    }
                    last = sum.map(|s| (s / n as f64 / cfg.max_torque).clamp(-1.0, 1.0));
                }
                out.extend_from_slice(&last);
            }
            Ok(out)
        }
    }
}
