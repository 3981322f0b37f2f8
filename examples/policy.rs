//! Flies the paper scenario with the shipped PPO gain scheduler, exported as plain JSON
//! (`training/export_policy.py`, format `ddmr-mlp-policy/1`): no Python, no torch.
//!
//! ```text
//! cargo run --release --example policy [-- --policy PATH] [--seed N] [--json]
//! cargo run --release --example policy -- --actions OBS.json
//! ```
//!
//! The policy is SB3's deterministic action: the observation normalised by the frozen
//! VecNormalize statistics, `clip((obs - mean) / sqrt(var + epsilon), -clip, clip)`,
//! through the MLP (`x -> act(W x + b)` per layer), clipped into the action box; all in
//! f64, as `ddmr_env.policy` computes it in NumPy. The env the policy was trained on is
//! the file's `env_kwargs`, whose names are `SimConfig` fields (`core_config` merged in,
//! `reward_weights` as `reward`).
//!
//! Prints the episode's metrics beside those of the same loop with the action held at
//! a = 0 (the gains at K0, which for the shipped agent are the tuned ASMC gains), or
//! with `--json` one JSON object `{"policy": metrics, "zero_action": metrics}`.
//! `--actions OBS.json` reads a JSON array of observations and prints the policy's
//! actions as a JSON array (the tests compare them with NumPy's).

use std::fs;
use std::path::PathBuf;
use std::process::ExitCode;

use ddmr::{EpisodeMetrics, Scenario, ScenarioSource, Sim, SimConfig};
use serde_json::{Map, Value};

const FORMAT: &str = "ddmr-mlp-policy/1";

#[derive(Clone, Copy)]
enum Activation {
    Tanh,
    Relu,
    Identity,
}

struct Layer {
    /// Row-major, `bias.len()` rows of the previous layer's width.
    weight: Vec<Vec<f64>>,
    bias: Vec<f64>,
    activation: Activation,
}

/// The exported policy: normalisation, layers, action box, and the env it expects.
struct Policy {
    mean: Vec<f64>,
    /// sqrt(var + epsilon).
    scale: Vec<f64>,
    clip: Option<f64>,
    layers: Vec<Layer>,
    low: Vec<f64>,
    high: Vec<f64>,
    env_kwargs: Map<String, Value>,
}

fn floats(v: &Value, what: &str) -> Result<Vec<f64>, String> {
    v.as_array()
        .ok_or_else(|| format!("{what}: expected an array of numbers"))?
        .iter()
        .map(|x| {
            x.as_f64()
                .filter(|f| f.is_finite())
                .ok_or_else(|| format!("{what}: {x} is not a finite number"))
        })
        .collect()
}

fn field<'a>(v: &'a Value, key: &str, what: &str) -> Result<&'a Value, String> {
    v.get(key).ok_or_else(|| format!("{what}: missing {key:?}"))
}

impl Policy {
    fn from_json(v: &Value) -> Result<Policy, String> {
        if v.get("format").and_then(Value::as_str) != Some(FORMAT) {
            return Err(format!(
                "not an exported policy (format must be {FORMAT:?})"
            ));
        }
        let obs = field(v, "observation", "policy")?;
        let mean = floats(field(obs, "mean", "observation")?, "observation.mean")?;
        let var = floats(field(obs, "var", "observation")?, "observation.var")?;
        let eps = obs.get("epsilon").and_then(Value::as_f64).unwrap_or(0.0);
        if var.len() != mean.len() || var.iter().any(|s| (s + eps).is_nan() || s + eps <= 0.0) {
            return Err("observation: mean and var differ in length, or var + epsilon <= 0".into());
        }
        let scale = var.iter().map(|s| (s + eps).sqrt()).collect();
        let clip = obs.get("clip").and_then(Value::as_f64);
        let mut layers = Vec::new();
        let mut width = mean.len();
        let raw = field(v, "layers", "policy")?
            .as_array()
            .ok_or("layers: expected an array")?;
        for (k, l) in raw.iter().enumerate() {
            let what = format!("layers[{k}]");
            let bias = floats(field(l, "bias", &what)?, &format!("{what}.bias"))?;
            let weight = field(l, "weight", &what)?
                .as_array()
                .ok_or(format!("{what}.weight: expected an array of rows"))?
                .iter()
                .map(|row| floats(row, &format!("{what}.weight")))
                .collect::<Result<Vec<_>, _>>()?;
            if weight.len() != bias.len() || weight.iter().any(|r| r.len() != width) {
                return Err(format!("{what}: weight must be {} x {width}", bias.len()));
            }
            let activation = match field(l, "activation", &what)?.as_str() {
                Some("tanh") => Activation::Tanh,
                Some("relu") => Activation::Relu,
                Some("identity") => Activation::Identity,
                other => {
                    return Err(format!(
                        "{what}.activation {other:?}: tanh, relu or identity"
                    ))
                }
            };
            width = bias.len();
            layers.push(Layer {
                weight,
                bias,
                activation,
            });
        }
        if layers.is_empty() {
            return Err("the policy has no layers".into());
        }
        let act = field(v, "action", "policy")?;
        let low = floats(field(act, "low", "action")?, "action.low")?;
        let high = floats(field(act, "high", "action")?, "action.high")?;
        if low.len() != width || high.len() != width {
            return Err(format!("action.low/high must have {width} entries"));
        }
        let env_kwargs = v
            .get("env_kwargs")
            .and_then(Value::as_object)
            .cloned()
            .unwrap_or_default();
        Ok(Policy {
            mean,
            scale,
            clip,
            layers,
            low,
            high,
            env_kwargs,
        })
    }

