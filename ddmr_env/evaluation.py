"""``ddmr_env.evaluate``: a policy over a frozen suite, with the metrics of docs/env.md "Evaluation and statistics"."""

from __future__ import annotations

import math
from typing import Any, Callable, Dict, Iterable, List, Optional, Union

import numpy as np

from ._aggregate import METRICS as METRICS  # re-exported: ddmr_env.evaluation.METRICS
from ._aggregate import aggregate as aggregate  # re-exported: ddmr_env.evaluation.aggregate
from .baselines import BASELINES
from .env import DDMRFaultEnv
from .planners import PLANNERS, evaluate_planner
from .scenario import Scenario
from .stats import paired_difference
from .suites import SuiteLike, load_suite

PolicyLike = Union[str, Callable[[np.ndarray], Any], Any]


def paired(
    result: Dict[str, Any], reference: Dict[str, Any], metric: str = "score", confidence: float = 0.95, seed: int = 0
) -> Dict[str, Any]:
    """Paired difference ``result − reference`` of ``metric`` over the suite entries both
    ran (matched on entry name and seed): mean, bootstrap CI ``lo``/``hi``, wins/losses
    (lower is better), Wilcoxon p-value (``ddmr_env.stats.paired_difference``).
    ``diverged`` is compared as 0/1."""
    ref = {(e["name"], e["seed"]): e for e in reference["episodes"]}
    a, b = [], []
    for e in result["episodes"]:
        r = ref.get((e["name"], e["seed"]))
        if r is None:
            continue
        a.append(float(e[metric]))
        b.append(float(r[metric]))
    if not a:
        raise ValueError("the two results share no suite entry (name, seed): they were run on different suites")
    return paired_difference(np.array(a), np.array(b), confidence=confidence, seed=seed)


ObsTransform = Callable[[np.ndarray], np.ndarray]


def _as_callable(policy: PolicyLike, obs_transform: Optional[ObsTransform]) -> Callable[[np.ndarray, bool], Any]:
    """(obs, episode_start) → action. A model's ``predict`` gets SB3's recurrent
    arguments: the state it returned last and ``episode_start`` (true at an episode's first
    observation), so stateful policies (SB3-contrib's recurrent ones, a gated policy on the
    peak error) keep their memory within an episode and restart it between episodes."""
    if hasattr(policy, "predict"):
        state: List[Any] = [None]

        def act(obs: np.ndarray, start: bool) -> Any:
            o = obs_transform(obs) if obs_transform is not None else obs
            a, state[0] = policy.predict(o, state=state[0], episode_start=np.array([start]), deterministic=True)
            return a

        return act
    if callable(policy):
        if obs_transform is None:
            return lambda obs, start: policy(obs)
        return lambda obs, start: policy(obs_transform(obs))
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
    **env_kwargs: Any,
) -> Dict[str, Any]:
    """Runs ``policy`` over every episode of ``suite`` and returns
    ``{"episodes": [...], "aggregate": {...}, "suite": name, "env_kwargs": {...}}``.

    Args:
        policy: an SB3 model (``predict(obs, state, episode_start, deterministic=True)``,
            the state it returned fed back within an episode), any callable
            obs → action, or a baseline name ``"fixed"``, ``"nn_tuner"``, ``"tuned"``,
            ``"nn_tuner_tuned"`` (the env then runs with that ``gain_source`` and
            ignores the action; ``fixed_gains=(Kx, Ky, Kθ)`` in ``env_kwargs`` sets the
            gains of ``"fixed"`` and the start of ``"nn_tuner"``), or a planner name
            ``"oracle"`` (privileged bound) or ``"mppi"`` (fair model-predictive
            baseline): then [`ddmr_env.planners.evaluate_planner`][ddmr_env.planners.evaluate_planner] runs it, with
            ``action_mode``, ``inner_controller``, ``planner_<setting>`` and
            ``num_threads`` from ``env_kwargs``.
        suite: ``"paper"``, ``"test"``, ``"validation"``, ``"ood"``, ``"torque"``, ``"validation_ood"``, ``"validation_ood_large"``, a suite JSON path or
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
    chattering, saturation, score (lower is better), return, diverged. Identical inputs
    give identical numbers.
    """
    if isinstance(policy, str) and policy in PLANNERS:
        return evaluate_planner(policy, suite, progress=progress, **env_kwargs)
    for k in ("scenario", "gain_source", "render_mode"):
        if k in env_kwargs:
            raise ValueError(f"evaluate() sets {k!r} itself; do not pass it")
    name = suite if isinstance(suite, str) else "custom"
    entries = load_suite(suite)
    baseline = policy if isinstance(policy, str) else None
    if baseline is not None and baseline not in BASELINES:
        raise ValueError(
            f"unknown baseline {baseline!r}; allowed: {list(BASELINES)}, a planner {list(PLANNERS)} or a model/callable"
        )
    gain_source = baseline if baseline is not None else "agent"
    act = None if baseline is not None else _as_callable(policy, obs_transform)
    env = DDMRFaultEnv(scenario="paper", gain_source=gain_source, **env_kwargs)
    shape = env.action_space.shape
    assert shape is not None
    zero = np.zeros(shape, np.float64)
    episodes, traces = [], []
    it: Iterable[Dict[str, Any]] = entries
    if progress:
        from tqdm.auto import tqdm

        label = baseline or type(policy).__name__
        it = tqdm(entries, desc=f"evaluate {label} on {name}", unit="ep", leave=False)
    for e in it:
        obs, info = env.reset(seed=e["seed"], options={"scenario": Scenario.from_dict(e["scenario"])})
        trace: Dict[str, List[Any]] = (
            {k: [info[k]] for k in ("t", "pose", "ref_pose", "errors", "velocity", "gains", "torques")}
            if record
            else {}
        )
        steps = 0
        if baseline is not None and not record:
            m = env.core.run_episode(list(zero))
            # Control steps actually run (fewer than the horizon if it diverged).
            steps = math.ceil(m["duration"] / env.control_period - 1e-9)
        else:
            while True:
                a = zero if act is None else np.asarray(act(obs, steps == 0), dtype=np.float64).reshape(shape)
                obs, r, term, trunc, info = env.step(a)  # type: ignore[arg-type]  # the env takes float64 too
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
            name=e["name"],
            seed=e["seed"],
            steps=steps,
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
