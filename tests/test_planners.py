"""The planners (docs/env.md "Planners"): ``evaluate("oracle" | "mppi")`` on short
episodes; the oracle with a horizon covering the whole episode never scores above the
tuned baseline (the cheapest sequence's cost can only fall from step to step); results
are deterministic and independent of the thread count; bad settings name the setting;
the headroom script's smoke run writes its table."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

import ddmr_env
from ddmr_env import _core, planners
from ddmr_env.baselines import tuned_gains
from ddmr_env.env import build_config
from ddmr_env.scenario import to_json
from ddmr_env.suites import load_suite
from test_training import load_script

#: 1 s episodes (20 control steps) with a horizon covering them.
SHORT = dict(episode_seconds=1.0, planner_samples=4, planner_horizon=20, planner_iterations=1, progress=False)


def test_planner_names_and_defaults_come_from_the_core():
    assert planners.PLANNERS == ("oracle", "mppi")
    assert set(planners.PLANNER_DEFAULTS) >= {"samples", "horizon", "iterations", "temperature", "noise_std"}
    assert planners.PLANNER_DEFAULTS == json.loads(_core.PLANNER_DEFAULTS)


@pytest.mark.parametrize("ctrl", ["asmc", "pid"])
def test_whole_episode_oracle_never_scores_above_the_tuned_baseline(ctrl):
    suite = load_suite("test")[:3]
    o = ddmr_env.evaluate("oracle", suite=suite, inner_controller=ctrl, **SHORT)
    t = ddmr_env.evaluate("tuned", suite=suite, progress=False, inner_controller=ctrl, episode_seconds=1.0)
    assert o["privileged"] and o["policy"] == "oracle"
    for a, b in zip(o["episodes"], t["episodes"]):
        assert (a["name"], a["seed"]) == (b["name"], b["seed"])
        assert a["score"] <= b["score"] + 1e-12, (a["name"], a["score"], b["score"])
        # Its hindsight grid's centre is the tuned gains; the episode never scores above the grid's best.
        assert a["score"] <= a["hindsight_score"] <= b["score"]
    # It does find something better than the tuned gains on some entry.
    assert any(a["score"] < b["score"] - 1e-6 for a, b in zip(o["episodes"], t["episodes"]))


def test_planned_actions_replay_through_the_plain_env():
    e = load_suite("test")[4]
    g = tuned_gains("asmc")
    cfg = build_config(action_mode="torques", episode_seconds=1.0)
    sc = to_json(e["scenario"], "scenario")
    pj = json.dumps({"samples": 4, "horizon": 5, "iterations": 1, "baseline_gains": list(g)})
    m = _core.plan_episode(cfg, sc, e["seed"], "oracle", pj)
    acts = np.asarray(m["actions"]).reshape(-1, 2)
    assert acts.shape == (20, 2) and np.all(np.abs(acts) <= 1.0)
    sim = _core.Sim(cfg, sc)
    sim.reset(e["seed"])
    for a in acts:
        sim.step(a)
    assert sim.metrics()["score"] == m["score"]
    assert _core.plan_episode(cfg, sc, e["seed"], "oracle", pj)["score"] == m["score"]  # deterministic


def test_mppi_is_ranked_deterministic_and_thread_count_free():
    suite = load_suite("ood")[:3]
    kw = dict(SHORT, planner_horizon=6)
    a = ddmr_env.evaluate("mppi", suite=suite, num_threads=1, **kw)
    b = ddmr_env.evaluate("mppi", suite=suite, num_threads=3, **kw)
    assert not a["privileged"]
    assert [e["score"] for e in a["episodes"]] == [e["score"] for e in b["episodes"]]
    assert a["aggregate"]["score"]["n"] == 3
    assert all(e["steps"] <= 20 for e in a["episodes"])


@pytest.mark.parametrize(
    "kwargs, needle",
    [
        ({"planner_samples": 0}, "planner.samples"),
        ({"planner_horizon": 21}, "planner.horizon"),
        ({"planner_iterations": 0}, "planner.iterations"),
        ({"planner_temperature": float("nan")}, "planner.temperature"),
        ({"planner_noise_std": 0.0}, "planner.noise_std"),
        ({"planner_replan_every": 0}, "planner.replan_every"),
        ({"planner_hindsight_grid": 12}, "planner.hindsight_grid"),
        ({"planner_samplez": 3}, "planner_samples"),
        ({"planner_baseline_gains": (1.0, -2.0, 3.0), "action_mode": "torques"}, "planner.baseline_gains"),
    ],
)
def test_bad_planner_settings_name_the_setting(kwargs, needle):
    with pytest.raises(ValueError, match=needle.replace(".", r"\.")):
        ddmr_env.evaluate("oracle", suite="test", episode_seconds=1.0, progress=False, **kwargs)


def test_an_empty_suite_and_unknown_planners_are_refused():
    with pytest.raises(ValueError, match="no entries"):
        ddmr_env.evaluate("oracle", suite=[], progress=False)
    with pytest.raises(ValueError, match="oracle"):
        ddmr_env.evaluate("oracel", suite="test", progress=False)
    with pytest.raises(ValueError, match="sets 'fixed_gains' itself"):
        ddmr_env.evaluate("mppi", suite="test", progress=False, fixed_gains=(1.0, 1.0, 1.0))


@pytest.mark.slow  # training/headroom.py end to end: about 26 s
def test_headroom_smoke_writes_its_table_and_the_leaderboard_reads_its_rows(tmp_path):
    mod = load_script("headroom")
    readme = tmp_path / "R.md"
    readme.write_text("a\n<!-- headroom -->\nold\n<!-- /headroom -->\nb\n")
    rep = mod.main(
        [
            "--suites", "test", "--limit", "3", "--samples", "2", "--horizon", "2", "--iterations", "1",
            "--convergence-entries", "2", "--out", str(tmp_path / "h"), "--resamples", "200",
            "--update-readme", str(readme),
        ]
    )  # fmt: skip
    a = rep["suites"]["test"]
    labels = [r["label"] for r in a["table"]]
    assert "grid best (hindsight)" in labels and any(lb.startswith("oracle torques") for lb in labels)
    assert a["n"] == 3 and math.isfinite(a["headroom"]["gains"]["mean"])
    assert set(rep["convergence"]["rows"]) == {
        "default",
        "2x samples",
        "2x horizon",
        "replanning every step",
        "another seed",
    }
    # The oracle's hindsight grid is the probe's grid: never above it on any entry.
    assert a["checks"]["oracle_gains_mean_minus_grid"] <= 0.0
    text = readme.read_text()
    assert "old" not in text and "`test`" in text and text.startswith("a\n") and text.endswith("b\n")
    assert (tmp_path / "h" / "headroom.md").exists()
    # The leaderboard's planner rows: the fair MPPI ranked, the oracles privileged.
    rows = load_script("leaderboard").planner_rows(str(tmp_path / "h"), ["test"])
    kinds = {m.label: m.kind for m in rows}
    ctrl = rep["suites"]["test"]["best"].split(" / ")[1]  # the best classical row's loop
    assert kinds == {
        f"mppi gains / {ctrl}": "baseline",
        f"oracle gains / {ctrl} [privileged]": "privileged",
        "oracle torques [privileged]": "privileged",
    }
    assert len(rows) == 3 and all(len(m.runs["test"][0]) == 3 for m in rows)


def test_headroom_bound_only_caches_the_oracle_row_a_full_run_reuses(tmp_path):
    mod = load_script("headroom")
    common = ["--suites", "test", "--limit", "2", "--samples", "2", "--horizon", "2", "--iterations", "1"]
    common += ["--out", str(tmp_path / "h"), "--resamples", "100", "--convergence-entries", "0"]
    mod.main([*common, "--bound-only"])
    files = sorted(p.name for p in (tmp_path / "h" / "test").glob("*.json"))
    assert [f for f in files if f.startswith(("oracle", "mppi", "grid"))] == ["oracle_gains_smc.json"]
    before = (tmp_path / "h" / "test" / "oracle_gains_smc.json").read_text()
    # The leaderboard reads it as the bound's row.
    rows = load_script("leaderboard").planner_rows(str(tmp_path / "h"), ["test"])
    assert [m.label for m in rows] == ["oracle gains / SMC [privileged]"]
    # A full run afterwards keeps the cached row (same settings) and adds the others.
    rep = mod.main(common)
    assert (tmp_path / "h" / "test" / "oracle_gains_smc.json").read_text() == before
    assert any(r["label"].startswith("mppi") for r in rep["suites"]["test"]["table"])


# --- reward_mode="score" (issue 20's first step: a reward equal to the ranked objective) ---


@pytest.mark.parametrize("action_mode", ["gains", "torques"])
def test_score_reward_return_is_minus_the_score_plus_the_reset_states(action_mode):
    import gymnasium as gym
    from gymnasium.utils.env_checker import check_env

    env = ddmr_env.DDMRFaultEnv(action_mode=action_mode, reward_mode="score", episode_seconds=4.0, scenario="random")
    check_env(env, skip_render_check=True)
    rng = np.random.default_rng(0)
    for seed in (0, 1):
        obs, info = env.reset(seed=seed)
        s0 = math.hypot(info["errors"][0], info["errors"][1]) / 0.1
        ret, done = 0.0, False
        while not done:
            obs, r, term, trunc, info = env.step(0.3 * rng.standard_normal(env.action_space.shape))
            assert sum(info["reward_terms"].values()) == pytest.approx(r, abs=1e-15)
            ret += r
            done = term or trunc
        assert ret == pytest.approx(s0 - env.metrics()["score"], abs=1e-9)
    v = gym.make_vec("DDMRFault-v0", num_envs=2, vectorization_mode="vector_entry_point", reward_mode="score")
    v.reset(seed=0)
    v.close()
    with pytest.raises(ValueError, match="reward_mode"):
        ddmr_env.DDMRFaultEnv(reward_mode="scor")
