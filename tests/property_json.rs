//! Property tests over the JSON the Python side hands to the core (issue 9): any
//! `Scenario` or `SimConfig` JSON either parses and validates, or fails with an error;
//! never a panic. Whatever validates runs: observations and rewards stay finite, and an
//! episode that blows up ends with `terminated` (diverged) instead of producing NaN.
//!
//! Inputs are valid documents (the presets, sampler draws, the default config) with one
//! to three fields replaced by arbitrary JSON (huge, tiny, negative, zero numbers,
//! strings, nulls, arrays, objects), deleted, or joined by an unknown field.

use proptest::prelude::*;
use serde_json::{json, Value};

use ddmr::rng;
use ddmr::{Scenario, ScenarioSource, Sim, SimConfig};

/// Numbers that stress a physical model: zero, signs, extremes, ordinary ranges.
fn any_number() -> impl Strategy<Value = f64> {
    prop_oneof![
        Just(0.0),
        Just(-0.0),
        Just(1e-300),
        Just(-1e300),
        Just(1e300),
        Just(f64::MAX),
        Just(f64::MIN_POSITIVE),
        -1e6f64..1e6,
        -2.0f64..2.0,
        0.0f64..50.0,
    ]
}

/// Arbitrary JSON leaves and small trees.
fn any_json() -> impl Strategy<Value = Value> {
    let leaf = prop_oneof![
        Just(Value::Null),
        any::<bool>().prop_map(Value::Bool),
        any::<i64>().prop_map(|i| json!(i)),
        any_number().prop_map(|f| json!(f)),
        "[a-z_]{0,12}".prop_map(Value::String),
        prop_oneof![
            Just("kinematic_loe"),
            Just("torque_loe"),
            Just("stuck"),
            Just("bias"),
            Just("circle"),
            Just("sinusoid"),
            Just("left"),
            Just("wheels"),
            Just("torques"),
            Just("pid"),
            Just("nn_tuner"),
        ]
        .prop_map(|s| Value::String(s.into())),
    ];
    leaf.prop_recursive(2, 8, 3, |inner| {
        prop_oneof![
            prop::collection::vec(inner.clone(), 0..4).prop_map(Value::Array),
            prop::collection::btree_map("[a-z_]{1,8}", inner, 0..3)
                .prop_map(|m| Value::Object(m.into_iter().collect())),
        ]
    })
}

/// Every path (object keys and array indices) to a value inside `v`.
fn paths(v: &Value, prefix: &mut Vec<PathStep>, out: &mut Vec<Vec<PathStep>>) {
    match v {
        Value::Object(m) => {
            for (k, c) in m {
                prefix.push(PathStep::Key(k.clone()));
                out.push(prefix.clone());
                paths(c, prefix, out);
                prefix.pop();
            }
        }
        Value::Array(a) => {
            for (i, c) in a.iter().enumerate() {
                prefix.push(PathStep::Index(i));
                out.push(prefix.clone());
                paths(c, prefix, out);
                prefix.pop();
            }
        }
        _ => {}
    }
}

#[derive(Debug, Clone)]
enum PathStep {
    Key(String),
    Index(usize),
}

#[derive(Debug, Clone)]
enum Edit {
    /// A number field set to another number (most edits: they keep the document's types).
    Number(usize, f64),
    Replace(usize, Value),
    Delete(usize),
    AddUnknown(usize, Value),
}

fn edit() -> impl Strategy<Value = Edit> {
    prop_oneof![
        8 => (any::<usize>(), any_number()).prop_map(|(i, v)| Edit::Number(i, v)),
        2 => (any::<usize>(), any_json()).prop_map(|(i, v)| Edit::Replace(i, v)),
        1 => any::<usize>().prop_map(Edit::Delete),
        1 => (any::<usize>(), any_json()).prop_map(|(i, v)| Edit::AddUnknown(i, v)),
    ]
}

fn get<'a>(doc: &'a Value, path: &[PathStep]) -> &'a Value {
    path.iter().fold(doc, |v, s| match s {
        PathStep::Key(k) => &v[k.as_str()],
        PathStep::Index(i) => &v[*i],
    })
}

