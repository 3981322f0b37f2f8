"""training/ars.py: the untrained linear policy is exactly the tuned baseline, the step
follows paired episodes, the saved best is the validation score's choice, and an
interrupted run resumes bit for bit."""

import json

import numpy as np
import pytest

import ddmr_env
from ddmr_env.policy import MlpPolicy, load_policy
from ddmr_env.suites import load_suite
from test_training import load_script

SMOKE = [
    "--iterations", "4", "--directions", "2", "--top", "1", "--episodes", "2", "--eval-every", "2",
    "--episode-seconds", "2", "--validation-entries", "2", "--normalizer-episodes", "4",
    "--noise", "0.05", "--step-size", "0.05",
]  # fmt: skip


def test_the_untrained_policy_is_the_tuned_baseline(tmp_path):
    mod = load_script("ars")
    out = tmp_path / "r"
    mod.main(["--out", str(out), *SMOKE])
    hist = json.loads((out / "scores.json").read_text())["evaluations"]
    assert hist[0]["iteration"] == 0
    # Iteration 0's policy has W = c = 0: a = 0 everywhere, which is the tuned gains of
    # the velocity loop: the same scores as the "tuned" baseline, bit for bit.
    args = mod.parse_args(["--out", str(out), *SMOKE])
    kw = mod.env_kwargs(args)
    entries = load_suite("validation")[:2]
    tuned = ddmr_env.evaluate(
        "tuned", suite=entries, progress=False, inner_controller="smc", episode_seconds=2.0, obs_history=10
    )
    assert hist[0]["scores"] == [e["score"] for e in tuned["episodes"]]
    # The saved best is the evaluation with the lowest mean validation score, and
    # re-evaluating the saved file gives that score.
    best = min(hist, key=lambda h: h["mean_score"])
    pol = load_policy(out / "best")
    again = ddmr_env.evaluate(pol, suite=entries, progress=False, **kw)
    assert [e["score"] for e in again["episodes"]] == best["scores"]
    assert [h["iteration"] for h in hist] == [0, 2, 4]
    cfg = json.loads((out / "config.json").read_text())["args"]
    assert (
        cfg["algo"] == "ars" and cfg["reward_mode"] == "score" and cfg["total_timesteps"] == 4 * (2 * 2 + 2) * 2 * 40
    )  # iterations x envs x steps


def test_the_step_moves_the_policy_and_an_interrupted_run_resumes_bitwise(tmp_path):
    mod = load_script("ars")
    whole, cut = tmp_path / "whole", tmp_path / "cut"
    mod.main(["--out", str(whole), *SMOKE, "--keep-checkpoints"])
    # --keep-checkpoints: every checkpoint's policy, the last one the final, the best one of them.
    kept = sorted(p.name for p in (whole / "checkpoints").iterdir())
    assert kept == ["0000", "0002", "0004"]
    final = (whole / "final" / "policy.json").read_text()
    assert (whole / "checkpoints" / "0004" / "policy.json").read_text() == final
    best = (whole / "best" / "policy.json").read_text()
    assert best in [(whole / "checkpoints" / k / "policy.json").read_text() for k in kept]
    # The same run stopped at its checkpoint at iteration 2 (state.json), then rerun with
    # the whole budget: it resumes there and ends with the same parameters and history.
    mod.main(["--out", str(cut), *SMOKE, "--iterations", "2"])
    mod.main(["--out", str(cut), *SMOKE])
    a = json.loads((whole / "state.json").read_text())
    b = json.loads((cut / "state.json").read_text())
    assert np.linalg.norm(np.array(a["theta"])) > 0  # the paired steps moved it
    assert a["theta"] == b["theta"] and a["history"] == b["history"] and a["env_steps"] == b["env_steps"]
    # Other settings in the same folder are refused, naming what to do.
    with pytest.raises(SystemExit, match="other settings"):
        mod.main(["--out", str(cut), *SMOKE, "--noise", "0.2"])


@pytest.mark.parametrize(
    "argv, message",
    [
        (["--top", "9", "--directions", "8"], "must not exceed --directions"),
        (["--residual-bound", "0"], "residual-bound"),
        (
            ["--features", "raw"],
            "allowed history-mean history-trend history-mean\\+reference history-mean\\+memory all",
        ),
        (["--obs-history", "0"], "needs --obs-history"),
        (["--episodes", "0"], "--episodes must be at least 1"),
    ],
)
def test_ars_rejects_flags_that_cannot_mean_what_they_say(argv, message):
    with pytest.raises(SystemExit, match=message):
        load_script("ars").parse_args(argv)


def test_export_best_copies_the_run_with_the_lowest_validation_score(tmp_path):
    mod = load_script("ars")
    runs = tmp_path / "runs"
    for seed in (0, 1):
        mod.main(["--out", str(runs / f"s{seed}"), "--seed", str(seed), *SMOKE])
    best = {
        s: min(h["mean_score"] for h in json.loads((runs / s / "scores.json").read_text())["evaluations"])
        for s in ("s0", "s1")
    }
    chosen = min(best, key=best.get)
    mod.main(["--export-best", str(tmp_path / "m"), "--runs", str(runs)])
    assert (tmp_path / "m" / "policy.json").read_text() == (runs / chosen / "best" / "policy.json").read_text()
    prov = (tmp_path / "m" / "provenance.txt").read_text()
    assert f"chosen: {chosen}" in prov and "reproduce this run alone: python training/ars.py" in prov
    with pytest.raises(SystemExit, match="no finished run"):
        mod.main(["--export-best", str(tmp_path / "m2"), "--runs", str(tmp_path / "none")])


