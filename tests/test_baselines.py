"""The named baselines, ``fixed_gains``, the tuned-gains file, the new metrics
(saturation, score), the torque-rate reward term and the evaluation statistics
(docs/env.md "Baselines", "Score", "Evaluation and statistics")."""

from __future__ import annotations


import numpy as np
import pytest

import ddmr_env
from ddmr_env import _core, baselines
from ddmr_env.evaluation import paired
from conftest import make

K0 = (2.0, 150.0, 5.0)


# --- names and kwargs ----------------------------------------------------------------


@pytest.mark.parametrize("ctrl", ["asmc", "smc", "pid"])
def test_tuned_gains_file_has_every_controller_inside_the_search_box(ctrl):
    doc = baselines.load_tuned()
    assert doc["score_version"] == _core.SCORE["version"]
    for k in ("command", "suite", "trials_per_controller", "seed"):
        assert k in doc["provenance"], k
    g = baselines.tuned_gains(ctrl)
    for k, k0 in zip(g, K0):
        assert k0 / 10 - 1e-12 <= k <= 10 * k0 + 1e-12


@pytest.mark.parametrize("ctrl", ["asmc", "smc", "pid"])
def test_tuned_gains_reproduce_their_recorded_validation_score(ctrl):
    rec = baselines.load_tuned()["controllers"][ctrl]
    r = ddmr_env.evaluate("tuned", suite=rec.get("suite", "validation"), progress=False, inner_controller=ctrl)
    assert r["aggregate"]["score"]["mean"] == pytest.approx(rec["validation_score"], rel=1e-9)
    nn = ddmr_env.evaluate("nn_tuner_tuned", suite="validation", progress=False, inner_controller=ctrl)
    assert nn["aggregate"]["score"]["mean"] == pytest.approx(rec["nn_tuner_from_tuned_validation"]["score"], rel=1e-9)


@pytest.mark.parametrize("ctrl", ["asmc", "smc", "pid"])
def test_tuned_gains_are_no_worse_than_k0_on_validation(ctrl):
    # Measured now, not read from the file: a physics change that made K0 better than
    # the shipped gains would show here (and mean the baselines need re-tuning).
    tuned = ddmr_env.evaluate("tuned", suite="validation", progress=False, inner_controller=ctrl)
    k0 = ddmr_env.evaluate("fixed", suite="validation", progress=False, inner_controller=ctrl)
    assert tuned["aggregate"]["score"]["mean"] <= k0["aggregate"]["score"]["mean"] + 1e-12


def test_gain_source_tuned_runs_the_tuned_gains():
    env = make(gain_source="tuned", inner_controller="smc", scenario="random")
    obs, info = env.reset(seed=3)
    env.step(env.action_space.sample())
    _, _, _, _, info = env.step(env.action_space.sample())
    assert info["gains"] == pytest.approx(baselines.tuned_gains("smc"), rel=1e-12)


def test_fixed_gains_kwarg_equals_tuned_name():
    g = baselines.tuned_gains("asmc")
    a = ddmr_env.evaluate("fixed", suite="validation", progress=False, fixed_gains=g)
    b = ddmr_env.evaluate("tuned", suite="validation", progress=False)
    assert [e["score"] for e in a["episodes"]] == [e["score"] for e in b["episodes"]]


def test_nn_tuner_starts_from_fixed_gains_and_moves_them():
    g = (4.0, 30.0, 8.0)
    env = make(gain_source="nn_tuner", fixed_gains=g, scenario="paper")
    _, info = env.reset(seed=0)
    assert info["gains"] == pytest.approx(g)
    for _ in range(40):
        _, _, _, _, info = env.step(np.zeros(3, np.float32))
    assert info["gains"] != pytest.approx(g)


@pytest.mark.parametrize(
    "kwargs,must_mention",
    [
        (dict(gain_source="tuned", fixed_gains=(1, 2, 3)), ["fixed_gains", "tuned"]),
        (dict(gain_source="agent", fixed_gains=(1, 2, 3)), ["fixed_gains", "agent"]),
        (dict(gain_source="fixed", fixed_gains=(1, 2)), ["fixed_gains", "three"]),
        (dict(gain_source="fixed", fixed_gains="abc"), ["fixed_gains"]),
        (dict(gain_source="fixed", fixed_gains="123"), ["fixed_gains", "string"]),
        (dict(gain_source="fixed", fixed_gains=(1.0, -2.0, 3.0)), ["fixed_gains[1]", "-2"]),
        (dict(gain_source="fixed", fixed_gains=(1.0, float("nan"), 3.0)), ["fixed_gains"]),
        (dict(gain_source="tunned"), ["gain_source", "tunned", "nn_tuner_tuned"]),
        (dict(reward_weights={"w_rate": -1.0}), ["reward_weights.w_rate"]),
        (
            dict(scenario={"sensor_noise": {"filter": {"pose_hz": -5.0, "velocity_hz": 20.0}}}),
            ["sensor_noise.filter.pose_hz"],
        ),
        (dict(scenario={"sensor_noise": {"filter": {"pose_hz": 5.0}}}), ["velocity_hz"]),
    ],
    ids=lambda x: repr(x) if isinstance(x, dict) else None,
)
def test_bad_baseline_arguments(kwargs, must_mention):
    with pytest.raises(ValueError) as exc:
        make(**kwargs)
    msg = str(exc.value)
    for word in must_mention:
        assert word in msg, f"{kwargs}: {msg!r} does not mention {word!r}"


