//! Long calls stop when their check says so (`ddmr::interrupt`), between whole units of
//! work, and leave an env that a reset recovers; a batch step in rounds gives the
//! numbers of single envs, bit for bit, whatever the rounds and threads.

use ddmr::batch::{AutoresetMode, Batch, BatchOut, ROUND_PHYSICS_STEPS};
use ddmr::interrupt::{never, Interrupted};
use ddmr::plan::{plan_episode, PlannerConfig, PlannerKind};
use ddmr::{DdmrError, Env, GainSource, Scenario, ScenarioSource, SimConfig};

/// A check that lets `n` calls pass and stops at the next.
fn stop_after(n: usize) -> impl FnMut() -> Result<(), Interrupted> {
    let mut calls = 0;
    move || {
        calls += 1;
        if calls > n {
            Err(Interrupted)
        } else {
            Ok(())
        }
    }
}

fn fixed_paper(episode_seconds: f64) -> Env {
    let cfg = SimConfig {
        gain_source: GainSource::Fixed,
        episode_seconds,
        ..SimConfig::default()
    };
    Env::new(cfg, ScenarioSource::Fixed(Scenario::paper())).unwrap()
}

#[test]
fn an_interrupted_episode_stops_after_whole_control_steps_and_a_reset_recovers() {
    let mut env = fixed_paper(20.0);
    env.reset(0, None, None).unwrap();
    let r = env.run_episode_checked(&[0.0; 3], &mut stop_after(7));
    assert_eq!(r.unwrap_err(), DdmrError::Interrupted);
    // the check runs after each control step: 7 passed, the 8th stopped it
    assert_eq!(env.sim().control_steps_taken(), 8);
    assert_eq!(env.sim().time().to_bits(), (8.0 * 0.05f64).to_bits());
    env.reset(1, None, None).unwrap();
    let after = env.run_episode(&[0.0; 3]).unwrap();
    let mut fresh = fixed_paper(20.0);
    fresh.reset(1, None, None).unwrap();
    let want = fresh.run_episode(&[0.0; 3]).unwrap();
    assert_eq!(after.score.to_bits(), want.score.to_bits());
    assert_eq!(after.rmse_x.to_bits(), want.rmse_x.to_bits());
}

#[test]
fn a_check_that_never_stops_changes_no_number() {
    let mut a = fixed_paper(20.0);
    let mut b = fixed_paper(20.0);
    a.reset(4, None, None).unwrap();
    b.reset(4, None, None).unwrap();
    let ma = a.run_episode(&[0.0; 3]).unwrap();
    let mb = b.run_episode_checked(&[0.0; 3], &mut never).unwrap();
    assert_eq!(format!("{ma:?}"), format!("{mb:?}"));
}

/// A batch config whose control step is 10 000 physics steps, so that a round holds only
/// a few envs.
fn long_step_config() -> SimConfig {
    SimConfig {
        control_period: 10.0,
        episode_seconds: 30.0,
        ..SimConfig::default()
    }
}

struct Bufs {
    obs: Vec<f32>,
    reward: Vec<f64>,
    term: Vec<bool>,
    trunc: Vec<bool>,
    reset: Vec<bool>,
    final_obs: Vec<f32>,
}

impl Bufs {
    fn new(n: usize, d: usize) -> Bufs {
        Bufs {
            obs: vec![0.0; n * d],
            reward: vec![0.0; n],
            term: vec![false; n],
            trunc: vec![false; n],
            reset: vec![false; n],
            final_obs: vec![0.0; n * d],
        }
    }
    fn out(&mut self) -> BatchOut<'_> {
        BatchOut {
            obs: &mut self.obs,
            reward: &mut self.reward,
            terminated: &mut self.term,
            truncated: &mut self.trunc,
            reset: &mut self.reset,
            final_obs: &mut self.final_obs,
            info: &mut [],
            final_info: &mut [],
        }
    }
}

#[test]
fn a_batch_step_in_rounds_equals_single_envs_bit_for_bit() {
    let cfg = long_step_config();
    let per_round = (ROUND_PHYSICS_STEPS / 10_000).next_multiple_of(4);
    let n = 2 * per_round + 3; // two whole rounds and a short one
    for threads in [1, 2] {
        let mut b = Batch::new(
            cfg,
            ScenarioSource::Random,
            n,
            AutoresetMode::SameStep,
            None,
            threads,
        )
        .unwrap();
        let (d, a) = (b.obs_dim(), b.action_dim());
        let seeds: Vec<u64> = (0..n as u64).map(|i| 50 + i).collect();
        let mut bufs = Bufs::new(n, d);
        b.reset_all(&seeds, &mut bufs.obs, &mut []).unwrap();
        let mut singles: Vec<Env> = seeds
            .iter()
            .map(|&s| {
                let mut e = Env::new(cfg, ScenarioSource::Random).unwrap();
                e.reset(s, None, None).unwrap();
                e
            })
            .collect();
        let actions: Vec<f64> = (0..n * a).map(|k| ((k % 5) as f64 - 2.0) / 3.0).collect();
        let mut rounds = 0;
        b.step_checked(&actions, &seeds, bufs.out(), &mut || {
            rounds += 1;
            Ok(())
        })
        .unwrap();
        assert_eq!(rounds, 2, "checks between the three rounds");
        let mut obs = vec![0.0f32; d];
        for (i, e) in singles.iter_mut().enumerate() {
            let r = e.step(&actions[i * a..(i + 1) * a]).unwrap();
            e.observe(&mut obs);
            assert_eq!(bufs.reward[i].to_bits(), r.reward.to_bits(), "env {i}");
            assert_eq!(&bufs.obs[i * d..(i + 1) * d], &obs[..], "env {i}");
        }
    }
}