def test_export_ensemble_averages_every_run_and_scores_what_it_wrote(tmp_path, monkeypatch):
    """``--export-ensemble``: one policy.json holding every finished run's best checkpoint,
    acting with their mean action; the validation score in its provenance is that of the
    file written; ``--runs`` given as an absolute path inside the working directory is
    recorded relative to it; a run trained for another env is refused."""
    monkeypatch.chdir(tmp_path)
    mod = load_script("ars")
    runs = tmp_path / "runs"
    for seed in (0, 1):
        mod.main(["--out", str(runs / f"s{seed}"), "--seed", str(seed), *SMOKE])
    mod.main(["--export-ensemble", str(tmp_path / "e"), "--runs", str(runs)])
    pol = load_policy(tmp_path / "e")
    members = [load_policy(runs / s / "best") for s in ("s0", "s1")]
    obs = np.random.default_rng(0).normal(size=(7, pol.obs_dim))
    np.testing.assert_array_equal(pol.action(obs), (members[0].action(obs) + members[1].action(obs)) / 2)
    entries = load_suite("validation")[:2]
    res = ddmr_env.evaluate(pol, suite=entries, progress=False, **pol.env_kwargs)
    mean = float(np.mean([e["score"] for e in res["episodes"]]))
    assert f"ensemble validation score (validation): {mean:.4f}" in (tmp_path / "e" / "provenance.txt").read_text()
    recorded = json.loads((tmp_path / "e" / "scores.json").read_text())
    assert recorded["ensemble"]["scores"] == [e["score"] for e in res["episodes"]]
    assert sorted(recorded["members_best"]) == ["s0", "s1"]
    assert json.loads((tmp_path / "e" / "policy.json").read_text())["source"]["runs"] == "runs"
    assert recorded["members_best"]["s1"] == min(
        h["mean_score"] for h in json.loads((runs / "s1" / "scores.json").read_text())["evaluations"]
    )
    # Another recipe in the same folder (here --obs-history 4) is refused, naming it.
    mod.main(["--out", str(runs / "other"), "--obs-history", "4", *SMOKE])
    with pytest.raises(SystemExit, match="s0 and other .* different recipes .*obs_history"):
        mod.main(["--export-ensemble", str(tmp_path / "e2"), "--runs", str(runs)])


def test_a_run_started_before_a_flag_existed_resumes(tmp_path):
    """A state.json without a flag added since (here ``hidden``) resumes as if it had been
    at its default, instead of being refused as written with other settings."""
    mod = load_script("ars")
    out = tmp_path / "r"
    mod.main(["--out", str(out), *SMOKE])
    st = json.loads((out / "state.json").read_text())
    del st["args"]["hidden"]
    (out / "state.json").write_text(json.dumps(st))
    mod.main(["--out", str(out), *SMOKE[:1], "6", *SMOKE[2:]])
    assert json.loads((out / "state.json").read_text())["iteration"] == 6
    # Not at its default: refused; and a saved flag this version does not know: refused.
    with pytest.raises(SystemExit, match="other settings"):
        mod.main(["--out", str(out), "--hidden", "4", *SMOKE])
    st = json.loads((out / "state.json").read_text())
    st["args"]["a_flag_from_elsewhere"] = 1
    (out / "state.json").write_text(json.dumps(st))
    with pytest.raises(SystemExit, match="other settings"):
        mod.main(["--out", str(out), *SMOKE[:1], "8", *SMOKE[2:]])


def test_the_privileged_teacher_reads_the_fault_channel(tmp_path):
    """--observe-fault: three more features, the fault's k_R, k_L and active, read as
    they are; the run is marked privileged and still starts at the tuned baseline."""
    import gymnasium as gym

    mod = load_script("ars")
    env = gym.make("DDMRFault-v0", observe_fault=True, obs_history=10).unwrapped
    names = list(env.observation_names)
    p = mod.projection(names, "history-mean")
    fair = mod.projection([n for n in names if not n.startswith("fault_")], "history-mean")
    assert p.shape == (fair.shape[0] + 3, len(names))
    np.testing.assert_array_equal(p[: fair.shape[0], : fair.shape[1]], fair)  # the same nine averages
    for j, n in enumerate(["fault_k_R", "fault_k_L", "fault_active"]):
        assert p[fair.shape[0] + j, names.index(n)] == 1.0 and p[fair.shape[0] + j].sum() == 1.0
    out = tmp_path / "priv"
    mod.main(["--out", str(out), "--observe-fault", *SMOKE])
    cfg = json.loads((out / "config.json").read_text())["args"]
    assert cfg["observe_fault"] is True
    assert json.loads((out / "best" / "policy.json").read_text())["env_kwargs"]["observe_fault"] is True
    hist = json.loads((out / "scores.json").read_text())["evaluations"]
    entries = load_suite("validation")[:2]
    tuned = ddmr_env.evaluate(
        "tuned", suite=entries, progress=False, inner_controller="smc", episode_seconds=2.0, obs_history=10
    )
    assert hist[0]["scores"] == [e["score"] for e in tuned["episodes"]]