    fn obs_dim(&self) -> usize {
        self.mean.len()
    }

    /// SB3's `predict(obs, deterministic=True)`, in f64.
    fn act(&self, obs: &[f64]) -> Vec<f64> {
        let mut x: Vec<f64> = obs
            .iter()
            .zip(self.mean.iter().zip(&self.scale))
            .map(|(o, (m, s))| {
                let z = (o - m) / s;
                match self.clip {
                    Some(c) => z.clamp(-c, c),
                    None => z,
                }
            })
            .collect();
        for l in &self.layers {
            x = l
                .weight
                .iter()
                .zip(&l.bias)
                .map(|(row, b)| {
                    let z = row.iter().zip(&x).map(|(w, xi)| w * xi).sum::<f64>() + b;
                    match l.activation {
                        Activation::Tanh => z.tanh(),
                        Activation::Relu => z.max(0.0),
                        Activation::Identity => z,
                    }
                })
                .collect();
        }
        x.iter()
            .zip(self.low.iter().zip(&self.high))
            .map(|(a, (lo, hi))| a.clamp(*lo, *hi))
            .collect()
    }

    /// The loop the policy was trained in: `env_kwargs` as `SimConfig` fields.
    fn sim_config(&self) -> Result<SimConfig, String> {
        let mut m = self.env_kwargs.clone();
        if let Some(Value::Object(core)) = m.remove("core_config") {
            m.extend(core);
        }
        // (`reward_weights` is a SimConfig field under the kwarg's name.)
        m.remove("scenario");
        m.retain(|_, v| !v.is_null());
        if let Some(g) = m.get("gain_source").and_then(Value::as_str) {
            if g != "agent" {
                return Err(format!(
                    "env_kwargs.gain_source = {g:?}: the policy must act"
                ));
            }
        }
        let cfg: SimConfig = serde_json::from_value(Value::Object(m))
            .map_err(|e| format!("env_kwargs do not make a SimConfig: {e}"))?;
        cfg.validate().map_err(|e| e.to_string())?;
        Ok(cfg)
    }
}

struct Args {
    policy: PathBuf,
    seed: u64,
    json: bool,
    actions: Option<PathBuf>,
}

const USAGE: &str = "usage: policy [--policy PATH] [--seed N] [--json] [--actions OBS.json]";

fn parse_args() -> Result<Args, String> {
    let mut args = Args {
        policy: PathBuf::from(env!("CARGO_MANIFEST_DIR"))
            .join("training/models/ppo_gains/policy.json"),
        seed: 0,
        json: false,
        actions: None,
    };
    let mut it = std::env::args().skip(1);
    while let Some(a) = it.next() {
        match a.as_str() {
            "--policy" => args.policy = PathBuf::from(it.next().ok_or("--policy needs a path")?),
            "--seed" => {
                let v = it.next().ok_or("--seed needs an integer")?;
                args.seed = v.parse().map_err(|e| format!("--seed {v:?}: {e}"))?;
            }
            "--json" => args.json = true,
            "--actions" => {
                args.actions = Some(PathBuf::from(it.next().ok_or("--actions needs a path")?))
            }
            "-h" | "--help" => return Err(USAGE.into()),
            other => return Err(format!("unknown argument {other:?}; {USAGE}")),
        }
    }
    Ok(args)
}

