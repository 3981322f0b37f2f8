"""The optional observation parts: ``obs_history`` diagnostic frames, the privileged
``observe_fault`` channel, and the ``broad`` training sampler (docs/env.md
"Observations", "Scenarios")."""

from __future__ import annotations

import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import ddmr_env
from ddmr_env import DDMRFaultVectorEnv, Scenario
from conftest import make


@pytest.mark.parametrize("mode,base", [("gains", 20), ("torques", 19)])
@pytest.mark.parametrize("hist,fault", [(0, False), (3, False), (2, True)])
def test_observation_layout_and_checker(mode, base, hist, fault):
    env = make(action_mode=mode, obs_history=hist, observe_fault=fault, scenario="broad")
    n = base + 9 * hist + (3 if fault else 0)
    assert env.observation_space.shape == (n,)
    names = env.unwrapped.observation_names
    assert len(names) == n and len(set(names)) == n
    if hist:
        assert names[base] == "x_e_t-0" and names[base + 9 * hist - 1] == f"odom_residual_w_t-{hist - 1}"
    if fault:
        assert names[-3:] == ["fault_k_R", "fault_k_L", "fault_active"]
    check_env(env.unwrapped, skip_render_check=True)


def test_vector_env_with_history_equals_single_envs():
    kw = dict(obs_history=4, observe_fault=True, scenario="broad")
    v = DDMRFaultVectorEnv(3, **kw)
    singles = [make(**kw) for _ in range(3)]
    vo, _ = v.reset(seed=5)
    so = [s.reset(seed=5 + i)[0] for i, s in enumerate(singles)]
    np.testing.assert_array_equal(vo, np.stack(so))
    rng = np.random.default_rng(1)
    for _ in range(60):
        a = rng.uniform(-1, 1, (3, 3)).astype(np.float32)
        vo, vr, *_ = v.step(a)
        outs = [s.step(a[i]) for i, s in enumerate(singles)]
        np.testing.assert_array_equal(vo, np.stack([o[0] for o in outs]))
        np.testing.assert_array_equal(vr, np.array([o[1] for o in outs]))


def test_torques_mode_observes_commanded_not_applied_torques():
    # A halved torque must not show in the observation: only the commanded torques do.
    fault = {"kind": "torque_loe", "onset": 0.0, "k_R": 0.5, "k_L": 0.5}
    obs = []
    for sc in ({"fault": None, "disturbance": None}, {"fault": fault, "disturbance": None}):
        env = make(action_mode="torques", scenario=sc)
        env.reset(seed=0)
        o, *_ = env.step(np.array([0.3, -0.2], np.float32))
        names = env.unwrapped.observation_names
        obs.append(o[[names.index("tau_cmd_R"), names.index("tau_cmd_L")]])
    np.testing.assert_allclose(obs[0], [0.3, -0.2], rtol=1e-6)
    np.testing.assert_array_equal(obs[0], obs[1])


def test_privileged_channel_tracks_the_paper_fault():
    env = make(observe_fault=True, scenario="paper", gain_source="tuned")
    obs, _ = env.reset(seed=0)
    assert list(obs[-3:]) == [0.5, 0.5, 0.0]
    for _ in range(130):  # 6.5 s: past the onset at 6 s
        obs, *_ = env.step(np.zeros(3, np.float32))
    assert list(obs[-3:]) == [0.5, 0.5, 1.0]


@pytest.mark.parametrize(
    "kwargs,must_mention",
    [
        (dict(obs_history=-1), ["obs_history"]),
        (dict(obs_history=1.5), ["obs_history"]),
        (dict(obs_history=True), ["obs_history"]),
        (dict(obs_history=17), ["obs_history", "16"]),
        (dict(observe_fault="yes"), ["observe_fault"]),
        (dict(scenario="broader"), ["broader", "broad"]),
    ],
    ids=repr,
)
def test_bad_observation_arguments(kwargs, must_mention):
    with pytest.raises(ValueError) as exc:
        make(**kwargs)
    for word in must_mention:
        assert word in str(exc.value), (kwargs, str(exc.value))


def test_broad_sampler_has_every_fault_kind_and_leaves_test_alone():
    kinds = {(Scenario.sample("broad", s).fault or {}).get("kind") for s in range(60)}
    assert kinds == {None, "kinematic_loe", "torque_loe", "stuck", "bias"}
    # The frozen suites are data: the new sampler cannot change them.
    t = ddmr_env.load_suite("test")
    assert {(e["scenario"]["fault"] or {}).get("kind") for e in t} == {None, "kinematic_loe", "torque_loe"}
