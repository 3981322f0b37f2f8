//! Physical facts of the plant (docs/model.md §4, §7) and of its integrator (§9), checked
//! both on the pure functions of `plant` / `integrate` and end to end through `Sim`.

use ddmr::integrate::rk4_step;
use ddmr::plant::{dynamics, kinetic_energy, PlantConsts, U2Gain};
use ddmr::sim::{N, TH, V, W, X, Y};
use ddmr::{
    ActionMode, Fault, FaultKind, GainSource, InnerController, RobotParams, Scenario,
    ScenarioSource, Sim, SimConfig,
};

// ---------------------------------------------------------------------------------
// helpers

/// Torques mode with nothing in the way of the agent's torques: no disturbance, no
/// fault, no torque limit, and a divergence bound far enough not to end the run.
fn open_loop_config(seconds: f64) -> SimConfig {
    SimConfig {
        action_mode: ActionMode::Torques,
        episode_seconds: seconds,
        divergence_bound: 1e6,
        ..SimConfig::default()
    }
}

/// The paper scenario with `overrides` (JSON) and without disturbance or fault.
fn quiet_scenario(overrides: &str) -> Scenario {
    Scenario::paper()
        .with_overrides(r#"{"disturbance": null, "fault": null, "torque_limit": null}"#)
        .unwrap()
        .with_overrides(overrides)
        .unwrap()
}

fn reset(cfg: SimConfig, sc: Scenario) -> Sim {
    let mut sim = Sim::new(cfg).unwrap();
    sim.reset(0, &ScenarioSource::Fixed(sc), None).unwrap();
    sim
}

/// Steps until the horizon, calling `each` after every control step.
fn run_with(sim: &mut Sim, action: &[f64], mut each: impl FnMut(&Sim)) {
    loop {
        let o = sim.step(action).unwrap();
        assert!(
            !o.terminated,
            "unexpected termination at t = {}",
            sim.time()
        );
        each(sim);
        if o.truncated {
            return;
        }
    }
}

// ---------------------------------------------------------------------------------
// energy

/// With u = 0 the coupling terms m_c d w² and −m_c d w v do no work (docs/model.md §7):
/// d/dt(½ m0 v² + ½ I0 w²) = m_c d (v w² − w² v) = 0. RK4 at 1 ms keeps it to ~1e-12.
#[test]
fn zero_input_conserves_kinetic_energy() {
    for d in [0.05, 0.3, -0.2] {
        let p = RobotParams {
            d,
            ..RobotParams::default()
        };
        let c = PlantConsts::new(&p, U2Gain::LOverR);
        let mut y = [0.8, 1.5];
        let e0 = kinetic_energy(&c, y[0], y[1]);
        let h = 1e-3;
        let mut max_rel = 0.0f64;
        for k in 0..20_000 {
            y = rk4_step(
                |_, _, s: &[f64; 2]| dynamics(&c, s[0], s[1], [0.0, 0.0]),
                k as f64 * h,
                &y,
                h,
            );
            let e = kinetic_energy(&c, y[0], y[1]);
            max_rel = max_rel.max((e - e0).abs() / e0);
        }
        assert!(max_rel < 1e-9, "d = {d}: relative energy drift {max_rel:e}");
        // The coupling did move energy between the two modes (else the test is void).
        let moved = (0.5 * c.i0 * (y[1] * y[1] - 1.5 * 1.5)).abs();
        assert!(
            moved > 0.05 * e0,
            "d = {d}: only {moved} J exchanged, coupling inactive?"
        );
    }
}

/// The same fact end to end: torques mode, action [0, 0], no disturbance, no fault.
#[test]
fn zero_input_conserves_kinetic_energy_through_sim() {
    let sc = quiet_scenario(r#"{"initial_state": {"v": 0.5, "w": 1.0}}"#);
    let mut sim = reset(open_loop_config(20.0), sc);
    let e0 = sim.kinetic_energy();
    let m0 = sc.params.m0();
    let i0 = sc.params.i0();
    assert!((e0 - (0.5 * m0 * 0.25 + 0.5 * i0 * 1.0)).abs() < 1e-12 * e0);
    let mut max_rel = 0.0f64;
    run_with(&mut sim, &[0.0, 0.0], |s| {
        max_rel = max_rel.max((s.kinetic_energy() - e0).abs() / e0);
    });
    assert!(max_rel < 1e-9, "relative energy drift {max_rel:e}");
    // The coupling did move energy from w to v (else the test is void).
    let [v, w] = sim.velocity();
    let moved = 0.5 * i0 * (1.0 - w * w);
    assert!(
        moved > 0.05 * e0 && v > 0.5,
        "v = {v}, w = {w}: coupling inactive?"
    );
}

// ---------------------------------------------------------------------------------
// straight line and turning in place

/// τ_R = τ_L gives u2 = 0, hence ẇ = −m_c d w v / I0 = 0 from w = 0 whatever d is:
/// θ and y stay exactly 0, and v̇ = u1 / (R m0) is constant.
#[test]
fn equal_torques_drive_straight() {
    for d in [0.05, 0.2, -0.1, 0.0] {
        let sc = quiet_scenario(&format!(r#"{{"params": {{"d": {d}}}}}"#));
        let cfg = open_loop_config(2.0);
        let mut sim = reset(cfg, sc);
        let a = 0.05;
        run_with(&mut sim, &[a, a], |s| {
            let y = s.state();
            assert_eq!(y[TH], 0.0, "d = {d}: θ left 0 at t = {}", s.time());
            assert_eq!(y[Y], 0.0, "d = {d}: y left 0 at t = {}", s.time());
            assert_eq!(y[W], 0.0, "d = {d}: w left 0 at t = {}", s.time());
        });
        let t = sim.time();
        let u1 = 2.0 * a * cfg.max_torque;
        let acc = u1 / (sc.params.r * sc.params.m0());
        let y = sim.state();
        assert!((y[V] - acc * t).abs() < 1e-12, "d = {d}: v = {}", y[V]);
        assert!(
            (y[X] - 0.5 * acc * t * t).abs() < 1e-12,
            "d = {d}: x = {}",
            y[X]
        );
    }
}

/// τ_R = −τ_L gives u1 = 0. With the centre of mass on the axle (d = 0) nothing
/// couples the spin into v: x, y, v stay exactly 0 and w grows as (L/R) u2 t / I0.
#[test]
fn opposite_torques_turn_in_place() {
    let sc = quiet_scenario(r#"{"params": {"d": 0.0}}"#);
    let cfg = open_loop_config(2.0);
    let mut sim = reset(cfg, sc);
    let a = 0.05;
    run_with(&mut sim, &[a, -a], |s| {
        let y = s.state();
        assert_eq!(y[X], 0.0, "x moved at t = {}", s.time());
        assert_eq!(y[Y], 0.0, "y moved at t = {}", s.time());
        assert_eq!(y[V], 0.0, "v moved at t = {}", s.time());
    });
    let t = sim.time();
    let u2 = 2.0 * a * cfg.max_torque;
    let wdot = sc.params.l / sc.params.r * u2 / sc.params.i0();
    let y = sim.state();
    assert!((y[W] - wdot * t).abs() < 1e-12, "w = {}", y[W]);
    assert!((y[TH] - 0.5 * wdot * t * t).abs() < 1e-12, "θ = {}", y[TH]);
    assert!(y[TH] > 1.0, "the robot should have turned, θ = {}", y[TH]);
}

/// With the centre of mass off the axle, spinning pushes v along sign(d):
/// v̇ = m_c d w² / m0 (eq. 44), so a robot with d ≠ 0 cannot turn in place.
#[test]
fn off_axle_centre_of_mass_couples_spin_into_forward_speed() {
    for d in [0.05, -0.05] {
        let sc = quiet_scenario(&format!(r#"{{"params": {{"d": {d}}}}}"#));
        let mut sim = reset(open_loop_config(1.0), sc);
        run_with(&mut sim, &[0.05, -0.05], |_| {});
        let [v, w] = sim.velocity();
        assert!(w > 1.0, "w = {w}");
        assert!(v * d > 0.0 && v.abs() > 1e-3, "d = {d}: v = {v}");
    }
}

// ---------------------------------------------------------------------------------
// faults on the open-loop plant

/// The paper's kinematic LOE scales only the pose rates (eq. 11-12): (v, w) evolve
/// bit for bit as without the fault, while the distance driven shrinks by k.
#[test]
fn kinematic_loe_slows_the_pose_not_the_velocity_state() {
    let k = 0.5;
    let healthy = quiet_scenario("{}");
    let mut faulty = healthy;
    faulty.fault = Some(Fault {
        kind: FaultKind::KinematicLoe,
        k_r: k,
        k_l: k,
        onset: 0.0,
        ..Fault::paper()
    });
    let mut a = reset(open_loop_config(2.0), healthy);
    let mut b = reset(open_loop_config(2.0), faulty);
    for _ in 0..40 {
        a.step(&[0.05, 0.05]).unwrap();
        b.step(&[0.05, 0.05]).unwrap();
        assert_eq!(a.velocity(), b.velocity());
        let (xa, xb) = (a.state()[X], b.state()[X]);
        assert!((xb - k * xa).abs() <= 1e-12 * xa.abs(), "{xb} vs {k}·{xa}");
    }
    assert!(b.fault_active());
}

/// The torque LOE scales the applied torques, so v̇ and v scale by k.
#[test]
fn torque_loe_scales_the_acceleration() {
    let k = 0.3;
    let healthy = quiet_scenario("{}");
    let mut faulty = healthy;
    faulty.fault = Some(Fault {
        kind: FaultKind::TorqueLoe,
        k_r: k,
        k_l: k,
        onset: 0.0,
        ..Fault::paper()
    });
    let mut a = reset(open_loop_config(1.0), healthy);
    let mut b = reset(open_loop_config(1.0), faulty);
    run_with(&mut a, &[0.05, 0.05], |_| {});
    run_with(&mut b, &[0.05, 0.05], |_| {});
    let (va, vb) = (a.velocity()[0], b.velocity()[0]);
    assert!(va > 0.1);
    assert!((vb - k * va).abs() < 1e-12, "{vb} vs {k}·{va}");
}

// ---------------------------------------------------------------------------------
// u2 gain switch

/// Eq. 44 as printed puts 1/R on u2, docs/model.md's default L/R: the angular
/// acceleration from the same u2 differs by (1/R)/(L/R) = 1/L, and v̇ not at all.
#[test]
fn printed_u2_gain_scales_angular_response_by_one_over_l() {
    let p = RobotParams::default();
    let lr = PlantConsts::new(&p, U2Gain::LOverR);
    let pr = PlantConsts::new(&p, U2Gain::Printed);
    for (v, w, u) in [
        (0.0, 0.0, [0.0, 1.0]),
        (0.0, 0.0, [2.0, -0.7]),
        (0.4, 0.0, [1.0, 3.0]),
    ] {
        let a = dynamics(&lr, v, w, u);
        let b = dynamics(&pr, v, w, u);
        assert_eq!(a[0], b[0], "v̇ must not depend on the u2 gain");
        let ratio = b[1] / a[1];
        assert!(
            (ratio - 1.0 / p.l).abs() < 1e-12,
            "ẇ ratio {ratio}, expected 1/L = {}",
            1.0 / p.l
        );
    }
    // With coupling (w ≠ 0) the ratio holds for the input part only.
    let (v, w, u) = (0.4, 0.9, [0.0, 1.0]);
    let free = dynamics(&lr, v, w, [0.0, 0.0])[1];
    assert_eq!(free, dynamics(&pr, v, w, [0.0, 0.0])[1]);
    let forced = |c: &PlantConsts| dynamics(c, v, w, u)[1] - free;
    assert!((forced(&pr) / forced(&lr) - 1.0 / p.l).abs() < 1e-9);

    // End to end: spinning in place (d = 0), w(t) scales by 1/L.
    let sc = quiet_scenario(r#"{"params": {"d": 0.0}}"#);
    let run = |u2: U2Gain| {
        let cfg = SimConfig {
            u2_gain: u2,
            ..open_loop_config(1.0)
        };
        let mut sim = reset(cfg, sc);
        run_with(&mut sim, &[0.02, -0.02], |_| {});
        sim.velocity()[1]
    };
    let ratio = run(U2Gain::Printed) / run(U2Gain::LOverR);
    assert!((ratio - 1.0 / sc.params.l).abs() < 1e-9, "ratio {ratio}");
}

// ---------------------------------------------------------------------------------
// RK4 order

fn norm_diff(a: &[f64], b: &[f64]) -> f64 {
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y) * (x - y))
        .sum::<f64>()
        .sqrt()
}

fn assert_fourth_order(what: &str, errs: &[f64; 3]) {
    for i in 0..2 {
        let ratio = errs[i] / errs[i + 1];
        assert!(
            (12.0..=20.0).contains(&ratio),
            "{what}: error ratio {ratio} when dt halves (errors {errs:?}); RK4 should give ~16"
        );
    }
}

/// Classical RK4 is fourth order: the global error at a fixed final time falls ~2⁴ = 16×
/// per halving of the step. Plant ODE (kinematics + eq. 44) with a smooth input.
#[test]
fn rk4_error_shrinks_16x_when_dt_halves_on_the_plant() {
    let c = PlantConsts::new(&RobotParams::default(), U2Gain::LOverR);
    let f = |_: usize, t: f64, y: &[f64; 5]| {
        // Healthy kinematics of point A, written out (the test is about the integrator).
        let (s, co) = y[2].sin_cos();
        let u = [0.5 * (3.0 * t).sin(), 0.3 * (2.0 * t).cos()];
        let a = dynamics(&c, y[3], y[4], u);
        [y[3] * co, y[3] * s, y[4], a[0], a[1]]
    };
    let solve = |n: usize| {
        let t_end = 2.0;
        let h = t_end / n as f64;
        let mut y = [0.0, 0.0, 0.3, 0.4, 1.2];
        for k in 0..n {
            y = rk4_step(f, k as f64 * h, &y, h);
        }
        y
    };
    let fine = solve(12_800);
    let errs = [100, 200, 400].map(|n| norm_diff(&solve(n), &fine));
    assert_fourth_order("plant ODE", &errs);
}

/// The same through `Sim`: the disturbed open-loop plant and the SMC and PID closed
/// loops (smooth right-hand sides; the ASMC's projection is not smooth, so it is not
/// used here). Final state at t = 2 s against a 1/16-step solution.
#[test]
fn rk4_error_shrinks_16x_when_dt_halves_in_the_sim() {
    let run = |cfg: SimConfig, sc: Scenario, action: &[f64], dt: f64| -> [f64; N] {
        let cfg = SimConfig {
            physics_dt: dt,
            episode_seconds: 2.0,
            divergence_bound: 1e3,
            ..cfg
        };
        let mut sim = reset(cfg, sc);
        run_with(&mut sim, action, |_| {});
        assert!((sim.time() - 2.0).abs() < 1e-9);
        *sim.state()
    };
    let dts = [0.005, 0.0025, 0.00125];
    let fine_dt = 0.00125 / 16.0;
    let open = Scenario::nominal()
        .with_overrides(r#"{"initial_state": {"v": 0.4, "w": 1.2}}"#)
        .unwrap();
    let offset = Scenario::nominal()
        .with_overrides(r#"{"initial_state": {"x": -0.1, "y": 0.1, "theta": 0.2}}"#)
        .unwrap();
    let closed = |inner| SimConfig {
        inner_controller: inner,
        gain_source: GainSource::Fixed,
        ..SimConfig::default()
    };
    let cases: [(&str, SimConfig, Scenario, &[f64]); 3] = [
        (
            "open loop, disturbed",
            SimConfig {
                action_mode: ActionMode::Torques,
                ..SimConfig::default()
            },
            open,
            &[0.1, -0.05],
        ),
        ("SMC", closed(InnerController::Smc), offset, &[0.0; 3]),
        (
            "PID",
            closed(InnerController::Pid),
            Scenario::nominal(),
            &[0.0; 3],
        ),
    ];
    for (what, cfg, sc, action) in cases {
        let fine = run(cfg, sc, action, fine_dt);
        let errs = dts.map(|dt| norm_diff(&run(cfg, sc, action, dt), &fine));
        assert_fourth_order(what, &errs);
    }
}
