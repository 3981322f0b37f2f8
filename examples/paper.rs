//! Reproduces Table 3 of the paper on the paper scenario.
//!
//! ```text
//! cargo run --release --example paper [-- --out DIR] [--seed N]
//! ```
//!
//! Runs ASMC, SMC and PID × gain source (fixed K0, the NN tuner) × horizon T = 15 s and
//! 20 s on `Scenario::paper()`, prints one Markdown table against the paper's Table 3,
//! the NN tuner's seed spread, whether the paper's ordering ASMC < SMC < PID on X holds,
//! and writes `table.md` plus one 10 ms time-series CSV per (controller, gain source)
//! at T = 20 s into the output directory (default `out/paper/`).

use std::fmt::Write as _;
use std::fs;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};
use std::process::ExitCode;

use ddmr::sim::{ALP, GAM};
use ddmr::{EpisodeMetrics, GainSource, InnerController, Scenario, ScenarioSource, Sim, SimConfig};

const CONTROLLERS: [InnerController; 3] = [
    InnerController::Asmc,
    InnerController::Smc,
    InnerController::Pid,
];
const GAIN_SOURCES: [GainSource; 2] = [GainSource::Fixed, GainSource::NnTuner];
const HORIZONS: [f64; 2] = [15.0, 20.0];
/// Seeds of the NN tuner's spread: 0..SPREAD_SEEDS.
const SPREAD_SEEDS: u64 = 20;
/// Sample period of the CSVs [s] (the control period of the CSV runs).
const CSV_PERIOD: f64 = 0.01;

/// Table 3 of the paper: (RMSE X, RMSE Y) with the paper's NN tuner.
fn paper_rmse(c: InnerController) -> (f64, f64) {
    match c {
        InnerController::Asmc => (0.3293, 0.2097),
        InnerController::Smc => (0.3852, 0.2397),
        InnerController::Pid => (0.4084, 0.2266),
    }
}

fn gs_name(g: GainSource) -> &'static str {
    match g {
        GainSource::Agent => "agent",
        GainSource::Fixed => "fixed",
        GainSource::NnTuner => "nn_tuner",
    }
}

struct Args {
    out: PathBuf,
    seed: u64,
}

fn parse_args() -> Result<Args, String> {
    let mut args = Args {
        out: PathBuf::from("out/paper"),
        seed: 0,
    };
    let mut it = std::env::args().skip(1);
    while let Some(a) = it.next() {
        match a.as_str() {
            "--out" => {
                args.out = PathBuf::from(it.next().ok_or("--out needs a directory")?);
            }
            "--seed" => {
                let v = it.next().ok_or("--seed needs an integer")?;
                args.seed = v.parse().map_err(|e| format!("--seed {v:?}: {e}"))?;
            }
            "-h" | "--help" => {
                return Err("usage: paper [--out DIR] [--seed N]".into());
            }
            other => {
                return Err(format!(
                    "unknown argument {other:?}; usage: paper [--out DIR] [--seed N]"
                ))
            }
        }
    }
    Ok(args)
}

fn config(c: InnerController, g: GainSource, t: f64, control_period: f64) -> SimConfig {
    SimConfig {
        inner_controller: c,
        gain_source: g,
        episode_seconds: t,
        control_period,
        ..SimConfig::default()
    }
}

fn paper_source() -> ScenarioSource {
    ScenarioSource::Fixed(Scenario::paper())
}

/// One whole episode at the default control period (the action is ignored).
fn episode(c: InnerController, g: GainSource, t: f64, seed: u64) -> ddmr::Result<EpisodeMetrics> {
    let mut sim = Sim::new(config(c, g, t, SimConfig::default().control_period))?;
    sim.reset(seed, &paper_source(), None)?;
    sim.run_episode(&[0.0; 3])
}

fn pct(ours: f64, paper: f64) -> f64 {
    100.0 * (ours - paper) / paper
}

fn mean_std(v: &[f64]) -> (f64, f64) {
    let n = v.len() as f64;
    let m = v.iter().sum::<f64>() / n;
    let var = v.iter().map(|x| (x - m) * (x - m)).sum::<f64>() / (n - 1.0).max(1.0);
    (m, var.sqrt())
}

const CSV_HEADER: &str =
    "t,x,y,theta,x_r,y_r,theta_r,v,w,v_r,w_r,tau_R,tau_L,Kx,Ky,Ktheta,e_x,e_y,gamma_hat,alpha_hat";

fn csv_row(sim: &Sim, w: &mut impl Write) -> std::io::Result<(f64, f64)> {
    let p = sim.pose();
    let vel = sim.velocity();
    let r = sim.reference_point();
    let tau = sim.torques();
    let k = sim.gains();
    let s = sim.state();
    let ex = r.x - p[0];
    let ey = r.y - p[1];
    writeln!(
        w,
        "{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{}",
        sim.time(),
        p[0],
        p[1],
        p[2],
        r.x,
        r.y,
        r.theta,
        vel[0],
        vel[1],
        r.v,
        r.w,
        tau[0],
        tau[1],
        k.kx,
        k.ky,
        k.kth,
        ex,
        ey,
        s[GAM],
        s[ALP]
    )?;
    Ok((ex, ey))
}

