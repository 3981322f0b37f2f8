"""Bad input raises ValueError naming what was wrong (docs/env.md "Errors", "Actions")."""

from __future__ import annotations

import re
import warnings

import gymnasium as gym
import numpy as np
import pytest

import ddmr_env
from conftest import make
from ddmr_env import DDMRFaultVectorEnv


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
    """docs/env.md "Errors": a ValueError naming the field and what is wrong. NaN/inf in a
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


# --- errors in the user's words (issue 23) ----------------------------------------------
# The kwarg as passed, its value, the allowed values, a "did you mean" for a near miss, no
# serde line/column; the same through every entry point.


def _did_you_mean(meant):
    return re.compile(r"did you mean [\"']" + re.escape(meant) + r"[\"']\?")


def _no_position(msg):
    assert not re.search(r"\b(line|column)\b", msg), f"serde position in {msg!r}"


def _vector(**kwargs):
    return DDMRFaultVectorEnv(2, **kwargs)


ENTRY_POINTS = {"DDMRFaultEnv": ddmr_env.DDMRFaultEnv, "gymnasium.make": _make_quiet, "DDMRFaultVectorEnv": _vector}


@pytest.mark.parametrize("entry", list(ENTRY_POINTS))
@pytest.mark.parametrize(
    "kwargs,must_mention,meant",
    [
        (dict(inner_controller="lqr"), ["inner_controller", '"lqr"', '"asmc", "smc", "pid"'], None),
        (dict(inner_controller="smcc"), ["inner_controller", '"smcc"', '"asmc", "smc", "pid"'], "smc"),
        (dict(action_mode="gain"), ["action_mode", '"gain"', '"gains", "torques"'], "gains"),
        (dict(reward_mode="scor"), ["reward_mode", '"scor"', '"shaped", "score"'], "score"),
        (dict(gain_source="tunned"), ["gain_source", "'tunned'", "'nn_tuner_tuned'"], "tuned"),
        (dict(scenario="papr"), ["scenario", "'papr'", "'paper'", "'random'"], "paper"),
        (dict(reward_weights={"w_thta": 1.0}), ["reward_weights", '"w_thta"', '"w_tau"', '"tau_ref"'], "w_theta"),
        (dict(reward_weights={"w_rate": -1.0}), ["reward_weights.w_rate", "-1", ">= 0"], None),
        (dict(core_config={"asmcc": {}}), ["core_config", "'asmcc'", "'pid'"], "asmc"),
        (dict(core_config={"asmc": {"bta": 1.0}}), ["asmc", '"bta"', '"beta"'], "beta"),
        (dict(obs_history=True), ["obs_history", "true", "invalid type"], None),
    ],
    ids=lambda x: repr(x) if isinstance(x, dict) else None,
)
def test_config_errors_in_the_users_words(entry, kwargs, must_mention, meant):
    with pytest.raises(ValueError) as exc:
        ENTRY_POINTS[entry](**kwargs)
    msg = str(exc.value)
    for word in must_mention:
        assert word in msg, f"{entry}({kwargs}): {msg!r} does not mention {word!r}"
    if meant is None:
        assert "did you mean" not in msg, msg
    else:
        assert _did_you_mean(meant).search(msg), f"{entry}({kwargs}): no suggestion of {meant!r} in {msg!r}"
    _no_position(msg)
    # the value quoted is the kwarg's, not the whole config
    assert '"divergence_bound"' not in msg, msg


@pytest.mark.parametrize(
    "build,where,typo,meant",
    [
        (ddmr_env.DDMRFaultEnv, "DDMRFaultEnv", "inner_contoller", "inner_controller"),
        (_make_quiet, "DDMRFaultEnv", "rewrad_weights", "reward_weights"),
        (ddmr_env.episode_steps, "EnvConfig", "episode_second", "episode_seconds"),
        (ddmr_env.EnvConfig, "EnvConfig", "episode_second", "episode_seconds"),
        (lambda **k: DDMRFaultVectorEnv(**k), "DDMRFaultVectorEnv", "num_env", "num_envs"),
        (_vector, "DDMRFaultVectorEnv", "gain_sorce", "gain_source"),
        (
            lambda **k: gym.make_vec("DDMRFault-v0", 2, vectorization_mode="vector_entry_point", **k),
            "DDMRFaultVectorEnv",
            "autoreset",
            "autoreset_mode",
        ),
    ],
    ids=lambda x: x if isinstance(x, str) else None,
)
def test_misspelt_kwarg_names_it_and_the_one_meant(build, where, typo, meant):
    with pytest.raises(TypeError) as exc:
        build(**{typo: 1})
    msg = str(exc.value)
    assert f"{where}() got an unexpected keyword argument {typo!r}" in msg, msg
    assert _did_you_mean(meant).search(msg), msg
    assert "divergence_bound" in msg, f"the allowed kwargs are listed: {msg!r}"


def test_misspelt_kwarg_of_the_sb3_vec_env():
    pytest.importorskip("stable_baselines3")
    from ddmr_env.sb3 import DDMRVecEnv

    with pytest.raises(TypeError) as exc:
        DDMRVecEnv(2, max_episode_step=10)
    msg = str(exc.value)
    assert "DDMRVecEnv()" in msg and _did_you_mean("max_episode_steps").search(msg), msg


def test_a_kwarg_far_from_every_name_gets_no_guess():
    with pytest.raises(TypeError) as exc:
        ddmr_env.DDMRFaultEnv(xyz=1)
    assert "'xyz'" in str(exc.value) and "did you mean" not in str(exc.value)


@pytest.mark.parametrize(
    "call,must_mention,meant",
    [
        (lambda: DDMRFaultVectorEnv(2, autoreset_mode="same-step"), ["autoreset_mode", "'same-step'"], "same_step"),
        (
            lambda: ddmr_env._core.Batch(ddmr_env.env.build_config(), "random", 2, "nextstep"),
            ["autoreset_mode", '"nextstep"', '"next_step", "same_step"'],
            "next_step",
        ),
        (lambda: _make_quiet(render_mode="rgb"), ["render_mode", "'rgb'", "'rgb_array'"], "rgb_array"),
        (lambda: ddmr_env.Scenario.preset("nomimal"), ["'nomimal'", "'paper'"], "nominal"),
        (lambda: ddmr_env.Scenario.sample("brod", 0), ["'brod'", "'ood'"], "broad"),
        (lambda: ddmr_env._core.preset_json("papr"), ['"papr"', '"nominal"'], "paper"),
        (lambda: ddmr_env.load_suite("tset"), ["'tset'", "'ood'"], "test"),
        (lambda: make(scenario={"fault": {"onsett": 3.0}}), ["scenario.fault", '"onsett"', '"k_R"'], "onset"),
        (lambda: make(scenario={"reference": {"kind": "circel"}}), ["scenario.reference", '"circel"'], "circle"),
        (
            lambda: ddmr_env.planners.planner_settings(planner_horizn=5),
            ["'planner_horizn'", "'planner_samples'"],
            "planner_horizon",
        ),
        (lambda: ddmr_env.planners.evaluate_planner("mpi", "paper"), ["'mpi'", "'oracle'"], "mppi"),
    ],
    ids=[
        "autoreset",
        "core-autoreset",
        "render_mode",
        "preset",
        "sampler",
        "core-preset",
        "suite",
        "scenario-key",
        "reference-kind",
        "planner-setting",
        "planner",
    ],
)
def test_choices_list_the_allowed_values_and_suggest(call, must_mention, meant):
    with pytest.raises(ValueError) as exc:
        call()
    msg = str(exc.value)
    for word in must_mention:
        assert word in msg, f"{msg!r} does not mention {word!r}"
    assert _did_you_mean(meant).search(msg), msg
    _no_position(msg)


def test_reset_option_typos_suggest():
    env = make(scenario="paper")
    env.reset(seed=0)
    with pytest.raises(ValueError) as exc:
        env.reset(seed=0, options={"initial_stat": {}})
    assert _did_you_mean("initial_state").search(str(exc.value)), str(exc.value)
    with pytest.raises(ValueError) as exc:
        env.reset(seed=0, options={"initial_state": {"thetaa": 1.0}})
    msg = str(exc.value)
    assert 'options["initial_state"]' in msg and '"thetaa"' in msg and '"w"' in msg, msg
    assert _did_you_mean("theta").search(msg), msg
    _no_position(msg)


def test_the_core_matcher():
    m = ddmr_env._core.did_you_mean
    assert m("smcc", ["asmc", "smc", "pid"]) == "smc"
    assert m("lqr", ["asmc", "smc", "pid"]) is None
    assert m("PID", ["asmc", "smc", "pid"]) == "pid"
    assert m("anything", []) is None
