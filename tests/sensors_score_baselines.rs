//! The sensors' low-pass filter, the saturation and score metrics, the torque-rate
//! reward term and the baselines' `fixed_gains` (docs/model.md "Sensors",
//! docs/env.md "Reward", "Score", "Baselines").

use approx::assert_relative_eq;
use ddmr::disturbance::{LowPass, SensorNoise};
use ddmr::metrics::score;
use ddmr::{ActionMode, DdmrError, GainSource, Scenario, ScenarioSource, Sim, SimConfig};

/// The paper scenario without disturbance, fault or torque limit, plus `overrides`.
fn quiet(overrides: &str) -> Scenario {
    Scenario::paper()
        .with_overrides(r#"{"disturbance": null, "fault": null, "torque_limit": null}"#)
        .unwrap()
        .with_overrides(overrides)
        .unwrap()
}

fn torques_cfg(seconds: f64) -> SimConfig {
    SimConfig {
        action_mode: ActionMode::Torques,
        episode_seconds: seconds,
        divergence_bound: 1e6,
        ..SimConfig::default()
    }
}

fn reset(cfg: SimConfig, sc: Scenario, seed: u64) -> Sim {
    let mut sim = Sim::new(cfg).unwrap();
    sim.reset(seed, &ScenarioSource::Fixed(sc), None).unwrap();
    sim
}

fn alpha(f_hz: f64, dt: f64) -> f64 {
    1.0 - (-2.0 * std::f64::consts::PI * f_hz * dt).exp()
}

// ---------------------------------------------------------------------------------
// sensors

/// A robot at rest under zero torque stays put, so what the sensors report minus the
/// truth is pure filtered noise: a first-order filter m += α (raw − m) passes white
/// noise of variance σ² as variance σ² α / (2 − α).
#[test]
fn lowpass_shrinks_white_noise_variance_by_alpha_over_two_minus_alpha() {
    let sc = quiet(
        r#"{"sensor_noise": {"position": 0.01, "heading": 0.02, "velocity": 0.03,
             "angular_velocity": 0.04, "filter": {"pose_hz": 5.0, "velocity_hz": 20.0}}}"#,
    );
    let mut sim = reset(torques_cfg(200.0), sc, 7);
    let mut sum2 = [0.0f64; 5];
    let mut n = 0.0;
    for k in 0..4000 {
        sim.step(&[0.0, 0.0]).unwrap();
        if k >= 10 {
            let e = sim.measurement_error();
            for i in 0..5 {
                sum2[i] += e[i] * e[i];
            }
            n += 1.0;
        }
    }
    assert_eq!(sim.pose(), [0.0, 0.0, 0.0], "the robot must stay at rest");
    let sd = [0.01, 0.01, 0.02, 0.03, 0.04];
    let hz = [5.0, 5.0, 5.0, 20.0, 20.0];
    for i in 0..5 {
        let a = alpha(hz[i], 0.001);
        let expect = sd[i] * sd[i] * a / (2.0 - a);
        // Samples every 50 ms are nearly independent at these cutoffs: 4000 of them
        // pin the variance to a few per cent.
        assert_relative_eq!(sum2[i] / n, expect, max_relative = 0.1);
    }
}

/// Without noise the filter is pure lag: at constant speed v the filtered position
/// trails the true one by v (1 − α) dt / α (the discrete filter's delay, ≈ 1/(2π f_c)).
#[test]
fn lowpass_on_exact_signals_lags_a_constant_speed_by_its_time_constant() {
    let sc = quiet(
        r#"{"initial_state": {"v": 1.5},
            "sensor_noise": {"filter": {"pose_hz": 5.0, "velocity_hz": 20.0}}}"#,
    );
    let mut sim = reset(torques_cfg(3.0), sc, 0);
    for _ in 0..40 {
        sim.step(&[0.0, 0.0]).unwrap();
    }
    assert_relative_eq!(sim.velocity()[0], 1.5, max_relative = 1e-12);
    let a = alpha(5.0, 0.001);
    let lag = 1.5 * (1.0 - a) * 0.001 / a;
    let e = sim.measurement_error();
    assert_relative_eq!(-e[0], lag, max_relative = 1e-6);
    assert_eq!(e[1], 0.0);
    assert!(
        e[3].abs() < 1e-12,
        "a constant speed passes the filter unchanged"
    );
}