def test_a_mixture_runs_draw_j_from_sampler_j_mod_s(tmp_path):
    """``--scenario random+broad``: env k runs draw j = k mod episodes, from sampler
    j mod 2; its returns are those of one-sampler vector envs on the same seeds."""
    mod = load_script("ars")
    args = mod.parse_args(["--out", str(tmp_path), *SMOKE, "--scenario", "random+broad"])
    kw = mod.env_kwargs(args)
    n_ep, n_env = 4, 8
    mix = mod.MixedRollout(["random", "broad"], n_env, n_ep, 1, kw)
    seeds = [11, 11, 12, 12] * 2  # draws 0 and 1: one seed, two samplers
    theta = np.zeros((n_env, 3, 1))
    ret, steps, _ = mix(None, theta, seeds)
    for name, draws in (("random", [0, 2]), ("broad", [1, 3])):
        idx = [k for k in range(n_env) if k % n_ep in draws]
        venv = ddmr_env.DDMRFaultVectorEnv(num_envs=len(idx), scenario=name, full_info=False, **kw)
        r, _, _ = mod.rollout(venv, None, theta[idx], [seeds[k] for k in idx])
        assert ret[idx].tolist() == r.tolist()
    # one seed, two samplers: different episodes (the mixture is not one sampler twice)
    assert ret[0] != ret[1] and ret[2] != ret[3]
    with pytest.raises(SystemExit, match="multiples of 2"):
        mod.parse_args(["--out", str(tmp_path), *SMOKE, "--scenario", "random+broad", "--episodes", "3"])
    with pytest.raises(SystemExit, match="'bogus' is not a sampler"):
        mod.parse_args(["--out", str(tmp_path), *SMOKE, "--scenario", "random+bogus"])


def test_fault_weights_reweight_the_draws_by_the_kind_each_reset_draws(tmp_path):
    """``--fault-weights``: the accepted seeds are the iteration's own (replayed bit for
    bit), their kinds are those the vector env's resets draw, a heavy weight makes its kind
    nearly every draw, a weight of 3 on one of ood's four equally likely kinds about half
    of them; malformed pairs are refused naming them."""
    from collections import Counter

    mod = load_script("ars")
    heavy = mod.weighted_seeds(["ood"], mod.fault_weights("torque_loe=1e6"), 0, 0, 8)
    assert heavy == mod.weighted_seeds(["ood"], mod.fault_weights("torque_loe=1e6"), 0, 0, 8)
    assert heavy != mod.weighted_seeds(["ood"], mod.fault_weights("torque_loe=1e6"), 0, 1, 8)
    venv = ddmr_env.DDMRFaultVectorEnv(num_envs=8, scenario="ood", full_info=True, action_mode="gains", obs_history=1)
    _, info = venv.reset(seed=heavy)
    assert list(info["fault"]["kind"]) == ["torque_loe"] * 8
    seeds = mod.weighted_seeds(["ood"], mod.fault_weights("torque_loe=3,bias=1"), 0, 2, 400)
    _, info = ddmr_env.DDMRFaultVectorEnv(
        num_envs=400, scenario="ood", full_info=True, action_mode="gains", obs_history=1
    ).reset(seed=seeds)
    share = Counter(info["fault"]["kind"])["torque_loe"] / 400
    assert 0.42 < share < 0.58  # 3 / (3 + 1 + 1 + 1) = 1/2
    assert mod.fault_weights("") == {}
    mod.main(["--out", str(tmp_path / "w"), *SMOKE, "--scenario", "ood", "--fault-weights", "torque_loe=2"])
    config = json.loads((tmp_path / "w" / "config.json").read_text())
    assert config["args"]["recipe"] == "ars weights=torque_loe=2"
    for bad, message in (("torque=2", "'torque' is not a fault kind"), ("stuck", "needs a finite weight > 0"),
                         ("stuck=0", "needs a finite weight > 0"), ("stuck=nan", "needs a finite weight > 0")):  # fmt: skip
        with pytest.raises(SystemExit, match=message):
            mod.parse_args(["--out", str(tmp_path), *SMOKE, "--fault-weights", bad])


def test_a_hidden_layer_starts_at_the_tuned_baseline_and_exports_what_was_evaluated(tmp_path):
    """``--hidden H``: a = b · tanh(W₂ tanh(W₁ x + c₁) + c₂) with W₂ = c₂ = 0 at the start:
    iteration 0 scores the tuned gains bit for bit although W₁ is not zero; the exported
    file (three layers) replays the best checkpoint's validation scores, and its actions
    are those of the numpy forward pass ARS trains with."""
    mod = load_script("ars")
    out = tmp_path / "mlp"
    mod.main(["--out", str(out), "--hidden", "4", *SMOKE])
    hist = json.loads((out / "scores.json").read_text())["evaluations"]
    entries = load_suite("validation")[:2]
    tuned = ddmr_env.evaluate(
        "tuned", suite=entries, progress=False, inner_controller="smc", episode_seconds=2.0, obs_history=10
    )
    assert hist[0]["scores"] == [e["score"] for e in tuned["episodes"]]
    st = json.loads((out / "state.json").read_text())
    assert len(st["theta"]) == 4 * (9 + 1) + 3 * (4 + 1)
    data = json.loads((out / "best" / "policy.json").read_text())
    assert [len(layer["weight"]) for layer in data["layers"]] == [4, 3, 3]
    kw = mod.env_kwargs(mod.parse_args(["--out", str(out), "--hidden", "4", *SMOKE]))
    best = min(hist, key=lambda h: h["mean_score"])
    again = ddmr_env.evaluate(load_policy(out / "best"), suite=entries, progress=False, **kw)
    assert [e["score"] for e in again["episodes"]] == best["scores"]
    # The numpy forward pass ARS trains with is the exported policy's (float32 obs aside).
    venv = ddmr_env.DDMRFaultVectorEnv(num_envs=3, scenario="random", full_info=False, **kw)
    obs, _ = venv.reset(seed=[1, 2, 3])
    for _ in range(5):
        obs, *_ = venv.step(np.zeros((3, 3)))
    proj = mod.projection(list(venv.observation_names), "history-mean")
    pol = mod.Policies(np.array(st["mean"]), np.array(st["std"]), 1.0, proj, 3, hidden=4)
    theta = np.array(st["theta"])
    exported = MlpPolicy(pol.export(theta, kw, {}))
    act = pol.actions(np.repeat(theta[None], 3, 0), obs)
    assert np.abs(act).max() > 1e-3  # trained: the hidden layer reaches the action
    np.testing.assert_allclose(act, exported.action(obs), atol=1e-6)
    with pytest.raises(SystemExit, match="--hidden must be"):
        mod.parse_args(["--out", str(out), "--hidden", "-1", *SMOKE])


