"""Bad input raises ValueError naming what was wrong (ENV.md "Errors", "Actions")."""

from __future__ import annotations

import warnings

import numpy as np
import pytest

import ddmr_env
from conftest import make


def _make_quiet(**kwargs):
    # gymnasium.make itself warns about an unknown render_mode before the env raises
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return make(**kwargs)


# --- constructor -------------------------------------------------------------------


@pytest.mark.parametrize(
    "kwargs,must_mention",
    [
        (dict(action_mode="gain"), ["action_mode", "gain", "torques"]),
        (dict(action_mode=None), ["action_mode"]),
        (dict(inner_controller="lqr"), ["inner_controller", "lqr", "asmc"]),
        (dict(gain_source="tuner"), ["gain_source", "tuner", "nn_tuner"]),
        (dict(scenario="papr"), ["papr", "paper"]),
        (dict(scenario=3), ["scenario"]),
        (dict(render_mode="rgb"), ["render_mode", "rgb", "rgb_array"]),
        (dict(physics_dt=0), ["physics_dt", "0"]),
        (dict(physics_dt=0.0), ["physics_dt"]),
        (dict(physics_dt=-0.001), ["physics_dt", "-0.001"]),
        (dict(physics_dt=float("nan")), ["physics_dt"]),
        (dict(control_period=0), ["control_period"]),
        (dict(control_period=-0.05), ["control_period"]),
        (dict(episode_seconds=0), ["episode_seconds"]),
        (dict(control_period=0.0015), ["control_period", "0.0015"]),
        (dict(episode_seconds=20.01), ["episode_seconds", "20.01"]),
        (dict(reward_weights={"w_thta": 1.0}), ["w_thta"]),
        (dict(divergence_bound=-1.0), ["divergence_bound"]),
        (dict(max_torque=0.0), ["max_torque"]),
    ],
    ids=lambda x: repr(x) if isinstance(x, dict) else None,
)
def test_bad_constructor_arguments(kwargs, must_mention):
    with pytest.raises(ValueError) as exc:
        _make_quiet(**kwargs)
    msg = str(exc.value)
    for word in must_mention:
        assert word in msg, f"{kwargs}: message {msg!r} does not mention {word!r}"


def test_physics_dt_not_dividing_control_period():
    with pytest.raises(ValueError) as exc:
        make(physics_dt=0.003)  # 0.05 / 0.003 is not whole
    msg = str(exc.value)
    assert "0.003" in msg and ("control_period" in msg or "physics_dt" in msg), msg
    with pytest.raises(ValueError) as exc:
        make(physics_dt=0.002, control_period=0.005)
    msg = str(exc.value)
    assert "0.005" in msg and ("control_period" in msg or "physics_dt" in msg), msg


# --- scenario fields ---------------------------------------------------------------


@pytest.mark.parametrize(
    "scenario,must_mention",
    [
        ({"fautl": None}, ["fautl"]),
        ({"fault": {"onsett": 3.0}}, ["onsett"]),
        ({"reference": {"amplitud": 3.0}}, ["amplitud"]),
        ({"params": {"mass": 3.0}}, ["mass"]),
        ({"initial_state": {"z": 0.0}}, ["z"]),
        ({"disturbance": {"amplitude": [1.0, 1.0], "frequenzy": [1.0, 1.0]}}, ["frequenzy"]),
        ({"params": {"mc": -1.0}}, ["mc", "-1"]),
        ({"fault": {"k_R": 1.5}}, ["k_R", "1.5"]),
        ({"torque_limit": -1.0}, ["torque_limit"]),
    ],
    ids=repr,
)
def test_bad_scenario_dict(scenario, must_mention):
    with pytest.raises(ValueError) as exc:
        make(scenario=scenario)
    msg = str(exc.value)
    for word in must_mention:
        assert word in msg, f"{scenario}: message {msg!r} does not mention {word!r}"
    # the same through reset(options={"scenario": ...}) ...
    env = make(scenario="paper")
    # (a successful first reset: gymnasium's PassiveEnvChecker cannot cope with a
    # first reset that raises)
    env.reset(seed=0)
    with pytest.raises(ValueError) as exc:
        env.reset(seed=0, options={"scenario": scenario})
    assert must_mention[0] in str(exc.value)
    # ... and the env is still usable with its own scenario afterwards
    env.reset(seed=0)
    env.step(np.zeros(3, np.float32))
    assert env.unwrapped.scenario == ddmr_env.Scenario.preset("paper")


