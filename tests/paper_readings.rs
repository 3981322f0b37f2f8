//! The readings of the paper's model behind docs/model.md §12: the velocity-feedback
//! switch (`velocity_feedback`, docs/model.md §6), the `paper_torque_loe` preset and the
//! `torque` sampler.

use ddmr::params::RobotParams;
use ddmr::plant::{wheel_velocities, PlantConsts, U2Gain};
use ddmr::rng;
use ddmr::scenario::sample_torque;
use ddmr::{
    EpisodeMetrics, FaultKind, GainSource, InnerController, Scenario, ScenarioSource, Sim,
    SimConfig, VelocityFeedback,
};

fn run(inner: InnerController, fb: VelocityFeedback, sc: Scenario) -> (EpisodeMetrics, Vec<f64>) {
    let cfg = SimConfig {
        gain_source: GainSource::Fixed,
        inner_controller: inner,
        velocity_feedback: fb,
        ..SimConfig::default()
    };
    let mut sim = Sim::new(cfg).unwrap();
    sim.reset(0, &ScenarioSource::Fixed(sc), None).unwrap();
    let mut v = vec![];
    loop {
        let out = sim.step(&[0.0; 3]).unwrap();
        v.push(sim.velocity()[0]);
        if out.truncated || out.terminated {
            break;
        }
    }
    (sim.metrics(), v)
}

fn same(a: &EpisodeMetrics, b: &EpisodeMetrics) -> bool {
    serde_json::to_string(a).unwrap() == serde_json::to_string(b).unwrap()
}

#[test]
fn wheel_velocities_are_the_body_velocities_scaled_per_wheel() {
    let c = PlantConsts::new(&RobotParams::default(), U2Gain::LOverR);
    let [v, w] = wheel_velocities(&c, 0.8, -0.3, [1.0, 1.0]);
    assert!((v - 0.8).abs() < 1e-15 && (w + 0.3).abs() < 1e-15);
    let [v, w] = wheel_velocities(&c, 0.8, -0.3, [0.5, 0.5]);
    assert!((v - 0.4).abs() < 1e-15 && (w + 0.15).abs() < 1e-15);
    // one wheel at 0: the robot pivots about the other, v_k = ± L w_k
    let [v, w] = wheel_velocities(&c, 0.8, 0.0, [0.0, 1.0]);
    assert!((v - 0.4).abs() < 1e-15 && (v + c.l * w).abs() < 1e-15);
}

#[test]
fn default_feedback_is_the_dynamic_models() {
    assert_eq!(
        SimConfig::default().velocity_feedback,
        VelocityFeedback::Dynamic
    );
}

/// Fed the faulty wheels' velocities, the sliding-mode loops drive k v to the command:
/// the dynamic model's v doubles under the paper's k = 0.5 and the tracking error
/// collapses; the PID ignores the switch (it never uses the wheel speeds).
#[test]
fn wheel_feedback_lets_asmc_and_smc_see_the_kinematic_fault() {
    for inner in [InnerController::Asmc, InnerController::Smc] {
        let (dynamic, _) = run(inner, VelocityFeedback::Dynamic, Scenario::paper());
        let (wheels, v) = run(inner, VelocityFeedback::Wheels, Scenario::paper());
        let (_, v_nominal) = run(inner, VelocityFeedback::Wheels, Scenario::nominal());
        // control steps of 50 ms: from 7 s on
        let late = 140..v.len();
        let ratio = v[late.clone()].iter().sum::<f64>() / v_nominal[late].iter().sum::<f64>();
        assert!(
            (ratio - 2.0).abs() < 0.01,
            "{inner:?}: v / v_nominal = {ratio}"
        );
        assert!(
            wheels.rmse_x < 0.02 * dynamic.rmse_x,
            "{inner:?}: RMSE x {} vs {}",
            wheels.rmse_x,
            dynamic.rmse_x
        );
    }
    let (a, _) = run(
        InnerController::Pid,
        VelocityFeedback::Dynamic,
        Scenario::paper(),
    );
    let (b, _) = run(
        InnerController::Pid,
        VelocityFeedback::Wheels,
        Scenario::paper(),
    );
    assert!(same(&a, &b), "the PID must not depend on the switch");
}

#[test]
fn wheel_feedback_is_bitwise_the_default_without_a_kinematic_fault() {
    for inner in [InnerController::Asmc, InnerController::Smc] {
        for sc in [Scenario::nominal(), Scenario::paper_torque_loe()] {
            let (a, _) = run(inner, VelocityFeedback::Dynamic, sc);
            let (b, _) = run(inner, VelocityFeedback::Wheels, sc);
            assert!(same(&a, &b), "{inner:?}");
        }
    }
}

#[test]
fn paper_torque_loe_is_the_paper_with_the_fault_in_the_torques() {
    let p = Scenario::paper();
    let t = Scenario::preset("paper_torque_loe").unwrap();
    let (fp, ft) = (p.fault.unwrap(), t.fault.unwrap());
    assert_eq!(ft.kind, FaultKind::TorqueLoe);
    assert_eq!((ft.k_r, ft.k_l, ft.onset), (fp.k_r, fp.k_l, fp.onset));
    assert_eq!(
        Scenario {
            fault: p.fault,
            ..t
        },
        p
    );
    // The velocity loops see this fault: ASMC and SMC hold on, the K0 PID spins out
    // (docs/model.md §12 explains why).
    let (asmc, _) = run(InnerController::Asmc, VelocityFeedback::Dynamic, t);
    let (pid, _) = run(InnerController::Pid, VelocityFeedback::Dynamic, t);
    assert!(!asmc.diverged && asmc.post_fault_rmse < 0.01, "{asmc:?}");
    assert!(pid.diverged, "{pid:?}");
}

#[test]
fn torque_sampler_always_draws_a_torque_loe() {
    for seed in 0..300 {
        let mut r = rng::stream(seed, rng::STREAM_SCENARIO);
        let sc = sample_torque(&mut r);
        sc.validate().unwrap();
        let f = sc.fault.expect("always a fault");
        assert_eq!(f.kind, FaultKind::TorqueLoe);
        assert!((0.2..=0.9).contains(&f.k_r) && (0.2..=0.9).contains(&f.k_l));
        assert!((2.0..=14.0).contains(&f.onset));
        assert_eq!(sc.torque_limit, Some(10.0));
        assert!(sc.sensor_noise.is_some());
        let mut r2 = rng::stream(seed, rng::STREAM_SCENARIO);
        assert_eq!(ScenarioSource::parse("torque").unwrap().draw(&mut r2), sc);
    }
}
