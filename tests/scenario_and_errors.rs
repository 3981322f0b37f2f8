//! Seeding and reproducibility, the scenario sampler, configuration and action errors,
//! divergence handling and the reward's bookkeeping (docs/env.md, STYLE.md 7 and 10).

use ddmr::control::asmc::AsmcConfig;
use ddmr::fault::Wheel;
use ddmr::rng;
use ddmr::scenario::sample_random;
use ddmr::{
    ActionMode, DdmrError, FaultKind, GainSource, Reference, RobotParams, Scenario, ScenarioSource,
    Sim, SimConfig,
};
use rand::RngCore;

fn field_of(e: &DdmrError) -> &str {
    match e {
        DdmrError::InvalidConfig { field, .. } => field,
        other => panic!("expected InvalidConfig, got {other:?}"),
    }
}

// ---------------------------------------------------------------------------------
// the seeded sampler

/// Regression values: they pin the portable ChaCha8 stream (seed 42, stream 0) and the
/// draw order of `sample_random` (payload, fault, disturbance, reference, offset). They
/// were computed once with this crate; a change here means every seeded scenario of
/// every user changed.
#[test]
fn seeded_random_draw_is_pinned() {
    let mut r = rng::stream(42, rng::STREAM_SCENARIO);
    assert_eq!(
        [r.next_u64(), r.next_u64(), r.next_u64()],
        [
            12578764544318200737,
            17529487244874322312,
            7886285670807131020
        ]
    );
    let mut r = rng::stream(42, rng::STREAM_SCENARIO);
    assert_eq!(rng::uniform(&mut r, 0.0, 1.0), 0.6818961923066714);

    let s = sample_random(&mut rng::stream(42, rng::STREAM_SCENARIO));
    assert_eq!(s.params.mc, 29.6382285552747);
    assert_eq!(s.params.ic, 4.207847610548287);
    let f = s.fault.expect("seed 42 draws a fault");
    assert_eq!(f.kind, FaultKind::KinematicLoe);
    assert_eq!(f.k_r, 0.6764163127184042);
    assert_eq!(f.k_l, 0.4731563274847096);
    assert_eq!(f.onset, 3.7995064434838994);
    let d = s.disturbance.expect("random always disturbs");
    assert_eq!(d.amplitude, [0.15402027979895483, 1.2058091507634403]);
    assert_eq!(d.phase, [4.845899007720681, 1.4990754276703881]);
    assert_eq!(
        s.reference,
        Reference::FigureEight {
            size: 3.9139805378322823,
            omega: 0.2889467855486501,
            phase: 5.666196440584801,
        }
    );
    assert_eq!(s.initial_state.x, -2.4483942825711953);
    assert_eq!(s.initial_state.y, -2.232260861169874);
    assert_eq!(s.initial_state.theta, 0.5034032435251687);
    assert_eq!(s.torque_limit, Some(10.0));
}

#[test]
fn same_seed_same_draw_different_seed_differs() {
    let draw = |seed| sample_random(&mut rng::stream(seed, rng::STREAM_SCENARIO));
    assert_eq!(draw(42), draw(42));
    assert_eq!(draw(42).to_json(), draw(42).to_json());
    assert_ne!(draw(42), draw(43));
    assert_ne!(draw(0), draw(1));
    // Streams are independent: the NN stream of the same seed is not the scenario's.
    let a = rng::stream(42, rng::STREAM_SCENARIO).next_u64();
    let b = rng::stream(42, rng::STREAM_NN).next_u64();
    assert_ne!(a, b);
}

