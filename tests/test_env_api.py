"""Gymnasium / SB3 API conformance, determinism, info dict and observation bounds."""

from __future__ import annotations

import contextlib
import io
import itertools
import json
import math
import os
import subprocess
import sys
import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env as gym_check_env
from stable_baselines3.common.env_checker import check_env as sb3_check_env

import ddmr_env
from ddmr_env import _core
from conftest import (
    ACTION_MODES,
    GAIN_SOURCES,
    INFO_KEYS,
    INNER_CONTROLLERS,
    REWARD_TERM_ORDER,
    ROOT,
    assert_bitwise_equal,
    assert_rollouts_equal,
    make,
    rollout,
)

ALL_CONFIGS = list(itertools.product(ACTION_MODES, INNER_CONTROLLERS, GAIN_SOURCES))


# --- checkers ------------------------------------------------------------------------


@pytest.mark.parametrize("action_mode,inner_controller,gain_source", ALL_CONFIGS)
def test_env_checkers_pass(action_mode, inner_controller, gain_source):
    env = make(action_mode=action_mode, inner_controller=inner_controller, gain_source=gain_source)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        gym_check_env(env.unwrapped)
        sb3_check_env(env, warn=True)
    msgs = [str(w.message) for w in caught]
    assert not msgs, f"env checkers warned: {msgs}"
    env.close()


def test_make_in_fresh_subprocess_without_import():
    code = (
        "import sys, gymnasium as gym\n"
        "assert 'ddmr_env' not in sys.modules\n"
        "env = gym.make('ddmr_env:DDMRFault-v0')\n"
        "obs, info = env.reset(seed=0)\n"
        "obs, r, te, tr, info = env.step(env.action_space.sample())\n"
        "assert env.observation_space.contains(obs)\n"
        "print('OK', env.spec.id, env.spec.max_episode_steps)\n"
    )
    proc = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.split() == ["OK", "DDMRFault-v0", "400"], proc.stdout


def test_registered_after_import():
    assert "DDMRFault-v0" in gym.registry
    spec = gym.spec("DDMRFault-v0")
    assert spec.max_episode_steps == 400
    env = gym.make("DDMRFault-v0")
    assert isinstance(env.unwrapped, ddmr_env.DDMRFaultEnv)


# --- spaces --------------------------------------------------------------------------


@pytest.mark.parametrize("action_mode,dim", [("gains", 3), ("torques", 2)])
def test_spaces_and_observation_names(action_mode, dim):
    env = make(action_mode=action_mode)
    assert env.action_space == gym.spaces.Box(-1.0, 1.0, (dim,), np.float32)
    obs_space = env.observation_space
    assert isinstance(obs_space, gym.spaces.Box) and obs_space.dtype == np.float32
    names = env.unwrapped.observation_names
    assert len(names) == obs_space.shape[0] and len(set(names)) == len(names)
    for n in ("x_e", "y_e", "sin_theta_e", "cos_theta_e", "v", "w", "v_r", "w_r", "e_v", "e_w"):
        assert n in names
    obs, _ = env.reset(seed=1)
    assert obs.dtype == np.float32 and obs.shape == obs_space.shape
    if action_mode == "gains":
        assert {"gain_x", "gain_y", "gain_theta"} <= set(names)
    else:
        assert {"tau_cmd_R", "tau_cmd_L"} <= set(names)


# --- determinism ---------------------------------------------------------------------


@pytest.mark.parametrize(
    "kwargs",
    [
        dict(),  # gains / asmc / agent, scenario random (noise, torque limit, fault)
        dict(action_mode="torques"),
        dict(gain_source="nn_tuner", inner_controller="pid"),
        dict(scenario="ood", inner_controller="smc"),
    ],
    ids=["gains-asmc-agent", "torques", "nn_tuner-pid", "ood-smc"],
)
def test_same_seed_same_actions_bitwise_identical(kwargs):
    env_a, env_b = make(**kwargs), make(**kwargs)
    actions = np.random.default_rng(123).uniform(-1.2, 1.2, (400, env_a.action_space.shape[0]))
    actions = actions.astype(np.float32)
    ra = rollout(env_a, 7, actions)
    rb = rollout(env_b, 7, actions)
    assert len(ra) > 10
    assert_rollouts_equal(ra, rb)
    assert env_a.unwrapped.scenario == env_b.unwrapped.scenario
    # the same env, reset again with the same seed, repeats itself too
    rc = rollout(env_a, 7, actions)
    assert_rollouts_equal(ra, rc)
    assert_bitwise_equal(env_a.unwrapped.metrics(), env_b.unwrapped.metrics())


