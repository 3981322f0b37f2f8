"""Pickling / deepcopy continue the trajectory bitwise; rgb_array rendering."""

from __future__ import annotations

import copy
import pickle

import numpy as np
import pytest
from PIL import Image

from conftest import assert_rollouts_equal, make

SPLIT = 37


def _continue(env, actions):
    out = []
    for a in actions:
        obs, r, term, trunc, info = env.step(a)
        out.append((obs.copy(), r, term, trunc, info))
        if term or trunc:
            break
    return out


@pytest.mark.parametrize("how", ["pickle", "deepcopy", "pickle-unwrapped"])
@pytest.mark.parametrize(
    "kwargs",
    [
        dict(),  # gains/asmc/agent on "random": sensor noise, torque limit, fault
        dict(action_mode="torques", inner_controller="pid"),
        dict(gain_source="nn_tuner", inner_controller="smc"),
        dict(scenario="paper", gain_source="nn_tuner"),
    ],
    ids=["gains-random", "torques-pid", "nn_tuner-smc-random", "nn_tuner-paper"],
)
def test_restored_env_continues_bitwise(kwargs, how):
    env = make(**kwargs)
    dim = env.action_space.shape[0]
    actions = np.random.default_rng(42).uniform(-1, 1, (400, dim)).astype(np.float32)
    env.reset(seed=9)
    for a in actions[:SPLIT]:
        _, _, term, trunc, _ = env.step(a)
        assert not (term or trunc)
    if how == "pickle":
        clone = pickle.loads(pickle.dumps(env))
    elif how == "deepcopy":
        clone = copy.deepcopy(env)
    else:
        clone = pickle.loads(pickle.dumps(env.unwrapped))
    assert clone.unwrapped is not env.unwrapped
    assert clone.unwrapped.core is not env.unwrapped.core
    assert clone.unwrapped.core.time == env.unwrapped.core.time
    assert clone.unwrapped.core.state() == env.unwrapped.core.state()
    assert clone.unwrapped.scenario == env.unwrapped.scenario
    rest = actions[SPLIT:]
    ra = _continue(env, rest)
    rb = _continue(clone, rest)
    assert len(ra) > 1
    assert_rollouts_equal(ra, rb)
    if how != "pickle-unwrapped":
        # the TimeLimit's counter travels with the wrapper: both end on the same step
        assert ra[-1][3] == rb[-1][3]
    assert clone.unwrapped.metrics().keys() == env.unwrapped.metrics().keys()
    # and the np_random stream continues identically: the next unseeded reset agrees
    oa, ia = env.reset()
    ob, ib = clone.reset()
    assert oa.tobytes() == ob.tobytes()
    assert env.unwrapped.scenario == clone.unwrapped.scenario


def test_pickled_fresh_env_and_after_reset():
    env = make(scenario="paper")
    clone = pickle.loads(pickle.dumps(env.unwrapped))  # never reset
    a = env.reset(seed=1)[0]
    b = clone.reset(seed=1)[0]
    assert a.tobytes() == b.tobytes()


# --- rendering -----------------------------------------------------------------------


def test_rgb_array_frame_changes_as_robot_moves():
    env = make(render_mode="rgb_array", scenario="paper", gain_source="fixed")
    env.reset(seed=0)
    f0 = env.render()
    assert isinstance(f0, np.ndarray) and f0.dtype == np.uint8
    assert f0.ndim == 3 and f0.shape[2] == 3 and f0.shape[0] > 0 and f0.shape[1] > 0
    assert f0.std() > 0, "blank first frame"
    for _ in range(40):
        env.step(np.zeros(3, np.float32))
    f1 = env.render()
    assert f1.shape == f0.shape and f1.dtype == np.uint8
    changed = np.any(f0 != f1, axis=2).mean()
    assert changed > 0.001, f"only {changed:.4%} of the pixels changed after 2 s of motion"
    env.close()


def test_record_full_episode_and_write_png(tmp_path):
    env = make(render_mode="rgb_array", action_mode="gains")
    env.reset(seed=3)
    frames = [env.render()]
    n = 0
    while True:
        _, _, term, trunc, _ = env.step(np.zeros(3, np.float32))
        frames.append(env.render())
        n += 1
        if term or trunc:
            break
    assert n == 400 and trunc
    assert len(frames) == 401
    shape = frames[0].shape
    assert all(f.shape == shape and f.dtype == np.uint8 for f in frames)
    assert len({frames[i].tobytes() for i in range(0, 401, 50)}) > 1
    path = tmp_path / "frame.png"
    Image.fromarray(frames[200]).save(path)
    assert path.stat().st_size > 0
    back = np.asarray(Image.open(path).convert("RGB"))
    assert back.shape == shape and np.array_equal(back, frames[200])
    env.close()


def test_render_without_mode_returns_none():
    env = make()
    env.reset(seed=0)
    with pytest.warns(UserWarning):
        assert env.unwrapped.render() is None


def test_pickle_render_env():
    env = make(render_mode="rgb_array", scenario="paper")
    env.reset(seed=0)
    env.render()
    for _ in range(5):
        env.step(np.zeros(3, np.float32))
    clone = pickle.loads(pickle.dumps(env))
    a, b = env.render(), clone.render()
    assert a.shape == b.shape and np.array_equal(a, b)


def test_pickle_after_reset_scenario_override():
    env = make(scenario="paper", gain_source="nn_tuner")
    env.reset(seed=4, options={"scenario": {"fault": None, "torque_limit": 6.0}})
    zeros = np.zeros(3, np.float32)
    for _ in range(SPLIT):
        env.step(zeros)
    clone = pickle.loads(pickle.dumps(env))
    assert clone.unwrapped.scenario == env.unwrapped.scenario
    assert clone.unwrapped.scenario.fault is None
    assert_rollouts_equal(_continue(env, [zeros] * 400), _continue(clone, [zeros] * 400))
    # both fall back to the constructor's scenario on the next reset
    env.reset(seed=1)
    clone.reset(seed=1)
    assert env.unwrapped.scenario.fault is not None
    assert env.unwrapped.scenario == clone.unwrapped.scenario