def test_trend_features_are_the_window_mean_and_the_newest_half_minus_the_oldest():
    """``--features history-trend``: 18 features per observation, the 9 diagnostic
    quantities' means over the H frames and, per quantity, the mean of the newest ⌊H/2⌋
    frames minus the mean of the oldest ⌊H/2⌋ (the frames are newest first); a constant
    history has no trend."""
    mod = load_script("ars")
    venv = ddmr_env.DDMRFaultVectorEnv(num_envs=1, scenario="random", full_info=False, obs_history=5)
    names = list(venv.observation_names)
    p = mod.projection(names, "history-trend")
    assert p.shape == (18, len(names))
    np.testing.assert_array_equal(p[:9], mod.projection(names, "history-mean"))
    x = np.zeros(len(names))
    for k in range(5):  # x_e_t-k = k: the error was larger in the past, so it shrinks
        x[names.index(f"x_e_t-{k}")] = k
    z = p @ x
    assert z[0] == pytest.approx(2.0)  # x_e is the frame's first quantity: the mean of 0..4
    assert z[9] == pytest.approx((0 + 1) / 2 - (3 + 4) / 2)  # newest two minus oldest two
    x[:] = 1.0
    np.testing.assert_allclose((p @ x)[9:], 0.0)
    with pytest.raises(SystemExit, match="history-trend needs --obs-history >= 2"):
        mod.parse_args(["--features", "history-trend", "--obs-history", "1"])


@pytest.mark.parametrize("name", ["ars_gains", "ars_mlp_gains"])
def test_a_shipped_ars_agent_replays_its_recorded_validation_scores(name):
    """The shipped file is the checkpoint its scores.json chose: evaluated again under its
    own env_kwargs, it gives the recorded validation scores bit for bit (first 10 entries)."""
    import pathlib

    folder = pathlib.Path(__file__).resolve().parents[1] / "training" / "models" / name
    ev = json.loads((folder / "scores.json").read_text())["evaluations"]
    best = min(ev, key=lambda e: e["mean_score"])
    assert best["iteration"] > 0  # the learner moved off the tuned gains
    data = json.loads((folder / "policy.json").read_text())
    pol = load_policy(folder / "policy.json")
    res = ddmr_env.evaluate(pol, suite=load_suite("validation")[:10], progress=False, **data["env_kwargs"])
    assert [e["score"] for e in res["episodes"]] == best["scores"][:10]


def test_reference_features_add_the_velocities_and_preview_and_take_a_history_mean_init():
    """``--features history-mean+reference``: the 9 window means, then v, w, v_r, w_r and
    the six preview coordinates, each its normalised entry; a ``history-mean`` ARS policy
    (the shipped ars_mlp_gains) read through it by ``init_theta`` acts exactly as
    exported, with zero weight on the ten new features."""
    import pathlib

    mod = load_script("ars")
    data = json.loads(
        (pathlib.Path(__file__).resolve().parents[1] / "training/models/ars_mlp_gains/policy.json").read_text()
    )
    kw = data["env_kwargs"]
    venv = ddmr_env.DDMRFaultVectorEnv(num_envs=4, scenario="ood", full_info=False, **kw)
    names = list(venv.observation_names)
    mean_p = mod.projection(names, "history-mean")
    ref_p = mod.projection(names, "history-mean+reference")
    assert ref_p.shape == (19, len(names))
    np.testing.assert_array_equal(ref_p[:9], mean_p)
    assert [names[int(np.argmax(r))] for r in ref_p[9:]] == ["v", "w", "v_r", "w_r"] + [
        f"preview_{c}_{t}s" for t in ("0.25", "0.5", "1") for c in "xy"
    ]
    theta = mod.init_theta(data, ref_p)
    w1 = theta[: 16 * 20].reshape(16, 20)
    assert np.all(np.abs(w1[:, 9:19]) < 1e-9)
    ob = data["observation"]
    pol = mod.Policies(np.array(ob["mean"]), np.sqrt(np.array(ob["var"])), 1.0, ref_p, 3, hidden=16)
    obs, _ = venv.reset(seed=[5, 6, 7, 8])
    for _ in range(30):
        obs, *_ = venv.step(np.zeros((4, 3)))
    np.testing.assert_allclose(pol.actions(np.repeat(theta[None], 4, 0), obs), MlpPolicy(data).action(obs), atol=1e-9)


