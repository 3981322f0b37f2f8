"""The paper's claims under each reading (docs/model.md §12), the velocity-feedback
switch, the torque-fault preset and suite, and why the PID diverges under a torque LOE.

The claims table is pinned: a change to the physics that flips a claim fails here."""

import json
import math

import gymnasium as gym
import numpy as np
import pytest

import ddmr_env  # noqa: F401
from ddmr_env import Scenario, _core, claims, load_suite

from conftest import assert_bitwise_equal

# Which claim holds (True), fails (False) or does not apply (None) in each cell, as
# measured when the switch was added (the margins are in runs/paper/claims.md).
PINNED = {
    ("kinematic_loe", "nn_tuner"): dict(
        rmse_x_order=True,
        rmse_x_margins=False,
        rmse_y_best=True,
        asmc_smoothest=False,
        velocity_rises=True,
        gains_change_little=True,
        pid_settles_later=True,
    ),
    ("kinematic_loe", "fixed"): dict(
        rmse_x_order=True,
        rmse_x_margins=False,
        rmse_y_best=False,
        asmc_smoothest=False,
        velocity_rises=True,
        gains_change_little=None,
        pid_settles_later=True,
    ),
    ("wheel_feedback", "nn_tuner"): dict(
        rmse_x_order=True,
        rmse_x_margins=False,
        rmse_y_best=True,
        asmc_smoothest=False,
        velocity_rises=True,
        gains_change_little=True,
        pid_settles_later=True,
    ),
    ("wheel_feedback", "fixed"): dict(
        rmse_x_order=True,
        rmse_x_margins=False,
        rmse_y_best=True,
        asmc_smoothest=False,
        velocity_rises=True,
        gains_change_little=None,
        pid_settles_later=True,
    ),
    ("torque_loe", "nn_tuner"): dict(
        rmse_x_order=True,
        rmse_x_margins=False,
        rmse_y_best=True,
        asmc_smoothest=False,
        velocity_rises=False,
        gains_change_little=False,
        pid_settles_later=True,
    ),
    ("torque_loe", "fixed"): dict(
        rmse_x_order=True,
        rmse_x_margins=False,
        rmse_y_best=True,
        asmc_smoothest=False,
        velocity_rises=False,
        gains_change_little=None,
        pid_settles_later=True,
    ),
}


@pytest.fixture(scope="module")
def cells():
    return {(c.reading, c.gain_source): c for c in claims.evaluate_claims(seed=0)}


def test_claims_table_is_pinned(cells):
    got = {k: {n: v.holds for n, v in c.verdicts.items()} for k, c in cells.items()}
    diff = {(k, n): (got[k][n], want) for k, row in PINNED.items() for n, want in row.items() if got[k][n] != want}
    assert set(got) == set(PINNED) and not diff, f"claims flipped (got, pinned): {diff}"
    for c in cells.values():
        for v in c.verdicts.values():
            assert v.holds is None or (v.margin > 0) == v.holds, (c.reading, c.gain_source, v)


def test_kinematic_fault_reading_reproduces_table3_magnitudes_with_tiny_margins(cells):
    """Today's reading: Table 3's magnitudes (0.3-0.4 m on x), but the three loops differ by
    less than 3 mm because none of them sees the fault (the paper: 56 and 79 mm)."""
    for g in claims.GAIN_SOURCES:
        r = cells[("kinematic_loe", g)].runs
        for c in claims.CONTROLLERS:
            assert 0.3 < r[c].metrics["rmse_x"] < 0.45 and 0.2 < r[c].metrics["rmse_y"] < 0.3
        assert 0 < r["pid"].metrics["rmse_x"] - r["asmc"].metrics["rmse_x"] < 3e-3


def test_wheel_feedback_lets_the_sliding_mode_loops_compensate_the_fault(cells):
    """Fed the faulty wheels' velocities, ASMC and SMC drive v_k = k v to the command:
    the dynamic model's v doubles under k = 0.5, the RMSE falls two orders of magnitude,
    and the PID (which does not use the wheel speeds) is unchanged bitwise."""
    wf, kin = cells[("wheel_feedback", "fixed")], cells[("kinematic_loe", "fixed")]
    for c in ("asmc", "smc"):
        late = wf.runs[c].t >= claims.FAULT_ONSET + 1.0
        ratio = np.mean(wf.runs[c].v[late]) / np.mean(wf.nominal[c].v[late])
        assert abs(ratio - 2.0) < 0.01, (c, ratio)
        assert wf.runs[c].metrics["rmse_x"] < 0.02 * kin.runs[c].metrics["rmse_x"]
    assert_bitwise_equal(wf.runs["pid"].metrics, kin.runs["pid"].metrics)
    np.testing.assert_array_equal(wf.runs["pid"].v, kin.runs["pid"].v)
    # the adaptive loop beats the frozen one once it sees the fault
    assert wf.runs["asmc"].metrics["post_fault_rmse"] < wf.runs["smc"].metrics["post_fault_rmse"]


def _episode(**kw):
    env = gym.make("DDMRFault-v0", gain_source="fixed", **kw)
    obs, _ = env.reset(seed=3)
    out = [obs]
    while True:
        obs, r, term, trunc, _ = env.step(np.zeros(3, np.float32))
        out.append(np.append(obs, r))
        if term or trunc:
            break
    m = env.unwrapped.metrics()
    env.close()
    return out, m


