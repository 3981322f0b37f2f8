"""ddmr_env.Scenario: JSON round trip, presets, dict overrides, frozen."""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest

from ddmr_env import Scenario
from conftest import core_seed_for, make


def _scenarios():
    out = [Scenario.preset("paper"), Scenario.preset("nominal")]
    for seed in range(5):
        out.append(Scenario.sample("random", seed))
        out.append(Scenario.sample("ood", seed))
    return out


def test_json_round_trip():
    for sc in _scenarios():
        s = sc.to_json()
        back = Scenario.from_json(s)
        assert back == sc
        assert back.to_json() == s
        assert json.loads(s) == sc.to_dict()
        assert Scenario.from_dict(sc.to_dict()) == sc
        assert Scenario(**json.loads(s)) == sc


def test_paper_preset_contents():
    p = Scenario.preset("paper")
    assert p.reference["kind"] == "sinusoid"
    assert p.fault["kind"] == "kinematic_loe"
    assert p.fault["k_R"] == 0.5 and p.fault["k_L"] == 0.5 and p.fault["onset"] == 6.0
    assert p.disturbance is not None
    assert p.sensor_noise is None and p.torque_limit is None
    assert set(p.params) >= {"mc", "mw", "R", "L", "d", "Ic", "Im", "Iw"}
    assert p.initial_state == {"x": 0.0, "y": 0.0, "theta": 0.0, "v": 0.0, "w": 0.0}
    assert Scenario.preset("nominal") == p.replace(fault=None)


def test_preset_equals_env_scenario_after_reset():
    env = make(scenario="paper")
    env.reset(seed=123)
    assert env.unwrapped.scenario == Scenario.preset("paper")
    env = make(scenario="nominal")
    env.reset(seed=0)
    assert env.unwrapped.scenario == Scenario.preset("nominal")
    env = make(scenario=Scenario.preset("paper"))
    env.reset(seed=0)
    assert env.unwrapped.scenario == Scenario.preset("paper")


def test_dict_overrides_start_from_paper():
    paper = Scenario.preset("paper")
    env = make(scenario={"disturbance": None})
    env.reset(seed=0)
    sc = env.unwrapped.scenario
    assert sc.disturbance is None
    assert sc == paper.replace(disturbance=None)
    for f in ("reference", "params", "fault", "sensor_noise", "torque_limit", "initial_state"):
        assert getattr(sc, f) == getattr(paper, f), f
    # nested dicts merge into the paper's values
    env = make(scenario={"fault": {"onset": 3.0}, "torque_limit": 8.0})
    env.reset(seed=0)
    sc = env.unwrapped.scenario
    assert sc.fault == {**paper.fault, "onset": 3.0}
    assert sc.torque_limit == 8.0
    # a different kind replaces the reference whole
    circle = {"kind": "circle", "radius": 2.0, "speed": 1.0, "phase": 0.0}
    env = make(scenario={"reference": circle})
    env.reset(seed=0)
    assert env.unwrapped.scenario.reference == circle
    assert env.unwrapped.scenario.fault == paper.fault


def test_sample_matches_the_env_draw():
    env = make(scenario="random")
    for seed in (0, 1, 2):
        env.reset(seed=seed)
        assert env.unwrapped.scenario == Scenario.sample("random", core_seed_for(seed))


def test_frozen():
    sc = Scenario.preset("paper")
    with pytest.raises(dataclasses.FrozenInstanceError):
        sc.fault = None
    with pytest.raises(dataclasses.FrozenInstanceError):
        sc.torque_limit = 3.0
    with pytest.raises(dataclasses.FrozenInstanceError):
        del sc.reference
    assert sc == Scenario.preset("paper")
    # replace returns a new object and leaves the original alone
    other = sc.replace(torque_limit=3.0)
    assert other.torque_limit == 3.0 and sc.torque_limit is None


def test_to_dict_is_a_copy():
    sc = Scenario.preset("paper")
    d = sc.to_dict()
    d["fault"]["onset"] = 1.0
    d["params"]["mc"] = 99.0
    assert sc.fault["onset"] == 6.0 and sc.params["mc"] == 17.0


def test_scenario_validated_on_construction():
    d = Scenario.preset("paper").to_dict()
    d["params"]["mc"] = -3.0
    with pytest.raises(ValueError, match="mc"):
        Scenario.from_dict(d)
    d = Scenario.preset("paper").to_dict()
    d["fault"]["kind"] = "melted"
    with pytest.raises(ValueError, match="melted"):
        Scenario.from_dict(d)


def test_scenario_option_forms_agree():
    """A preset name, the Scenario and its dict give the same episode."""
    obs = []
    for spec in ("paper", Scenario.preset("paper"), {}, Scenario.preset("paper").to_dict()):
        env = make(scenario=spec, gain_source="fixed")
        env.reset(seed=0)
        for _ in range(10):
            o, *_ = env.step(np.zeros(3, np.float32))
        obs.append(o.tobytes())
    assert len(set(obs)) == 1
