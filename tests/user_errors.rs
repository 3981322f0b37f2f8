//! Configuration errors in the user's words (docs/env.md "Errors"): the field as the
//! user spelt it, the value passed, the allowed values, a "did you mean" for a near
//! miss, and none of serde's line/column positions (a kwarg has no line).

use ddmr::error::{did_you_mean, edit_distance};
use ddmr::{DdmrError, Scenario, SimConfig};

fn config_error(json: &str) -> (String, String, String, String) {
    // A Python dict reaches the core as a parsed document (SimConfig::from_value): it
    // must fail the same way, word for word, as the JSON text does.
    if let Ok(doc) = serde_json::from_str::<serde_json::Value>(json) {
        let (a, b) = (SimConfig::from_json(json), SimConfig::from_value(doc));
        assert_eq!(
            a.as_ref().map_err(|e| e.to_string()).err(),
            b.as_ref().map_err(|e| e.to_string()).err(),
            "{json}: from_json and from_value disagree"
        );
    }
    match SimConfig::from_json(json) {
        Err(e @ DdmrError::InvalidConfig { .. }) => {
            let msg = e.to_string();
            let DdmrError::InvalidConfig {
                field,
                value,
                reason,
            } = e
            else {
                unreachable!()
            };
            (field, value, reason, msg)
        }
        other => panic!("{json}: expected InvalidConfig, got {other:?}"),
    }
}

fn assert_no_position(msg: &str) {
    // serde's " at line L column C" (words, not "baseline")
    assert!(
        !msg.contains(" line ") && !msg.contains(" column "),
        "serde position in {msg:?}"
    );
}