/// One paper-scenario episode; `policy` None holds a = 0.
fn fly(cfg: SimConfig, policy: Option<&Policy>, seed: u64) -> Result<EpisodeMetrics, String> {
    let mut sim = Sim::new(cfg).map_err(|e| e.to_string())?;
    if let Some(p) = policy {
        if p.obs_dim() != sim.observation_dim() {
            return Err(format!(
                "the policy takes {} inputs; the env observes {}",
                p.obs_dim(),
                sim.observation_dim()
            ));
        }
    }
    sim.reset(seed, &ScenarioSource::Fixed(Scenario::paper()), None)
        .map_err(|e| e.to_string())?;
    let mut obs = vec![0.0f32; sim.observation_dim()];
    let zero = vec![0.0; cfg.action_dim()];
    loop {
        let a = match policy {
            Some(p) => {
                sim.observe(&mut obs);
                let o: Vec<f64> = obs.iter().map(|&x| f64::from(x)).collect();
                p.act(&o)
            }
            None => zero.clone(),
        };
        let out = sim.step(&a).map_err(|e| e.to_string())?;
        if out.terminated || out.truncated {
            break;
        }
    }
    Ok(sim.metrics())
}

fn run() -> Result<(), String> {
    let args = parse_args()?;
    let text = fs::read_to_string(&args.policy).map_err(|e| {
        format!(
            "{}: {e} (training/export_policy.py writes it)",
            args.policy.display()
        )
    })?;
    let v: Value =
        serde_json::from_str(&text).map_err(|e| format!("{}: {e}", args.policy.display()))?;
    let policy = Policy::from_json(&v).map_err(|e| format!("{}: {e}", args.policy.display()))?;

    if let Some(path) = &args.actions {
        let text = fs::read_to_string(path).map_err(|e| format!("{}: {e}", path.display()))?;
        let rows: Value =
            serde_json::from_str(&text).map_err(|e| format!("{}: {e}", path.display()))?;
        let rows = rows
            .as_array()
            .ok_or("--actions: expected a JSON array of observations")?;
        let mut out = Vec::with_capacity(rows.len());
        for (k, r) in rows.iter().enumerate() {
            let o = floats(r, &format!("observation {k}"))?;
            if o.len() != policy.obs_dim() {
                return Err(format!(
                    "observation {k} has {} entries, expected {}",
                    o.len(),
                    policy.obs_dim()
                ));
            }
            out.push(policy.act(&o));
        }
        println!(
            "{}",
            serde_json::to_string(&out).map_err(|e| e.to_string())?
        );
        return Ok(());
    }

    let cfg = policy.sim_config()?;
    let ours = fly(cfg, Some(&policy), args.seed)?;
    let zero = fly(cfg, None, args.seed)?;
    if args.json {
        let out = serde_json::json!({"policy": ours, "zero_action": zero});
        println!(
            "{}",
            serde_json::to_string(&out).map_err(|e| e.to_string())?
        );
        return Ok(());
    }
    println!(
        "paper scenario, {} s, {:?} under the exported policy ({})",
        cfg.episode_seconds,
        cfg.inner_controller,
        args.policy.display()
    );
    println!();
    println!("| metric | policy | a = 0 (K0 = {:.3?}) |", cfg.k0);
    println!("|---|---:|---:|");
    let rows: [(&str, f64, f64); 9] = [
        ("rmse_x [m]", ours.rmse_x, zero.rmse_x),
        ("rmse_y [m]", ours.rmse_y, zero.rmse_y),
        ("rmse_position [m]", ours.rmse_position, zero.rmse_position),
        (
            "post_fault_rmse [m]",
            ours.post_fault_rmse,
            zero.post_fault_rmse,
        ),
        ("recovery_time [s]", ours.recovery_time, zero.recovery_time),
        ("effort [N^2 m^2 s]", ours.effort, zero.effort),
        ("chattering [N m/s]", ours.chattering, zero.chattering),
        ("score", ours.score, zero.score),
        ("return", ours.episode_return, zero.episode_return),
    ];
    for (name, a, b) in rows {
        println!("| {name} | {a:.4} | {b:.4} |");
    }
    println!("| diverged | {} | {} |", ours.diverged, zero.diverged);
    Ok(())
}

fn main() -> ExitCode {
    match run() {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("policy: {e}");
            ExitCode::FAILURE
        }
    }
}
