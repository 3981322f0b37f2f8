"""The info declared once (src/info.rs, ``_core.INFO_SCHEMA``) and the typed values at
the Rust/Python seam: every form of the info is built from one row by the schema, the
episode's scenario is read once per episode, a reset takes its scenario, and states
cross as one JSON document (0.2's layout still restores)."""

from __future__ import annotations

import json

import numpy as np
import pytest

import ddmr_env
from ddmr_env import _core
from ddmr_env.scenario import Scenario


def flat_keys(d, prefix=""):
    out = []
    for k, v in d.items():
        if isinstance(v, dict):
            out += flat_keys(v, f"{prefix}{k}.")
        else:
            out.append(prefix + k)
    return out


def stepped_sim(steps=130, scenario="paper"):
    sim = _core.Sim(json.dumps({"gain_source": "fixed"}), scenario)
    sim.reset(7)
    for _ in range(steps):
        sim.step(np.zeros(3))
    return sim


def test_the_info_dict_has_the_schema_keys_in_order_and_widths():
    info = stepped_sim().info()
    assert flat_keys(info) == [k for k, _, _ in _core.INFO_SCHEMA]
    for key, width, ty in _core.INFO_SCHEMA:
        v = info
        for part in key.split("."):
            v = v[part]
        if width > 1:
            assert isinstance(v, tuple) and len(v) == width, key
        elif ty == "bool":
            assert isinstance(v, bool), key
    assert sum(w for _, w, _ in _core.INFO_SCHEMA) == _core.INFO_WIDTH == len(_core.INFO_NAMES)


def test_the_dict_is_the_row_read_by_the_schema():
    sim = stepped_sim()
    row = sim.info_row()
    assert row.shape == (_core.INFO_WIDTH,)
    assert _core.info_dict(row) == sim.info()
    assert _core.info_dicts(np.stack([row, row])) == [sim.info(), sim.info()]
    cols = {name: k for k, name in enumerate(_core.INFO_NAMES)}
    assert row[cols["pose[1]"]] == sim.info()["pose"][1]
    assert row[cols["fault.k_R"]] == 0.5 and row[cols["fault.onset"]] == 6.0
    assert _core.FAULT_KINDS[int(row[cols["fault.kind"]])] == "kinematic_loe"


def test_no_fault_reads_none():
    info = stepped_sim(3, "nominal").info()
    assert info["fault"] == {
        "kind": None,
        "k_R": 1.0,
        "k_L": 1.0,
        "onset": None,
        "active": False,
        "wheels": (False, False),
    }


def test_info_rows_of_the_wrong_width_raise():
    with pytest.raises(ValueError, match="info row"):
        _core.info_dict(np.zeros(_core.INFO_WIDTH - 1))
    with pytest.raises(ValueError, match="columns"):
        _core.info_dicts(np.zeros((2, _core.INFO_WIDTH + 1)))


def test_batched_info_matches_single_env_infos_on_a_sampler():
    """The vector env's arrays and the single envs' dicts, built from the same rows."""
    n = 5
    venv = ddmr_env.DDMRFaultVectorEnv(n, scenario="broad", num_threads=1)
    singles = [ddmr_env.DDMRFaultEnv(scenario="broad") for _ in range(n)]
    _, vinfo = venv.reset(seed=40)
    sinfos = [s.reset(seed=40 + i)[1] for i, s in enumerate(singles)]
    a = np.zeros((n, 3), np.float32)
    for _ in range(3):
        _, _, _, _, vinfo = venv.step(a)
        sinfos = [s.step(a[0])[4] for s in singles]
    for i, si in enumerate(sinfos):
        for key, width, _ in _core.INFO_SCHEMA:
            group, _, name = key.rpartition(".")
            got = (vinfo[group] if group else vinfo)[name][i]
            want = (si[group] if group else si)[name]
            if width > 1:
                assert tuple(got) == want, key
            else:
                assert got == want, key
    kinds = {si["fault"]["kind"] for si in sinfos}
    assert len(kinds) > 1, "the draw should mix fault kinds (or no fault)"


def test_the_scenario_is_read_once_per_episode():
    env = ddmr_env.DDMRFaultEnv(scenario="random")
    env.reset(seed=1)
    s1 = env.scenario
    assert env.scenario is s1
    assert s1 == Scenario.from_json(env.core.scenario_json())
    env.reset(seed=2)
    assert env.scenario is not s1 and env.scenario != s1


def test_a_reset_option_scenario_leaves_the_source_alone():
    env = ddmr_env.DDMRFaultEnv(scenario="paper")
    env.reset(seed=0, options={"scenario": "nominal"})
    assert env.scenario.fault is None
    env.reset(seed=0)
    assert env.scenario.fault is not None


def test_the_batch_evaluates_each_envs_reference():
    b = _core.Batch("{}", "random", 3)
    obs = np.zeros((3, b.observation_dim), np.float32)
    b.reset_all(np.array([5, 6, 7], np.uint64), obs)
    for i, seed in enumerate([5, 6, 7]):
        s = _core.Sim("{}", "random")
        s.reset(seed)
        for t in (0.0, 3.3, 11.0):
            assert b.reference_at(i, t) == s.reference_at(t)
    with pytest.raises(ValueError, match="out of range"):
        b.reference_at(3, 0.0)


def test_a_state_is_one_json_document_and_0_2_states_restore():
    sim = stepped_sim(40)
    state = json.loads(sim.get_state())
    assert set(state) == {"format", "env"} and isinstance(state["env"]["sim"], dict)
    assert isinstance(state["env"]["source"], dict), "a fixed scenario crosses as its object"
    # The 0.2 layout: the source as its spec string, the Sim as a JSON string.
    old = {
        "sim": json.dumps(state["env"]["sim"]),
        "source": json.dumps(state["env"]["source"]),
        "last": state["env"]["last"],
    }
    for saved in (sim.get_state(), json.dumps(old)):
        copy = _core.Sim.from_state(saved)
        assert copy.info() == sim.info()
        a = np.array([0.3, -0.1, 0.2])
        assert copy.step(a)[1] == stepped_sim(40).step(a)[1]
    sampler = _core.Sim("{}", "ood")
    assert json.loads(sampler.get_state())["env"]["source"] == "ood"
