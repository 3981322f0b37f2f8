"""The per-episode boundary carries Python values, not JSON text.

A suite evaluation and ``reset(options=...)`` hand the core dicts (converted in
``src/python/convert.rs``); these tests count every JSON encode and decode the Python
side makes (the ``json`` module's functions and the core's ``*_json`` functions) and
check that evaluating more entries, or resetting with a scenario and an initial state,
adds none. What crosses as a dict must mean what the JSON meant: the same episode.
"""

from __future__ import annotations

import json
import math
from collections import Counter
from typing import Any, Callable, Dict, Iterator

import numpy as np
import pytest

from ddmr_env import DDMRFaultEnv, DDMRFaultVectorEnv, Scenario, _core, evaluate
from ddmr_env.suites import load_suite
from conftest import make


@pytest.fixture
def json_calls(monkeypatch: pytest.MonkeyPatch) -> Iterator[Counter]:
    """Counts calls of json.dumps/loads/dump/load and of every ``_core.*_json`` function."""
    calls: Counter = Counter()

    def counting(name: str, fn: Callable[..., Any]) -> Callable[..., Any]:
        def wrapper(*a: Any, **k: Any) -> Any:
            calls[name] += 1
            return fn(*a, **k)

        return wrapper

    for name in ("dumps", "loads", "dump", "load"):
        monkeypatch.setattr(json, name, counting(f"json.{name}", getattr(json, name)))
    for name in dir(_core):
        fn = getattr(_core, name)
        if name.endswith("_json") and callable(fn):
            monkeypatch.setattr(_core, name, counting(f"_core.{name}", fn))
    yield calls


def _entries(n: int) -> list:
    return load_suite("test")[:n]


@pytest.mark.parametrize("policy", ["tuned", "callable"])
def test_evaluate_adds_no_json_per_episode(json_calls: Counter, policy: str) -> None:
    zero = np.zeros(3)
    pol: Any = policy if policy == "tuned" else (lambda obs: zero)
    kwargs: Dict[str, Any] = {"episode_seconds": 0.5} if policy == "callable" else {}
    entries2, entries6 = _entries(2), _entries(6)  # loaded before counting starts
    evaluate(pol, _entries(1), **kwargs)  # caches what is read once (the tuned gains file)
    json_calls.clear()
    evaluate(pol, entries2, **kwargs)
    two = Counter(json_calls)
    json_calls.clear()
    evaluate(pol, entries6, **kwargs)
    six = Counter(json_calls)
    # Neither construction (the config crosses as EnvConfig.core, a dict) nor episodes.
    assert sum(two.values()) == 0 and sum(six.values()) == 0, f"JSON calls: {dict(two)}, {dict(six)}"


def test_planner_episodes_use_no_json(json_calls: Counter) -> None:
    from ddmr_env.planners import evaluate_planner

    kw: Dict[str, Any] = dict(
        episode_seconds=0.5, progress=False, num_threads=1, planner_samples=2, planner_horizon=2, planner_iterations=1
    )
    entries = _entries(3)
    json_calls.clear()
    evaluate_planner("mppi", entries, **kw)
    assert sum(json_calls.values()) == 0, dict(json_calls)


def test_env_config_fields_are_the_cores() -> None:
    """EnvConfig declares every SimConfig field once, with the core's defaults: a field
    added to the core and not here (or the reverse) fails this."""
    from ddmr_env.config import CORE_DEFAULTS, EnvConfig, fields

    assert fields() == list(CORE_DEFAULTS)  # the core's order too (undeclared ones filled in)
    assert EnvConfig().resolved() == _core.default_config()
    assert EnvConfig().core == {} and EnvConfig().overrides() == {}


def test_the_kwargs_type_is_env_configs_fields() -> None:
    """EnvConfigFields (the static type of DDMRFaultEnv's **overrides) has EnvConfig's
    fields, names, order and annotations."""
    import dataclasses

    from ddmr_env.config import UNDECLARED, EnvConfig, EnvConfigFields

    typed = {k: getattr(v, "__forward_arg__", v) for k, v in EnvConfigFields.__annotations__.items()}
    declared = {f.name: f.type for f in dataclasses.fields(EnvConfig) if f.init and f.name not in UNDECLARED}
    assert list(typed.items()) == list(declared.items())


