//! The SIMD kernel equals the single env bit for bit: four Sims stepped together with
//! `Sim::step4` (whatever instruction set the run-time dispatch picks) give the same
//! rewards, terms, flags, states and metrics as the same four stepped one by one, over
//! whole episodes of every sampler, every inner controller, the NN tuner and both action
//! modes, through divergences and mixed reference kinds.

use ddmr::scenario::InitialStateOverride;
use ddmr::sim::ExoTable;
use ddmr::{
    ActionMode, GainSource, InnerController, Scenario, ScenarioSource, Sim, SimConfig, StepOut,
};

fn configs() -> Vec<SimConfig> {
    let c = |inner, gain_source, action_mode| SimConfig {
        inner_controller: inner,
        gain_source,
        action_mode,
        ..SimConfig::default()
    };
    vec![
        c(InnerController::Asmc, GainSource::Fixed, ActionMode::Gains),
        c(
            InnerController::Asmc,
            GainSource::NnTuner,
            ActionMode::Gains,
        ),
        c(InnerController::Smc, GainSource::Agent, ActionMode::Gains),
        c(InnerController::Pid, GainSource::Fixed, ActionMode::Gains),
        c(
            InnerController::Asmc,
            GainSource::Agent,
            ActionMode::Torques,
        ),
    ]
}

fn same(a: &StepOut, b: &StepOut) -> bool {
    a.reward.to_bits() == b.reward.to_bits()
        && a.terms.total().to_bits() == b.terms.total().to_bits()
        && a.terminated == b.terminated
        && a.truncated == b.truncated
}

#[test]
fn step4_equals_four_single_steps_bit_for_bit() {
    let mut diverged = 0;
    // One table for every configuration and sampler: the paper's lanes share it.
    let mut table = ExoTable::new();
    for cfg in configs() {
        for source in ["random", "ood", "broad", "paper"] {
            let src = ScenarioSource::parse(source).unwrap();
            let mut lanes: Vec<Sim> = (0..4).map(|_| Sim::new(cfg).unwrap()).collect();
            let mut single = lanes.clone();
            for (i, (a, b)) in lanes.iter_mut().zip(single.iter_mut()).enumerate() {
                let seed = 1000 + i as u64;
                a.reset(seed, &src, None).unwrap();
                b.reset(seed, &src, None).unwrap();
            }
            let dim = cfg.action_dim();
            let mut done = [false; 4];
            for k in 0..400 {
                let acts: Vec<Vec<f64>> = (0..4)
                    .map(|i| {
                        (0..dim)
                            .map(|j| ((k * 7 + i * 3 + j) as f64 * 0.37).sin())
                            .collect()
                    })
                    .collect();
                if done.iter().all(|d| *d) {
                    break;
                }
                // Finished robots keep stepping from their last state (both ways alike).
                let [a, b, c, d] = &mut lanes[..] else {
                    unreachable!()
                };
                let got = Sim::step4(
                    [a, b, c, d],
                    [&acts[0][..], &acts[1][..], &acts[2][..], &acts[3][..]],
                    &mut table,
                )
                .unwrap();
                for i in 0..4 {
                    let want = single[i].step(&acts[i]).unwrap();
                    assert!(
                        same(&got[i], &want),
                        "{source} {cfg:?} env {i} step {k}: {:?} vs {want:?}",
                        got[i]
                    );
                    let (sa, sb) = (lanes[i].state(), single[i].state());
                    assert!(
                        sa.iter().zip(sb).all(|(x, y)| x.to_bits() == y.to_bits()),
                        "state {source} {i} {k}"
                    );
                    if want.terminated && !done[i] {
                        diverged += 1;
                    }
                    done[i] |= want.terminated || want.truncated;
                }
            }
            for i in 0..4 {
                let (ma, mb) = (lanes[i].metrics(), single[i].metrics());
                assert_eq!(format!("{ma:?}"), format!("{mb:?}"), "metrics {source} {i}");
            }
        }
    }
    // The comparison covered robots leaving the lanes early.
    assert!(
        diverged > 0,
        "no episode diverged: the early exit was not exercised"
    );
}

/// The exogenous-signal table ([`ExoTable`]) changes no bit when groups share it: three
/// groups of four robots, stepped in turn with one table, against the same twelve
/// robots stepped one by one. Groups A and B run the paper scenario from different
/// initial poses, B two control steps behind A (same parameters, another start: the
/// table must not be reused); group C a disturbance with other phases (other
/// parameters, same start as A).
#[test]
fn shared_exo_table_changes_no_bit() {
    let cfg = SimConfig {
        gain_source: GainSource::Fixed,
        ..SimConfig::default()
    };
    let paper = ScenarioSource::Fixed(Scenario::paper());
    let mut other = Scenario::paper();
    let d = other
        .disturbance
        .as_mut()
        .expect("the paper has a disturbance");
    d.phase = [0.3, -1.1];
    let other = ScenarioSource::Fixed(other);
    let mut lanes: Vec<Sim> = (0..12).map(|_| Sim::new(cfg).unwrap()).collect();
    for (i, s) in lanes.iter_mut().enumerate() {
        let init = InitialStateOverride {
            x: Some(0.05 * (i % 4) as f64),
            theta: Some(-0.1 * (i % 4) as f64),
            ..InitialStateOverride::default()
        };
        let src = if i >= 8 { &other } else { &paper };
        s.reset(i as u64, src, Some(&init)).unwrap();
    }
    let mut single = lanes.clone();
    let act = [0.0; 3];
    // B starts two control steps late.
    for s in lanes[4..8].iter_mut().chain(single[4..8].iter_mut()) {
        s.step(&act).unwrap();
        s.step(&act).unwrap();
    }
    let mut table = ExoTable::new();
    for k in 0..60 {
        for g in [0, 4, 8] {
            let [a, b, c, d] = &mut lanes[g..g + 4] else {
                unreachable!()
            };
            let got = Sim::step4([a, b, c, d], [&act[..]; 4], &mut table).unwrap();
            for i in 0..4 {
                let want = single[g + i].step(&act).unwrap();
                assert!(same(&got[i], &want), "group {g} env {i} step {k}");
                let (sa, sb) = (lanes[g + i].state(), single[g + i].state());
                assert!(
                    sa.iter().zip(sb).all(|(x, y)| x.to_bits() == y.to_bits()),
                    "state: group {g} env {i} step {k}"
                );
            }
        }
    }
    for i in 0..12 {
        let (ma, mb) = (lanes[i].metrics(), single[i].metrics());
        assert_eq!(format!("{ma:?}"), format!("{mb:?}"), "metrics {i}");
    }
}
