//! The env type shared by the single env and the batch slots (`ddmr::Env`), the info
//! schema declared once (`ddmr::info`), and the scenario source's serialised form.

use ddmr::batch::{AutoresetMode, Batch, BatchOut};
use ddmr::info::{column_names, FAULT_KINDS, INFO_FIELDS, INFO_WIDTH};
use ddmr::{Env, FaultKind, GainSource, Scenario, ScenarioSource, SimConfig};

fn col(name: &str) -> usize {
    column_names()
        .iter()
        .position(|c| c == name)
        .unwrap_or_else(|| panic!("no info column {name:?}"))
}

fn paper_env() -> Env {
    let cfg = SimConfig {
        gain_source: GainSource::Fixed,
        ..SimConfig::default()
    };
    let mut env = Env::new(cfg, ScenarioSource::Fixed(Scenario::paper())).unwrap();
    env.reset(3, None, None).unwrap();
    env
}

#[test]
fn the_info_row_holds_what_the_sim_reports_under_the_schema_names() {
    let mut env = paper_env();
    // Past the fault's onset (6 s), so that every column has moved.
    for _ in 0..140 {
        env.step(&[0.0; 3]).unwrap();
    }
    let row = env.info_row();
    let sim = env.sim();
    assert_eq!(row[col("t")], sim.time());
    assert_eq!(
        [
            row[col("pose[0]")],
            row[col("pose[1]")],
            row[col("pose[2]")]
        ],
        sim.pose()
    );
    let e = sim.errors();
    assert_eq!(row[col("errors[2]")], e[2]);
    assert_eq!(row[col("velocity[1]")], sim.velocity()[1]);
    assert_eq!(row[col("gains[1]")], sim.gains().ky);
    assert_eq!(row[col("torques[0]")], sim.torques()[0]);
    let f = sim.scenario().fault.unwrap();
    assert_eq!(
        FAULT_KINDS[row[col("fault.kind")] as usize],
        FaultKind::KinematicLoe
    );
    assert_eq!(row[col("fault.k_R")], f.k_r);
    assert_eq!(row[col("fault.k_L")], f.k_l);
    assert_eq!(row[col("fault.onset")], 6.0);
    assert_eq!(row[col("fault.active")], 1.0);
    assert_eq!(row[col("params.m0")], sim.scenario().params.m0());
    let t = env.last().terms;
    assert_eq!(row[col("reward_terms.torque_rate")], t.torque_rate);
    assert_eq!(row[col("reward_terms.position")], t.position);
    assert_eq!(row[col("diverged")], 0.0);
    assert!(t.position < 0.0 && t.torque_rate < 0.0);
}

#[test]
fn without_a_fault_the_row_says_none_and_full_effectiveness() {
    let cfg = SimConfig::default();
    let mut env = Env::new(cfg, ScenarioSource::Fixed(Scenario::nominal())).unwrap();
    env.reset(0, None, None).unwrap();
    let row = env.info_row();
    assert!(row[col("fault.kind")].is_nan());
    assert!(row[col("fault.onset")].is_nan());
    assert_eq!([row[col("fault.k_R")], row[col("fault.k_L")]], [1.0, 1.0]);
    assert_eq!(row[col("fault.active")], 0.0);
}

#[test]
fn the_schema_lists_every_key_of_the_info_dict_once() {
    let keys: Vec<String> = INFO_FIELDS.iter().map(|f| f.key()).collect();
    for (i, k) in keys.iter().enumerate() {
        assert_eq!(keys.iter().position(|x| x == k), Some(i), "{k} twice");
    }
    assert_eq!(
        INFO_FIELDS.iter().map(|f| f.width).sum::<usize>(),
        INFO_WIDTH
    );
}

#[test]
fn a_reset_can_take_its_scenario_for_one_episode() {
    let mut env = paper_env();
    let once = ScenarioSource::Fixed(Scenario::nominal());
    env.reset(5, Some(&once), None).unwrap();
    assert!(env.sim().scenario().fault.is_none());
    env.reset(5, None, None).unwrap();
    assert!(
        env.sim().scenario().fault.is_some(),
        "the source is unchanged"
    );
}