/// Everything the sampler draws is a valid scenario and respects docs/env.md's ranges.
#[test]
fn random_draws_are_valid_and_in_range() {
    let mut r = rng::stream(1, rng::STREAM_SCENARIO);
    for _ in 0..500 {
        let s = sample_random(&mut r);
        s.validate().unwrap();
        let (m0, i0) = (s.params.m0(), s.params.i0());
        assert!((17.51 - 1e-9..=37.51 + 1e-9).contains(&m0), "m0 = {m0}");
        assert!((0.57 - 1e-9..=4.57 + 1e-9).contains(&i0), "I0 = {i0}");
        if let Some(f) = s.fault {
            assert!(matches!(
                f.kind,
                FaultKind::KinematicLoe | FaultKind::TorqueLoe
            ));
            assert!((0.3..0.9).contains(&f.k_r) && (0.3..0.9).contains(&f.k_l));
            assert!((2.0..14.0).contains(&f.onset));
            assert_eq!(f.stuck_wheel, Wheel::Right);
        }
        assert_eq!(s.initial_state.v, 0.0);
        assert_eq!(s.initial_state.w, 0.0);
        let p0 = s.reference.eval(0.0);
        let off = (s.initial_state.x - p0.x).hypot(s.initial_state.y - p0.y);
        assert!(off <= 0.5 + 1e-12, "start offset {off}");
    }
}

// ---------------------------------------------------------------------------------
// reproducible rollouts

fn rollout_bits(cfg: SimConfig, source: &ScenarioSource, seed: u64) -> Vec<u64> {
    let mut sim = Sim::new(cfg).unwrap();
    sim.reset(seed, source, None).unwrap();
    let mut bits = Vec::new();
    let mut obs = vec![0.0f32; sim.observation_dim()];
    let mut acts = rng::stream(seed, 1234);
    loop {
        let a: Vec<f64> = (0..cfg.action_dim())
            .map(|_| rng::uniform(&mut acts, -1.0, 1.0))
            .collect();
        let o = sim.step(&a).unwrap();
        bits.extend(sim.state().iter().map(|v| v.to_bits()));
        bits.push(o.reward.to_bits());
        sim.observe(&mut obs);
        bits.extend(obs.iter().map(|v| v.to_bits() as u64));
        let k = sim.gains();
        bits.extend([k.kx, k.ky, k.kth].map(f64::to_bits));
        if o.terminated || o.truncated {
            return bits;
        }
    }
}