def test_bad_scenario_dataclass_fields():
    with pytest.raises(ValueError) as exc:
        ddmr_env.Scenario.from_dict({**ddmr_env.Scenario.preset("paper").to_dict(), "fautl": None})
    assert "fautl" in str(exc.value)
    with pytest.raises(ValueError) as exc:
        ddmr_env.Scenario.preset("papr")
    assert "papr" in str(exc.value)
    with pytest.raises(ValueError) as exc:
        ddmr_env.Scenario.preset("paper").replace(fault={"onsett": 1.0})
    assert "onsett" in str(exc.value)


# --- reset options -----------------------------------------------------------------


@pytest.mark.parametrize(
    "options,must_mention",
    [
        ({"initial_stat": {"x": 1.0}}, ["initial_stat"]),
        ({"seed": 3}, ["seed"]),
        ({"initial_state": {"z": 1.0}}, ["z"]),
        ({"initial_state": {"x": 0.0, "thetaa": 1.0}}, ["thetaa"]),
        ({"initial_state": [0.0, 0.0]}, ["initial_state"]),
        ({"initial_state": {"x": float("nan")}}, ["initial_state"]),
        ({"initial_state": {"v": float("inf")}}, ["initial_state"]),
    ],
    ids=repr,
)
def test_bad_reset_options(options, must_mention):
    env = make(scenario="paper")
    env.reset(seed=0)
    with pytest.raises(ValueError) as exc:
        env.reset(seed=0, options=options)
    msg = str(exc.value)
    for word in must_mention:
        assert word in msg, f"{options}: message {msg!r} does not mention {word!r}"


# --- actions -----------------------------------------------------------------------


@pytest.mark.parametrize("gain_source", ["agent", "fixed", "nn_tuner"])
@pytest.mark.parametrize("action_mode", ["gains", "torques"])
def test_non_finite_actions_raise(action_mode, gain_source):
    env = make(action_mode=action_mode, gain_source=gain_source, scenario="paper")
    env.reset(seed=0)
    dim = env.action_space.shape[0]
    for bad_value in (np.nan, np.inf, -np.inf):
        for i in range(dim):
            a = np.zeros(dim, np.float32)
            a[i] = bad_value
            with pytest.raises(ValueError) as exc:
                env.step(a)
            msg = str(exc.value)
            assert "finite" in msg and f"[{i}]" in msg, msg
    # a rejected action leaves the episode untouched: the env steps normally from t=0
    _, _, _, _, info = env.step(np.zeros(dim, np.float32))
    assert info["t"] == pytest.approx(0.05)


@pytest.mark.parametrize("action_mode,dim", [("gains", 3), ("torques", 2)])
def test_wrong_shape_actions_raise(action_mode, dim):
    env = make(action_mode=action_mode)
    env.reset(seed=0)
    for bad in (np.zeros(dim + 1), np.zeros(dim - 1), np.zeros((1, dim)), np.zeros(()), 0.0, []):
        with pytest.raises(ValueError) as exc:
            env.step(bad)
        msg = str(exc.value)
        assert "shape" in msg and f"({dim},)" in msg, msg
    with pytest.raises(ValueError):
        env.step(["a"] * dim)


def test_rust_errors_are_not_panics():
    """Nothing from the core reaches Python as a PanicException (a BaseException)."""
    env = ddmr_env.DDMRFaultEnv()
    with pytest.raises(Exception) as exc:
        env.step(np.zeros(3))  # before reset
    assert isinstance(exc.value, Exception)
    assert "reset" in str(exc.value)


NAN, INF = float("nan"), float("inf")


@pytest.mark.parametrize(
    "where,value,key",
    [
        ("initial_state", NAN, "x"),
        ("initial_state", INF, "v"),
        ("initial_state", -INF, "theta"),
        ("scenario", NAN, "torque_limit"),
        ("scenario_fault", NAN, "onset"),
        ("reward_weights", NAN, "w_theta"),
    ],
    ids=lambda x: repr(x),
)
def test_non_finite_config_values_are_named(where, value, key):
    """ENV.md "Errors": a ValueError naming the field and what is wrong. NaN/inf in a
    dict-valued argument must be reported as non-finite for that field, not as a JSON
    syntax error ("expected value at line 1 column 7")."""
    if where == "initial_state":
        env = make(scenario="paper")
        env.reset(seed=0)
        call = lambda: env.reset(seed=0, options={"initial_state": {key: value}})  # noqa: E731
    elif where == "scenario":
        call = lambda: make(scenario={key: value})  # noqa: E731
    elif where == "scenario_fault":
        call = lambda: make(scenario={"fault": {key: value}})  # noqa: E731
    else:
        call = lambda: make(reward_weights={key: value})  # noqa: E731
    with pytest.raises(ValueError) as exc:
        call()
    msg = str(exc.value)
    assert key in msg and "finite" in msg, msg