def test_different_seeds_different_draws():
    env = make(scenario="random")
    draws = []
    for seed in range(6):
        obs, info = env.reset(seed=seed)
        draws.append((obs.copy(), info, env.unwrapped.scenario))
    params = {(d[1]["params"]["m0"], d[1]["params"]["I0"]) for d in draws}
    assert len(params) == len(draws), f"m0/I0 repeated across seeds: {params}"
    scen_json = {d[2].to_json() for d in draws}
    assert len(scen_json) == len(draws)
    assert len({d[0].tobytes() for d in draws}) == len(draws)
    for _, info, sc in draws:
        assert 17.51 <= info["params"]["m0"] <= 37.51
        assert 0.57 <= info["params"]["I0"] <= 4.57
        assert sc.torque_limit == 10.0


def test_reset_without_seed_continues_the_rng():
    """After reset(seed=s), an unseeded reset draws a new scenario (np_random advances)."""
    env = make()
    env.reset(seed=3)
    s1 = env.unwrapped.scenario
    env.reset()
    s2 = env.unwrapped.scenario
    assert s1 != s2
    env.reset(seed=3)
    assert env.unwrapped.scenario == s1


# --- info and reward -----------------------------------------------------------------


def _check_info(info, dim_action_mode):
    missing = [k for k in INFO_KEYS if k not in info]
    assert not missing, f"info lacks {missing}"
    assert isinstance(info["t"], float)
    for k, n in (("pose", 3), ("ref_pose", 3), ("errors", 3), ("velocity", 2), ("gains", 3), ("torques", 2)):
        assert len(info[k]) == n, f"info[{k!r}] = {info[k]!r}"
        assert all(isinstance(x, float) for x in info[k]), f"info[{k!r}] = {info[k]!r}"
    f = info["fault"]
    for k in ("kind", "k_R", "k_L", "active"):
        assert k in f, f"info['fault'] lacks {k!r}: {f}"
    assert isinstance(f["active"], bool)
    assert f["kind"] is None or isinstance(f["kind"], str)
    assert set(info["params"]) >= {"m0", "I0"}
    assert set(info["reward_terms"]) == set(REWARD_TERM_ORDER)
    assert isinstance(info["diverged"], bool)


@pytest.mark.parametrize(
    "kwargs",
    [dict(), dict(action_mode="torques"), dict(gain_source="nn_tuner", scenario="paper")],
    ids=["gains", "torques", "nn_tuner-paper"],
)
def test_info_keys_every_step_and_reward_terms_sum(kwargs):
    env = make(**kwargs)
    rng = np.random.default_rng(0)
    obs, info = env.reset(seed=11)
    _check_info(info, kwargs.get("action_mode", "gains"))
    assert info["t"] == 0.0
    steps = 0
    t_prev = 0.0
    while True:
        obs, reward, term, trunc, info = env.step(rng.uniform(-1, 1, env.action_space.shape))
        steps += 1
        _check_info(info, kwargs.get("action_mode", "gains"))
        assert info["t"] > t_prev
        t_prev = info["t"]
        terms = info["reward_terms"]
        total = terms["position"]
        for k in REWARD_TERM_ORDER[1:]:
            total = total + terms[k]
        assert isinstance(reward, float)
        assert total == reward, f"step {steps}: terms {terms} sum to {total!r}, reward {reward!r}"
        assert math.isclose(sum(terms.values()), reward, rel_tol=1e-12, abs_tol=1e-12)
        assert terms["divergence"] == 0.0 or info["diverged"]
        if term or trunc:
            break
    if term:
        assert info["diverged"] and info["reward_terms"]["divergence"] < 0.0
    else:
        assert steps == 400 and trunc
    if kwargs.get("action_mode", "gains") == "gains":
        # the paper's loop under random gains stays within the bound: full episode
        assert steps == 400 and trunc and not term