def test_the_shipped_ensemble_replays_its_validation_scores_and_beats_each_member():
    """training/models/ars_mlp_ensemble: evaluated again, its validation scores are the
    recorded ones bit for bit; its member s3 is the shipped ars_mlp_gains; its mean
    validation score is below every member's best checkpoint's (so averaging the seeds'
    actions helped on validation)."""
    import pathlib

    folder = pathlib.Path(__file__).resolve().parents[1] / "training" / "models" / "ars_mlp_ensemble"
    rec = json.loads((folder / "scores.json").read_text())
    pol = load_policy(folder)
    assert len(pol.members) == len(rec["members_best"]) == 5
    res = ddmr_env.evaluate(pol, suite=load_suite(rec["suite"]), progress=False, **pol.env_kwargs)
    assert [e["score"] for e in res["episodes"]] == rec["ensemble"]["scores"]
    assert rec["ensemble"]["mean_score"] == float(np.mean(rec["ensemble"]["scores"]))
    # The member seed 3 is the shipped single agent, with its recorded best score.
    single = folder.parent / "ars_mlp_gains"
    assert (
        pol.members[3].action(np.zeros(pol.obs_dim)).tolist()
        == load_policy(single).action(np.zeros(pol.obs_dim)).tolist()
    )
    shipped_best = min(e["mean_score"] for e in json.loads((single / "scores.json").read_text())["evaluations"])
    assert rec["members_best"]["s3"] == shipped_best
    assert rec["ensemble"]["mean_score"] < min(rec["members_best"].values())


def test_draw_normalised_returns_ignore_a_draws_scale_and_offset():
    """--draw-normalise: a draw whose scores are ten times larger (an ``ood`` draw beside
    ``random`` ones) and shifted weighs the same in the candidates' ranking; without it
    that draw decides the ranking."""
    mod = load_script("ars")
    rng = np.random.default_rng(0)
    per_draw = rng.standard_normal((6, 4))
    scaled = per_draw.copy()
    scaled[:, 2] = 10.0 * scaled[:, 2] - 3.0
    assert np.allclose(mod.candidate_returns(per_draw, True), mod.candidate_returns(scaled, True))
    assert not np.allclose(mod.candidate_returns(per_draw, False), mod.candidate_returns(scaled, False))
    assert np.array_equal(mod.candidate_returns(per_draw, False), per_draw.mean(axis=1))
    # a draw on which every candidate scores the same adds nothing (no division by zero)
    flat = per_draw.copy()
    flat[:, 1] = 5.0
    assert np.all(np.isfinite(mod.candidate_returns(flat, True)))


def test_checkpoints_on_two_suites_are_scored_relative_to_the_tuned_gains(tmp_path):
    """--eval-suite validation+validation_ood: the checkpoint's score is the mean over the
    suites of its mean ÷ the tuned gains' mean, so the untrained policy scores exactly 1."""
    mod = load_script("ars")
    out = tmp_path / "r"
    argv = ["--out", str(out), *SMOKE, "--scenario", "random+ood", "--draw-normalise"]
    mod.main([*argv, "--eval-suite", "validation+validation_ood"])
    hist = json.loads((out / "scores.json").read_text())["evaluations"]
    assert hist[0]["mean_score"] == 1.0
    assert set(hist[0]["by_suite"]) == {"validation", "validation_ood"} and len(hist[0]["scores"]) == 4
    for h in hist:
        rel = [v["mean_score"] / v["tuned_mean_score"] for v in h["by_suite"].values()]
        assert h["mean_score"] == pytest.approx(np.mean(rel))
    with pytest.raises(SystemExit, match="--eval-suite 'validation\\+nope'"):
        mod.parse_args(["--out", str(out), "--eval-suite", "validation+nope"])


def test_a_rescue_trains_under_a_frozen_nominal_policy_and_exports_the_gated_policy(tmp_path):
    """--nominal: the trained policy is the rescue of a gated policy. With a gate beyond
    every reachable position error the untrained gated policy is the nominal one, bit for
    bit; the exported checkpoint is a gated policy that replays its recorded scores; the
    ensemble of gated runs is the gated policy of their rescues' mean, which acts as the
    mean of the runs' gated actions; a nominal policy for another env is refused."""
    from ddmr_env.policy import GatedPolicy

    mod = load_script("ars")
    mod.main(["--out", str(tmp_path / "nominal"), "--hidden", "4", *SMOKE])
    nominal = tmp_path / "nominal" / "best"
    entries = load_suite("validation")[:2]
    far = ["--nominal", str(nominal), "--gate-threshold", "100", "--gate-width", "1"]
    mod.main(["--out", str(tmp_path / "far"), *SMOKE, *far])
    hist = json.loads((tmp_path / "far" / "scores.json").read_text())["evaluations"]
    nom = load_policy(nominal)
    alone = ddmr_env.evaluate(nom, suite=entries, progress=False, **nom.env_kwargs)
    assert hist[0]["scores"] == [e["score"] for e in alone["episodes"]]
    runs = tmp_path / "runs"
    for seed in (0, 1):
        mod.main(["--out", str(runs / f"s{seed}"), "--seed", str(seed), *SMOKE, "--nominal", str(nominal)])
    best = load_policy(runs / "s0" / "best")
    assert isinstance(best, GatedPolicy) and (best.threshold, best.width) == (0.6, 0.3)
    again = ddmr_env.evaluate(best, suite=entries, progress=False, **best.env_kwargs)
    hist = json.loads((runs / "s0" / "scores.json").read_text())["evaluations"]
    assert [e["score"] for e in again["episodes"]] == min(hist, key=lambda h: h["mean_score"])["scores"]
    cfg = json.loads((runs / "s0" / "config.json").read_text())["args"]
    assert cfg["recipe"] == "ars rescue gate=0.6/0.3"
    mod.main(["--export-ensemble", str(tmp_path / "e"), "--runs", str(runs)])
    ens = load_policy(tmp_path / "e")
    members = [load_policy(runs / s / "best") for s in ("s0", "s1")]
    obs = np.random.default_rng(3).normal(scale=0.4, size=(50, ens.obs_dim))
    assert isinstance(ens, GatedPolicy) and 0 < np.mean(ens.weight(obs) > 0) < 1
    np.testing.assert_allclose(ens.action(obs), (members[0].action(obs) + members[1].action(obs)) / 2, atol=1e-14)
    with pytest.raises(SystemExit, match="--nominal .*trained for another env .*obs_history"):
        mod.parse_args(["--out", str(tmp_path / "x"), *SMOKE, "--nominal", str(nominal), "--obs-history", "4"])
    with pytest.raises(SystemExit, match="--gate-width must be finite and > 0"):
        mod.parse_args(["--out", str(tmp_path / "x"), *SMOKE, "--gate-width", "0"])