/// Same seed ⇒ the same episode to the last bit: scenario draw, sensor noise, NN
/// weights, observations, rewards. Different seeds give different episodes.
#[test]
fn same_seed_gives_bitwise_identical_rollouts() {
    let configs = [
        SimConfig {
            gain_source: GainSource::NnTuner,
            episode_seconds: 10.0,
            ..SimConfig::default()
        },
        SimConfig {
            episode_seconds: 10.0,
            ..SimConfig::default()
        },
        SimConfig {
            action_mode: ActionMode::Torques,
            episode_seconds: 5.0,
            ..SimConfig::default()
        },
    ];
    for cfg in configs {
        for source in [ScenarioSource::Random, ScenarioSource::Ood] {
            let a = rollout_bits(cfg, &source, 7);
            let b = rollout_bits(cfg, &source, 7);
            assert!(
                a == b,
                "{:?} {source:?}: seed 7 not reproducible",
                cfg.gain_source
            );
            let c = rollout_bits(cfg, &source, 8);
            assert!(
                a != c,
                "{:?} {source:?}: seeds 7 and 8 agree",
                cfg.gain_source
            );
        }
    }
    // A fixed scenario: the NN tuner's weights and the noise still follow the seed.
    let noisy = Scenario::paper()
        .with_overrides(r#"{"sensor_noise": {"position": 0.01}}"#)
        .unwrap();
    let cfg = SimConfig {
        gain_source: GainSource::NnTuner,
        episode_seconds: 5.0,
        ..SimConfig::default()
    };
    let src = ScenarioSource::Fixed(noisy);
    assert!(rollout_bits(cfg, &src, 3) == rollout_bits(cfg, &src, 3));
    assert!(rollout_bits(cfg, &src, 3) != rollout_bits(cfg, &src, 4));
}

/// Reusing one `Sim` across resets gives the same episode as a fresh one.
#[test]
fn reset_forgets_the_previous_episode() {
    let cfg = SimConfig {
        gain_source: GainSource::NnTuner,
        episode_seconds: 5.0,
        ..SimConfig::default()
    };
    let fresh = |seed| {
        let mut s = Sim::new(cfg).unwrap();
        s.reset(seed, &ScenarioSource::Random, None).unwrap();
        s.run_episode(&[0.0; 3]).unwrap()
    };
    let mut sim = Sim::new(cfg).unwrap();
    sim.reset(1, &ScenarioSource::Random, None).unwrap();
    sim.run_episode(&[0.0; 3]).unwrap();
    sim.reset(2, &ScenarioSource::Random, None).unwrap();
    let reused = sim.run_episode(&[0.0; 3]).unwrap();
    let new = fresh(2);
    assert_eq!(reused.rmse_x.to_bits(), new.rmse_x.to_bits());
    assert_eq!(reused.effort.to_bits(), new.effort.to_bits());
    assert_eq!(
        reused.episode_return.to_bits(),
        new.episode_return.to_bits()
    );
}

// ---------------------------------------------------------------------------------
// configuration errors

#[test]
fn negative_mass_is_rejected_naming_the_field() {
    let e = Scenario::paper()
        .with_overrides(r#"{"params": {"mc": -1.0}}"#)
        .unwrap_err();
    assert_eq!(field_of(&e), "params.mc");
    assert!(e.to_string().contains("params.mc"), "{e}");

    let p = RobotParams {
        mc: -17.0,
        ..RobotParams::default()
    };
    assert_eq!(field_of(&p.validate().unwrap_err()), "params.mc");
    let p = RobotParams {
        mw: 0.0,
        ..RobotParams::default()
    };
    assert_eq!(field_of(&p.validate().unwrap_err()), "params.mw");

    // Through a reset: refused, and the Sim stays un-reset.
    let bad = Scenario {
        params: RobotParams {
            mc: -1.0,
            ..RobotParams::default()
        },
        ..Scenario::paper()
    };
    let mut sim = Sim::new(SimConfig::default()).unwrap();
    let e = sim.reset(0, &ScenarioSource::Fixed(bad), None).unwrap_err();
    assert_eq!(field_of(&e), "params.mc");
    assert_eq!(sim.step(&[0.0; 3]).unwrap_err(), DdmrError::NotReset);

    // The controller's own model of the robot is checked too.
    let cfg = SimConfig {
        asmc: AsmcConfig {
            nominal: RobotParams {
                mc: -1.0,
                ..RobotParams::default()
            },
            ..AsmcConfig::default()
        },
        ..SimConfig::default()
    };
    assert_eq!(field_of(&Sim::new(cfg).unwrap_err()), "asmc.nominal.mc");
}

#[test]
fn zero_step_is_rejected_naming_physics_dt() {
    for dt in [0.0, -0.001, f64::NAN] {
        let cfg = SimConfig {
            physics_dt: dt,
            ..SimConfig::default()
        };
        let e = Sim::new(cfg).unwrap_err();
        assert_eq!(field_of(&e), "physics_dt", "dt = {dt}");
        assert_eq!(cfg.validate().unwrap_err(), e);
    }
}

#[test]
fn control_period_must_be_a_multiple_of_the_step() {
    let cfg = SimConfig {
        control_period: 0.0505,
        physics_dt: 0.001,
        ..SimConfig::default()
    };
    let e = Sim::new(cfg).unwrap_err();
    assert_eq!(field_of(&e), "control_period");
    assert!(e.to_string().contains("0.0505"), "{e}");
    // A step larger than the period does not divide it either.
    let cfg = SimConfig {
        control_period: 0.0005,
        ..SimConfig::default()
    };
    assert_eq!(field_of(&Sim::new(cfg).unwrap_err()), "control_period");
    // Multiples are fine, including ones not exact in binary.
    for (dt, period) in [(0.001, 0.05), (0.001, 0.1), (0.0005, 0.04), (0.002, 0.05)] {
        let cfg = SimConfig {
            control_period: period,
            physics_dt: dt,
            ..SimConfig::default()
        };
        Sim::new(cfg).unwrap_or_else(|e| panic!("dt {dt}, period {period}: {e}"));
    }
}

/// The horizon must be a whole number of control periods, and the message should say
/// so: it currently reuses the physics-step wording of `error::steps_per`.
#[test]

fn horizon_not_a_multiple_of_the_control_period_names_the_period() {
    let cfg = SimConfig {
        control_period: 0.03,
        ..SimConfig::default()
    };
    let e = Sim::new(cfg).unwrap_err();
    assert_eq!(field_of(&e), "episode_seconds");
    let msg = e.to_string();
    assert!(!msg.contains("physics step"), "{msg}");
    assert!(msg.contains("control"), "{msg}");
}

#[test]
fn other_invalid_fields_are_named() {
    let bad_fault = Scenario::paper()
        .with_overrides(r#"{"fault": {"k_R": 1.5}}"#)
        .unwrap_err();
    assert_eq!(field_of(&bad_fault), "fault.k_R");
    let bad_limit = Scenario::paper()
        .with_overrides(r#"{"torque_limit": 0.0}"#)
        .unwrap_err();
    assert_eq!(field_of(&bad_limit), "torque_limit");
    let cfg = SimConfig {
        episode_seconds: 0.0,
        ..SimConfig::default()
    };
    assert_eq!(field_of(&Sim::new(cfg).unwrap_err()), "episode_seconds");
    let cfg = SimConfig {
        k0: [2.0, -150.0, 5.0],
        ..SimConfig::default()
    };
    assert_eq!(field_of(&Sim::new(cfg).unwrap_err()), "k0[1]");
    let e = ScenarioSource::from_name("papr").unwrap_err();
    assert_eq!(field_of(&e), "scenario");
    assert!(Scenario::from_json("{").is_err());
}

// ---------------------------------------------------------------------------------
// action errors

#[test]
fn non_finite_or_misshapen_actions_are_refused() {
    let mut sim = Sim::new(SimConfig::default()).unwrap();
    assert_eq!(sim.step(&[0.0; 3]).unwrap_err(), DdmrError::NotReset);
    sim.reset(0, &ScenarioSource::Fixed(Scenario::paper()), None)
        .unwrap();
    let before = *sim.state();
    for bad in [
        vec![f64::NAN, 0.0, 0.0],
        vec![0.0, f64::INFINITY, 0.0],
        vec![0.0, 0.0, f64::NEG_INFINITY],
    ] {
        assert!(matches!(sim.step(&bad), Err(DdmrError::InvalidAction(_))));
    }
    for len in [0, 2, 4] {
        let e = sim.step(&vec![0.0; len]).unwrap_err();
        assert!(matches!(e, DdmrError::InvalidAction(_)), "{e:?}");
        assert!(e.to_string().contains('3'), "{e}");
    }
    // A refused action leaves the episode untouched.
    assert_eq!(*sim.state(), before);
    assert_eq!(sim.control_steps_taken(), 0);

    // Torques mode wants two values; fixed gain sources still validate the action.
    let mut sim = Sim::new(SimConfig {
        action_mode: ActionMode::Torques,
        ..SimConfig::default()
    })
    .unwrap();
    sim.reset(0, &ScenarioSource::Fixed(Scenario::paper()), None)
        .unwrap();
    assert!(matches!(
        sim.step(&[0.0; 3]),
        Err(DdmrError::InvalidAction(_))
    ));
    sim.step(&[0.0; 2]).unwrap();
    let mut sim = Sim::new(SimConfig {
        gain_source: GainSource::Fixed,
        ..SimConfig::default()
    })
    .unwrap();
    sim.reset(0, &ScenarioSource::Fixed(Scenario::paper()), None)
        .unwrap();
    assert!(matches!(
        sim.step(&[f64::NAN, 0.0, 0.0]),
        Err(DdmrError::InvalidAction(_))
    ));
}

// ---------------------------------------------------------------------------------
// divergence

/// Full torque on both wheels runs the robot straight off the sinusoid: the episode
/// terminates (not truncates) when the position error passes the bound, the state is
/// finite, and the divergence term charges the remaining steps at the worst rate.
#[test]
fn full_torque_diverges_and_terminates() {
    let cfg = SimConfig {
        action_mode: ActionMode::Torques,
        ..SimConfig::default()
    };
    let mut sim = Sim::new(cfg).unwrap();
    sim.reset(0, &ScenarioSource::Fixed(Scenario::paper()), None)
        .unwrap();
    let last = loop {
        let o = sim.step(&[1.0, 1.0]).unwrap();
        if o.terminated || o.truncated {
            break o;
        }
    };
    assert!(last.terminated && !last.truncated);
    assert!(sim.time() < 3.0, "took until t = {}", sim.time());
    assert!(sim.state().iter().all(|v| v.is_finite()));
    let r = sim.reference_point();
    let p = sim.pose();
    assert!((r.x - p[0]).hypot(r.y - p[1]) > cfg.divergence_bound);
    let remaining = (sim.control_steps_per_episode() - sim.control_steps_taken()) as f64;
    let expected = -remaining * (cfg.divergence_bound.powi(2) + 2.0 * cfg.reward.w_theta);
    assert!(last.terms.divergence < 0.0);
    assert!((last.terms.divergence - expected).abs() <= 1e-9 * expected.abs());
    assert!(sim.diverged() && sim.metrics().diverged);
}

/// A step whose RK4 result is not finite is discarded: the episode terminates with
/// the last finite state. Validated inputs cannot reach this (every number is bounded,
/// docs/env.md "Errors"), so the state is planted: v = 1e300 m/s overflows v² in the
/// first stage.
#[test]
fn non_finite_step_terminates_with_the_last_finite_state() {
    let cfg = SimConfig {
        action_mode: ActionMode::Torques,
        ..SimConfig::default()
    };
    let mut sim = Sim::new(cfg).unwrap();
    sim.reset(0, &ScenarioSource::Fixed(Scenario::paper()), None)
        .unwrap();
    let mut v: serde_json::Value = serde_json::from_str(&sim.to_json()).unwrap();
    v["run"]["state"][ddmr::sim::W] = serde_json::json!(1e300);
    let mut sim = Sim::from_value(v).unwrap();
    let before = *sim.state();
    let o = sim.step(&[1.0, 1.0]).unwrap();
    assert!(o.terminated);
    assert!(o.terms.divergence < 0.0);
    assert_eq!(*sim.state(), before);
    assert!(sim.state().iter().all(|v| v.is_finite()));
    assert!(sim.metrics().diverged);
}

/// The baselines' controllers on the paper scenario do not diverge.
#[test]
fn paper_baselines_complete_the_episode() {
    let mut sim = Sim::new(SimConfig {
        gain_source: GainSource::NnTuner,
        ..SimConfig::default()
    })
    .unwrap();
    sim.reset(0, &ScenarioSource::Fixed(Scenario::paper()), None)
        .unwrap();
    let m = sim.run_episode(&[0.0; 3]).unwrap();
    assert!(!m.diverged);
    assert!((m.duration - 20.0).abs() < 1e-9);
    assert_eq!(sim.control_steps_taken(), 400);
    assert!(m.rmse_x < 1.0 && m.rmse_y < 1.0, "{m:?}");
}

// ---------------------------------------------------------------------------------
// reward bookkeeping

/// `terms` sum to `reward` (in the documented order), every term is a penalty, the
/// smoothness term is −w_Δ‖a_t − a_{t−1}‖² of the clipped actions, and the episode
/// return is the sum of the rewards.
#[test]
fn reward_terms_sum_to_the_reward() {
    let cfg = SimConfig::default();
    let mut sim = Sim::new(cfg).unwrap();
    sim.reset(3, &ScenarioSource::Random, None).unwrap();
    let mut acts = rng::stream(3, 555);
    let mut prev = [0.0f64; 3];
    let mut ret = 0.0;
    let mut saw_divergence_or_end = false;
    for _ in 0..400 {
        // Some actions outside [−1, 1] to exercise the clipping.
        let a = [(); 3].map(|_| rng::uniform(&mut acts, -1.5, 1.5));
        let o = sim.step(&a).unwrap();
        let t = o.terms;
        assert_eq!(
            o.reward,
            t.position + t.heading + t.torque + t.smoothness + t.torque_rate + t.divergence
        );
        assert_eq!(o.reward, t.total());
        for x in [
            t.position,
            t.heading,
            t.torque,
            t.smoothness,
            t.torque_rate,
            t.divergence,
        ] {
            assert!(x <= 0.0 && x.is_finite(), "{t:?}");
        }
        let clipped = a.map(|x| x.clamp(-1.0, 1.0));
        let d2: f64 = (0..3).map(|i| (clipped[i] - prev[i]).powi(2)).sum();
        assert!((t.smoothness + cfg.reward.w_delta * d2).abs() < 1e-15);
        prev = clipped;
        ret += o.reward;
        if o.terminated || o.truncated {
            saw_divergence_or_end = true;
            break;
        }
    }
    assert!(saw_divergence_or_end);
    assert_eq!(sim.metrics().episode_return, ret);

    // With the gains not from the agent, the action is ignored and costs nothing.
    let mut sim = Sim::new(SimConfig {
        gain_source: GainSource::Fixed,
        ..SimConfig::default()
    })
    .unwrap();
    sim.reset(0, &ScenarioSource::Fixed(Scenario::paper()), None)
        .unwrap();
    for k in 0..20 {
        let s = if k % 2 == 0 { 1.0 } else { -1.0 };
        let o = sim.step(&[s, -s, s]).unwrap();
        assert_eq!(o.terms.smoothness, 0.0);
        assert_eq!(o.reward, o.terms.total());
    }
}

// ---------------------------------------------------------------------------------
// the episode-less Sim and saved state

#[test]
fn a_sim_without_an_episode_reads_the_paper_and_rest_and_saves() {
    let mut sim = Sim::new(SimConfig::default()).unwrap();
    // Before the first reset: the paper's scenario, at rest at the origin, t = 0.
    assert_eq!(*sim.scenario(), Scenario::paper());
    assert_eq!(*sim.state(), [0.0; ddmr::sim::N]);
    assert_eq!(sim.time(), 0.0);
    assert_eq!(sim.kinetic_energy(), 0.0);
    let mut obs = vec![0.0f32; sim.observation_dim()];
    sim.observe(&mut obs);
    assert!(obs.iter().all(|v| v.is_finite()));
    // Saved and restored, it is still waiting for a reset.
    let mut restored = Sim::from_json(&sim.to_json()).unwrap();
    assert_eq!(restored.step(&[0.0; 3]).unwrap_err(), DdmrError::NotReset);

    // Mid-episode, a restored copy continues bit for bit.
    let source = ScenarioSource::Random;
    sim.reset(7, &source, None).unwrap();
    for _ in 0..30 {
        sim.step(&[0.3, -0.2, 0.1]).unwrap();
    }
    let mut copy = Sim::from_json(&sim.to_json()).unwrap();
    for _ in 0..30 {
        let a = sim.step(&[-0.5, 0.4, 0.0]).unwrap();
        let b = copy.step(&[-0.5, 0.4, 0.0]).unwrap();
        assert_eq!(a.reward.to_bits(), b.reward.to_bits());
        assert_eq!(
            sim.state().map(f64::to_bits),
            copy.state().map(f64::to_bits)
        );
    }

    // A rejected reset leaves no episode: stepping is refused until the next reset.
    let bad = Scenario {
        params: RobotParams {
            mc: -1.0,
            ..RobotParams::default()
        },
        ..Scenario::paper()
    };
    assert!(sim.reset(0, &ScenarioSource::Fixed(bad), None).is_err());
    assert_eq!(sim.step(&[0.0; 3]).unwrap_err(), DdmrError::NotReset);
    sim.reset(7, &source, None).unwrap();
    sim.step(&[0.0; 3]).unwrap();
}
