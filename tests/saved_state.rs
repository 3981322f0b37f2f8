//! The saved-state format (`ddmr::state`): what `_core.Sim` and `_core.Batch` pickle
//! carries `"format": 2`; a state without it (format 1, saved before) is read as
//! before, an unknown format is refused naming the format found and the one expected,
//! and a restored state continues bit for bit.

use ddmr::batch::{AutoresetMode, Batch};
use ddmr::info::INFO_WIDTH;
use ddmr::state::{STATE_FORMAT, UNVERSIONED_FORMAT};
use ddmr::{Env, ScenarioSource, SimConfig};
use serde_json::{json, Value};

fn stepped_env() -> Env {
    let mut env = Env::new(SimConfig::default(), ScenarioSource::Random).unwrap();
    env.reset(11, None, None).unwrap();
    for _ in 0..30 {
        env.step(&[0.1, -0.2, 0.3]).unwrap();
    }
    env
}

fn batch() -> Batch {
    let n = 3;
    let mut b = Batch::new(
        SimConfig::default(),
        ScenarioSource::Ood,
        n,
        AutoresetMode::NextStep,
        None,
        1,
    )
    .unwrap();
    let mut obs = vec![0.0f32; n * b.obs_dim()];
    let mut info = vec![0.0; n * INFO_WIDTH];
    b.reset_all(&[4, 5, 6], &mut obs, &mut info).unwrap();
    b
}

/// `env` and `copy` step alike, bit for bit, for 30 control steps.
fn assert_continues_alike(mut env: Env, mut copy: Env) {
    let bits = |e: &Env| e.info_row().map(f64::to_bits);
    assert_eq!(bits(&copy), bits(&env));
    for _ in 0..30 {
        let a = env.step(&[0.0, 0.2, -0.1]).unwrap();
        let b = copy.step(&[0.0, 0.2, -0.1]).unwrap();
        assert_eq!(a.reward.to_bits(), b.reward.to_bits());
    }
    assert_eq!(bits(&copy), bits(&env));
}

fn parsed(s: &str) -> Value {
    serde_json::from_str(s).unwrap()
}

#[test]
fn a_state_carries_the_format_it_was_written_in() {
    assert_eq!(STATE_FORMAT, 2);
    let env = parsed(&stepped_env().to_state());
    assert_eq!(env["format"], json!(STATE_FORMAT));
    assert!(env["env"].is_object());
    assert_eq!(parsed(&batch().to_json())["format"], json!(STATE_FORMAT));
}

#[test]
fn a_restored_state_continues_bit_for_bit() {
    let env = stepped_env();
    let copy = Env::from_state(&env.to_state()).unwrap();
    assert_eq!(copy.to_state(), env.to_state());
    assert_continues_alike(env, copy);
    let b = batch();
    let s = b.to_json();
    assert_eq!(Batch::from_json(&s).unwrap().to_json(), s);
}

#[test]
fn an_unversioned_state_is_read_as_format_1() {
    let env = stepped_env();
    // The layout written before the field: {"env": ...} without "format".
    let mut v = parsed(&env.to_state());
    v.as_object_mut().unwrap().remove("format");
    let copy = Env::from_state(&v.to_string()).unwrap();
    assert_continues_alike(env.clone(), copy);
    // 0.2's layout: {"sim", "source", "last"}, the Sim as a JSON string.
    let inner = &v["env"];
    let old = json!({
        "sim": inner["sim"].to_string(),
        "source": inner["source"].clone(),
        "last": inner["last"].clone(),
    });
    assert_continues_alike(env, Env::from_state(&old.to_string()).unwrap());
    // A batch's layout without the field.
    let b = batch();
    let mut v = parsed(&b.to_json());
    v.as_object_mut().unwrap().remove("format");
    assert_eq!(
        Batch::from_json(&v.to_string()).unwrap().to_json(),
        b.to_json()
    );
}

#[test]
fn an_unversioned_state_of_an_older_layout_is_refused_naming_both_formats() {
    // A batch as 0.2.0 saved it: slots of {sim, steps, pending_reset, last} and a
    // source spec string, no format.
    let b = parsed(&batch().to_json());
    let slot = &b["slots"][0]["env"];
    let mut old = b.clone();
    old.as_object_mut().unwrap().remove("format");
    old["slots"] = json!([{
        "sim": slot["sim"].clone(),
        "steps": 0,
        "pending_reset": false,
        "last": slot["last"].clone(),
    }]);
    old["source_spec"] = json!("ood");
    let e = Batch::from_json(&old.to_string()).unwrap_err().to_string();
    assert!(e.starts_with("invalid saved state: batch:"), "{e}");
    assert!(
        e.contains(&format!("format {UNVERSIONED_FORMAT}")) && e.contains("format 2"),
        "{e}"
    );
    // The same for a Sim whose saved env lacks a field this version needs.
    let mut v = parsed(&stepped_env().to_state());
    v.as_object_mut().unwrap().remove("format");
    v["env"].as_object_mut().unwrap().remove("last");
    let e = Env::from_state(&v.to_string()).unwrap_err().to_string();
    assert!(e.contains("format 1") && e.contains("format 2"), "{e}");
    assert!(e.contains("last"), "{e}");
}

#[test]
fn a_newer_or_unknown_format_is_refused_naming_it() {
    let env = stepped_env().to_state();
    let b = batch().to_json();
    for (state, what) in [(&env, "sim"), (&b, "batch")] {
        let with = |f: Value| {
            let mut v = parsed(state);
            v["format"] = f;
            v.to_string()
        };
        let restore = |s: &str| match what {
            "sim" => Env::from_state(s).map(|_| ()),
            _ => Batch::from_json(s).map(|_| ()),
        };
        let e = restore(&with(json!(3))).unwrap_err().to_string();
        assert!(
            e.contains("state format 3 is newer") && e.contains("(format 2)"),
            "{what}: {e}"
        );
        let e = restore(&with(json!(0))).unwrap_err().to_string();
        assert!(
            e.contains("format 0 does not exist") && e.contains("1 to 2"),
            "{what}: {e}"
        );
        for f in [json!("2"), json!(2.5), json!(-1), Value::Null] {
            let e = restore(&with(f.clone())).unwrap_err().to_string();
            assert!(e.contains("is not a format number"), "{what}, {f}: {e}");
        }
        let e = restore("[1, 2]").unwrap_err().to_string();
        assert!(e.contains("not a JSON object"), "{what}: {e}");
    }
}

#[test]
fn a_format_2_sim_state_needs_its_env() {
    let e = Env::from_state(r#"{"format": 2, "sim": {}}"#)
        .unwrap_err()
        .to_string();
    assert!(e.contains("format 2 has no `env` field"), "{e}");
}
