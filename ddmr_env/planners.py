"""Planners (docs/env.md "Planners"): ``"oracle"``, the clairvoyant bound, and ``"mppi"``,
the fair model-predictive baseline, run on a suite by [`evaluate_planner`][ddmr_env.planners.evaluate_planner] (which
``ddmr_env.evaluate("oracle" | "mppi", ...)`` calls).

Both are the same sampling-based receding-horizon optimiser in the Rust core
(``src/plan/``: MPPI with a few refinement iterations per control step, warm-started
from the previous plan shifted by one step, the tuned classical stack's action
sequence always among the candidates, the applied action the first of the cheapest
sequence rolled out). They differ in what they plan on:

* ``"oracle"`` (privileged, a bound, never ranked): the forked true simulator, which
  knows the fault's kind, size and onset, the disturbance and the future sensor noise.
* ``"mppi"`` (fair, ranked): the nominal, fault-free robot at the controller's nominal
  parameters (Table 1), no disturbance, exact sensors, restarted at every control step
  from the measured (filtered) state and the controller's own state.

The cost of a rollout is the episode score projected to the end of the episode: the
score's own terms (position RMSE, chattering, effort, divergence) over what has run
plus the rollout, with the position error at the horizon's end held for
``terminal_horizons`` horizons as the terminal cost.

The oracle in gains mode also has **hindsight** (``hindsight_grid``, ``hindsight_span``,
``replan_every``), which makes it a bound on whole episodes: it starts from the best of
the 27 constant gains K_b ⊙ 10^a, a ∈ {−0.3, 0, 0.3}³ around the baseline's, each rolled
over the whole episode, as its *incumbent* plan, and every ``replan_every`` steps rolls
up to four challengers to the episode's end (then the incumbent's constant gains): its
window search's best plan, that plan's first steps spliced into the incumbent's, and the
search's next cheapest plans, replacing the incumbent only with a plan whose whole
episode scores lower. Its score is therefore never above any of those constant gains (the tuned ones
included: they are the grid's centre); each episode's ``hindsight_score`` is the grid's
best.
"""

from __future__ import annotations

import json
import math
import os
import threading
from concurrent.futures import ThreadPoolExecutor
from typing import Any, Dict, Iterable, List, Mapping, Optional

from gymnasium.utils import seeding

from . import _core
from ._aggregate import aggregate
from ._suggest import suggestion
from .baselines import tuned_gains
from .config import make_config
from .env import core_seed
from .suites import SuiteLike, load_suite

#: The planners by name (the core's list).
PLANNERS = tuple(_core.PLANNERS)

#: The optimiser's settings and their defaults (the core's ``PlannerConfig``); pass them
#: to [`evaluate_planner`][ddmr_env.planners.evaluate_planner] / ``evaluate`` as ``planner_<name>=...``.
PLANNER_DEFAULTS: Dict[str, Any] = json.loads(_core.PLANNER_DEFAULTS)

#: Planners that see what no deployed controller can: their rows are ``[privileged]``.
PRIVILEGED = ("oracle",)

#: Per-planner defaults over ``PLANNER_DEFAULTS``. The fair MPPI's model is wrong
#: (nominal payload, no fault, no disturbance), so it plans in a trust region around the
#: tuned gains: ``deviation_cost`` 30, chosen on the first 8 `validation` entries among
#: 0, 3 and 30 (``benchmarks/tune_mppi.py``; 0 lets the model's optimism diverge).
PLANNER_OVERRIDES: Dict[str, Dict[str, Any]] = {"oracle": {}, "mppi": {"deviation_cost": 30.0}}


def planner_settings(**planner_kwargs: Any) -> Dict[str, Any]:
    """``planner_<name>`` kwargs as the core's settings dict; an unknown name raises a
    ``ValueError`` listing the allowed ones (values are the core's to check)."""
    out: Dict[str, Any] = {}
    for k, v in planner_kwargs.items():
        name = k[len("planner_") :] if k.startswith("planner_") else k
        if name not in PLANNER_DEFAULTS:
            allowed = sorted(f"planner_{n}" for n in PLANNER_DEFAULTS)
            raise ValueError(f"unknown planner setting {k!r}; allowed: {allowed}{suggestion(k, allowed)}")
        out[name] = list(v) if isinstance(v, (tuple, list)) else v
    return out


