"""Exports a saved SB3 PPO model (and its VecNormalize statistics) as a framework-free
policy: plain JSON that ``ddmr_env.policy.load_policy`` runs in NumPy and
``cargo run --release --example policy`` runs in Rust.

    python training/export_policy.py [--model training/models/ppo_gains/model.zip]
        [--out training/models/ppo_gains/policy.json] [--check 2000]

What is exported is the deterministic action of SB3's ``predict(obs,
deterministic=True)``: the policy MLP (``mlp_extractor.policy_net`` then ``action_net``,
i.e. the Gaussian's mean) on the observation normalised by the frozen ``VecNormalize``
(``clip((obs - mean) / sqrt(var + epsilon), -clip_obs, clip_obs)``), clipped into the
action box. The value network and log-std are not needed for acting and are left out.
Weights are written as the float32 values SB3 holds, each exactly (a float32 printed
as the shortest float64 decimal that round-trips).

Beside the weights the file holds ``env_kwargs`` (from ``config.json``, checked by
``ddmr_env.env.build_config``): the env the policy expects. Their names are the Rust
``SimConfig`` fields (``core_config``'s entries merged in, ``reward_weights`` as
``reward``), which is how the Rust example builds the same loop. ``--check N`` compares the NumPy runner with SB3 on N
observations gathered from the env (maximum absolute difference, must be < 1e-6).

Needs stable-baselines3 (torch); running the exported file does not.
"""

from __future__ import annotations

import hashlib
import json
import os
import pickle
import sys
from dataclasses import dataclass
from typing import Any, Dict, List, Optional, Sequence

import numpy as np
import tyro

HERE = os.path.dirname(os.path.abspath(__file__))
DEFAULT_MODEL = os.path.join(HERE, "models", "ppo_gains", "model.zip")


@dataclass
class Args:
    model: str = DEFAULT_MODEL
    """the SB3 model.zip (its config.json and vecnormalize.pkl beside it are read)"""
    out: Optional[str] = None
    """output JSON (None: policy.json beside the model)"""
    check: int = 2000
    """observations on which to compare the NumPy runner with SB3 (0: skip the check)"""


def parse_args(argv: Optional[Sequence[str]] = None) -> Args:
    """``Args`` from the command line (tyro: every field is a ``--flag``, its docstring the help)."""
    return tyro.cli(Args, args=argv, description=__doc__.split("\n\n")[0])


def _f(x: Any) -> Any:
    """float32 arrays as nested lists of Python floats (exact)."""
    return np.asarray(x, dtype=np.float64).tolist()


def _activation_name(policy: Any) -> str:
    import torch.nn as nn

    act = policy.activation_fn
    names = {nn.Tanh: "tanh", nn.ReLU: "relu"}
    if act not in names:
        raise ValueError(f"activation {act!r} is not exportable; supported: Tanh, ReLU")
    return names[act]


