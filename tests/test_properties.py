"""Property-based tests of the Python front (issue 9), bounded so CI stays fast: any env
kwargs, scenario dict, action or reset option either works or raises ``ValueError`` /
``TypeError`` with a message; never a panic (``pyo3_runtime.PanicException``), an
abort, a hang, or a NaN/inf in an observation or a reward. The Rust side has the same
over its JSON (tests/property_json.rs)."""

import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from ddmr_env import DDMRFaultEnv, DDMRFaultVectorEnv

SETTINGS = settings(max_examples=60, deadline=None, derandomize=True, suppress_health_check=[HealthCheck.too_slow])

# numbers that stress a physical model
numbers = st.one_of(
    st.sampled_from([0.0, -0.0, 1e-300, -1e300, 1e300, 1e-9, 1e6, 1e7, math.inf, -math.inf, math.nan]),
    st.floats(-1e3, 1e3, allow_nan=False),
    st.floats(0.0, 30.0, allow_nan=False),
    st.integers(-5, 500),
)
junk = st.one_of(
    st.none(),
    st.booleans(),
    st.text(max_size=6),
    numbers,
    st.lists(numbers, max_size=4),
    st.dictionaries(st.text(max_size=4), numbers, max_size=2),
)

kwargs = st.fixed_dictionaries(
    {},
    optional={
        "action_mode": st.sampled_from(["gains", "torques", "wheels", 3]),
        "inner_controller": st.sampled_from(["asmc", "smc", "pid", "lqr"]),
        "gain_source": st.sampled_from(["agent", "fixed", "nn_tuner", "tuned", "nope"]),
        "scenario": st.sampled_from(["paper", "nominal", "paper_torque_loe", "random", "ood", "broad", "torque", "x"]),
        "episode_seconds": st.one_of(numbers, st.sampled_from([1.0, 2.0, 20.0])),
        "control_period": st.one_of(numbers, st.sampled_from([0.01, 0.05, 0.1])),
        "physics_dt": st.one_of(numbers, st.sampled_from([0.001, 0.002, 0.0005])),
        "divergence_bound": numbers,
        "max_torque": numbers,
        "obs_history": st.one_of(st.integers(-2, 20), junk),
        "observe_fault": st.one_of(st.booleans(), junk),
        "fixed_gains": st.one_of(st.none(), st.lists(numbers, min_size=0, max_size=4)),
        "reward_weights": st.one_of(
            st.none(),
            st.dictionaries(
                st.sampled_from(["w_theta", "w_tau", "tau_ref", "w_delta", "w_rate", "bogus"]), numbers, max_size=3
            ),
        ),
        "core_config": st.one_of(
            st.none(),
            st.dictionaries(
                st.sampled_from(["k0", "u2_gain", "velocity_feedback", "metric_period", "recovery_band", "asmc"]),
                junk,
                max_size=2,
            ),
        ),
    },
)

# kwargs a user would pass: valid values, extremes included, so most envs get built
valid_kwargs = st.fixed_dictionaries(
    {},
    optional={
        "action_mode": st.sampled_from(["gains", "torques"]),
        "inner_controller": st.sampled_from(["asmc", "smc", "pid"]),
        "gain_source": st.sampled_from(["agent", "fixed", "nn_tuner", "tuned", "nn_tuner_tuned"]),
        "scenario": st.sampled_from(["paper", "nominal", "paper_torque_loe", "random", "ood", "broad", "torque"]),
        "episode_seconds": st.sampled_from([1.0, 2.0, 20.0]),
        "control_period": st.sampled_from([0.01, 0.05, 0.1]),
        "divergence_bound": st.sampled_from([1e-6, 0.01, 5.0, 1e6]),
        "max_torque": st.sampled_from([1e-6, 1.0, 10.0, 1e6]),
        "obs_history": st.integers(0, 16),
        "observe_fault": st.booleans(),
        "core_config": st.sampled_from(
            [
                None,
                {"velocity_feedback": "wheels"},
                {"k0": [1e-3, 1e3, 1e-3]},
                {"k0": [1e6, 1e6, 1e6]},
                {"u2_gain": "printed"},
            ]
        ),
    },
)
kwargs = st.one_of(valid_kwargs, kwargs)