# --- suite files (issue 24) -----------------------------------------------------------


def _suite_file(tmp_path, entries, name="bad_suite.json"):
    path = tmp_path / name
    path.write_text(__import__("json").dumps(entries))
    return str(path)


def _paper_entry(name, seed=0):
    return {"name": name, "seed": seed, "scenario": ddmr_env.Scenario.preset("paper").to_dict()}


def test_suite_entry_missing_scenario_fields_names_file_entry_and_fields(tmp_path):
    second = {"name": "second", "seed": 1, "scenario": {"reference": {"kind": "circle"}}}
    path = _suite_file(tmp_path, [_paper_entry("first"), second])
    for call in (lambda: ddmr_env.load_suite(path), lambda: ddmr_env.evaluate("fixed", suite=path, progress=False)):
        with pytest.raises(ValueError) as exc:
            call()
        msg = str(exc.value)
        for part in (path, "entry 1", "'second'", "scenario", "params", "fault", "torque_limit"):
            assert part in msg, f"{part!r} not in {msg!r}"


def test_suite_entry_with_a_bad_scenario_value_names_the_field(tmp_path):
    bad = _paper_entry("broken", seed=7)
    bad["scenario"]["fault"]["k_R"] = 2.0
    path = _suite_file(tmp_path, [_paper_entry("ok"), _paper_entry("ok2"), bad])
    with pytest.raises(ValueError) as exc:
        ddmr_env.load_suite(path)
    msg = str(exc.value)
    for part in (path, "entry 2", "'broken'", "fault.k_R", "[0, 1]"):
        assert part in msg, f"{part!r} not in {msg!r}"


@pytest.mark.parametrize(
    "entry,must_mention",
    [
        (dict(seed=-1), ["entry 1", "'seed'", "-1"]),
        (dict(seed="3"), ["entry 1", "'seed'", "'3'"]),
        (dict(name=5), ["entry 1", "'name'"]),
        (dict(scenario="paper"), ["entry 1", "'scenario'", "dict"]),
        (dict(scenario=None), ["entry 1", "'scenario'"]),
    ],
    ids=lambda x: repr(x) if isinstance(x, dict) else None,
)
def test_suite_entry_bad_fields_are_named(tmp_path, entry, must_mention):
    e = dict(_paper_entry("entry-b"), **entry)
    path = _suite_file(tmp_path, [_paper_entry("entry-a"), e])
    with pytest.raises(ValueError) as exc:
        ddmr_env.load_suite(path)
    for part in [path] + must_mention:
        assert part in str(exc.value), f"{part!r} not in {exc.value!s}"


def test_suite_entry_without_scenario_is_named(tmp_path):
    path = _suite_file(tmp_path, [_paper_entry("a"), {"name": "no-scenario", "seed": 3}])
    with pytest.raises(ValueError, match=r"entry 1 \('no-scenario'\): missing field 'scenario'"):
        ddmr_env.load_suite(path)


def test_suite_file_that_is_not_a_list_or_not_json_names_the_file(tmp_path):
    path = _suite_file(tmp_path, {"entries": []})
    with pytest.raises(ValueError, match="JSON list") as exc:
        ddmr_env.load_suite(path)
    assert path in str(exc.value)
    broken = tmp_path / "cut.json"
    broken.write_text('[{"name": "a", "seed": 0, "scen')
    with pytest.raises(ValueError, match="not valid JSON") as exc:
        ddmr_env.load_suite(str(broken))
    assert str(broken) in str(exc.value)


@pytest.mark.parametrize("policy", ["fixed", "oracle"])
def test_an_empty_suite_is_an_error(tmp_path, policy):
    path = _suite_file(tmp_path, [])
    for suite in (path, []):
        with pytest.raises(ValueError, match="no entries") as exc:
            ddmr_env.evaluate(policy, suite=suite, progress=False)
        if isinstance(suite, str):
            assert path in str(exc.value)
    with pytest.raises(ValueError, match="no entries"):
        ddmr_env.SuiteEnv([])


def test_shipped_suites_load_unchanged():
    import json

    for name in ddmr_env.suites.SUITES:
        with open(f"{ddmr_env.suites.SUITE_DIR}/{name}.json") as f:
            raw = json.load(f)
        loaded = ddmr_env.load_suite(name)
        assert [e["scenario"] for e in loaded] == [e["scenario"] for e in raw]
        assert [(e["name"], e["seed"]) for e in loaded] == [(e["name"], e["seed"]) for e in raw]