def evaluate_planner(
    planner: str,
    suite: SuiteLike = "test",
    action_mode: str = "gains",
    inner_controller: str = "asmc",
    num_threads: Optional[int] = None,
    progress: bool = True,
    limit: Optional[int] = None,
    core_config: Optional[Mapping[str, Any]] = None,
    return_actions: bool = False,
    **kwargs: Any,
) -> Dict[str, Any]:
    """Runs ``planner`` (``"oracle"`` or ``"mppi"``) over every episode of ``suite`` and
    returns the same ``{"episodes", "aggregate", "suite", "policy", "env_kwargs"}`` as
    [`ddmr_env.evaluate`][ddmr_env.evaluation.evaluate], plus ``"privileged"`` and ``"planner"`` (the settings used).

    Args:
        planner: ``"oracle"`` (privileged bound) or ``"mppi"`` (fair baseline).
        suite: a suite name, JSON path or list of entries (as ``evaluate``).
        action_mode: ``"gains"`` plans the gain schedule K = K0 ⊙ 10^a around the inner
            loop ``inner_controller``, with K0 = that loop's tuned gains (so a = 0 is the
            tuned baseline); ``"torques"`` plans the wheel torques.
        inner_controller: the velocity loop of gains mode, and the loop whose tuned
            gains give the baseline sequence always among the candidates.
        num_threads: episodes planned at once (default: the CPUs); each episode is
            planned on one thread, so results do not depend on it.
        progress: a tqdm bar over the episodes.
        limit: only the first ``limit`` entries of the suite.
        core_config: further core ``SimConfig`` fields, as for the env.
        return_actions: keep each episode's applied actions (``"actions"``, steps ×
            action_dim) and, with hindsight, ``"hindsight_action"`` (a teacher's
            dataset: ``training/distill.py``).
        **kwargs: ``planner_<setting>`` (``samples``, ``horizon``, ``iterations``,
            ``noise_std``, ``noise_correlation``, ``temperature``,
            ``terminal_horizons``, ``deviation_cost``, ``seed``, ``baseline_gains``,
            and the oracle's hindsight in gains mode: ``hindsight_grid``,
            ``hindsight_span``, ``replan_every``;
            defaults in ``PLANNER_DEFAULTS``, with ``PLANNER_OVERRIDES`` over them:
            the fair MPPI's ``deviation_cost`` is 30), and the env kwargs (``EnvConfig``'s fields)
            (``episode_seconds``, ``control_period``, ...).

    Bad settings (zero samples, a horizon longer than the episode, a NaN temperature)
    raise ``ValueError`` naming the setting.
    """
    if planner not in PLANNERS:
        raise ValueError(f"unknown planner {planner!r}; allowed: {list(PLANNERS)}{suggestion(planner, PLANNERS)}")
    pk = {k: v for k, v in kwargs.items() if k.startswith("planner_")}
    env_kwargs = {k: v for k, v in kwargs.items() if not k.startswith("planner_")}
    for k in ("scenario", "gain_source", "render_mode", "fixed_gains"):
        if k in env_kwargs:
            raise ValueError(f"evaluate_planner() sets {k!r} itself; do not pass it")
    settings = dict(PLANNER_OVERRIDES[planner], **planner_settings(**pk))
    gains = tuned_gains(inner_controller)
    settings.setdefault("baseline_gains", list(gains))
    cc: Dict[str, Any] = dict(core_config or {})
    if action_mode == "gains":
        cc.setdefault("k0", list(settings["baseline_gains"]))
    config = make_config(action_mode=action_mode, inner_controller=inner_controller, core_config=cc, **env_kwargs)
    core = config.core  # the dict every episode's plan_episode reads (no JSON text)
    control_period = float(config.control_period)
    name = suite if isinstance(suite, str) else "custom"
    entries = load_suite(suite)
    if limit is not None:
        entries = entries[:limit]
    if not entries:
        raise ValueError(f"suite {name!r} has no entries to plan")

    def run(e: Dict[str, Any]) -> Dict[str, Any]:
        # The core seed an env reset with seed=entry["seed"] hands to Rust (Gymnasium's
        # seeding, then one draw), so the planner runs exactly the episode `evaluate` runs.
        seed = core_seed(seeding.np_random(int(e["seed"]))[0])
        m = dict(_core.plan_episode(core, e["scenario"], seed, planner, settings, cancel=stop.is_set))
        acts = m.pop("actions")
        ha = m.pop("hindsight_action")
        if return_actions:
            m.update(actions=acts.reshape(-1, 3 if action_mode == "gains" else 2), hindsight_action=ha)
        sc = e["scenario"]
        m.update(
            name=e["name"],
            seed=e["seed"],
            steps=math.ceil(m["duration"] / control_period - 1e-9),
            fault=None if sc.get("fault") is None else sc["fault"]["kind"],
            reference=sc["reference"]["kind"],
        )
        return m

    threads = num_threads or os.cpu_count() or 1
    episodes: List[Dict[str, Any]] = []
    # The episodes run on worker threads, where Python runs no signal handler: Ctrl-C
    # reaches the main thread, which then stops them through `cancel` (within a control
    # step) instead of waiting for every planned episode.
    stop = threading.Event()
    with ThreadPoolExecutor(max_workers=threads) as pool:
        it: Iterable[Dict[str, Any]] = pool.map(run, entries)
        if progress:
            from tqdm.auto import tqdm

            it = tqdm(it, total=len(entries), desc=f"plan {planner}/{action_mode} on {name}", unit="ep", leave=False)
        try:
            episodes = list(it)
        except BaseException:
            stop.set()
            pool.shutdown(wait=True, cancel_futures=True)
            raise
    return {
        "suite": name,
        "policy": planner,
        "privileged": planner in PRIVILEGED,
        "planner": settings,
        "env_kwargs": dict(env_kwargs, action_mode=action_mode, inner_controller=inner_controller),
        "episodes": episodes,
        "aggregate": aggregate(episodes),
    }