def test_gate_py_writes_the_gate_with_the_lowest_validation_score(tmp_path):
    """training/gate.py: every (feature, threshold, width) is scored as a checkpoint would
    be, and the one written is the lowest; its file replays that score (a peak gate's too:
    evaluate feeds it its state); an unknown feature is refused."""
    ars = load_script("ars")
    for name, seed in (("a", 0), ("b", 1)):
        ars.main(["--out", str(tmp_path / name), "--seed", str(seed), "--hidden", "4", *SMOKE])
    gate = load_script("gate")
    argv = ["--nominal", str(tmp_path / "a" / "best"), "--rescue", str(tmp_path / "b" / "best")]
    argv += ["--out", str(tmp_path / "g"), "--thresholds", "0.05", "0.2", "--width-ratios", "0.5", "2"]
    argv += ["--eval-suite", "validation", "--validation-entries", "2"]
    scores = gate.gate_grid(gate.tyro.cli(gate.Args, args=argv))
    rows = scores["candidates"]
    grid = [(0.05, 0.025), (0.05, 0.1), (0.2, 0.1), (0.2, 0.4)]
    features = ["position_error", "position_error_peak"]  # both by default
    assert [(r["feature"], r["threshold"], r["width"]) for r in rows] == [(f, *g) for f in features for g in grid]
    assert scores["chosen"] == min(rows, key=lambda r: r["mean_score"])
    pol = load_policy(tmp_path / "g")
    ch = scores["chosen"]
    assert (pol.feature, pol.threshold, pol.width) == (ch["feature"], ch["threshold"], ch["width"])
    res = ddmr_env.evaluate(pol, suite=load_suite("validation")[:2], progress=False, **pol.env_kwargs)
    assert [e["score"] for e in res["episodes"]] == scores["chosen"]["scores"]
    with pytest.raises(SystemExit, match="must be finite and positive"):
        gate.gate_grid(gate.tyro.cli(gate.Args, args=[*argv[:6], "--thresholds", "0"]))
    with pytest.raises(SystemExit, match="--features: unknown 'heading'"):
        gate.gate_grid(gate.tyro.cli(gate.Args, args=[*argv[:6], "--features", "heading"]))


def suites_scores(pol, suites: str) -> list:
    """The episode scores of ``pol`` on each suite of ``"a+b"`` in turn, as checkpoints record them."""
    scores: list = []
    for suite in suites.split("+"):
        res = ddmr_env.evaluate(pol, suite=suite, progress=False, **pol.env_kwargs)
        scores += [e["score"] for e in res["episodes"]]
    return scores


def test_the_shipped_gated_agent_replays_its_validation_scores_and_beats_both_parts():
    """training/models/ars_gated (training/gate.py): evaluated again on validation and
    validation_ood, it gives the recorded scores of the chosen gate bit for bit; its nominal
    part is the shipped ensemble; the chosen gate is the lowest of the candidates and lower
    than either part alone (so the gate, not one part, is what scores). Its gate latches
    (``position_error_peak``): evaluate feeds it its state."""
    import pathlib

    from ddmr_env.policy import GatedPolicy

    models = pathlib.Path(__file__).resolve().parents[1] / "training" / "models"
    rec = json.loads((models / "ars_gated" / "scores.json").read_text())
    pol = load_policy(models / "ars_gated")
    assert isinstance(pol, GatedPolicy) and (pol.feature, pol.threshold, pol.width) == ("position_error_peak", 0.6, 0.3)
    assert rec["chosen"]["feature"] == pol.feature and rec["chosen"]["width"] == pytest.approx(0.3)
    assert suites_scores(pol, rec["suite"]) == rec["chosen"]["scores"]
    ens = json.loads((models / "ars_mlp_ensemble" / "policy.json").read_text())
    assert pol.data["nominal"] == ens
    assert rec["chosen"] == min(rec["candidates"], key=lambda r: r["mean_score"])
    assert rec["chosen"]["mean_score"] < min(p["mean_score"] for p in rec["parts"].values())


