//! The planners' building blocks (`ddmr::plan`): a fork of an episode is the episode's
//! future, bit for bit; the classical twin is the classical stack; the nominal model
//! is the truth when the world is nominal; the oracle is deterministic, replayable and
//! never worse than the baseline it always considers, and with hindsight never worse than
//! any constant gain of its grid; bad settings name themselves.

use ddmr::interrupt::never;
use ddmr::plan::{plan_episode, Fork, PlannerConfig, PlannerKind};
use ddmr::{
    ActionMode, DdmrError, Env, GainSource, InnerController, Scenario, ScenarioSource, SimConfig,
};

fn action(k: usize, i: usize, dim: usize) -> Vec<f64> {
    (0..dim)
        .map(|j| 0.6 * ((k * 7 + i * 3 + j) as f64 * 0.37).sin())
        .collect()
}

fn short(action_mode: ActionMode) -> SimConfig {
    SimConfig {
        action_mode,
        episode_seconds: 3.0,
        ..SimConfig::default()
    }
}

fn same_env(a: &Env, b: &Env) -> bool {
    let (sa, sb) = (a.sim(), b.sim());
    sa.state().map(f64::to_bits) == sb.state().map(f64::to_bits)
        && sa.metrics().score.to_bits() == sb.metrics().score.to_bits()
        && sa.metrics().chattering.to_bits() == sb.metrics().chattering.to_bits()
        && sa.metrics().episode_return.to_bits() == sb.metrics().episode_return.to_bits()
        && a.info_row().map(f64::to_bits) == b.info_row().map(f64::to_bits)
}

#[test]
fn forked_copies_replay_the_original_bit_for_bit() {
    // Noisy sensors with filters, payloads, faults, torque limits: every random stream
    // and filter state must be copied. Six copies: one SIMD group and two singles.
    for (mode, source) in [
        (ActionMode::Gains, "random"),
        (ActionMode::Gains, "ood"),
        (ActionMode::Torques, "torque"),
    ] {
        let cfg = SimConfig {
            episode_seconds: 8.0,
            obs_history: 4,
            ..short(mode)
        };
        let dim = cfg.action_dim();
        let mut env = Env::new(cfg, ScenarioSource::parse(source).unwrap()).unwrap();
        env.reset(7, None, None).unwrap();
        for k in 0..40 {
            env.step(&action(k, 0, dim)).unwrap();
        }
        let mut fork = Fork::new(&env, 6).unwrap();
        let mut other = Fork::new(&env, 6).unwrap();
        for k in 40..160 {
            let a = action(k, 0, dim);
            env.step(&a).unwrap();
            fork.step(&a.repeat(6)).unwrap();
            let b: Vec<f64> = (0..6).flat_map(|i| action(k, i + 1, dim)).collect();
            other.step(&b).unwrap();
        }
        for i in 0..6 {
            assert!(
                same_env(fork.env(i), &env),
                "{source}: copy {i} left the original"
            );
            assert!(
                !same_env(other.env(i), &env),
                "{source}: other actions, same future"
            );
        }
    }
}

#[test]
fn a_fork_stops_stepping_copies_whose_episode_ended() {
    let cfg = short(ActionMode::Torques);
    let mut env = Env::new(cfg, ScenarioSource::parse("paper").unwrap()).unwrap();
    env.reset(0, None, None).unwrap();
    let mut fork = Fork::new(&env, 5).unwrap();
    // Full torque on both wheels drives off the reference until it diverges.
    let mut steps = 0;
    while !fork.all_done() {
        fork.step(&[1.0; 10]).unwrap();
        steps += 1;
    }
    assert!(
        steps <= 60,
        "3 s episode: at most 60 control steps, took {steps}"
    );
    for i in 0..5 {
        assert!(fork.done(i));
    }
    assert!(Fork::new(&env, 0).is_err());
}

#[test]
fn the_classical_twin_is_the_classical_stack() {
    // A fixed-gains env and its twin (one physics step per control step) reach the same
    // state after the same simulated time.
    let cfg = SimConfig {
        gain_source: GainSource::Fixed,
        fixed_gains: Some([6.7, 46.5, 35.1]),
        ..short(ActionMode::Gains)
    };
    let mut env = Env::new(cfg, ScenarioSource::parse("random").unwrap()).unwrap();
    env.reset(3, None, None).unwrap();
    let mut twin = env.sim().classical_twin([6.7, 46.5, 35.1]).unwrap();
    for _ in 0..20 {
        env.step(&[0.0; 3]).unwrap();
    }
    for _ in 0..1000 {
        twin.step(&[0.0; 3]).unwrap();
    }
    assert_eq!(
        env.sim().state().map(f64::to_bits),
        twin.state().map(f64::to_bits)
    );
    assert_eq!(env.sim().time().to_bits(), twin.time().to_bits());
}