#[test]
fn the_scenario_source_serialises_as_a_name_or_a_scenario() {
    for name in ["random", "ood", "broad", "torque"] {
        let s = ScenarioSource::from_name(name).unwrap();
        let j = serde_json::to_value(s).unwrap();
        assert_eq!(j, serde_json::Value::String(name.into()));
        assert_eq!(serde_json::from_value::<ScenarioSource>(j).unwrap(), s);
    }
    let fixed = ScenarioSource::Fixed(Scenario::paper());
    let j = serde_json::to_value(fixed).unwrap();
    assert!(j.is_object());
    assert_eq!(serde_json::from_value::<ScenarioSource>(j).unwrap(), fixed);
    // A preset's name reads as its fixed scenario.
    let p: ScenarioSource = serde_json::from_str("\"paper\"").unwrap();
    assert_eq!(p, fixed);
    assert!(serde_json::from_str::<ScenarioSource>("\"nope\"").is_err());
}

#[test]
fn a_restored_env_continues_bit_for_bit() {
    let mut env = paper_env();
    for _ in 0..30 {
        env.step(&[0.1, -0.2, 0.3]).unwrap();
    }
    let mut copy = Env::from_value(serde_json::to_value(&env).unwrap()).unwrap();
    assert_eq!(
        copy.info_row().map(f64::to_bits),
        env.info_row().map(f64::to_bits)
    );
    for _ in 0..30 {
        let a = env.step(&[0.0, 0.2, -0.1]).unwrap();
        let b = copy.step(&[0.0, 0.2, -0.1]).unwrap();
        assert_eq!(a.reward.to_bits(), b.reward.to_bits());
    }
    assert_eq!(
        copy.info_row().map(f64::to_bits),
        env.info_row().map(f64::to_bits)
    );
}

#[test]
fn a_saved_state_with_a_bad_scenario_is_rejected_naming_it() {
    let env = paper_env();
    let mut v = serde_json::to_value(&env).unwrap();
    v["source"]["torque_limit"] = serde_json::json!(-1.0);
    let e = Env::from_value(v).unwrap_err().to_string();
    assert!(e.contains("source"), "{e}");
}

/// Each batch slot is an `Env`: its info rows equal a single env's, stepped alone.
#[test]
fn batch_info_rows_equal_single_env_rows() {
    let cfg = SimConfig::default();
    let n = 6;
    let mut b = Batch::new(
        cfg,
        ScenarioSource::Random,
        n,
        AutoresetMode::NextStep,
        None,
        1,
    )
    .unwrap();
    let (d, a) = (b.obs_dim(), b.action_dim());
    let seeds: Vec<u64> = (0..n as u64).map(|i| 100 + i).collect();
    let mut obs = vec![0.0f32; n * d];
    let mut info = vec![0.0; n * INFO_WIDTH];
    b.reset_all(&seeds, &mut obs, &mut info).unwrap();
    let mut singles: Vec<Env> = seeds
        .iter()
        .map(|&s| {
            let mut e = Env::new(cfg, ScenarioSource::Random).unwrap();
            e.reset(s, None, None).unwrap();
            e
        })
        .collect();
    let actions: Vec<f64> = (0..n * a).map(|k| ((k % 7) as f64 - 3.0) / 4.0).collect();
    let (mut reward, mut term, mut trunc, mut reset) =
        (vec![0.0; n], vec![false; n], vec![false; n], vec![false; n]);
    let mut final_obs = vec![0.0f32; n * d];
    let mut final_info = vec![0.0; n * INFO_WIDTH];
    for _ in 0..25 {
        b.step(
            &actions,
            &seeds,
            BatchOut {
                obs: &mut obs,
                reward: &mut reward,
                terminated: &mut term,
                truncated: &mut trunc,
                reset: &mut reset,
                final_obs: &mut final_obs,
                info: &mut info,
                final_info: &mut final_info,
            },
        )
        .unwrap();
        for (i, e) in singles.iter_mut().enumerate() {
            e.step(&actions[i * a..(i + 1) * a]).unwrap();
        }
    }
    for (i, e) in singles.iter().enumerate() {
        let row = &info[i * INFO_WIDTH..(i + 1) * INFO_WIDTH];
        let want = e.info_row();
        for k in 0..INFO_WIDTH {
            assert_eq!(
                row[k].to_bits(),
                want[k].to_bits(),
                "env {i}, column {}",
                column_names()[k]
            );
        }
    }
}