fn apply(doc: &mut Value, e: &Edit) {
    let mut all = vec![];
    paths(doc, &mut vec![], &mut all);
    if let Edit::Number(..) = e {
        all.retain(|p| get(doc, p).is_number());
    }
    if all.is_empty() {
        return;
    }
    let pick = |i: usize| all[i % all.len()].clone();
    let (path, action) = match e {
        Edit::Number(i, _) | Edit::Replace(i, _) | Edit::Delete(i) | Edit::AddUnknown(i, _) => {
            (pick(*i), e)
        }
    };
    let (last, parent_path) = path.split_last().unwrap();
    let mut parent = &mut *doc;
    for s in parent_path {
        parent = match s {
            PathStep::Key(k) => &mut parent[k.as_str()],
            PathStep::Index(i) => &mut parent[*i],
        };
    }
    match (action, last) {
        (Edit::Number(_, x), PathStep::Key(k)) => parent[k.as_str()] = json!(x),
        (Edit::Number(_, x), PathStep::Index(i)) => parent[*i] = json!(x),
        (Edit::Replace(_, v), PathStep::Key(k)) => parent[k.as_str()] = v.clone(),
        (Edit::Replace(_, v), PathStep::Index(i)) => parent[*i] = v.clone(),
        (Edit::Delete(_), PathStep::Key(k)) => {
            parent.as_object_mut().unwrap().remove(k);
        }
        (Edit::Delete(_), PathStep::Index(i)) => {
            parent.as_array_mut().unwrap().remove(*i);
        }
        (Edit::AddUnknown(_, v), _) => {
            if let Some(o) = parent.as_object_mut() {
                o.insert("not_a_field".into(), v.clone());
            }
        }
    }
}

fn base_scenario(k: u8, seed: u64) -> Value {
    let sc = match k % 6 {
        0 => Scenario::paper(),
        1 => Scenario::paper_torque_loe(),
        2 => ScenarioSource::Random.draw(&mut rng::stream(seed, rng::STREAM_SCENARIO)),
        3 => ScenarioSource::Ood.draw(&mut rng::stream(seed, rng::STREAM_SCENARIO)),
        4 => ScenarioSource::Broad.draw(&mut rng::stream(seed, rng::STREAM_SCENARIO)),
        _ => ScenarioSource::Torque.draw(&mut rng::stream(seed, rng::STREAM_SCENARIO)),
    };
    serde_json::to_value(sc).unwrap()
}

/// Runs up to `steps` control steps with `action`; every observation and reward must be
/// finite, and a non-finite state must end the episode as diverged.
fn fly(cfg: SimConfig, sc: Scenario, seed: u64, action: &[f64], steps: usize) {
    let mut sim = Sim::new(cfg).expect("a validated config builds");
    sim.reset(seed, &ScenarioSource::Fixed(sc), None)
        .expect("a validated scenario resets");
    let mut obs = vec![0.0f32; sim.observation_dim()];
    sim.observe(&mut obs);
    assert!(obs.iter().all(|x| x.is_finite()), "reset obs {obs:?}");
    let a = &action[..cfg.action_dim()];
    for _ in 0..steps {
        let out = sim.step(a).expect("a finite action steps");
        sim.observe(&mut obs);
        assert!(obs.iter().all(|x| x.is_finite()), "obs {obs:?}");
        assert!(out.reward.is_finite(), "reward {out:?}");
        assert!(sim.state().iter().all(|x| x.is_finite()), "state");
        if out.terminated || out.truncated {
            break;
        }
    }
}

/// Cases per property: 400, or `PROPTEST_CASES` (more for a soak). The generator's seed is
/// fixed, so CI runs the same cases every time; `PROPTEST_SEED=n` explores others.
fn config() -> ProptestConfig {
    let env = |k: &str| std::env::var(k).ok().and_then(|v| v.parse::<u64>().ok());
    ProptestConfig {
        cases: env("PROPTEST_CASES").unwrap_or(400) as u32,
        rng_seed: proptest::test_runner::RngSeed::Fixed(env("PROPTEST_SEED").unwrap_or(9)),
        failure_persistence: None,
        ..ProptestConfig::default()
    }
}

proptest! {
    #![proptest_config(config())]

    #[test]
    fn scenario_json_parses_or_errs_and_what_parses_runs(
        k in any::<u8>(), seed in 0u64..1000, edits in prop::collection::vec(edit(), 1..4),
        action in prop::array::uniform3(-1.5f64..1.5),
    ) {
        let mut doc = base_scenario(k, seed);
        for e in &edits {
            apply(&mut doc, e);
        }
        let text = doc.to_string();
        if let Ok(sc) = Scenario::from_json(&text) {
            fly(SimConfig::default(), sc, seed, &action, 40);
        }
    }

    #[test]
    fn config_json_parses_or_errs_and_what_validates_runs(
        edits in prop::collection::vec(edit(), 1..4), seed in 0u64..1000,
        action in prop::array::uniform3(-1.5f64..1.5),
    ) {
        let mut doc = serde_json::to_value(SimConfig::default()).unwrap();
        for e in &edits {
            apply(&mut doc, e);
        }
        let parsed: Result<SimConfig, _> = serde_json::from_value(doc);
        if let Ok(cfg) = parsed {
            if cfg.validate().is_ok() && cfg.episode_seconds <= 60.0 && cfg.physics_dt >= 1e-4 {
                fly(cfg, Scenario::paper(), seed, &action, 40);
            }
        }
    }
}
