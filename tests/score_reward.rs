//! `reward_mode = "score"` (docs/env.md "Reward"): the reward is minus the step's
//! increment of the episode score's terms, so the undiscounted return is minus the
//! episode's score plus the score of the reset state (its position error / 0.1 m),
//! through truncation and divergence alike; the terms sum to the reward; the SIMD
//! kernel gives the same rewards bit for bit.

use ddmr::{ActionMode, GainSource, RewardMode, ScenarioSource, Sim, SimConfig};

fn score_cfg(action_mode: ActionMode, gain_source: GainSource) -> SimConfig {
    SimConfig {
        action_mode,
        gain_source,
        reward_mode: RewardMode::Score,
        episode_seconds: 6.0,
        ..SimConfig::default()
    }
}

/// A varying action of amplitude `scale`; `scale` > 1: full torque forward on both
/// wheels (which drives off the reference).
fn action(k: usize, i: usize, dim: usize, scale: f64) -> Vec<f64> {
    if scale > 1.0 {
        return vec![1.0; dim];
    }
    (0..dim)
        .map(|j| scale * ((k * 7 + i * 3 + j) as f64 * 0.37).sin())
        .collect()
}

/// Runs one episode; returns (return, score, score of the reset state, diverged).
fn episode(cfg: SimConfig, source: &str, seed: u64, scale: f64) -> (f64, f64, f64, bool) {
    let mut sim = Sim::new(cfg).unwrap();
    sim.reset(seed, &ScenarioSource::parse(source).unwrap(), None)
        .unwrap();
    let [xe, ye, _] = sim.errors();
    let s0 = (xe * xe + ye * ye).sqrt() / 0.1;
    let mut ret = 0.0;
    for k in 0.. {
        let o = sim.step(&action(k, 0, cfg.action_dim(), scale)).unwrap();
        assert!(
            (o.terms.total() - o.reward).abs() <= 1e-15,
            "terms sum to the reward"
        );
        if cfg.reward_mode == RewardMode::Score {
            assert_eq!(o.terms.heading, 0.0);
            assert_eq!(o.terms.smoothness, 0.0);
        }
        ret += o.reward;
        if o.terminated || o.truncated {
            break;
        }
    }
    let m = sim.metrics();
    (ret, m.score, s0, m.diverged)
}

#[test]
fn the_return_is_minus_the_score_plus_the_reset_states() {
    let mut diverged = 0;
    for (mode, gs, scale) in [
        (ActionMode::Gains, GainSource::Agent, 0.8),
        (ActionMode::Gains, GainSource::Fixed, 0.0),
        (ActionMode::Torques, GainSource::Agent, 0.3),
        (ActionMode::Torques, GainSource::Agent, 1.0),
        (ActionMode::Torques, GainSource::Agent, 2.0),
    ] {
        for source in ["random", "ood", "paper"] {
            for seed in 0..3 {
                let (ret, score, s0, div) = episode(score_cfg(mode, gs), source, seed, scale);
                diverged += div as u32;
                assert!(
                    (ret - (s0 - score)).abs() < 1e-9,
                    "{mode:?} {source} {seed}: return {ret} vs −score + S0 = {}",
                    s0 - score
                );
            }
        }
    }
    assert!(diverged > 0, "the divergence path is exercised");
}

#[test]
fn the_shaped_reward_is_unchanged_and_the_score_reward_differs() {
    let shaped = SimConfig {
        reward_mode: RewardMode::Shaped,
        ..score_cfg(ActionMode::Gains, GainSource::Agent)
    };
    let (r_shaped, score_a, _, _) = episode(shaped, "random", 1, 0.5);
    let (r_score, score_b, _, _) = episode(
        score_cfg(ActionMode::Gains, GainSource::Agent),
        "random",
        1,
        0.5,
    );
    assert_eq!(
        score_a.to_bits(),
        score_b.to_bits(),
        "the physics is the same"
    );
    assert!((r_shaped - r_score).abs() > 1e-6);
}

#[test]
fn the_simd_kernel_gives_the_same_score_rewards() {
    let cfg = score_cfg(ActionMode::Gains, GainSource::Agent);
    let src = ScenarioSource::parse("random").unwrap();
    let mut lanes: Vec<Sim> = (0..4).map(|_| Sim::new(cfg).unwrap()).collect();
    let mut single = lanes.clone();
    for i in 0..4 {
        lanes[i].reset(10 + i as u64, &src, None).unwrap();
        single[i].reset(10 + i as u64, &src, None).unwrap();
    }
    for k in 0..120 {
        let acts: Vec<Vec<f64>> = (0..4).map(|i| action(k, i, 3, 0.7)).collect();
        let [a, b, c, d] = &mut lanes[..] else {
            unreachable!()
        };
        let out = Sim::step4(
            [a, b, c, d],
            [&acts[0][..], &acts[1][..], &acts[2][..], &acts[3][..]],
            &mut ddmr::sim::ExoTable::new(),
        )
        .unwrap();
        for i in 0..4 {
            let o = single[i].step(&acts[i]).unwrap();
            assert_eq!(o.reward.to_bits(), out[i].reward.to_bits());
        }
    }
}