def export(model_path: str, out_path: str) -> Dict[str, Any]:
    """Writes the policy JSON for ``model_path`` to ``out_path`` and returns it."""
    import stable_baselines3 as sb3
    from stable_baselines3.common.policies import ActorCriticPolicy

    from ddmr_env.config import make_config

    model_dir = os.path.dirname(os.path.abspath(model_path))
    cfg_path = os.path.join(model_dir, "config.json")
    cfg = json.load(open(cfg_path)) if os.path.exists(cfg_path) else {}
    algo = (cfg.get("algo") or "ppo").lower()
    if algo not in ("ppo", "a2c"):
        raise ValueError(f"{model_path}: algorithm {algo!r} is not exportable (PPO and A2C MLP policies are)")
    model = getattr(sb3, algo.upper()).load(model_path, device="cpu")
    policy = model.policy
    if not isinstance(policy, ActorCriticPolicy) or policy.use_sde or policy.squash_output:
        raise ValueError("only a plain ActorCriticPolicy (MlpPolicy, no gSDE, no squashing) is exportable")
    import torch.nn as nn

    layers: List[Dict[str, Any]] = []
    act = _activation_name(policy)
    for m in policy.mlp_extractor.policy_net:
        if isinstance(m, nn.Linear):
            layers.append(
                {"weight": _f(m.weight.detach().numpy()), "bias": _f(m.bias.detach().numpy()), "activation": act}
            )
        elif not isinstance(m, (nn.Tanh, nn.ReLU)):
            raise ValueError(f"unexpected module {m!r} in the policy network")
    head = policy.action_net
    layers.append(
        {"weight": _f(head.weight.detach().numpy()), "bias": _f(head.bias.detach().numpy()), "activation": "identity"}
    )

    obs_dim = int(np.prod(model.observation_space.shape))
    vn_path = os.path.join(model_dir, "vecnormalize.pkl")
    if os.path.exists(vn_path):
        with open(vn_path, "rb") as f:
            vn = pickle.load(f)  # a VecNormalize without its venv: only the statistics are read
        if not vn.norm_obs:
            raise ValueError(f"{vn_path}: norm_obs is False; nothing to export")
        observation = {
            "mean": _f(vn.obs_rms.mean),
            "var": _f(vn.obs_rms.var),
            "epsilon": float(vn.epsilon),
            "clip": float(vn.clip_obs),
        }
    else:  # no normalisation: the identity
        observation = {"mean": [0.0] * obs_dim, "var": [1.0] * obs_dim, "epsilon": 0.0, "clip": None}
    observation["dim"] = obs_dim

    env_kwargs = dict(cfg.get("env_kwargs") or {})
    sim_config = make_config(**env_kwargs).resolved()
    if sim_config.get("gain_source") != "agent":
        raise ValueError("the model's env kwargs do not let the agent act (gain_source must be 'agent')")
    low, high = model.action_space.low, model.action_space.high
    with open(model_path, "rb") as f:
        digest = hashlib.sha256(f.read()).hexdigest()
    data = {
        "format": "ddmr-mlp-policy/1",
        "description": "SB3 predict(obs, deterministic=True): clip(MLP(clip((obs - mean) / sqrt(var + epsilon), "
        "-clip, clip)), low, high); layers applied in order, x -> act(W x + b)",
        "source": {
            "model": os.path.relpath(os.path.abspath(model_path), os.path.dirname(os.path.abspath(out_path))),
            "sha256": digest,
            "algo": algo,
            "stable_baselines3": sb3.__version__,
            "exported_by": "training/export_policy.py",
        },
        "env_kwargs": env_kwargs,
        "observation": observation,
        "layers": layers,
        "action": {"dim": int(low.size), "low": _f(low), "high": _f(high)},
    }
    os.makedirs(os.path.dirname(os.path.abspath(out_path)), exist_ok=True)
    from ddmr_env._atomic import write_text

    write_text(out_path, json.dumps(data, separators=(",", ":")) + "\n")
    return data


def gather_observations(env_kwargs: Dict[str, Any], n: int, seed: int = 0) -> np.ndarray:
    """``n`` observations from the env under random actions: ``broad`` and ``ood``
    scenarios (so normalised inputs reach the clip), a fresh episode every 100 steps."""
    import ddmr_env

    rng = np.random.default_rng(seed)
    out: List[np.ndarray] = []
    k = 0
    while len(out) < n:
        env = ddmr_env.DDMRFaultEnv(scenario=("broad", "ood", "random")[k % 3], **env_kwargs)
        obs, _ = env.reset(seed=seed + k)
        for _ in range(100):
            out.append(obs)
            obs, _, term, trunc, _ = env.step(rng.uniform(-1, 1, env.action_space.shape))
            if term or trunc or len(out) >= n:
                break
        k += 1
    return np.asarray(out[:n], dtype=np.float32)


def check(model_path: str, policy_path: str, n: int) -> float:
    """Max |NumPy − SB3| over ``n`` observations of SB3's deterministic actions."""
    import stable_baselines3 as sb3

    from ddmr_env.policy import load_policy

    pol = load_policy(policy_path)
    model = getattr(sb3, pol.source.get("algo", "ppo").upper()).load(model_path, device="cpu")
    vn_path = os.path.join(os.path.dirname(os.path.abspath(model_path)), "vecnormalize.pkl")
    obs = gather_observations(pol.env_kwargs, n)
    norm = obs
    if os.path.exists(vn_path):
        with open(vn_path, "rb") as f:
            vn = pickle.load(f)
        vn.training = False
        norm = vn.normalize_obs(obs)
    ref, _ = model.predict(norm, deterministic=True)
    mine, _ = pol.predict(obs)
    return float(np.max(np.abs(mine - ref)))


def main(argv: Optional[Sequence[str]] = None) -> Dict[str, Any]:
    args = parse_args(argv)
    out = args.out or os.path.join(os.path.dirname(os.path.abspath(args.model)), "policy.json")
    data = export(args.model, out)
    n_params = sum(len(l["bias"]) * (1 + len(l["weight"][0])) for l in data["layers"])
    print(f"wrote {out}: {len(data['layers'])} layers, {n_params} parameters, {os.path.getsize(out) / 1024:.0f} KiB")
    result: Dict[str, Any] = {"out": out, "params": n_params}
    if args.check > 0:
        err = check(args.model, out, args.check)
        print(f"max |NumPy - SB3| over {args.check} observations: {err:.3g}")
        result["max_abs_diff"] = err
        if not err < 1e-6:
            print("the exported policy does not reproduce SB3's actions to 1e-6", file=sys.stderr)
            raise SystemExit(1)
    return result


if __name__ == "__main__":
    main(sys.argv[1:])