scenario_dicts = st.dictionaries(
    st.sampled_from(
        ["fault", "disturbance", "torque_limit", "initial_state", "params", "reference", "sensor_noise", "bogus"]
    ),
    st.one_of(
        junk,
        st.fixed_dictionaries(
            {},
            optional={
                "onset": numbers,
                "k_R": numbers,
                "k_L": numbers,
                "kind": st.sampled_from(["torque_loe", "stuck", "bias", "?"]),
            },
        ),
        st.fixed_dictionaries({}, optional={"x": numbers, "y": numbers, "theta": numbers, "v": numbers}),
        st.fixed_dictionaries({}, optional={"mc": numbers, "R": numbers, "L": numbers, "Ic": numbers}),
        st.fixed_dictionaries({"kind": st.just("circle")}, optional={"radius": numbers, "speed": numbers}),
    ),
    max_size=3,
)

actions = st.one_of(
    st.lists(st.floats(-3, 3, allow_nan=False), min_size=3, max_size=3),
    st.lists(numbers, min_size=0, max_size=4),
)


def _make(kw):
    try:
        return DDMRFaultEnv(**kw)
    except (ValueError, TypeError) as e:
        assert str(e), "errors must say what was wrong"
        return None


def _finite_step(env, a):
    obs, r, term, trunc, info = env.step(a)
    assert np.all(np.isfinite(obs)) and env.observation_space.contains(obs)
    assert math.isfinite(r)
    return term or trunc


@SETTINGS
@given(kw=kwargs, seed=st.integers(0, 2**32), acts=st.lists(actions, max_size=6))
def test_env_kwargs_and_actions_work_or_raise_value_or_type_errors(kw, seed, acts):
    env = _make(kw)
    if env is None:
        return
    obs, _ = env.reset(seed=seed)
    assert np.all(np.isfinite(obs))
    for a in acts:
        arr = np.asarray(a, dtype=np.float64)
        ok = arr.shape == env.action_space.shape and np.all(np.isfinite(arr))
        if not ok:
            with pytest.raises((ValueError, TypeError)):
                env.step(arr)
            continue
        if _finite_step(env, arr):
            break


@SETTINGS
@given(sc=scenario_dicts, seed=st.integers(0, 1000))
def test_scenario_dicts_work_or_raise_value_or_type_errors(sc, seed):
    env = _make({"scenario": sc, "episode_seconds": 2.0})
    if env is None:
        return
    env.reset(seed=seed)
    for _ in range(40):
        if _finite_step(env, np.zeros(3, np.float32)):
            break


@SETTINGS
@given(
    options=st.one_of(
        st.none(),
        st.dictionaries(
            st.sampled_from(["scenario", "initial_state", "bogus"]),
            st.one_of(
                junk,
                scenario_dicts,
                st.sampled_from(["paper", "random", "ood"]),
                st.fixed_dictionaries({}, optional={"x": numbers, "theta": numbers, "q": numbers}),
            ),
            max_size=2,
        ),
    ),
    seed=st.one_of(st.none(), st.integers(0, 2**32)),
)
def test_reset_options_work_or_raise_value_or_type_errors(options, seed):
    env = DDMRFaultEnv(scenario="paper", episode_seconds=2.0)
    try:
        obs, _ = env.reset(seed=seed, options=options)
    except (ValueError, TypeError) as e:
        assert str(e)
        return
    assert np.all(np.isfinite(obs))
    for _ in range(40):
        if _finite_step(env, np.zeros(3, np.float32)):
            break


@settings(max_examples=25, deadline=None, derandomize=True)
@given(
    n=st.one_of(st.integers(-3, 6), st.sampled_from([2**20 + 1, 10**9, 2**63])),
    kw=st.fixed_dictionaries(
        {},
        optional={
            "scenario": st.sampled_from(["random", "paper", "x"]),
            "autoreset_mode": st.sampled_from(["next_step", "same_step", "?"]),
        },
    ),
)
def test_vector_env_sizes_work_or_raise(n, kw):
    """Any num_envs: a working env, or ValueError / TypeError / MemoryError (never an
    abort of the process, as an unchecked allocation would be)."""
    from gymnasium.vector import AutoresetMode

    if "autoreset_mode" in kw:
        kw["autoreset_mode"] = {"next_step": AutoresetMode.NEXT_STEP, "same_step": AutoresetMode.SAME_STEP}.get(
            kw["autoreset_mode"], kw["autoreset_mode"]
        )
    try:
        env = DDMRFaultVectorEnv(n, **kw)
    except (ValueError, TypeError, MemoryError) as e:
        assert str(e)
        return
    obs, _ = env.reset(seed=0)
    assert obs.shape[0] == n and np.all(np.isfinite(obs))
    obs, r, *_ = env.step(np.zeros(env.action_space.shape, np.float32))
    assert np.all(np.isfinite(obs)) and np.all(np.isfinite(r))
    env.close()
