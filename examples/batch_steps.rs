//! Steps a batch of envs (or one Sim) for a fixed number of control steps: the workload
//! of instruction counts (`valgrind --tool=callgrind`, `perf stat`), which, unlike
//! times, do not depend on the machine's load.
//!
//! ```text
//! cargo run --release --example batch_steps -- [N] [CONTROL_STEPS] [paper|random] [batch|single] [THREADS]
//! ```

use ddmr::batch::{AutoresetMode, Batch, BatchOut};
use ddmr::{GainSource, ScenarioSource, Sim, SimConfig};

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let n: usize = args.get(1).map_or(64, |s| s.parse().expect("N"));
    let steps: usize = args
        .get(2)
        .map_or(20, |s| s.parse().expect("CONTROL_STEPS"));
    let scenario = args.get(3).map_or("paper", |s| s.as_str());
    let mode = args.get(4).map_or("batch", |s| s.as_str());
    // The batch's threads (1: serial on this thread, as the instruction counts assume).
    let threads: usize = args.get(5).map_or(1, |s| s.parse().expect("THREADS"));
    let cfg = SimConfig {
        gain_source: GainSource::Fixed,
        ..SimConfig::default()
    };
    let source = ScenarioSource::parse(scenario).expect("scenario");
    if mode == "single" {
        let mut sims: Vec<Sim> = (0..n)
            .map(|i| {
                let mut s = Sim::new(cfg).expect("config");
                s.reset(i as u64, &source, None).expect("reset");
                s
            })
            .collect();
        let a = [0.0; 3];
        let mut total = 0.0;
        for _ in 0..steps {
            for s in &mut sims {
                total += s.step(&a[..cfg.action_dim()]).expect("step").reward;
            }
        }
        println!("single: {n} sims x {steps} control steps, sum of rewards {total}");
        return;
    }
    let mut b = Batch::new(cfg, source, n, AutoresetMode::NextStep, None, threads).expect("batch");
    let (d, a) = (b.obs_dim(), b.action_dim());
    let mut obs = vec![0.0f32; n * d];
    let seeds: Vec<u64> = (0..n as u64).collect();
    b.reset_all(&seeds, &mut obs, &mut []).expect("reset");
    let actions = vec![0.0; n * a];
    let (mut reward, mut term, mut trunc, mut reset) =
        (vec![0.0; n], vec![false; n], vec![false; n], vec![false; n]);
    let mut final_obs = vec![0.0f32; n * d];
    let mut total = 0.0;
    for _ in 0..steps {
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
                info: &mut [],
                final_info: &mut [],
            },
        )
        .expect("step");
        total += reward.iter().sum::<f64>();
    }
    println!(
        "batch: {n} envs x {steps} control steps on {threads} thread(s), sum of rewards {total}"
    );
}