/// No noise and no filter are the exact sensors of the paper scenario, bitwise.
#[test]
fn zero_noise_without_filter_equals_exact_sensors() {
    let cfg = SimConfig::default();
    let exact = Scenario::paper();
    let zero = Scenario {
        sensor_noise: Some(SensorNoise {
            filter: None,
            ..SensorNoise::default()
        }),
        ..exact
    };
    let mut a = reset(cfg, exact, 3);
    let mut b = reset(cfg, zero, 3);
    let ma = a.run_episode(&[0.0, 0.0, 0.0]).unwrap();
    let mb = b.run_episode(&[0.0, 0.0, 0.0]).unwrap();
    assert_eq!(ma, mb);
}

/// The noise path that makes every controller chatter: with the paper's K0 under the
/// `random` sensors' raw noise the ASMC's torque variation is in the thousands of
/// N m/s; the default filter cuts it by more than an order of magnitude.
#[test]
fn default_filter_cuts_asmc_chattering_under_random_noise() {
    let noisy = |filter: Option<LowPass>| {
        quiet(r#"{"torque_limit": 10.0}"#).with_overrides(&format!(
            r#"{{"sensor_noise": {{"position": 0.005, "heading": 0.005, "velocity": 0.005,
                 "angular_velocity": 0.01, "filter": {}}}}}"#,
            serde_json::to_string(&filter).unwrap()
        ))
    };
    let cfg = SimConfig {
        gain_source: GainSource::Fixed,
        ..SimConfig::default()
    };
    let raw = reset(cfg, noisy(None).unwrap(), 1)
        .run_episode(&[0.0; 3])
        .unwrap();
    let filt = reset(cfg, noisy(Some(LowPass::DEFAULT)).unwrap(), 1)
        .run_episode(&[0.0; 3])
        .unwrap();
    assert!(raw.chattering > 2000.0, "raw {}", raw.chattering);
    assert!(
        filt.chattering * 10.0 < raw.chattering,
        "filtered {} vs raw {}",
        filt.chattering,
        raw.chattering
    );
}