def test_fixed_gains_info_and_nominal_gain_action():
    """gain_source='fixed' reports K0 = (2, 150, 5); in gains/agent mode a = 0 is K0."""
    env = make(gain_source="fixed", scenario="paper")
    env.reset(seed=0)
    _, _, _, _, info = env.step(np.array([0.9, -0.9, 0.5], np.float32))
    assert info["gains"] == (2.0, 150.0, 5.0)
    assert info["reward_terms"]["smoothness"] == 0.0
    env = make(scenario="paper")
    env.reset(seed=0)
    _, _, _, _, info = env.step(np.zeros(3, np.float32))
    assert info["gains"] == (2.0, 150.0, 5.0)
    _, _, _, _, info = env.step(np.ones(3, np.float32))
    assert np.allclose(info["gains"], (20.0, 1500.0, 50.0), rtol=1e-12)
    _, _, _, _, info = env.step(-np.ones(3, np.float32))
    assert np.allclose(info["gains"], (0.2, 15.0, 0.5), rtol=1e-12)


@pytest.mark.parametrize("action_mode", ACTION_MODES)
def test_out_of_box_actions_are_clipped(action_mode):
    env_a, env_b = make(action_mode=action_mode), make(action_mode=action_mode)
    dim = env_a.action_space.shape[0]
    rng = np.random.default_rng(5)
    env_a.reset(seed=2)
    env_b.reset(seed=2)
    for _ in range(20):
        big = rng.uniform(-5, 5, dim)
        out_a = env_a.step(big)
        out_b = env_b.step(np.clip(big, -1, 1))
        assert_rollouts_equal([out_a], [out_b])


def test_reset_initial_state_option():
    env = make(scenario="paper")
    _, info = env.reset(seed=0, options={"initial_state": {"x": 0.3, "theta": 0.2, "v": 0.1}})
    assert info["pose"] == (0.3, 0.0, 0.2)
    assert info["velocity"] == (0.1, 0.0)
    sc = env.unwrapped.scenario
    assert sc.initial_state["x"] == 0.3 and sc.initial_state["theta"] == 0.2
    # the override is per reset: the next plain reset starts from the scenario again
    _, info = env.reset(seed=0)
    assert info["pose"] == (0.0, 0.0, 0.0) and info["velocity"] == (0.0, 0.0)


def test_reset_scenario_option_is_per_episode():
    env = make(scenario="paper")
    env.reset(seed=0, options={"scenario": {"fault": None}})
    assert env.unwrapped.scenario.fault is None
    _, info = env.reset(seed=0, options={"scenario": "nominal"})
    assert info["fault"]["kind"] is None
    _, info = env.reset(seed=0)
    assert info["fault"]["kind"] == "kinematic_loe"
    assert env.unwrapped.scenario == ddmr_env.Scenario.preset("paper")


def test_paper_fault_becomes_active_at_onset():
    env = make(scenario="paper", gain_source="fixed")
    env.reset(seed=0)
    seen = []
    for _ in range(400):
        _, _, term, trunc, info = env.step(np.zeros(3, np.float32))
        seen.append((info["t"], info["fault"]["active"]))
        if term or trunc:
            break
    f = info["fault"]
    assert f["kind"] == "kinematic_loe" and f["k_R"] == 0.5 and f["k_L"] == 0.5
    assert all(not a for t, a in seen if t < 6.0 - 1e-9)
    assert all(a for t, a in seen if t > 6.0 + 1e-9)


# --- observations --------------------------------------------------------------------


@pytest.mark.parametrize(
    "kwargs",
    [
        dict(),
        dict(action_mode="torques"),
        dict(scenario="ood", gain_source="agent"),
        dict(inner_controller="pid", scenario="random"),
    ],
    ids=["gains-random", "torques-random", "gains-ood", "pid-random"],
)
def test_observation_finite_and_in_space_random_actions(kwargs):
    env = make(**kwargs)
    space = env.observation_space
    for seed in (0, 1):
        obs, _ = env.reset(seed=seed)
        assert np.all(np.isfinite(obs)) and space.contains(obs)
        env.action_space.seed(seed)
        while True:
            obs, r, term, trunc, info = env.step(env.action_space.sample())
            assert np.all(np.isfinite(obs)), f"non-finite obs {obs} at t={info['t']}"
            assert space.contains(obs), f"obs {obs} outside the space at t={info['t']}"
            assert math.isfinite(r)
            if term or trunc:
                break