def test_evaluate_rejects_unknown_baseline_names():
    with pytest.raises(ValueError, match="tuned"):
        ddmr_env.evaluate("best", suite="paper", progress=False)


# --- metrics and reward ----------------------------------------------------------------


def test_score_is_the_documented_combination_of_metrics():
    r = ddmr_env.evaluate("tuned", suite="validation", progress=False)
    S = _core.SCORE
    for e in r["episodes"]:
        expect = (
            e["rmse_position"] / S["position"]
            + e["chattering"] / S["chattering"]
            + e["effort"] / e["duration"] / S["effort_rate"]
            + S["divergence"] * e["diverged"]
        )
        assert e["score"] == pytest.approx(expect, rel=1e-12)
        assert 0.0 <= e["saturation"] <= 1.0


def test_torque_rate_reward_term_is_part_of_the_sum_and_vanishes_with_zero_weight():
    env = make(scenario="random")
    env.reset(seed=1)
    seen = 0.0
    for _ in range(20):
        _, r, _, _, info = env.step(env.action_space.sample())
        t = info["reward_terms"]
        assert r == pytest.approx(sum(t.values()), abs=1e-12)
        assert t["torque_rate"] <= 0.0
        seen += t["torque_rate"]
    assert seen < 0.0
    env = make(scenario="random", reward_weights={"w_rate": 0.0})
    env.reset(seed=1)
    _, _, _, _, info = env.step(env.action_space.sample())
    assert info["reward_terms"]["torque_rate"] == 0.0


def test_paper_table3_is_unchanged_by_the_filter_and_the_reward():
    # The paper scenario has exact sensors (no filter); the reward never touches the
    # physics: changing every reward weight leaves the metrics bitwise equal.
    a = ddmr_env.evaluate("fixed", suite="paper", progress=False)["episodes"][0]
    b = ddmr_env.evaluate(
        "fixed", suite="paper", progress=False, reward_weights={"w_rate": 1.0, "w_tau": 0.5, "w_theta": 2.0}
    )["episodes"][0]
    for k in ("rmse_x", "rmse_y", "effort", "chattering", "score"):
        assert a[k] == b[k], k


def test_default_filter_cuts_k0_asmc_chattering_under_random_noise():
    from ddmr_env.suites import load_suite

    entries = load_suite("validation")[:5]
    raw = [
        dict(e, scenario=dict(e["scenario"], sensor_noise=dict(e["scenario"]["sensor_noise"], filter=None)))
        for e in entries
    ]
    c_raw = ddmr_env.evaluate("fixed", suite=raw, progress=False)["aggregate"]["chattering"]["mean"]
    c_filt = ddmr_env.evaluate("fixed", suite=entries, progress=False)["aggregate"]["chattering"]["mean"]
    assert c_raw > 3000.0
    assert c_filt < c_raw / 10


# --- statistics of evaluate() ------------------------------------------------------------


def test_aggregate_has_bootstrap_ci_around_the_mean():
    r = ddmr_env.evaluate("tuned", suite="validation", progress=False)
    a = r["aggregate"]["score"]
    vals = [e["score"] for e in r["episodes"]]
    assert a["mean"] == pytest.approx(float(np.mean(vals)))
    assert a["lo"] < a["mean"] < a["hi"]
    assert a["ci95"] == pytest.approx((a["hi"] - a["lo"]) / 2)


def test_paired_difference_of_tuned_vs_k0_on_identical_entries():
    t = ddmr_env.evaluate("tuned", suite="validation", progress=False)
    k = ddmr_env.evaluate("fixed", suite="validation", progress=False)
    d = paired(t, k, "score")
    assert d["n"] == 20
    assert d["mean"] == pytest.approx(np.mean([a["score"] - b["score"] for a, b in zip(t["episodes"], k["episodes"])]))
    # The tuned gains were chosen on this very suite: they beat K0 on it.
    assert d["hi"] < 0.0 and d["wins"] > d["losses"]
    same = paired(t, t, "score")
    assert same["mean"] == 0.0 and same["ties"] == 20
    other = ddmr_env.evaluate("tuned", suite="paper", progress=False)
    with pytest.raises(ValueError, match="share no suite entry"):
        paired(other, k)