#[test]
fn filter_cutoffs_must_be_positive() {
    let e = Scenario::paper()
        .with_overrides(r#"{"sensor_noise": {"filter": {"pose_hz": 0.0, "velocity_hz": 20.0}}}"#)
        .unwrap_err();
    assert!(
        matches!(&e, DdmrError::InvalidConfig { field, .. } if field == "sensor_noise.filter.pose_hz"),
        "{e}"
    );
}

// ---------------------------------------------------------------------------------
// saturation, torque rate, score

#[test]
fn saturation_counts_steps_with_a_commanded_torque_at_the_limit() {
    let run = |limit: &str, a: [f64; 2]| {
        let sc = quiet(&format!(r#"{{"torque_limit": {limit}}}"#));
        reset(torques_cfg(2.0), sc, 0)
            .run_episode(&a)
            .unwrap()
            .saturation
    };
    assert_eq!(run("10.0", [1.0, 0.2]), 1.0);
    assert_eq!(run("10.0", [0.5, -0.5]), 0.0);
    assert_eq!(run("null", [1.0, 1.0]), 0.0);
    assert_eq!(run("4.0", [-0.5, 0.1]), 1.0);
}

/// Σ over an episode of the torque-rate reward terms is −w_rate · chattering · T /
/// (τ_ref · control_period): the same total variation the chattering metric reports.
#[test]
fn torque_rate_terms_add_up_to_the_chattering_metric() {
    let cfg = SimConfig {
        gain_source: GainSource::Fixed,
        ..SimConfig::default()
    };
    let mut sim = Sim::new(cfg).unwrap();
    sim.reset(5, &ScenarioSource::Random, None).unwrap();
    let mut sum = 0.0;
    loop {
        let o = sim.step(&[0.0; 3]).unwrap();
        assert!(o.terms.torque_rate <= 0.0);
        sum += o.terms.torque_rate;
        if o.terminated || o.truncated {
            break;
        }
    }
    let m = sim.metrics();
    let rw = cfg.reward;
    let expect = -rw.w_rate * m.chattering * m.duration / (rw.tau_ref * cfg.control_period);
    assert!(m.chattering > 0.0);
    assert_relative_eq!(sum, expect, max_relative = 1e-9);
}

#[test]
fn constant_torques_without_disturbance_cost_no_torque_rate() {
    let mut sim = reset(torques_cfg(2.0), quiet("{}"), 0);
    sim.step(&[0.3, 0.1]).unwrap(); // the step from 0 to the first torques
    for _ in 0..20 {
        let o = sim.step(&[0.3, 0.1]).unwrap();
        assert_eq!(o.terms.torque_rate, 0.0);
    }
}

#[test]
fn score_is_the_documented_combination() {
    let mut sim = reset(
        SimConfig {
            gain_source: GainSource::Fixed,
            ..SimConfig::default()
        },
        Scenario::paper(),
        0,
    );
    let m = sim.run_episode(&[0.0; 3]).unwrap();
    let expect = m.rmse_position / 0.1 + m.chattering / 1000.0 + m.effort / m.duration / 50.0;
    assert_relative_eq!(m.score, expect, max_relative = 1e-12);
    assert_eq!(
        score::of(m.rmse_position, m.chattering, m.effort, m.duration, true),
        m.score + 10.0
    );
}

// ---------------------------------------------------------------------------------
// fixed_gains

#[test]
fn fixed_gains_equal_to_k0_change_nothing() {
    for src in [GainSource::Fixed, GainSource::NnTuner] {
        let base = SimConfig {
            gain_source: src,
            ..SimConfig::default()
        };
        let with = SimConfig {
            fixed_gains: Some(base.k0),
            ..base
        };
        let a = reset(base, Scenario::paper(), 9)
            .run_episode(&[0.0; 3])
            .unwrap();
        let b = reset(with, Scenario::paper(), 9)
            .run_episode(&[0.0; 3])
            .unwrap();
        assert_eq!(a, b, "{src:?}");
    }
}

#[test]
fn fixed_gains_hold_and_seed_the_nn_tuner() {
    let k = [4.0, 20.0, 10.0];
    let cfg = SimConfig {
        gain_source: GainSource::Fixed,
        fixed_gains: Some(k),
        ..SimConfig::default()
    };
    let mut sim = reset(cfg, Scenario::paper(), 0);
    for _ in 0..50 {
        sim.step(&[0.9, -0.9, 0.1]).unwrap();
        assert_eq!(sim.gains().as_array(), k);
    }
    let cfg = SimConfig {
        gain_source: GainSource::NnTuner,
        ..cfg
    };
    let mut sim = reset(cfg, Scenario::paper(), 0);
    assert_eq!(sim.gains().as_array(), k);
    for _ in 0..100 {
        sim.step(&[0.0; 3]).unwrap();
    }
    let g = sim.gains().as_array();
    assert_ne!(g, k, "the tuner moves the gains");
    for i in 0..3 {
        // Its bounds scale with the start: [K/10, 10 K].
        assert!(g[i] > k[i] / 10.0 && g[i] < k[i] * 10.0);
    }
}

#[test]
fn fixed_gains_are_validated_by_name() {
    let bad = SimConfig {
        gain_source: GainSource::Fixed,
        fixed_gains: Some([1.0, -2.0, 3.0]),
        ..SimConfig::default()
    };
    let e = Sim::new(bad).unwrap_err();
    assert!(
        matches!(&e, DdmrError::InvalidConfig { field, .. } if field == "fixed_gains[1]"),
        "{e}"
    );
    let agent = SimConfig {
        fixed_gains: Some([1.0, 2.0, 3.0]),
        ..SimConfig::default()
    };
    let e = Sim::new(agent).unwrap_err();
    assert!(
        matches!(&e, DdmrError::InvalidConfig { field, .. } if field == "fixed_gains"),
        "{e}"
    );
}
