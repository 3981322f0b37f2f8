//! One environment as Gymnasium sees it (docs/env.md): a closed loop, the source its
//! episodes' scenarios are drawn from, and what its last step returned. The single env
//! (`ddmr_env._core.Sim`) is one of these and every slot of a [`Batch`] is one, so both
//! reset, step and report their info the same way.
//!
//! [`Batch`]: crate::batch::Batch

use serde::{Deserialize, Serialize};

use crate::error::{DdmrError, Result};
use crate::info::{write_info_row, INFO_WIDTH};
use crate::interrupt::{never, Check};
use crate::metrics::EpisodeMetrics;
use crate::scenario::{InitialStateOverride, ScenarioSource};
use crate::sim::{ExoTable, Sim, SimConfig, StepOut};
use crate::state;

/// A closed loop with its scenario source and its last step.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Env {
    sim: Sim,
    /// Where each episode's scenario comes from (a sampler, or one fixed scenario).
    source: ScenarioSource,
    /// The last step's result; the default (all zero) right after a reset.
    last: StepOut,
}

impl Env {
    /// An env with a validated configuration, not yet reset.
    pub fn new(cfg: SimConfig, source: ScenarioSource) -> Result<Env> {
        Ok(Env {
            sim: Sim::new(cfg)?,
            source,
            last: StepOut::default(),
        })
    }

    /// Starts an episode with `seed`. The scenario is drawn from `scenario` if given (for
    /// this episode only: Gymnasium's `reset(options={"scenario": ...})`), else from
    /// the env's source; `init` overrides parts of its initial state.
    pub fn reset(
        &mut self,
        seed: u64,
        scenario: Option<&ScenarioSource>,
        init: Option<&InitialStateOverride>,
    ) -> Result<()> {
        self.last = StepOut::default();
        self.sim.reset(seed, scenario.unwrap_or(&self.source), init)
    }

    /// One control step under `action` (see [`Sim::step`]).
    pub fn step(&mut self, action: &[f64]) -> Result<StepOut> {
        let out = self.sim.step(action)?;
        self.last = out;
        Ok(out)
    }

    /// Runs to the end of the episode under a constant action; returns its metrics.
    pub fn run_episode(&mut self, action: &[f64]) -> Result<EpisodeMetrics> {
        self.run_episode_checked(action, &mut never)
    }

    /// [`Env::run_episode`], calling `check` after every control step but the last (see
    /// [`crate::interrupt`]).
    pub fn run_episode_checked(
        &mut self,
        action: &[f64],
        check: &mut Check<'_>,
    ) -> Result<EpisodeMetrics> {
        loop {
            let o = self.step(action)?;
            if o.terminated || o.truncated {
                return Ok(self.sim.metrics());
            }
            check()?;
        }
    }

    /// One control step of four envs in SIMD lanes ([`Sim::step4`]): the same numbers
    /// as four [`Env::step`]s; `table` as in [`Sim::step4`].
    pub fn step4(
        envs: [&mut Env; 4],
        actions: [&[f64]; 4],
        table: &mut ExoTable,
    ) -> Result<[StepOut; 4]> {
        let [a, b, c, d] = envs;
        let out = Sim::step4(
            [&mut a.sim, &mut b.sim, &mut c.sim, &mut d.sim],
            actions,
            table,
        )?;
        for (e, o) in [a, b, c, d].into_iter().zip(out) {
            e.last = o;
        }
        Ok(out)
    }

    /// Writes the observation into `obs` (length [`Sim::observation_dim`]).
    #[inline]
    pub fn observe(&self, obs: &mut [f32]) {
        self.sim.observe(obs);
    }

    /// Writes the info row ([`crate::info::INFO_FIELDS`]) into `row`
    /// (length [`INFO_WIDTH`]).
    #[inline]
    pub fn write_info(&self, row: &mut [f64]) {
        write_info_row(&self.sim, &self.last, row);
    }

    /// The info row as an array.
    pub fn info_row(&self) -> [f64; INFO_WIDTH] {
        let mut row = [0.0; INFO_WIDTH];
        self.write_info(&mut row);
        row
    }

    /// This env with its simulation replaced by [`Sim::nominal_model`]: what the fair
    /// MPPI plans on.
    pub fn nominal_model(&self) -> Result<Env> {
        Ok(Env {
            sim: self.sim.nominal_model()?,
            source: self.source,
            last: self.last,
        })
    }

    pub fn sim(&self) -> &Sim {
        &self.sim
    }
    pub fn source(&self) -> &ScenarioSource {
        &self.source
    }
    /// Replaces the source the next resets draw from.
    pub fn set_source(&mut self, source: ScenarioSource) {
        self.source = source;
    }
    pub fn last(&self) -> &StepOut {
        &self.last
    }

    /// Restores an env saved with serde (its JSON value), checking what a reset would
    /// have: the config, the scenarios and a finite state.
    pub fn from_value(v: serde_json::Value) -> Result<Env> {
        Env::from_value_of_format(v, state::STATE_FORMAT)
    }

    /// [`Env::from_value`] for a value out of a saved state of `format` (its errors say
    /// which format did not parse).
    fn from_value_of_format(v: serde_json::Value, format: u64) -> Result<Env> {
        let mut env: Env =
            serde_json::from_value(v).map_err(|e| state::unreadable("env", format, e))?;
        env.after_restore()?;
        Ok(env)
    }

    /// The saved state of `_core.Sim` (`get_state`, pickling): `{"format": 2, "env": ...}`
    /// ([`crate::state`]); [`Env::from_state`] continues it bitwise.
    pub fn to_state(&self) -> String {
        state::stamp(serde_json::json!({ "env": self })).to_string()
    }

    /// Restores an env saved by [`Env::to_state`]. A state without a format (format 1:
    /// saved before the field) is read as before: `{"env": ...}`, or 0.2's
    /// `{"sim", "source", "last"}` with the Sim as an object or as a JSON string and the
    /// source as its spec string. Any other format is refused ([`crate::state::open`]).
    pub fn from_state(saved: &str) -> Result<Env> {
        use serde_json::Value;
        let (mut v, format) = state::open(saved, "sim")?;
        if let Some(env) = v.get_mut("env") {
            return Env::from_value_of_format(env.take(), format);
        }
        let bad = |m: String| DdmrError::InvalidState(m);
        if format != state::UNVERSIONED_FORMAT {
            return Err(bad(format!(
                "sim: a state of format {format} has no `env` field"
            )));
        }
        let sim = match v["sim"].take() {
            Value::String(s) => serde_json::from_str(&s).map_err(|e| bad(format!("sim: {e}")))?,
            Value::Null => return Err(bad("no `env` field".into())),
            other => other,
        };
        let source = match v["source"].take() {
            Value::String(s) if s.trim_start().starts_with('{') => {
                serde_json::from_str(&s).map_err(|e| bad(format!("source: {e}")))?
            }
            Value::String(s) => Value::String(s),
            _ => return Err(bad("no `source` field".into())),
        };
        let last = v["last"].take();
        let env = serde_json::json!({"sim": sim, "source": source, "last": last});
        Env::from_value_of_format(env, format)
    }

    /// Checks a deserialised env and recomputes what its saved state leaves out.
    pub(crate) fn after_restore(&mut self) -> Result<()> {
        self.source
            .validate()
            .map_err(|e| DdmrError::InvalidState(format!("env.source: {e}")))?;
        self.sim.after_restore()
    }
}