@pytest.mark.parametrize("controller", ["asmc", "smc", "pid"])
def test_velocity_feedback_switch_changes_nothing_without_a_kinematic_fault(controller):
    """No kinematic LOE: the wheels' velocities are the dynamic model's, bitwise; and the
    explicit default equals the default."""
    for scenario in ("nominal", "paper_torque_loe", "random"):
        base = _episode(scenario=scenario, inner_controller=controller)
        for fb in ("wheels", "dynamic"):
            got = _episode(scenario=scenario, inner_controller=controller, core_config={"velocity_feedback": fb})
            assert_bitwise_equal(got[1], base[1], f"{scenario} {fb} metrics")
            assert_bitwise_equal(got[0], base[0], f"{scenario} {fb} observations")


def test_velocity_feedback_default_and_bad_value():
    assert json.loads(_core.default_config_json())["velocity_feedback"] == "dynamic"
    with pytest.raises(ValueError, match="velocity_feedback"):
        gym.make("DDMRFault-v0", core_config={"velocity_feedback": "encoders"})


def test_paper_torque_loe_preset_and_torque_suite():
    p, t = Scenario.preset("paper"), Scenario.preset("paper_torque_loe")
    assert t.fault["kind"] == "torque_loe"
    assert {k: t.fault[k] for k in ("k_R", "k_L", "onset")} == {k: p.fault[k] for k in ("k_R", "k_L", "onset")}
    assert t.replace(fault=p.fault) == p
    suite = load_suite("torque")
    assert len(suite) == 100 and len({e["seed"] for e in suite}) == 100
    test_seeds = {e["seed"] for e in load_suite("test")}
    assert not test_seeds & {e["seed"] for e in suite}
    for e in suite:
        f = e["scenario"]["fault"]
        assert f["kind"] == "torque_loe" and 0.2 <= f["k_R"] <= 0.9 and 0.2 <= f["k_L"] <= 0.9
        assert 2.0 <= f["onset"] <= 14.0
        assert e["scenario"] == json.loads(_core.sample_scenario_json("torque", e["seed"]))
    env = gym.make("DDMRFault-v0", scenario="torque")
    for s in range(5):
        env.reset(seed=s)
        assert env.unwrapped.scenario.fault["kind"] == "torque_loe"


# --- why the PID diverges ----------------------------------------------------------------
@pytest.fixture(scope="module")
def facts():
    return claims.pid_divergence_facts(seed=0)


def test_the_pid_loop_alone_is_stable_for_any_torque_effectiveness(facts):
    for k in (1.0, 0.5, 0.2, 0.05):
        assert np.all(claims.inner_loop_poles(k).real < 0), k


def test_the_heading_loop_with_k0_is_linearly_unstable_and_worse_with_the_fault(facts):
    g = facts["growth"]
    for k in (1.0, 0.5, 0.2):
        assert all(e.real > 0.5 for e in g[("k0", k)]), (k, g[("k0", k)])
    assert g[("k0", 0.5)][0].real > 2 * g[("k0", 1.0)][0].real
    # with the tuned PID gains it is stable without the fault over the whole path's v_r
    assert all(e.real < -0.5 for e in g[("tuned", 1.0)])


def test_heading_cascade_matrix_reduces_to_the_ideal_outer_loop():
    """With an infinitely fast inner loop (w = w_c) the heading loop is
    s² + v_r Kθ s + v_r² Ky: check the linearisation against that limit by making the
    PID very stiff."""
    pid, (r, l, i0) = claims.table_constants()
    stiff = (2000.0, 0.0, 0.0, 1.0)
    a = claims.heading_cascade_matrix(1.0, (2.0, 150.0, 5.0), 1.0, stiff, (r, l, i0))
    e = np.linalg.eigvals(a)  # besides the pair: ∫e_w at 0 (Ki = 0), x_f at −N, w at ≈ −stiffness
    for w in np.roots([1.0, 5.0, 150.0]):
        assert min(abs(z - w) for z in e) < 0.1, (e, w)


def test_the_pid_limit_cycles_without_fault_and_spins_out_under_the_torque_loe(facts):
    sim = facts["sim"]
    assert sim[("nominal", "pid")]["max_theta_e_2_6"] > 0.3
    assert sim[("nominal", "asmc")]["max_theta_e_2_6"] < 0.01
    assert sim[("nominal", "smc")]["max_theta_e_2_6"] < 0.01
    assert not any(sim[("nominal", c)]["diverged"] for c in claims.CONTROLLERS)
    assert 1.5 < facts["limit_cycle_hz"] < 4.0  # near the linear prediction's 13-17 rad/s
    k0 = sim[("paper_torque_loe", "k0")]
    assert k0["diverged"] and claims.FAULT_ONSET < k0["end"] < 20.0
    assert k0["max_theta_e_6_10"] > 2.0
    tuned = sim[("paper_torque_loe", "tuned")]
    assert not tuned["diverged"] and tuned["rmse_x"] < 0.05


def test_sliding_mode_loops_do_not_diverge_under_the_torque_loe_preset(cells):
    r = cells[("torque_loe", "fixed")].runs
    assert not r["asmc"].diverged and not r["smc"].diverged
    assert r["pid"].diverged
    assert r["asmc"].metrics["post_fault_rmse"] < r["smc"].metrics["post_fault_rmse"]
    assert math.isfinite(r["asmc"].metrics["chattering"])