#[test]
fn the_nominal_model_is_the_truth_in_a_nominal_world() {
    // No fault, no disturbance, exact sensors, Table 1 parameters: the model a
    // practitioner plans on is the true robot, so the fair MPPI equals the oracle.
    let sc = Scenario {
        disturbance: None,
        ..Scenario::nominal()
    };
    let cfg = short(ActionMode::Gains);
    let mut env = Env::new(cfg, ScenarioSource::Fixed(sc)).unwrap();
    env.reset(1, None, None).unwrap();
    for k in 0..10 {
        env.step(&action(k, 0, 3)).unwrap();
    }
    let mut model = env.nominal_model().unwrap();
    for k in 10..40 {
        env.step(&action(k, 0, 3)).unwrap();
        model.step(&action(k, 0, 3)).unwrap();
    }
    assert_eq!(
        env.sim().state().map(f64::to_bits),
        model.sim().state().map(f64::to_bits)
    );
    // The same window search on both (the oracle's hindsight off: the MPPI has none).
    let pc = PlannerConfig {
        samples: 4,
        horizon: 4,
        iterations: 2,
        hindsight_grid: 0,
        ..PlannerConfig::default()
    };
    let run = |kind| {
        let mut e = Env::new(cfg, ScenarioSource::Fixed(sc)).unwrap();
        e.reset(1, None, None).unwrap();
        plan_episode(&mut e, kind, &pc, 1, &mut never).unwrap()
    };
    let (o, m) = (run(PlannerKind::Oracle), run(PlannerKind::Mppi));
    assert_eq!(o.metrics.score.to_bits(), m.metrics.score.to_bits());
    assert_eq!(o.actions, m.actions);
}

#[test]
fn the_nominal_model_forgets_the_fault_and_the_disturbance() {
    let mut env = Env::new(
        short(ActionMode::Gains),
        ScenarioSource::parse("paper").unwrap(),
    )
    .unwrap();
    env.reset(0, None, None).unwrap();
    let model = env.nominal_model().unwrap();
    assert!(model.sim().scenario().fault.is_none());
    assert!(model.sim().scenario().disturbance.is_none());
    assert!(model.sim().scenario().sensor_noise.is_none());
    assert_eq!(
        model.sim().scenario().reference,
        env.sim().scenario().reference
    );
}

/// The tuned baseline as an env: constant gains `g` under `inner`.
fn baseline_score(inner: InnerController, g: [f64; 3], source: &ScenarioSource, seed: u64) -> f64 {
    let cfg = SimConfig {
        inner_controller: inner,
        gain_source: GainSource::Fixed,
        fixed_gains: Some(g),
        ..short(ActionMode::Gains)
    };
    let mut env = Env::new(cfg, *source).unwrap();
    env.reset(seed, None, None).unwrap();
    env.run_episode(&[0.0; 3]).unwrap().score
}

#[test]
fn the_oracle_is_deterministic_replayable_and_beats_its_baseline() {
    let g = [6.73, 46.55, 35.11]; // about the shipped tuned ASMC gains
    let pc = PlannerConfig {
        samples: 8,
        horizon: 8,
        iterations: 2,
        baseline_gains: Some(g),
        ..PlannerConfig::default()
    };
    for (mode, inner) in [
        (ActionMode::Gains, InnerController::Asmc),
        (ActionMode::Gains, InnerController::Pid),
        (ActionMode::Torques, InnerController::Asmc),
    ] {
        let cfg = SimConfig {
            inner_controller: inner,
            k0: g,
            ..short(mode)
        };
        for seed in [0u64, 1] {
            let source = ScenarioSource::parse("random").unwrap();
            let run = || {
                let mut e = Env::new(cfg, source).unwrap();
                e.reset(seed, None, None).unwrap();
                plan_episode(&mut e, PlannerKind::Oracle, &pc, seed, &mut never).unwrap()
            };
            let (a, b) = (run(), run());
            assert_eq!(a.actions, b.actions, "deterministic");
            assert_eq!(a.metrics.score.to_bits(), b.metrics.score.to_bits());
            // The applied actions, replayed through a plain env, give the same episode.
            let mut e = Env::new(cfg, source).unwrap();
            e.reset(seed, None, None).unwrap();
            let d = cfg.action_dim();
            for step in a.actions.chunks(d) {
                e.step(step).unwrap();
            }
            assert_eq!(e.sim().metrics().score.to_bits(), a.metrics.score.to_bits());
            if mode == ActionMode::Gains {
                let base = baseline_score(inner, g, &source, seed);
                assert!(
                    a.metrics.score <= base,
                    "{inner:?} seed {seed}: oracle {} > tuned baseline {base}",
                    a.metrics.score
                );
            }
        }
    }
}

/// The whole-episode score of constant action `a` in gains mode around K0 = `g`.
fn constant_action_score(cfg: SimConfig, a: [f64; 3], source: &ScenarioSource, seed: u64) -> f64 {
    let mut env = Env::new(cfg, *source).unwrap();
    env.reset(seed, None, None).unwrap();
    env.run_episode(&a).unwrap().score
}

