//! Behaviour of the paper's control stack in closed loop: the ASMC's projection
//! (docs/model.md §6), the fault's effect on tracking (§4), the full-effectiveness limit
//! and the literal-reference switch (§3).

use ddmr::control::asmc::{AdaptationSign, AsmcConfig};
use ddmr::rng;
use ddmr::scenario::sample_random;
use ddmr::sim::{ALP, GAM};
use ddmr::{
    ActionMode, Fault, FaultKind, GainSource, InnerController, Reference, Scenario, ScenarioSource,
    Sim, SimConfig,
};

fn position_error(sim: &Sim) -> f64 {
    let r = sim.reference_point();
    let p = sim.pose();
    (r.x - p[0]).hypot(r.y - p[1])
}

fn fixed_gains(inner: InnerController) -> SimConfig {
    SimConfig {
        inner_controller: inner,
        gain_source: GainSource::Fixed,
        ..SimConfig::default()
    }
}

// ---------------------------------------------------------------------------------
// adaptive estimates

/// γ̂ and α̂ stay inside [m0_bounds·R] and [I0_bounds·R/L] at every physics step of
/// whole episodes: the paper scenario, random scenarios, random gain actions, and with
/// the printed (destabilising) adaptation sign. The control period is one physics
/// step so that every step is observed.
#[test]
fn adaptive_estimates_never_leave_their_bounds() {
    let mut touched_bound = false;
    let mut moved = false;
    for sign in [AdaptationSign::Lyapunov, AdaptationSign::Printed] {
        let asmc = AsmcConfig {
            adaptation_sign: sign,
            ..AsmcConfig::default()
        };
        let b = asmc.bounds();
        let (g0, a0) = asmc.initial_estimates();
        let sources = [
            (ScenarioSource::Fixed(Scenario::paper()), GainSource::Fixed),
            (ScenarioSource::Random, GainSource::Fixed),
            (ScenarioSource::Random, GainSource::Agent),
            (ScenarioSource::Ood, GainSource::Agent),
        ];
        for (source, gain_source) in sources {
            let cfg = SimConfig {
                asmc,
                gain_source,
                control_period: 0.001,
                episode_seconds: 20.0,
                ..SimConfig::default()
            };
            let mut sim = Sim::new(cfg).unwrap();
            for seed in 0..3u64 {
                sim.reset(seed, &source, None).unwrap();
                let mut actions = rng::stream(seed, 99);
                let mut a = [0.0; 3];
                loop {
                    if sim.control_steps_taken().is_multiple_of(500) {
                        a = [(); 3].map(|_| rng::uniform(&mut actions, -1.0, 1.0));
                    }
                    let o = sim.step(&a).unwrap();
                    let y = sim.state();
                    let (g, al) = (y[GAM], y[ALP]);
                    assert!(
                        g >= b.gamma[0] && g <= b.gamma[1],
                        "{sign:?} {source:?} seed {seed}: γ̂ = {g} outside {:?} at t = {}",
                        b.gamma,
                        sim.time()
                    );
                    assert!(
                        al >= b.alpha[0] && al <= b.alpha[1],
                        "{sign:?} {source:?} seed {seed}: α̂ = {al} outside {:?} at t = {}",
                        b.alpha,
                        sim.time()
                    );
                    touched_bound |=
                        g == b.gamma[0] || g == b.gamma[1] || al == b.alpha[0] || al == b.alpha[1];
                    moved |= (g - g0).abs() > 1e-3 * g0 || (al - a0).abs() > 1e-3 * a0;
                    if o.terminated || o.truncated {
                        break;
                    }
                }
            }
        }
    }
    // Otherwise the projection was never exercised and the test proves nothing.
    assert!(moved, "the estimates never adapted");
    assert!(touched_bound, "no run reached a projection bound");
}

/// The SMC is the ASMC law with adaptation off: γ̂, α̂ stay at m0 R and I0 R / L.
#[test]
fn smc_keeps_its_estimates_frozen() {
    let cfg = fixed_gains(InnerController::Smc);
    let (g0, a0) = cfg.asmc.initial_estimates();
    let mut sim = Sim::new(cfg).unwrap();
    sim.reset(0, &ScenarioSource::Fixed(Scenario::paper()), None)
        .unwrap();
    loop {
        let o = sim.step(&[0.0; 3]).unwrap();
        assert_eq!(sim.state()[GAM], g0);
        assert_eq!(sim.state()[ALP], a0);
        if o.terminated || o.truncated {
            break;
        }
    }
    assert!(!sim.diverged());
}

// ---------------------------------------------------------------------------------
// the paper's fault

