//! Plain-timing bench of one full 20 s paper episode (1 ms RK4, 20 000 physics steps).
//!
//! ```text
//! cargo bench --bench episode [-- --reps N --warmup N]
//! ```
//!
//! Each repetition times `reset` + the whole episode on an already constructed `Sim`.
//! No external harness: std::time::Instant and std::hint::black_box.

use std::hint::black_box;
use std::time::{Duration, Instant};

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

/// One timed episode; returns the simulated duration (checked by the caller).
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

fn arg(name: &str, default: usize) -> usize {
    // `cargo bench` passes `--bench` (and maybe a filter); ignore everything else.
    let args: Vec<String> = std::env::args().collect();
    args.iter()
        .position(|a| a == name)
        .and_then(|i| args.get(i + 1))
        .and_then(|v| v.parse().ok())
        .unwrap_or(default)
}

fn ms(d: Duration) -> f64 {
    d.as_secs_f64() * 1e3
}

fn main() {
    let reps = arg("--reps", 200).max(1);
    let warmup = arg("--warmup", 20);
    let source = ScenarioSource::Fixed(Scenario::paper());
    println!(
        "One 20 s paper episode, RK4 dt = 1 ms (20 000 physics steps), control period 50 ms; \
         {warmup} warm-up + {reps} timed repetitions each (reset included).\n"
    );
    println!(
        "| case | min [ms] | median [ms] | mean [ms] | max [ms] | ns / physics step (median) | × real time (median) |"
    );
    println!("|---|---:|---:|---:|---:|---:|---:|");
    for case in cases() {
        let mut sim = Sim::new(case.cfg).expect("config");
        let mut obs = vec![0.0f32; sim.observation_dim()];
        let steps = (case.cfg.episode_seconds / case.cfg.physics_dt).round();
        for _ in 0..warmup {
            episode(&mut sim, &source, case.drive, &mut obs);
        }
        let mut times = Vec::with_capacity(reps);
        for _ in 0..reps {
            let t0 = Instant::now();
            let dur = episode(&mut sim, &source, case.drive, &mut obs);
            times.push(t0.elapsed());
            assert!(
                (dur - case.cfg.episode_seconds).abs() < 1e-9,
                "{}: episode ended at {dur} s, not {} s",
                case.name,
                case.cfg.episode_seconds
            );
        }
        times.sort();
        let min = times[0];
        let max = times[reps - 1];
        let median = if reps % 2 == 1 {
            times[reps / 2]
        } else {
            (times[reps / 2 - 1] + times[reps / 2]) / 2
        };
        let mean = times.iter().sum::<Duration>() / reps as u32;
        println!(
            "| {} | {:.3} | {:.3} | {:.3} | {:.3} | {:.0} | {:.0} |",
            case.name,
            ms(min),
            ms(median),
            ms(mean),
            ms(max),
            median.as_secs_f64() * 1e9 / steps,
            case.cfg.episode_seconds / median.as_secs_f64()
        );
    }
}