def test_the_shipped_latch_ensemble_replays_its_validation_scores_and_beats_the_gate_it_refines():
    """training/models/ars_latch (make ars-latch): the shipped gate's nominal ensemble and
    latch, with the mean of five rescues fine-tuned under that latch. Evaluated again on
    validation and validation_ood it gives the recorded scores bit for bit; its nominal part
    and gate are the shipped gate's; its mean validation score is below that gate's (the
    fine-tuning improved on where it started, on the suites that chose both)."""
    import pathlib

    from ddmr_env.policy import GatedPolicy

    models = pathlib.Path(__file__).resolve().parents[1] / "training" / "models"
    rec = json.loads((models / "ars_latch" / "scores.json").read_text())
    pol = load_policy(models / "ars_latch")
    gated = json.loads((models / "ars_gated" / "policy.json").read_text())
    assert isinstance(pol, GatedPolicy) and pol.data["gate"] == gated["gate"]
    assert pol.data["nominal"] == gated["nominal"]
    assert len(pol.data["rescue"]["members"]) == len(rec["members_best"]) == 5
    assert suites_scores(pol, rec["suite"]) == rec["ensemble"]["scores"]
    gate_rec = json.loads((models / "ars_gated" / "scores.json").read_text())
    assert rec["suite"] == gate_rec["suite"]
    assert rec["ensemble"]["mean_score"] < gate_rec["chosen"]["mean_score"]


def test_a_rescue_under_a_latching_gate_starts_from_init_and_replays_its_scores(tmp_path):
    """--gate-feature position_error_peak: every rollout env keeps its own peak error, so
    the exported (stateful) gated checkpoint replays the recorded validation scores bit for
    bit through evaluate. --init starts from another run's best checkpoint: without a
    nominal its iteration 0 scores that checkpoint's scores; a policy of another shape is
    refused."""
    from ddmr_env.policy import GatedPolicy

    mod = load_script("ars")
    mod.main(["--out", str(tmp_path / "a"), "--hidden", "4", *SMOKE])
    mod.main(["--out", str(tmp_path / "b"), "--seed", "1", "--hidden", "4", *SMOKE])
    entries = load_suite("validation")[:2]
    start = load_policy(tmp_path / "b" / "final")  # trained 4 iterations: both layers nonzero
    mod.main(
        [
            "--out",
            str(tmp_path / "i"),
            "--hidden",
            "4",
            *SMOKE,
            "--iterations",
            "1",
            "--init",
            str(tmp_path / "b" / "final"),
        ]
    )
    hist = json.loads((tmp_path / "i" / "scores.json").read_text())["evaluations"]
    want = [e["score"] for e in ddmr_env.evaluate(start, suite=entries, progress=False, **start.env_kwargs)["episodes"]]
    np.testing.assert_allclose(hist[0]["scores"], want, rtol=1e-9)
    tuned = json.loads((tmp_path / "a" / "scores.json").read_text())["evaluations"][0]["scores"]
    assert want != tuned  # the start is not the tuned gains
    latch = ["--nominal", str(tmp_path / "a" / "best"), "--gate-threshold", "0.05", "--gate-width", "0.02"]
    latch += ["--gate-feature", "position_error_peak", "--init", str(tmp_path / "b" / "final")]
    mod.main(["--out", str(tmp_path / "r"), "--hidden", "4", *SMOKE, *latch])
    pol = load_policy(tmp_path / "r" / "best")
    assert isinstance(pol, GatedPolicy) and pol.stateful and (pol.threshold, pol.width) == (0.05, 0.02)
    hist = json.loads((tmp_path / "r" / "scores.json").read_text())["evaluations"]
    again = ddmr_env.evaluate(pol, suite=entries, progress=False, **pol.env_kwargs)
    assert [e["score"] for e in again["episodes"]] == min(hist, key=lambda h: h["mean_score"])["scores"]
    # The latch is what was trained: the memoryless gate of the same parts scores otherwise.
    plain = GatedPolicy({**pol.data, "gate": {**pol.data["gate"], "feature": "position_error"}})
    other = ddmr_env.evaluate(plain, suite=entries, progress=False, **pol.env_kwargs)
    assert [e["score"] for e in other["episodes"]] != [e["score"] for e in again["episodes"]]
    cfg = json.loads((tmp_path / "r" / "config.json").read_text())["args"]
    assert cfg["recipe"] == "ars hidden=4 rescue gate=0.05/0.02 peak init"
    with pytest.raises(SystemExit, match="--init .*do not match --hidden 8"):
        mod.parse_args(["--out", str(tmp_path / "x"), *SMOKE, "--hidden", "8", "--init", str(tmp_path / "b" / "final")])
    with pytest.raises(SystemExit, match="--gate-feature 'heading'"):
        mod.parse_args(["--out", str(tmp_path / "x"), *SMOKE, "--gate-feature", "heading"])