#[test]
fn an_interrupted_batch_step_refuses_to_step_until_a_reset() {
    let cfg = long_step_config();
    let per_round = (ROUND_PHYSICS_STEPS / 10_000).next_multiple_of(4);
    let n = 3 * per_round;
    let mut b = Batch::new(
        cfg,
        ScenarioSource::Random,
        n,
        AutoresetMode::NextStep,
        None,
        2,
    )
    .unwrap();
    let (d, a) = (b.obs_dim(), b.action_dim());
    let seeds: Vec<u64> = (0..n as u64).collect();
    let mut bufs = Bufs::new(n, d);
    b.reset_all(&seeds, &mut bufs.obs, &mut []).unwrap();
    let actions = vec![0.0; n * a];
    let r = b.step_checked(&actions, &seeds, bufs.out(), &mut stop_after(1));
    assert_eq!(r.unwrap_err(), DdmrError::Interrupted);
    // two rounds stepped, the third not
    let steps: Vec<u64> = (0..n).map(|i| b.sim(i).control_steps_taken()).collect();
    assert!(steps[..2 * per_round].iter().all(|&s| s == 1), "{steps:?}");
    assert!(steps[2 * per_round..].iter().all(|&s| s == 0), "{steps:?}");
    let again = b.step(&actions, &seeds, bufs.out());
    assert_eq!(again.unwrap_err(), DdmrError::StepInterrupted);
    b.reset_all(&seeds, &mut bufs.obs, &mut []).unwrap();
    b.step(&actions, &seeds, bufs.out()).unwrap();
    assert!((0..n).all(|i| b.sim(i).control_steps_taken() == 1));
}

#[test]
fn an_interrupted_reset_all_must_be_repeated_before_a_step() {
    let n = 8;
    let mut b = Batch::new(
        SimConfig::default(),
        ScenarioSource::Random,
        n,
        AutoresetMode::NextStep,
        None,
        1,
    )
    .unwrap();
    let (d, a) = (b.obs_dim(), b.action_dim());
    let seeds: Vec<u64> = (0..n as u64).collect();
    let mut bufs = Bufs::new(n, d);
    b.reset_all(&seeds, &mut bufs.obs, &mut []).unwrap();
    let r = b.reset_all_checked(&seeds, &mut bufs.obs, &mut [], &mut stop_after(3));
    assert_eq!(r.unwrap_err(), DdmrError::Interrupted);
    let actions = vec![0.0; n * a];
    assert_eq!(
        b.step(&actions, &seeds, bufs.out()).unwrap_err(),
        DdmrError::StepInterrupted
    );
    b.reset_all(&seeds, &mut bufs.obs, &mut []).unwrap();
    b.step(&actions, &seeds, bufs.out()).unwrap();
}

#[test]
fn a_planned_episode_stops_before_a_control_step() {
    let cfg = SimConfig {
        episode_seconds: 2.0,
        ..SimConfig::default()
    };
    // The window search alone (no hindsight): checked before each control step.
    let pc = PlannerConfig {
        samples: 4,
        horizon: 4,
        hindsight_grid: 0,
        ..PlannerConfig::default()
    };
    let mut env = Env::new(cfg, ScenarioSource::Fixed(Scenario::paper())).unwrap();
    env.reset(0, None, None).unwrap();
    let r = plan_episode(&mut env, PlannerKind::Oracle, &pc, 0, &mut stop_after(3));
    assert_eq!(r.unwrap_err(), DdmrError::Interrupted);
    // three planned and applied, the fourth stopped
    assert_eq!(env.sim().control_steps_taken(), 3);
    // With hindsight the grid's whole-episode rollouts are checked every control step too:
    // stopped before the episode's first step.
    let pc = PlannerConfig {
        hindsight_grid: 3,
        ..pc
    };
    let mut env = Env::new(cfg, ScenarioSource::Fixed(Scenario::paper())).unwrap();
    env.reset(0, None, None).unwrap();
    let r = plan_episode(&mut env, PlannerKind::Oracle, &pc, 0, &mut stop_after(3));
    assert_eq!(r.unwrap_err(), DdmrError::Interrupted);
    assert_eq!(env.sim().control_steps_taken(), 0);
}