def test_an_env_config_and_its_kwargs_build_the_same_env() -> None:
    from ddmr_env import EnvConfig

    kw: Dict[str, Any] = dict(inner_controller="smc", episode_seconds=1.0, obs_history=3, k0=[1.5, 120.0, 4.0])
    cfg = EnvConfig(**kw)
    assert cfg.overrides() == kw and cfg.core == {**kw, "obs_history": 3}
    builds = [
        DDMRFaultEnv(config=cfg, scenario="paper"),
        DDMRFaultEnv(scenario="paper", **kw),
        DDMRFaultEnv(config=kw, scenario="paper"),
        DDMRFaultEnv(scenario="paper", core_config={"k0": kw["k0"]}, **{k: v for k, v in kw.items() if k != "k0"}),
        DDMRFaultEnv(config=EnvConfig(inner_controller="smc"), scenario="paper", **{k: v for k, v in kw.items() if k != "inner_controller"}),
    ]  # fmt: skip
    runs = []
    for env in builds:
        assert env.config == cfg
        obs, _ = env.reset(seed=1)
        out = [obs]
        for _ in range(5):
            out.append(env.step(np.full(3, 0.2, np.float32))[0])
        runs.append(np.array(out))
    for r in runs[1:]:
        assert np.array_equal(r, runs[0])
    v = DDMRFaultVectorEnv(num_envs=2, config=cfg, scenario="paper")
    assert v._engine.config == cfg


def test_an_env_config_is_checked_at_construction() -> None:
    from ddmr_env import EnvConfig

    with pytest.raises(ValueError, match="physics_dt"):
        EnvConfig(physics_dt=0.0)
    cfg = EnvConfig(episode_seconds=2.0)
    with pytest.raises(ValueError, match="control_period"):
        cfg.replace(control_period=0.0015)
    with pytest.raises(TypeError, match="did you mean 'obs_history'"):
        cfg.replace(obs_histroy=2)
    assert cfg.replace(obs_history=2).obs_history == 2 and cfg.obs_history == 0  # a copy
    with pytest.raises(ValueError, match=r"config and the kwargs both set \['episode_seconds'\]"):
        DDMRFaultEnv(config={"episode_seconds": 1.0}, episode_seconds=2.0)
    with pytest.raises(ValueError, match=r"core_config repeats kwargs \['k0'\]"):
        DDMRFaultEnv(core_config={"k0": [1.0, 1.0, 1.0]}, k0=[2.0, 2.0, 2.0])
    with pytest.raises(TypeError, match="config must be an EnvConfig"):
        DDMRFaultEnv(config=3)


def test_reset_with_scenario_and_initial_state_uses_no_json(json_calls: Counter) -> None:
    env = make(episode_seconds=0.5)
    sc = Scenario.sample("random", 3).to_dict()
    init = {"x": 0.1, "y": -0.2, "theta": 0.3}
    json_calls.clear()
    for seed in range(3):
        env.reset(seed=seed, options={"scenario": sc, "initial_state": init})
        env.reset(seed=seed, options={"scenario": Scenario.from_dict(sc)})
        env.reset(seed=seed, options={"scenario": "ood"})
        env.reset(seed=seed, options={"scenario": "paper_torque_loe"})
    _ = env.unwrapped.scenario
    assert sum(json_calls.values()) == 0, dict(json_calls)


def test_dict_and_json_scenarios_give_the_same_episode() -> None:
    """The dict path and the old JSON text path (still accepted) build one episode."""
    sc = Scenario.sample("ood", 7)
    runs = []
    for spec in (sc.to_dict(), sc, sc.to_json()):
        env = make(episode_seconds=1.0, scenario="paper")
        obs, _ = env.reset(
            seed=5, options={"scenario": spec if not isinstance(spec, str) else Scenario.from_json(spec)}
        )
        trace = [obs]
        for _ in range(20):
            obs, *_ = env.step(env.action_space.sample() * 0)
            trace.append(obs)
        runs.append((np.array(trace), env.unwrapped.scenario, env.unwrapped.metrics()))
    for trace, scen, m in runs[1:]:
        np.testing.assert_array_equal(trace, runs[0][0])
        assert scen == runs[0][1] == sc
        np.testing.assert_equal(m, runs[0][2])  # NaN (no fault yet) equals NaN here


def test_core_scenario_dict_equals_its_json() -> None:
    for name in ("paper", "nominal", "paper_torque_loe"):
        assert _core.preset(name) == json.loads(_core.preset_json(name))
    for seed in range(4):
        assert _core.sample_scenario("ood", seed) == json.loads(_core.sample_scenario_json("ood", seed))


@pytest.mark.parametrize(
    "bad, field",
    [
        ({"fault": {"onset": math.nan}}, "scenario.fault.onset"),
        ({"params": {"mass": math.inf}}, "scenario.params.mass"),
        ({"fault": {"onset": object()}}, "scenario.fault.onset"),
        ({"fault": {1: 2.0}}, "scenario.fault"),
    ],
)
def test_unusable_values_are_named(bad: Dict[str, Any], field: str) -> None:
    env = make(episode_seconds=0.5)
    with pytest.raises(ValueError, match=field.replace(".", r"\.")):
        env.reset(seed=0, options={"scenario": bad})