/// Mean position error over [4, 6) s and [6.5, 9] s.
fn error_before_and_after_onset(cfg: SimConfig, sc: Scenario) -> (f64, f64) {
    let mut sim = Sim::new(cfg).unwrap();
    sim.reset(0, &ScenarioSource::Fixed(sc), None).unwrap();
    let (mut pre, mut n_pre, mut post, mut n_post) = (0.0, 0, 0.0, 0);
    loop {
        let o = sim.step(&[0.0; 3]).unwrap();
        let t = sim.time();
        let e = position_error(&sim);
        if (4.0..6.0).contains(&t) {
            pre += e;
            n_pre += 1;
        }
        if (6.5..=9.0).contains(&t) {
            post += e;
            n_post += 1;
        }
        assert!(!o.terminated);
        if o.truncated || t > 9.5 {
            break;
        }
    }
    (pre / n_pre as f64, post / n_post as f64)
}

/// The 50 % kinematic LOE from 6 s halves the distance the wheels cover; the velocity
/// loops feed back the unfaulted (v, w), so only the kinematic controller reacts,
/// through a steady x_e. The position error jumps after the onset; without the fault
/// it does not.
#[test]
fn paper_fault_makes_position_error_jump_after_onset() {
    for inner in [
        InnerController::Asmc,
        InnerController::Smc,
        InnerController::Pid,
    ] {
        let cfg = fixed_gains(inner);
        let (pre, post) = error_before_and_after_onset(cfg, Scenario::paper());
        assert!(
            post > 5.0 * pre && post > 0.2,
            "{inner:?} paper: mean error {pre} m before, {post} m after the fault"
        );
        let (pre_n, post_n) = error_before_and_after_onset(cfg, Scenario::nominal());
        assert_eq!(pre_n, pre, "{inner:?}: the run differs before the onset");
        assert!(
            post_n < 2.0 * pre_n && post_n < 0.1,
            "{inner:?} nominal: mean error {pre_n} m, then {post_n} m"
        );
    }
}

/// The fault flag switches at the first physics step that starts at t ≥ t_fault
/// (docs/model.md §9): still off after the step ending at 6 s, on after the next one.
#[test]
fn fault_switches_on_at_the_first_step_starting_at_onset() {
    let mut sim = Sim::new(fixed_gains(InnerController::Asmc)).unwrap();
    sim.reset(0, &ScenarioSource::Fixed(Scenario::paper()), None)
        .unwrap();
    for _ in 0..120 {
        sim.step(&[0.0; 3]).unwrap();
        assert!(!sim.fault_active(), "fault on at t = {}", sim.time());
    }
    assert!((sim.time() - 6.0).abs() < 1e-12);
    sim.step(&[0.0; 3]).unwrap();
    assert!(sim.fault_active());
}

// ---------------------------------------------------------------------------------
// full effectiveness

/// Runs a whole episode and returns every control step's (state, reward) bits and the
/// final metrics.
fn rollout(cfg: SimConfig, sc: Scenario, seed: u64) -> (Vec<u64>, ddmr::EpisodeMetrics) {
    let mut sim = Sim::new(cfg).unwrap();
    sim.reset(seed, &ScenarioSource::Fixed(sc), None).unwrap();
    let mut bits = Vec::new();
    let mut acts = rng::stream(seed, 77);
    loop {
        let a: Vec<f64> = (0..cfg.action_dim())
            .map(|_| rng::uniform(&mut acts, -0.3, 0.3))
            .collect();
        let o = sim.step(&a).unwrap();
        bits.extend(sim.state().iter().map(|v| v.to_bits()));
        bits.push(o.reward.to_bits());
        if o.terminated || o.truncated {
            return (bits, sim.metrics());
        }
    }
}