def test_a_memory_rescue_starts_from_a_latch_checkpoint_and_trains_what_it_exports(tmp_path):
    """--features history-mean+memory: the rescue also reads the mean observation since the
    latch opened and the open steps. --init of a latching gated checkpoint starts from its
    rescue with zero weights on the memory, so iteration 0 scores that checkpoint's scores;
    the training rollouts act as the exported gated policy does through its state; the
    best checkpoint replays its recorded scores; a memory without the latch is refused."""
    from ddmr_env import DDMRFaultVectorEnv
    from ddmr_env.policy import GatedPolicy

    mod = load_script("ars")
    mod.main(["--out", str(tmp_path / "a"), "--hidden", "4", *SMOKE])
    latch = ["--nominal", str(tmp_path / "a" / "best"), "--gate-threshold", "0.05", "--gate-width", "0.02"]
    latch += ["--gate-feature", "position_error_peak"]
    mod.main(["--out", str(tmp_path / "r"), "--seed", "1", "--hidden", "4", *SMOKE, *latch])
    start = load_policy(tmp_path / "r" / "final")
    memory = [*latch, "--features", "history-mean+memory", "--init", str(tmp_path / "r" / "final")]
    mod.main(["--out", str(tmp_path / "m"), "--seed", "2", "--hidden", "4", *SMOKE, *memory])
    entries = load_suite("validation")[:2]
    hist = json.loads((tmp_path / "m" / "scores.json").read_text())["evaluations"]
    want = [e["score"] for e in ddmr_env.evaluate(start, suite=entries, progress=False, **start.env_kwargs)["episodes"]]
    np.testing.assert_allclose(hist[0]["scores"], want, rtol=1e-9)
    pol = load_policy(tmp_path / "m" / "final")
    assert isinstance(pol, GatedPolicy) and pol.memory and pol.rescue.obs_dim == 2 * pol.obs_dim + 1
    best = load_policy(tmp_path / "m" / "best")
    again = ddmr_env.evaluate(best, suite=entries, progress=False, **best.env_kwargs)
    assert [e["score"] for e in again["episodes"]] == min(hist, key=lambda h: h["mean_score"])["scores"]
    cfg = json.loads((tmp_path / "m" / "config.json").read_text())["args"]
    assert cfg["recipe"] == "ars hidden=4 features=history-mean+memory rescue gate=0.05/0.02 peak init"
    # The training-side policy (Policies, its state carried by the rollout) is the export.
    args = mod.parse_args(["--out", str(tmp_path / "x"), "--hidden", "4", *SMOKE, *memory])
    st = json.loads((tmp_path / "m" / "state.json").read_text())
    venv = DDMRFaultVectorEnv(num_envs=3, scenario="ood", **mod.env_kwargs(args))
    proj = mod.projection(list(venv.observation_names), args.features)
    gate = (mod.nominal_policy(args), 0.05, 0.02, "position_error_peak")
    train = mod.Policies(np.array(st["mean"]), np.array(st["std"]), 1.0, proj, 3, 4, gate, True)
    theta = np.array(st["theta"])
    obs, _ = venv.reset(seed=[5, 6, 7])
    state, exported = train.initial_state(3, obs.shape[1]), None
    for t in range(40):
        a = train.actions(np.repeat(theta[None], 3, 0), obs, state)
        b, exported = pol.predict(obs, exported, np.array([t == 0] * 3))
        np.testing.assert_allclose(a, b, atol=1e-6)
        state = train.next_state(obs, state)
        obs, *_ = venv.step(a)
    np.testing.assert_allclose(state, exported, atol=1e-12)
    assert state[:, 1].max() > 0  # the gate opened: the memory was read
    with pytest.raises(SystemExit, match="history-mean\\+memory is a latching rescue's"):
        mod.parse_args(["--out", str(tmp_path / "x"), *SMOKE, "--features", "history-mean+memory"])


def test_selection_probe_scores_every_kept_checkpoint_and_each_rule_picks_as_ars_does(tmp_path, monkeypatch):
    """training/selection_probe.py: with --keep-checkpoints and two validation suites, the
    recipe's rule picks each run's best checkpoint (the one ars.py saved as best/), start
    and last pick the first and last iterations, the in-sample suite-best rule scores no
    worse in any run than every other rule, --every restricts the choice, and a rerun reads
    the cached evaluations instead of evaluating again."""
    ars = load_script("ars")
    runs = tmp_path / "runs"
    two = ["--eval-suite", "validation+validation_ood", "--keep-checkpoints", "--eval-every", "1"]
    for seed in (0, 1):
        ars.main(["--out", str(runs / f"s{seed}"), "--seed", str(seed), *SMOKE, *two])
    sp = load_script("selection_probe")
    argv = ["--runs", str(runs), "--suite", "validation", "--out", str(tmp_path / "p")]
    argv += ["--rules", "validation+validation_ood", "validation", "start", "last", "suite-best"]
    p = sp.main(argv)
    rows = {r["rule"]: r for r in p["rows"]}
    for s in ("s0", "s1"):
        hist = json.loads((runs / s / "scores.json").read_text())["evaluations"]
        assert rows["validation+validation_ood"]["picks"][s] == min(hist, key=lambda h: h["mean_score"])["iteration"]
        assert rows["start"]["picks"][s] == 0 and rows["last"]["picks"][s] == 4
        for r in rows.values():
            assert rows["suite-best"]["per_run_mean"][s] <= r["per_run_mean"][s]
    assert set(p["correlation"]) == {"validation", "validation_ood"}
    assert all(-1.0 <= c <= 1.0 for c in p["correlation"].values())
    # The cache: no evaluation on the rerun.
    monkeypatch.setattr(sp, "evaluate", lambda *a, **k: pytest.fail("evaluated again"))
    again = sp.main(argv)
    assert again["rows"] == p["rows"]
    even = sp.main([*argv, "--every", "2"])
    assert all(i % 2 == 0 for r in even["rows"] for i in r["picks"].values())
    with pytest.raises(SystemExit, match="has no 'validation_ood_large'"):
        sp.main([*argv, "--rules", "validation_ood_large"])