def test_diverging_configuration_terminates_with_finite_obs():
    """Constant full torque in torques mode on the paper scenario drives the robot
    away from the reference: terminated, diverged, obs finite and in the space,
    and the terminal reward charges the remaining steps."""
    env = make(action_mode="torques", scenario="paper")
    space = env.observation_space
    obs, _ = env.reset(seed=0)
    steps, ret = 0, 0.0
    while True:
        obs, r, term, trunc, info = env.step(np.ones(2, np.float32))
        steps += 1
        ret += r
        assert np.all(np.isfinite(obs)) and space.contains(obs)
        assert math.isfinite(r)
        if term or trunc:
            break
    assert term and not trunc, f"expected divergence, got truncation after {steps} steps"
    assert info["diverged"] is True
    assert steps < 400
    remaining = 400 - steps
    assert info["reward_terms"]["divergence"] == pytest.approx(-remaining * (5.0**2 + 2 * 0.1))
    m = env.unwrapped.metrics()
    assert m["diverged"] is True
    # diverging never pays: worse than the worst non-divergent per-step cost bound
    assert ret < -remaining * 25.0


def test_step_before_reset_raises():
    env = ddmr_env.DDMRFaultEnv()
    with pytest.raises(Exception):
        env.step(np.zeros(3, np.float32))


def test_non_finite_state_terminates_cleanly():
    """A state so large that one RK4 step overflows: the step is discarded, the episode
    terminates as diverged, obs and reward stay finite (nothing silently NaN). Validated
    input cannot get there (every number is bounded), so the state is planted through
    the pickled state: w = 1e300 rad/s."""
    env = make(action_mode="torques", scenario="paper")
    obs0, _ = env.reset(seed=0)
    state = json.loads(env.unwrapped.core.get_state())
    state["env"]["sim"]["run"]["state"][4] = 1e300
    env.unwrapped._sim = _core.Sim.from_state(json.dumps(state))
    obs, r, term, trunc, info = env.step(np.ones(2, np.float32))
    assert term and not trunc and info["diverged"] is True
    assert np.all(np.isfinite(obs)) and env.observation_space.contains(obs)
    assert math.isfinite(r)
    assert all(math.isfinite(x) for x in info["pose"] + info["velocity"])
    assert all(math.isfinite(x) for x in env.unwrapped.core.state())
    assert info["reward_terms"]["divergence"] == pytest.approx(-399 * (5.0**2 + 2 * 0.1))
    m = env.unwrapped.metrics()
    assert m["diverged"] is True and math.isfinite(m["return"])


def test_gymnasium_checker_with_rgb_array_render():
    env = make(render_mode="rgb_array", action_mode="torques")
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        gym_check_env(env.unwrapped)
    assert not [str(w.message) for w in caught]


_DIGEST_CODE = r"""
import hashlib, struct, sys
import numpy as np, gymnasium as gym
env = gym.make("ddmr_env:DDMRFault-v0", gain_source=sys.argv[1])
h = hashlib.sha256()
obs, info = env.reset(seed=2024)
h.update(obs.tobytes())
rng = np.random.default_rng(1)
for _ in range(400):
    obs, r, te, tr, info = env.step(rng.uniform(-1, 1, 3))
    h.update(obs.tobytes()); h.update(struct.pack("<d", r)); h.update(bytes([te, tr]))
    h.update(struct.pack("<3d", *info["pose"]))
    if te or tr:
        break
print(h.hexdigest())
"""


@pytest.mark.parametrize("gain_source", ["agent", "nn_tuner"])
def test_rollout_identical_across_processes(gain_source):
    """Bitwise determinism does not depend on the process (hash seeds, threads, ...)."""
    outs = set()
    for hashseed in ("0", "12345"):
        proc = subprocess.run(
            [sys.executable, "-c", _DIGEST_CODE, gain_source],
            cwd=ROOT,
            capture_output=True,
            text=True,
            timeout=120,
            env={**os.environ, "PYTHONHASHSEED": hashseed},
        )
        assert proc.returncode == 0, proc.stderr
        outs.add(proc.stdout.strip())
    # ... and equals the same rollout in this process
    ns = {}
    buf = io.StringIO()
    old_argv = sys.argv
    try:
        sys.argv = ["-c", gain_source]
        with contextlib.redirect_stdout(buf):
            exec(_DIGEST_CODE, ns)
    finally:
        sys.argv = old_argv
    outs.add(buf.getvalue().strip())
    assert len(outs) == 1, outs


def test_seed_sets_nn_tuner_initial_weights():
    """On the fixed paper scenario only the NN tuner depends on the seed."""

    def gains_trace(seed):
        env = make(scenario="paper", gain_source="nn_tuner")
        env.reset(seed=seed)
        return [env.step(np.zeros(3, np.float32))[4]["gains"] for _ in range(100)]

    a, b, a2 = gains_trace(0), gains_trace(1), gains_trace(0)
    assert a == a2
    assert a != b
