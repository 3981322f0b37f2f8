"""``ddmr_env.evaluate``: a policy over a frozen suite, with ENV.md's metrics."""

from __future__ import annotations

import math
from typing import Any, Callable, Dict, List, Optional, Union

import numpy as np

from .env import DDMRFaultEnv
from .scenario import Scenario
from .suites import SuiteLike, load_suite

#: Metrics aggregated over a suite, and whether larger is worse (for the worst case).
METRICS: Dict[str, bool] = {
    "rmse_x": True,
    "rmse_y": True,
    "rmse_position": True,
    "rmse_heading": True,
    "max_position_error": True,
    "post_fault_rmse": True,
    "recovery_time": True,
    "effort": True,
    "chattering": True,
    "return": False,
}

BASELINES = ("fixed", "nn_tuner")

PolicyLike = Union[str, Callable[[np.ndarray], Any], Any]


def _t95(n: int) -> float:
    """Two-sided 95 % Student-t quantile for n − 1 degrees of freedom."""
    table = {1: 12.706, 2: 4.303, 3: 3.182, 4: 2.776, 5: 2.571, 6: 2.447, 7: 2.365, 8: 2.306,
             9: 2.262, 10: 2.228, 15: 2.131, 20: 2.086, 25: 2.060, 30: 2.042, 40: 2.021,
             60: 2.000, 120: 1.980}
    df = n - 1
    if df <= 0:
        return float("nan")
    for k in sorted(table):
        if df <= k:
            return table[k]
    return 1.960


def aggregate(episodes: List[dict]) -> dict:
    """Mean, 95 % CI half-width (Student t), worst case and count per metric, over the
    episodes where it is defined (post-fault metrics need a fault); plus divergences."""
    agg: dict = {}
    for key, larger_is_worse in METRICS.items():
        vals = np.array([e[key] for e in episodes if e.get(key) is not None and not math.isnan(e[key])], float)
        n = len(vals)
        if n == 0:
            agg[key] = {"mean": float("nan"), "ci95": float("nan"), "worst": float("nan"), "n": 0}
            continue
        mean = float(vals.mean())
        ci = float(_t95(n) * vals.std(ddof=1) / math.sqrt(n)) if n > 1 else float("nan")
        worst = float(vals.max() if larger_is_worse else vals.min())
        agg[key] = {"mean": mean, "ci95": ci, "worst": worst, "n": n}
    agg["diverged"] = {"count": int(sum(bool(e["diverged"]) for e in episodes)), "n": len(episodes)}
    return agg


def _as_callable(policy: PolicyLike, obs_transform: Optional[Callable]) -> Callable[[np.ndarray], np.ndarray]:
    if hasattr(policy, "predict"):
        def act(obs):
            o = obs_transform(obs) if obs_transform is not None else obs
            a, _ = policy.predict(o, deterministic=True)
            return a
        return act
    if callable(policy):
        if obs_transform is None:
            return policy
        return lambda obs: policy(obs_transform(obs))
    raise ValueError(
        f"policy must be a stable-baselines3 model, a callable obs -> action, or one of {list(BASELINES)}; "
        f"got {policy!r}"
    )


def evaluate(
    policy: PolicyLike,
    suite: SuiteLike = "test",
    progress: bool = True,
    obs_transform: Optional[Callable[[np.ndarray], np.ndarray]] = None,
    record: bool = False,
    **env_kwargs,
) -> dict:
    """Runs ``policy`` over every episode of ``suite`` and returns
    ``{"episodes": [...], "aggregate": {...}, "suite": name, "env_kwargs": {...}}``.

    Args:
        policy: an SB3 model (``predict(obs, deterministic=True)``), any callable
            obs → action, or a baseline name ``"fixed"`` / ``"nn_tuner"`` (the env then
            runs with that ``gain_source`` and ignores the action).
        suite: ``"paper"``, ``"test"``, ``"validation"``, ``"ood"``, a suite JSON path or
            a list of ``{"scenario", "seed"}`` entries.
        progress: a tqdm bar over the episodes.
        obs_transform: applied to each observation before the policy (e.g. a saved
            ``VecNormalize``'s ``normalize_obs``).
        record: also return each episode's time series (t, pose, ref_pose, errors,
            velocity, gains, torques) under ``"traces"``.
        **env_kwargs: ``DDMRFaultEnv`` kwargs (``action_mode``, ``inner_controller``, ...);
            ``scenario`` and ``gain_source`` are set by the suite and the policy.

    Per-episode metrics: rmse_x, rmse_y (Table 3, 10 ms samples), rmse_position,
    rmse_heading, max_position_error, post_fault_rmse, recovery_time, effort,
    chattering, return, diverged. Identical inputs give identical numbers.
    """
    for k in ("scenario", "gain_source", "render_mode"):
        if k in env_kwargs:
            raise ValueError(f"evaluate() sets {k!r} itself; do not pass it")
    name = suite if isinstance(suite, str) else "custom"
    entries = load_suite(suite)
    baseline = policy if isinstance(policy, str) else None
    if baseline is not None and baseline not in BASELINES:
        raise ValueError(f"unknown baseline {baseline!r}; allowed: {list(BASELINES)} or a model/callable")
    gain_source = baseline if baseline is not None else "agent"
    act = None if baseline is not None else _as_callable(policy, obs_transform)
    env = DDMRFaultEnv(scenario="paper", gain_source=gain_source, **env_kwargs)
    zero = np.zeros(env.action_space.shape, np.float64)
    episodes, traces = [], []
    it = entries
    if progress:
        from tqdm.auto import tqdm

        label = baseline or type(policy).__name__
        it = tqdm(entries, desc=f"evaluate {label} on {name}", unit="ep", leave=False)
    for e in it:
        obs, info = env.reset(seed=e["seed"], options={"scenario": Scenario.from_dict(e["scenario"])})
        trace = {k: [info[k]] for k in ("t", "pose", "ref_pose", "errors", "velocity", "gains", "torques")} if record else None
        steps = 0
        if baseline is not None and not record:
            m = env.core.run_episode(list(zero))
            # Control steps actually run (fewer than the horizon if it diverged).
            steps = math.ceil(m["duration"] / env.control_period - 1e-9)
        else:
            while True:
                a = zero if act is None else np.asarray(act(obs), dtype=np.float64).reshape(env.action_space.shape)
                obs, r, term, trunc, info = env.step(a)
                steps += 1
                if record:
                    for k in trace:
                        trace[k].append(info[k])
                if term or trunc:
                    break
            m = env.metrics()
        sc = e["scenario"]
        m = dict(m)
        m.update(
            name=e["name"], seed=e["seed"], steps=steps,
            fault=None if sc.get("fault") is None else sc["fault"]["kind"],
            reference=sc["reference"]["kind"],
        )
        episodes.append(m)
        if record:
            traces.append({k: np.array(v) for k, v in trace.items()})
    env.close()
    out = {
        "suite": name,
        "policy": baseline or type(policy).__name__,
        "env_kwargs": dict(env_kwargs, gain_source=gain_source),
        "episodes": episodes,
        "aggregate": aggregate(episodes),
    }
    if record:
        out["traces"] = traces
    return out
