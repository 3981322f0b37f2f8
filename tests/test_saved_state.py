"""Saved states (pickling, ``get_state``) of ``_core.Sim`` and ``_core.Batch`` carry a
format version (``src/state.rs``, docs/env.md "Errors"): format 2 is written; a state
without the field (format 1, saved before it existed) is read as before; a format this
version does not know is refused with a ValueError naming the format found and the one
expected; the round trip still continues bitwise."""

from __future__ import annotations

import json
import pickle

import numpy as np
import pytest

import ddmr_env
from ddmr_env import _core

FORMAT = 2


def stepped_sim(steps=40):
    sim = _core.Sim("{}", "random")
    sim.reset(3)
    for _ in range(steps):
        sim.step(np.array([0.2, -0.1, 0.3]))
    return sim


def stepped_batch(n=3, steps=20):
    b = _core.Batch("{}", "ood", n, "next_step", None, 1)
    d, a, w = b.observation_dim, b.action_dim, _core.INFO_WIDTH
    obs, info = np.zeros((n, d), np.float32), np.zeros((n, w))
    b.reset_all(np.arange(n, dtype=np.uint64) + 10, obs, info)
    bufs = _buffers(n, d, w)
    for _ in range(steps):
        b.step(np.full((n, a), 0.1), np.arange(n, dtype=np.uint64) + 50, obs, *bufs)
    return b


def _buffers(n, d, w):
    return (
        np.zeros(n),
        np.zeros(n, bool),
        np.zeros(n, bool),
        np.zeros(n, bool),
        np.zeros((n, d), np.float32),
        np.zeros((n, w)),
        np.zeros((n, w)),
    )


def batch_rollout(b, steps=15):
    """Observations and rewards of ``steps`` more steps, as arrays (bitwise comparable)."""
    n, d, a, w = b.num_envs, b.observation_dim, b.action_dim, _core.INFO_WIDTH
    obs = np.zeros((n, d), np.float32)
    out = []
    for _ in range(steps):
        bufs = _buffers(n, d, w)
        b.step(np.full((n, a), -0.2), np.arange(n, dtype=np.uint64) + 90, obs, *bufs)
        out.append((obs.copy(), bufs[0].copy()))
    return out


def sim_rollout(sim, steps=30):
    return [sim.step(np.array([0.0, 0.2, -0.1]))[:2] for _ in range(steps)]


def with_format(state: str, value) -> str:
    doc = json.loads(state)
    if value is None:
        del doc["format"]
    else:
        doc["format"] = value
    return json.dumps(doc)


def test_states_carry_format_2():
    assert json.loads(stepped_sim().get_state())["format"] == FORMAT
    assert json.loads(stepped_batch().get_state())["format"] == FORMAT


def test_the_round_trip_still_continues_bitwise():
    sim = stepped_sim()
    copy = _core.Sim.from_state(sim.get_state())
    assert copy.get_state() == sim.get_state()
    for (o1, r1), (o2, r2) in zip(sim_rollout(sim), sim_rollout(copy)):
        assert o1.tobytes() == o2.tobytes() and r1 == r2
    b = stepped_batch()
    restored = pickle.loads(pickle.dumps(b))
    assert restored.get_state() == b.get_state()
    for (o1, r1), (o2, r2) in zip(batch_rollout(b), batch_rollout(restored)):
        assert o1.tobytes() == o2.tobytes() and r1.tobytes() == r2.tobytes()


def test_an_unversioned_state_is_migrated_as_format_1():
    sim = stepped_sim()
    old = with_format(sim.get_state(), None)  # as every state saved before the field
    copy = _core.Sim.from_state(old)
    assert json.loads(copy.get_state())["format"] == FORMAT  # written in the new format
    for (o1, r1), (o2, r2) in zip(sim_rollout(stepped_sim()), sim_rollout(copy)):
        assert o1.tobytes() == o2.tobytes() and r1 == r2
    b = stepped_batch()
    assert _core.Batch.from_state(with_format(b.get_state(), None)).get_state() == b.get_state()


@pytest.mark.parametrize("kind", ["sim", "batch"])
def test_a_future_format_is_refused_naming_both_versions(kind):
    core = stepped_sim() if kind == "sim" else stepped_batch()
    cls = type(core)
    with pytest.raises(ValueError, match=r"state format 3 is newer than this version of ddmr reads \(format 2\)"):
        cls.from_state(with_format(core.get_state(), 3))
    with pytest.raises(ValueError, match=r"format 0 does not exist"):
        cls.from_state(with_format(core.get_state(), 0))
    with pytest.raises(ValueError, match=r"is not a format number"):
        cls.from_state(with_format(core.get_state(), "2"))


def test_an_old_layout_without_a_format_is_refused_naming_both_versions():
    """A batch as 0.2.0 pickled it (slots of {sim, steps, pending_reset, last}, no format)."""
    doc = json.loads(stepped_batch().get_state())
    del doc["format"]
    env = doc["slots"][0]["env"]
    doc["slots"] = [{"sim": env["sim"], "steps": 0, "pending_reset": False, "last": env["last"]}]
    with pytest.raises(ValueError, match=r"invalid saved state: batch: a state of format 1 .* format 2\)"):
        _core.Batch.from_state(json.dumps(doc))


def test_an_env_pickled_with_a_future_format_does_not_unpickle():
    env = ddmr_env.DDMRFaultEnv(scenario="paper")
    env.reset(seed=0)
    d = env.__getstate__()
    d["_sim"] = with_format(d["_sim"], 3)
    clone = ddmr_env.DDMRFaultEnv.__new__(ddmr_env.DDMRFaultEnv)
    with pytest.raises(ValueError, match="state format 3"):
        clone.__setstate__(d)
