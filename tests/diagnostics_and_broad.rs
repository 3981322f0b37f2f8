//! The diagnostic frames of `obs_history`, the privileged fault channel and the
//! `broad` training sampler (src/diagnostics.rs, docs/env.md "Observations").

use ddmr::diagnostics::FRAME_LEN;
use ddmr::rng;
use ddmr::scenario::sample_broad;
use ddmr::{DdmrError, FaultKind, GainSource, Scenario, ScenarioSource, Sim, SimConfig};

fn paper_sim(obs_history: usize, observe_fault: bool) -> Sim {
    let cfg = SimConfig {
        gain_source: GainSource::Fixed,
        obs_history,
        observe_fault,
        ..SimConfig::default()
    };
    let mut sim = Sim::new(cfg).unwrap();
    sim.reset(0, &ScenarioSource::Fixed(Scenario::paper()), None)
        .unwrap();
    sim
}

fn obs(sim: &Sim) -> Vec<f32> {
    let mut o = vec![0.0; sim.observation_dim()];
    sim.observe(&mut o);
    o
}

/// Under the paper's 50 % kinematic LOE the pose advances at half the measured body
/// speed: the odometry residual Δs/T − v̄ is ≈ 0 before the onset and ≈ −v̄/2 after.
#[test]
fn odometry_residual_reveals_the_kinematic_loe() {
    let mut sim = paper_sim(1, false);
    let base = sim.observation_dim() - FRAME_LEN;
    let iv = base + 7;
    let mut before = 0.0f32;
    let mut ratios = vec![];
    loop {
        let out = sim.step(&[0.0; 3]).unwrap();
        let o = obs(&sim);
        let t = sim.time();
        if (1.0..5.9).contains(&t) {
            before = before.max(o[iv].abs());
        } else if t > 7.0 {
            ratios.push(o[iv] as f64 / sim.velocity()[0]);
        }
        if out.truncated {
            break;
        }
    }
    // (After the start-up transient: v̄ averages the step-start samples, Δs integrates.)
    assert!(before < 5e-3, "residual before the fault {before}");
    let mean = ratios.iter().sum::<f64>() / ratios.len() as f64;
    assert!(
        (mean + 0.5).abs() < 0.03,
        "residual / v after the fault {mean}"
    );
}

#[test]
fn history_shifts_one_frame_per_control_step() {
    let mut sim = paper_sim(3, false);
    let base = sim.observation_dim() - 3 * FRAME_LEN;
    let mut prev = obs(&sim);
    // At reset the history is the first frame, repeated.
    assert_eq!(
        prev[base..base + FRAME_LEN],
        prev[base + FRAME_LEN..base + 2 * FRAME_LEN]
    );
    for _ in 0..30 {
        sim.step(&[0.0; 3]).unwrap();
        let o = obs(&sim);
        assert_eq!(
            o[base + FRAME_LEN..base + 3 * FRAME_LEN],
            prev[base..base + 2 * FRAME_LEN]
        );
        // The newest frame's errors are the base observation's.
        assert_eq!(o[base], o[0]);
        assert_eq!(o[base + 1], o[1]);
        prev = o;
    }
    assert_eq!(
        sim.observation_names()[base + FRAME_LEN],
        "x_e_t-1".to_string()
    );
}

#[test]
fn privileged_channel_reports_the_fault_and_its_onset() {
    let mut sim = paper_sim(0, true);
    let n = sim.observation_dim();
    assert_eq!(n, 23);
    loop {
        let out = sim.step(&[0.0; 3]).unwrap();
        let o = obs(&sim);
        assert_eq!(&o[n - 3..n - 1], &[0.5, 0.5]);
        assert_eq!(o[n - 1], if sim.fault_active() { 1.0 } else { 0.0 });
        if out.truncated {
            break;
        }
    }
    assert!(sim.fault_active());
}

#[test]
fn the_default_observation_is_unchanged() {
    let a = paper_sim(0, false);
    assert_eq!(a.observation_dim(), 20);
    let b = paper_sim(2, true);
    assert_eq!(obs(&a)[..], obs(&b)[..20]);
}

#[test]
fn obs_history_is_bounded() {
    let cfg = SimConfig {
        obs_history: 17,
        ..SimConfig::default()
    };
    let e = Sim::new(cfg).unwrap_err();
    assert!(
        matches!(&e, DdmrError::InvalidConfig { field, .. } if field == "obs_history"),
        "{e}"
    );
}

#[test]
fn broad_sampler_draws_every_fault_kind_within_its_ranges() {
    let mut r = rng::stream(11, rng::STREAM_SCENARIO);
    let mut seen = [0usize; 5];
    for _ in 0..400 {
        let s = sample_broad(&mut r);
        s.validate().unwrap();
        match s.fault {
            None => seen[0] += 1,
            Some(f) => {
                assert!((1.0..=16.0).contains(&f.onset));
                match f.kind {
                    FaultKind::KinematicLoe | FaultKind::TorqueLoe => {
                        seen[if f.kind == FaultKind::KinematicLoe {
                            1
                        } else {
                            2
                        }] += 1;
                        assert!((0.2..=0.9).contains(&f.k_r) && (0.2..=0.9).contains(&f.k_l));
                    }
                    FaultKind::Stuck => seen[3] += 1,
                    FaultKind::Bias => {
                        seen[4] += 1;
                        assert!(f.bias_r.abs() <= 2.0 && f.bias_l.abs() <= 2.0);
                    }
                }
            }
        }
        assert_eq!(s.torque_limit, Some(10.0));
    }
    assert!(seen.iter().all(|&n| n > 50), "{seen:?}");
}