def test_initial_state_non_finite_is_named() -> None:
    env = make(episode_seconds=0.5)
    with pytest.raises(ValueError, match=r"initial_state"):
        env.reset(seed=0, options={"initial_state": {"x": math.nan}})


# The names the Python side needs come from their Rust declarations.


def test_metrics_are_the_cores_list() -> None:
    env = make(episode_seconds=0.5)
    env.reset(seed=0)
    assert list(env.unwrapped.metrics()) == list(_core.METRICS)
    from ddmr_env._aggregate import METRICS as AGGREGATED

    assert set(AGGREGATED) == set(_core.METRICS) - {"diverged", "duration"}
    agg = evaluate("tuned", _entries(2))["aggregate"]
    assert set(AGGREGATED) <= set(agg) and "diverged" in agg


@pytest.mark.parametrize("controller", list(_core.INNER_CONTROLLERS))
def test_every_inner_controller_runs(controller: str) -> None:
    env = make(episode_seconds=0.5, inner_controller=controller)
    env.reset(seed=0)
    for _ in range(5):
        obs, *_ = env.step(np.zeros(env.action_space.shape))
    assert np.all(np.isfinite(obs))
    with pytest.raises(ValueError, match="inner_controller"):
        make(inner_controller="lqr")


@pytest.mark.parametrize("mode", list(_core.AUTORESET_MODES))
def test_every_autoreset_mode_builds_a_vector_env(mode: str) -> None:
    import gymnasium as gym

    from ddmr_env.vector import DDMRFaultVectorEnv

    v = DDMRFaultVectorEnv(num_envs=2, autoreset_mode=mode, episode_seconds=0.5)
    assert v.metadata["autoreset_mode"] == gym.vector.AutoresetMode[mode.upper()]
    assert v._engine.core.autoreset_mode == mode
    with pytest.raises(ValueError, match="autoreset_mode"):
        DDMRFaultVectorEnv(num_envs=2, autoreset_mode="sometimes")


@pytest.mark.parametrize("kw", [{}, {"episode_seconds": 0.5}, {"control_period": 0.05, "episode_seconds": 3.0}])
def test_horizon_without_a_sim_equals_the_sims(kw: Dict[str, Any]) -> None:
    from ddmr_env.env import build_config, episode_steps

    cfg = build_config(**kw)
    assert _core.control_steps(cfg) == _core.Sim(cfg).control_steps_per_episode == episode_steps(**kw)
    with pytest.raises(ValueError, match="control_period"):
        _core.control_steps(json.dumps({"control_period": 0.0}))


def test_config_getters_equal_the_config_json() -> None:
    from ddmr_env.env import build_config

    cfg = build_config(episode_seconds=2.0, inner_controller="pid")
    sim = _core.Sim(cfg)
    assert sim.config() == json.loads(sim.config_json) == json.loads(cfg)
    assert list(sim.config()) == list(json.loads(cfg))  # field order too
    batch = _core.Batch(cfg, "paper", 2, "next_step", None, 1)
    assert batch.config() == sim.config()
    assert _core.default_config() == json.loads(_core.default_config_json())


def test_a_core_field_envconfig_does_not_declare_is_still_a_kwarg() -> None:
    """A SimConfig field added in Rust (a new velocity loop's config section, "pi" here)
    becomes an EnvConfig field, in the core's order, without a change to config.py; a
    fresh interpreter whose core reports one more default field, with config.py executed
    again, shows it."""
    import subprocess
    import sys
    import textwrap

    code = textwrap.dedent(
        """
        from ddmr_env import _core
        real = _core.default_config
        def with_pi():
            d = real()
            d["pi"] = {"kp": 1.0, "ki": 0.5}
            return d
        _core.default_config = with_pi
        import importlib
        import ddmr_env.config
        importlib.reload(ddmr_env.config)  # its fields as a core with one more would make them
        from ddmr_env.config import UNDECLARED, EnvConfig, fields
        assert UNDECLARED == ["pi"], UNDECLARED
        assert fields()[-1] == "pi" and "pi" not in EnvConfig().core
        try:
            EnvConfig(pi={"kp": 2.0})  # reaches the core, which (here) has no such field
        except ValueError as e:
            assert "pi" in str(e), e
        else:
            raise AssertionError("the core accepted a field it does not have")
        print("ok")
        """
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0 and out.stdout.strip() == "ok", out.stderr