#[test]
fn unknown_enum_value_names_the_field_the_value_and_the_allowed_values() {
    let (field, value, reason, msg) = config_error(r#"{"inner_controller": "lqr"}"#);
    assert_eq!(field, "inner_controller");
    assert_eq!(value, r#""lqr""#);
    assert!(reason.contains(r#""asmc", "smc", "pid""#), "{msg}");
    // "lqr" is no near miss of any loop: no guess
    assert!(!msg.contains("did you mean"), "{msg}");
    assert_no_position(&msg);
    // not the whole config JSON as the value
    assert!(!msg.contains(r#"{"inner_controller""#), "{msg}");
}

#[test]
fn near_miss_of_an_enum_value_gets_a_suggestion() {
    for (json, meant) in [
        (r#"{"inner_controller": "smcc"}"#, "smc"),
        (r#"{"action_mode": "gain"}"#, "gains"),
        (r#"{"gain_source": "nn_tunr"}"#, "nn_tuner"),
        (r#"{"reward_mode": "Score"}"#, "score"),
        (r#"{"velocity_feedback": "wheel"}"#, "wheels"),
    ] {
        let (_, _, reason, msg) = config_error(json);
        assert!(
            reason.ends_with(&format!("did you mean {meant:?}?")),
            "{json}: {msg}"
        );
        assert_no_position(&msg);
    }
}

#[test]
fn reward_weight_typo_is_reported_under_the_kwarg_with_the_weight_meant() {
    let (field, value, reason, msg) = config_error(r#"{"reward_weights": {"w_thta": 0.2}}"#);
    assert_eq!(field, "reward_weights");
    assert_eq!(value, r#"{"w_thta":0.2}"#);
    assert!(reason.contains(r#"unknown key "w_thta""#), "{msg}");
    for w in ["w_theta", "w_tau", "tau_ref", "w_delta", "w_rate"] {
        assert!(
            reason.contains(&format!("{w:?}")),
            "{w} not allowed in {msg}"
        );
    }
    assert!(reason.ends_with(r#"did you mean "w_theta"?"#), "{msg}");
    assert_no_position(&msg);
}

#[test]
fn reward_weights_is_the_config_key_and_the_old_reward_key_still_reads() {
    let new = SimConfig::from_json(r#"{"reward_weights": {"w_theta": 0.3}}"#).unwrap();
    let old = SimConfig::from_json(r#"{"reward": {"w_theta": 0.3}}"#).unwrap();
    assert_eq!(new, old);
    assert_eq!(new.reward.w_theta, 0.3);
    let json = serde_json::to_value(SimConfig::default()).unwrap();
    assert!(json.get("reward_weights").is_some() && json.get("reward").is_none());
    // a bad weight's value is named under the kwarg too
    let (field, _, _, msg) = config_error(r#"{"reward_weights": {"w_rate": -1}}"#);
    assert_eq!(field, "reward_weights.w_rate", "{msg}");
}

#[test]
fn unknown_nested_key_and_wrong_type_name_their_path_and_value() {
    let (field, _, reason, msg) = config_error(r#"{"asmc": {"bta": 1.0}}"#);
    assert_eq!(field, "asmc", "{msg}");
    assert!(reason.contains(r#"unknown key "bta""#), "{msg}");
    assert_no_position(&msg);
    let (field, value, reason, msg) = config_error(r#"{"obs_history": true}"#);
    assert_eq!((field.as_str(), value.as_str()), ("obs_history", "true"));
    assert!(reason.contains("invalid type: boolean"), "{msg}");
    assert_no_position(&msg);
    let (field, value, _, msg) = config_error(r#"{"k0": [2.0, "x", 5.0]}"#);
    assert_eq!(
        (field.as_str(), value.as_str()),
        ("k0[1]", r#""x""#),
        "{msg}"
    );
    // an unknown top-level key: the config itself
    let (field, _, reason, msg) = config_error(r#"{"episode_second": 10.0}"#);
    assert_eq!(field, "config");
    assert!(
        reason.ends_with(r#"did you mean "episode_seconds"?"#),
        "{msg}"
    );
}

#[test]
fn scenario_errors_name_the_key_and_suggest() {
    let e = Scenario::paper()
        .with_overrides(r#"{"fault": {"onsett": 3.0}}"#)
        .unwrap_err()
        .to_string();
    assert!(e.contains("`scenario.fault`"), "{e}");
    assert!(e.contains(r#"unknown key "onsett""#), "{e}");
    assert!(e.ends_with(r#"did you mean "onset"?"#), "{e}");
    assert_no_position(&e);
    let e = Scenario::paper()
        .with_overrides(r#"{"reference": {"kind": "circl"}}"#)
        .unwrap_err()
        .to_string();
    assert!(
        e.contains(r#""circle""#) && e.ends_with(r#"did you mean "circle"?"#),
        "{e}"
    );
    let e = Scenario::preset("papr").unwrap_err().to_string();
    assert!(e.contains(r#""papr""#) && e.contains(r#""random""#), "{e}");
    assert!(e.ends_with(r#"did you mean "paper"?"#), "{e}");
}

#[test]
fn json_syntax_errors_keep_their_position() {
    // a hand-written document's only pointer to the mistake
    let e = SimConfig::from_json(r#"{"physics_dt": }"#)
        .unwrap_err()
        .to_string();
    assert!(e.contains("line 1 column"), "{e}");
}

#[test]
fn did_you_mean_takes_near_misses_only() {
    assert_eq!(edit_distance("w_thta", "w_theta"), 1);
    assert_eq!(edit_distance("smcc", "smc"), 1);
    assert_eq!(edit_distance("ascm", "asmc"), 1); // a swap of neighbours
    assert_eq!(edit_distance("", "pid"), 3);
    let loops = ["asmc", "smc", "pid"];
    assert_eq!(did_you_mean("lqr", &loops), None);
    assert_eq!(did_you_mean("ASMC", &loops), Some("asmc"));
    assert_eq!(did_you_mean("pdi", &loops), Some("pid"));
    assert_eq!(
        did_you_mean("tuner", &["agent", "fixed", "nn_tuner"]),
        Some("nn_tuner")
    );
    assert_eq!(
        did_you_mean("inner_contoller", &["inner_controller", "gain_source"]),
        Some("inner_controller")
    );
    // an exact match is no misspelling
    assert_eq!(did_you_mean("smc", &loops), None);
}
