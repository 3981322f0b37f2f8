//! Criterion benches of the Rust core alone: whole 20 s paper episodes of one `Sim`
//! (1 ms RK4, 20 000 physics steps, reset included) under each inner controller and
//! drive, and a `Batch` of 1024 envs stepping control steps on one thread.
//!
//! ```text
//! cargo bench --bench episode                      # criterion's defaults
//! cargo bench --bench episode -- --quick           # a fast estimate (seconds)
//! cargo bench --bench episode -- batch             # one group by name
//! ```
//!
//! The throughput is reported per physics step (`Throughput::Elements`): criterion prints
//! physics steps per second; ns per physics step (per robot) is its reciprocal.

use std::hint::black_box;
use std::time::Duration;

use criterion::{criterion_group, criterion_main, Criterion, Throughput};

use ddmr::batch::{AutoresetMode, Batch, BatchOut};
use ddmr::{ActionMode, GainSource, InnerController, Scenario, ScenarioSource, Sim, SimConfig};

/// How a case drives its episode.
#[derive(Clone, Copy)]
enum Drive {
    /// `Sim::run_episode` with a constant (ignored) action.
    RunEpisode,
    /// `Sim::observe` + `Sim::step` every control period, as an RL loop does.
    ObserveStep,
}

struct Case {
    name: &'static str,
    cfg: SimConfig,
    drive: Drive,
}

fn cases() -> Vec<Case> {
    let classical = |inner, gain_source| SimConfig {
        inner_controller: inner,
        gain_source,
        ..SimConfig::default()
    };
    vec![
        Case {
            name: "ASMC / fixed",
            cfg: classical(InnerController::Asmc, GainSource::Fixed),
            drive: Drive::RunEpisode,
        },
        Case {
            name: "ASMC / nn_tuner",
            cfg: classical(InnerController::Asmc, GainSource::NnTuner),
            drive: Drive::RunEpisode,
        },
        Case {
            name: "SMC / fixed",
            cfg: classical(InnerController::Smc, GainSource::Fixed),
            drive: Drive::RunEpisode,
        },
        Case {
            name: "PID / fixed",
            cfg: classical(InnerController::Pid, GainSource::Fixed),
            drive: Drive::RunEpisode,
        },
        Case {
            name: "ASMC / fixed, observe+step",
            cfg: classical(InnerController::Asmc, GainSource::Fixed),
            drive: Drive::ObserveStep,
        },
        Case {
            // Zero torques never reach the reference; lift the divergence bound so the
            // episode runs its full 20 s like the others.
            name: "torques / agent, observe+step",
            cfg: SimConfig {
                action_mode: ActionMode::Torques,
                gain_source: GainSource::Agent,
                divergence_bound: 1e6,
                ..SimConfig::default()
            },
            drive: Drive::ObserveStep,
        },
    ]
}

/// One episode (reset included); returns the simulated duration.
#[inline(never)]
fn episode(sim: &mut Sim, source: &ScenarioSource, drive: Drive, obs: &mut [f32]) -> f64 {
    sim.reset(black_box(0), source, None).expect("reset");
    let dim = sim.config().action_dim();
    let action = [0.0f64; 3];
    match drive {
        Drive::RunEpisode => {
            let m = sim.run_episode(black_box(&action[..dim])).expect("episode");
            black_box(m).duration
        }
        Drive::ObserveStep => {
            loop {
                sim.observe(obs);
                black_box(&*obs);
                let o = sim.step(black_box(&action[..dim])).expect("step");
                black_box(o);
                if o.terminated || o.truncated {
                    break;
                }
            }
            black_box(sim.metrics()).duration
        }
    }
}

fn single_episodes(c: &mut Criterion) {
    let source = ScenarioSource::Fixed(Scenario::paper());
    let mut g = c.benchmark_group("episode");
    // An episode takes ~5 ms: 10 samples of a few episodes each are plenty.
    g.sample_size(20).measurement_time(Duration::from_secs(3));
    for case in cases() {
        let mut sim = Sim::new(case.cfg).expect("config");
        let mut obs = vec![0.0f32; sim.observation_dim()];
        let steps = (case.cfg.episode_seconds / case.cfg.physics_dt).round() as u64;
        // Every case must run its full episode, or its time per step means nothing.
        let dur = episode(&mut sim, &source, case.drive, &mut obs);
        assert!(
            (dur - case.cfg.episode_seconds).abs() < 1e-9,
            "{}: episode ended at {dur} s, not {} s",
            case.name,
            case.cfg.episode_seconds
        );
        g.throughput(Throughput::Elements(steps));
        g.bench_function(case.name, |b| {
            b.iter(|| episode(&mut sim, &source, case.drive, &mut obs))
        });
    }
    g.finish();
}

/// N envs of the paper scenario (ASMC, fixed gains), stepped `CONTROL_STEPS` control steps
/// per iteration on the calling thread, autoreset included (an episode is 400 control steps).
fn batch(c: &mut Criterion) {
    const N: usize = 1024;
    const CONTROL_STEPS: usize = 10;
    let cfg = SimConfig {
        gain_source: GainSource::Fixed,
        ..SimConfig::default()
    };
    let mut b = Batch::new(
        cfg,
        ScenarioSource::Fixed(Scenario::paper()),
        N,
        AutoresetMode::NextStep,
        None,
        1,
    )
    .expect("batch");
    let (d, a) = (b.obs_dim(), b.action_dim());
    let seeds: Vec<u64> = (0..N as u64).collect();
    let mut obs = vec![0.0f32; N * d];
    b.reset_all(&seeds, &mut obs, &mut []).expect("reset");
    let actions = vec![0.0f64; N * a];
    let mut reward = vec![0.0f64; N];
    let mut terminated = vec![false; N];
    let mut truncated = vec![false; N];
    let mut reset = vec![false; N];
    let mut final_obs = vec![0.0f32; N * d];
    let physics_per_control = (cfg.control_period / cfg.physics_dt).round() as u64;

    let mut g = c.benchmark_group("batch");
    g.sample_size(10).measurement_time(Duration::from_secs(5));
    g.throughput(Throughput::Elements(
        N as u64 * CONTROL_STEPS as u64 * physics_per_control,
    ));
    g.bench_function(
        format!("paper ASMC fixed, N = {N}, 1 thread, {CONTROL_STEPS} control steps"),
        |bench| {
            bench.iter(|| {
                for _ in 0..CONTROL_STEPS {
                    b.step(
                        black_box(&actions),
                        &seeds,
                        BatchOut {
                            obs: &mut obs,
                            reward: &mut reward,
                            terminated: &mut terminated,
                            truncated: &mut truncated,
                            reset: &mut reset,
                            final_obs: &mut final_obs,
                            info: &mut [],
                            final_info: &mut [],
                        },
                    )
                    .expect("step");
                }
                black_box(reward[0])
            })
        },
    );
    g.finish();
}

criterion_group!(benches, single_episodes, batch);
criterion_main!(benches);