/// k_R = k_L = 1 is a healthy robot: for both LOE kinds the episode is bit for bit the
/// one without a fault (the fault-only metrics aside), with every inner controller,
/// with the NN tuner, on the paper scenario and on a noisy random draw.
#[test]
fn full_effectiveness_equals_no_fault() {
    let random = sample_random(&mut rng::stream(5, rng::STREAM_SCENARIO));
    let bases = [
        Scenario::nominal(),
        Scenario {
            fault: None,
            ..random
        },
    ];
    let configs = [
        fixed_gains(InnerController::Asmc),
        fixed_gains(InnerController::Smc),
        fixed_gains(InnerController::Pid),
        SimConfig {
            gain_source: GainSource::NnTuner,
            ..SimConfig::default()
        },
        SimConfig::default(), // gains from the (random) action
        SimConfig {
            action_mode: ActionMode::Torques,
            divergence_bound: 1e3,
            ..SimConfig::default()
        },
    ];
    for kind in [FaultKind::KinematicLoe, FaultKind::TorqueLoe] {
        for base in bases {
            let with = Scenario {
                fault: Some(Fault {
                    kind,
                    k_r: 1.0,
                    k_l: 1.0,
                    onset: 3.0,
                    ..Fault::paper()
                }),
                ..base
            };
            for cfg in configs {
                let cfg = SimConfig {
                    episode_seconds: 10.0,
                    ..cfg
                };
                let (a, ma) = rollout(cfg, base, 11);
                let (b, mb) = rollout(cfg, with, 11);
                let what = format!("{kind:?}, {:?}", cfg.inner_controller);
                assert!(a == b, "{what}: k = 1 changed the trajectory");
                for (x, y) in [
                    (ma.rmse_x, mb.rmse_x),
                    (ma.rmse_y, mb.rmse_y),
                    (ma.rmse_heading, mb.rmse_heading),
                    (ma.max_position_error, mb.max_position_error),
                    (ma.effort, mb.effort),
                    (ma.chattering, mb.chattering),
                    (ma.episode_return, mb.episode_return),
                ] {
                    assert_eq!(x.to_bits(), y.to_bits(), "{what}: metrics differ");
                }
                assert!(ma.post_fault_rmse.is_nan() && mb.post_fault_rmse.is_finite());
            }
        }
    }
    // The comparison can fail: k = 0.9 does change the run.
    let cfg = fixed_gains(InnerController::Asmc);
    let partial = Scenario {
        fault: Some(Fault {
            k_r: 0.9,
            k_l: 0.9,
            ..Fault::paper()
        }),
        ..Scenario::nominal()
    };
    assert!(rollout(cfg, Scenario::nominal(), 11).0 != rollout(cfg, partial, 11).0);
}

// ---------------------------------------------------------------------------------
// literal reference switch

/// `literal: true` keeps Table 1's printed feed-forward (θ_r = 0, v_r = 0.06,
/// w_r = 0) on the path x_r = t, y_r = sin t; the default derives v_r = √(1 + cos² t).
#[test]
fn literal_reference_switch_feeds_table1_constants() {
    let literal = Reference::Sinusoid {
        amplitude: 1.0,
        omega: 1.0,
        speed: 1.0,
        phase: 0.0,
        literal: true,
    };
    let consistent = Reference::paper();
    for k in 0..40 {
        let t = 0.37 * k as f64;
        let (p, q) = (literal.eval(t), consistent.eval(t));
        assert_eq!(
            (p.v, p.w, p.theta, p.v_dot, p.w_dot),
            (0.06, 0.0, 0.0, 0.0, 0.0)
        );
        assert_eq!((p.x, p.y), (q.x, q.y), "same path at t = {t}");
        assert!((q.v - (1.0 + t.cos().powi(2)).sqrt()).abs() < 1e-12);
    }
    // Through a scenario override and a reset, as a user would switch it.
    let sc = Scenario::paper()
        .with_overrides(r#"{"reference": {"literal": true}}"#)
        .unwrap();
    let mut sim = Sim::new(fixed_gains(InnerController::Asmc)).unwrap();
    sim.reset(0, &ScenarioSource::Fixed(sc), None).unwrap();
    for _ in 0..10 {
        sim.step(&[0.0; 3]).unwrap();
        let r = sim.reference_point();
        assert_eq!((r.v, r.w, r.theta), (0.06, 0.0, 0.0));
        assert_eq!(r.y, sim.time().sin());
    }
}

// ---------------------------------------------------------------------------------
// NN tuner

/// Eq. 63's clamp keeps the tuned gains in [gain_min·K0, gain_max·K0] at every sample,
/// and the tuner does move them away from K0 (the paper's point of having it).
#[test]
fn nn_tuner_gains_stay_in_their_box_and_adapt() {
    let cfg = SimConfig {
        gain_source: GainSource::NnTuner,
        control_period: 0.01,
        ..SimConfig::default()
    };
    let (lo, hi) = (cfg.nn_tuner.gain_min, cfg.nn_tuner.gain_max);
    let mut sim = Sim::new(cfg).unwrap();
    let mut moved = false;
    for (seed, source) in [
        (0, ScenarioSource::Fixed(Scenario::paper())),
        (1, ScenarioSource::Random),
        (2, ScenarioSource::Ood),
    ] {
        sim.reset(seed, &source, None).unwrap();
        loop {
            let o = sim.step(&[0.0; 3]).unwrap();
            let k = sim.gains().as_array();
            for (i, (&ki, &k0i)) in k.iter().zip(cfg.k0.iter()).enumerate() {
                assert!(
                    ki >= lo * k0i && ki <= hi * k0i,
                    "seed {seed}: K[{i}] = {ki} outside the box at t = {}",
                    sim.time()
                );
                moved |= (ki - k0i).abs() > 1e-6 * k0i;
            }
            if o.terminated || o.truncated {
                break;
            }
        }
    }
    assert!(moved, "the tuner never changed the gains");
}