#[test]
fn with_hindsight_the_oracle_beats_every_constant_gain_of_its_grid() {
    // The grid's best whole-episode score is the planner's starting incumbent, and an
    // incumbent is only replaced by a plan whose whole episode scores lower: the
    // episode never scores above any constant gain of the grid, diverging ones included.
    let g = [6.73, 46.55, 35.11];
    for (inner, source, replan) in [
        (InnerController::Asmc, "random", 1),
        (InnerController::Smc, "ood", 2),
        (InnerController::Asmc, "ood", 3),
    ] {
        let cfg = SimConfig {
            inner_controller: inner,
            k0: g,
            ..short(ActionMode::Gains)
        };
        let pc = PlannerConfig {
            samples: 6,
            horizon: 6,
            iterations: 2,
            baseline_gains: Some(g),
            replan_every: replan,
            ..PlannerConfig::default()
        };
        let source = ScenarioSource::parse(source).unwrap();
        for seed in [0u64, 3] {
            let mut grid = Vec::new();
            for i in 0..27 {
                let o = |j: usize| [-0.3, 0.0, 0.3][j];
                let a = [o(i / 9), o(i / 3 % 3), o(i % 3)];
                grid.push(constant_action_score(cfg, a, &source, seed));
            }
            let best = grid.iter().copied().fold(f64::INFINITY, f64::min);
            let mut e = Env::new(cfg, source).unwrap();
            e.reset(seed, None, None).unwrap();
            let out = plan_episode(&mut e, PlannerKind::Oracle, &pc, seed, &mut never).unwrap();
            let (hs, ha) = out.hindsight.expect("gains-mode oracle has hindsight");
            assert_eq!(
                hs.to_bits(),
                best.to_bits(),
                "the grid's best, as a plain env scores it"
            );
            assert_eq!(
                constant_action_score(cfg, ha, &source, seed).to_bits(),
                hs.to_bits()
            );
            assert!(
                out.metrics.score <= best,
                "{inner:?} {source:?} seed {seed}: oracle {} > grid best {best}",
                out.metrics.score
            );
            assert!(!out.metrics.diverged || grid.iter().all(|s| *s >= 10.0));
        }
    }
    // The fair MPPI and torques mode have no hindsight.
    let cfg = SimConfig {
        k0: g,
        ..short(ActionMode::Gains)
    };
    let pc = PlannerConfig {
        samples: 2,
        horizon: 4,
        iterations: 1,
        ..PlannerConfig::default()
    };
    let source = ScenarioSource::parse("random").unwrap();
    let mut e = Env::new(cfg, source).unwrap();
    e.reset(1, None, None).unwrap();
    assert!(plan_episode(&mut e, PlannerKind::Mppi, &pc, 1, &mut never)
        .unwrap()
        .hindsight
        .is_none());
}

#[test]
fn the_oracle_with_only_the_baseline_is_the_baseline() {
    // An infinite deviation cost leaves the baseline's sequence the only affordable one.
    let g = [6.73, 46.55, 35.11];
    let pc = PlannerConfig {
        samples: 4,
        horizon: 4,
        iterations: 1,
        deviation_cost: 1e9,
        baseline_gains: Some(g),
        hindsight_grid: 0,
        ..PlannerConfig::default()
    };
    let cfg = SimConfig {
        k0: g,
        ..short(ActionMode::Gains)
    };
    let source = ScenarioSource::parse("random").unwrap();
    let mut e = Env::new(cfg, source).unwrap();
    e.reset(5, None, None).unwrap();
    let out = plan_episode(&mut e, PlannerKind::Oracle, &pc, 5, &mut never).unwrap();
    assert!(out.actions.iter().all(|a| *a == 0.0));
    let base = baseline_score(InnerController::Asmc, g, &source, 5);
    assert_eq!(out.metrics.score.to_bits(), base.to_bits());
}

#[test]
fn bad_planner_settings_name_the_setting() {
    let cfg = short(ActionMode::Gains);
    let mut env = Env::new(cfg, ScenarioSource::parse("paper").unwrap()).unwrap();
    env.reset(0, None, None).unwrap();
    let with = |f: fn(&mut PlannerConfig)| {
        let mut pc = PlannerConfig::default();
        f(&mut pc);
        pc
    };
    let cases: [(&str, PlannerConfig); 11] = [
        ("hindsight_grid", with(|c| c.hindsight_grid = 10)),
        ("hindsight_span", with(|c| c.hindsight_span = f64::INFINITY)),
        ("replan_every", with(|c| c.replan_every = 0)),
        ("replan_every", with(|c| c.replan_every = 17)),
        ("samples", with(|c| c.samples = 0)),
        ("horizon", with(|c| c.horizon = 61)),
        ("horizon", with(|c| c.horizon = 0)),
        ("iterations", with(|c| c.iterations = 0)),
        ("temperature", with(|c| c.temperature = f64::NAN)),
        ("noise_std", with(|c| c.noise_std = -1.0)),
        (
            "baseline_gains",
            with(|c| c.baseline_gains = Some([1.0, 0.0, 1.0])),
        ),
    ];
    for (field, pc) in cases {
        match plan_episode(&mut env.clone(), PlannerKind::Oracle, &pc, 0, &mut never) {
            Err(DdmrError::InvalidConfig { field: f, .. }) => {
                assert_eq!(f, format!("planner.{field}"))
            }
            other => panic!("{field}: expected an InvalidConfig, got {other:?}"),
        }
    }
}