/// The T = 20 s episode at a 10 ms control period, one CSV row per control step (plus
/// t = 0). Returns the metrics and the RMSE (X, Y) recomputed from the written samples.
fn write_csv(
    c: InnerController,
    g: GainSource,
    seed: u64,
    path: &Path,
) -> Result<(EpisodeMetrics, f64, f64, usize), Box<dyn std::error::Error>> {
    let mut sim = Sim::new(config(c, g, 20.0, CSV_PERIOD))?;
    sim.reset(seed, &paper_source(), None)?;
    let mut w = BufWriter::new(fs::File::create(path)?);
    writeln!(w, "{CSV_HEADER}")?;
    let (mut sx, mut sy, mut n) = (0.0, 0.0, 0usize);
    let mut acc = |(ex, ey): (f64, f64)| {
        sx += ex * ex;
        sy += ey * ey;
        n += 1;
    };
    acc(csv_row(&sim, &mut w)?);
    loop {
        let o = sim.step(&[0.0; 3])?;
        acc(csv_row(&sim, &mut w)?);
        if o.terminated || o.truncated {
            break;
        }
    }
    w.flush()?;
    let nf = n as f64;
    Ok((sim.metrics(), (sx / nf).sqrt(), (sy / nf).sqrt(), n))
}

fn run(args: &Args) -> Result<(), Box<dyn std::error::Error>> {
    fs::create_dir_all(&args.out)?;
    let mut rep = String::new();

    // --- the main table -------------------------------------------------------------
    let mut rows = Vec::new();
    for c in CONTROLLERS {
        for g in GAIN_SOURCES {
            for t in HORIZONS {
                rows.push((c, g, t, episode(c, g, t, args.seed)?));
            }
        }
    }
    writeln!(
        rep,
        "Paper scenario (sinusoid, 50 % kinematic LOE at 6 s, paper disturbance), RK4 1 ms, \
         RMSE over 10 ms samples incl. t = 0, seed {}.",
        args.seed
    )?;
    writeln!(
        rep,
        "Paper columns are Table 3 (NN-tuned); they are repeated on every row for comparison. \
         diff % = (ours − paper) / paper."
    )?;
    writeln!(rep)?;
    writeln!(
        rep,
        "| controller / gains / T | paper X | ours X | diff % | paper Y | ours Y | diff % | post-fault RMSE [m] | effort [N²m²s] | chattering [N m/s] |"
    )?;
    writeln!(rep, "|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|")?;
    for (c, g, t, m) in &rows {
        let (px, py) = paper_rmse(*c);
        writeln!(
            rep,
            "| {} / {} / {} s | {:.4} | {:.4} | {:+.1} | {:.4} | {:.4} | {:+.1} | {:.4} | {:.2} | {:.2} |{}",
            c.name().to_uppercase(),
            gs_name(*g),
            t,
            px,
            m.rmse_x,
            pct(m.rmse_x, px),
            py,
            m.rmse_y,
            pct(m.rmse_y, py),
            m.post_fault_rmse,
            m.effort,
            m.chattering,
            if m.diverged { " DIVERGED" } else { "" }
        )?;
    }
    writeln!(rep)?;

    // --- ordering -------------------------------------------------------------------
    let find = |c: InnerController, g: GainSource, t: f64| {
        rows.iter()
            .find(|r| r.0 == c && r.1 == g && r.2 == t)
            .map(|r| r.3)
            .expect("every combination was run")
    };
    let mut all_hold = true;
    for g in GAIN_SOURCES {
        for t in HORIZONS {
            let [a, s, p] = CONTROLLERS.map(|c| find(c, g, t));
            let holds = a.rmse_x < s.rmse_x && s.rmse_x < p.rmse_x;
            all_hold &= holds;
            writeln!(
                rep,
                "- Ordering ASMC < SMC < PID on X ({}, T = {} s): {} (ASMC {:.4}, SMC {:.4}, PID {:.4}; \
                 SMC − ASMC = {:+.2e}, PID − SMC = {:+.2e})",
                gs_name(g),
                t,
                if holds { "HOLDS" } else { "DOES NOT HOLD" },
                a.rmse_x,
                s.rmse_x,
                p.rmse_x,
                s.rmse_x - a.rmse_x,
                p.rmse_x - s.rmse_x
            )?;
        }
    }
    writeln!(
        rep,
        "- Ordering ASMC < SMC < PID on X holds in our numbers: {} (paper: yes, with gaps of 17 % and 6 %).",
        if all_hold {
            "YES, on every gain source and horizon"
        } else {
            "NO, not on every gain source and horizon (see above)"
        }
    )?;
    writeln!(rep)?;

    // --- seed spread of the NN tuner -----------------------------------------------
    writeln!(
        rep,
        "NN tuner, T = 20 s, seeds 0..{SPREAD_SEEDS} ({SPREAD_SEEDS} seeds; the seed only sets the tuner's \
         initial weights; mean ± sample std):"
    )?;
    writeln!(rep)?;
    writeln!(
        rep,
        "| controller | X mean ± std | X min … max | Y mean ± std | Y min … max |"
    )?;
    writeln!(rep, "|---|---:|---:|---:|---:|")?;
    let mut per_seed_x: Vec<Vec<f64>> = Vec::new();
    for c in CONTROLLERS {
        let mut xs = Vec::new();
        let mut ys = Vec::new();
        for seed in 0..SPREAD_SEEDS {
            let m = episode(c, GainSource::NnTuner, 20.0, seed)?;
            xs.push(m.rmse_x);
            ys.push(m.rmse_y);
        }
        per_seed_x.push(xs.clone());
        let (mx, sx) = mean_std(&xs);
        let (my, sy) = mean_std(&ys);
        let mn = |v: &[f64]| v.iter().cloned().fold(f64::INFINITY, f64::min);
        let mxf = |v: &[f64]| v.iter().cloned().fold(f64::NEG_INFINITY, f64::max);
        writeln!(
            rep,
            "| {} | {:.4} ± {:.4} | {:.4} … {:.4} | {:.4} ± {:.4} | {:.4} … {:.4} |",
            c.name().to_uppercase(),
            mx,
            sx,
            mn(&xs),
            mxf(&xs),
            my,
            sy,
            mn(&ys),
            mxf(&ys)
        )?;
    }
    writeln!(rep)?;
    let paired = (0..SPREAD_SEEDS as usize)
        .filter(|&i| per_seed_x[0][i] < per_seed_x[1][i] && per_seed_x[1][i] < per_seed_x[2][i])
        .count();
    writeln!(
        rep,
        "- Same seed for all three controllers: ASMC < SMC < PID on X holds for {paired} of {SPREAD_SEEDS} seeds."
    )?;

    // Fixed gains on the fixed, noise-free paper scenario must not depend on the seed.
    let mut seed_free = true;
    for c in CONTROLLERS {
        let a = episode(c, GainSource::Fixed, 20.0, args.seed)?;
        let b = episode(c, GainSource::Fixed, 20.0, args.seed.wrapping_add(12345))?;
        seed_free &= a.rmse_x == b.rmse_x && a.rmse_y == b.rmse_y;
    }
    writeln!(
        rep,
        "- Fixed-gain rows are seed-independent (seed {} vs {}, bitwise): {}",
        args.seed,
        args.seed.wrapping_add(12345),
        if seed_free { "yes" } else { "NO" }
    )?;

    // --- CSVs at a 10 ms control period --------------------------------------------
    let mut max_dev = 0.0f64;
    let mut csv_bitwise = true;
    let mut files = Vec::new();
    for c in CONTROLLERS {
        for g in GAIN_SOURCES {
            let name = format!("{}_{}_T20.csv", c.name(), gs_name(g));
            let path = args.out.join(&name);
            let (m10, rx, ry, n) = write_csv(c, g, args.seed, &path)?;
            let m50 = find(c, g, 20.0);
            // Same physics: the 50 ms and 10 ms control periods must agree exactly.
            let same = m10.rmse_x == m50.rmse_x
                && m10.rmse_y == m50.rmse_y
                && m10.post_fault_rmse == m50.post_fault_rmse
                && m10.effort == m50.effort
                && m10.chattering == m50.chattering
                && m10.max_position_error == m50.max_position_error;
            csv_bitwise &= same;
            max_dev = max_dev
                .max((m10.rmse_x - m50.rmse_x).abs())
                .max((m10.rmse_y - m50.rmse_y).abs())
                .max((rx - m50.rmse_x).abs())
                .max((ry - m50.rmse_y).abs());
            files.push((path.display().to_string(), n));
        }
    }
    writeln!(
        rep,
        "- CSV runs use control_period = {CSV_PERIOD} s (one row per control step, 10 ms): metrics equal the \
         table's 50 ms runs bitwise: {}; max |ΔRMSE| incl. RMSE recomputed from the CSV samples = {:.1e}.",
        if csv_bitwise { "yes" } else { "NO" },
        max_dev
    )?;
    writeln!(
        rep,
        "- tau_R, tau_L in the CSVs are the applied torques at the start of the last 1 ms physics step \
         (t − 1 ms), as `Sim::torques` reports them."
    )?;

    print!("{rep}");
    fs::write(args.out.join("table.md"), &rep)?;
    println!(
        "\nwrote {}, {}",
        args.out.join("table.md").display(),
        files
            .iter()
            .map(|(f, n)| format!("{f} ({n} rows)"))
            .collect::<Vec<_>>()
            .join(", ")
    );
    Ok(())
}

fn main() -> ExitCode {
    let args = match parse_args() {
        Ok(a) => a,
        Err(e) => {
            eprintln!("{e}");
            return ExitCode::from(2);
        }
    };
    match run(&args) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e}");
            ExitCode::FAILURE
        }
    }
}
