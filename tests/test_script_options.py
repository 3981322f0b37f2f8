"""The training scripts' options that shape an experiment, without training: train.py's
--k0 / --obs-history / --observe-fault, sweep.py's exported provenance flags, and the
leaderboard's privileged rows and README update (docs/env.md "Sweeps and leaderboard")."""

from __future__ import annotations

import json

import numpy as np
import pytest

from ddmr_env import baselines
from test_training import load_script


def test_train_k0_and_observation_flags_reach_the_env_kwargs():
    train = load_script("train")
    args = train.parse_args(
        ["--k0", "tuned", "--obs-history", "4", "--observe-fault", "true", "--inner-controller", "smc"]
    )
    kw = train.env_kwargs(args)
    assert kw["core_config"] == {"k0": list(baselines.tuned_gains("smc"))}
    assert kw["obs_history"] == 4 and kw["observe_fault"] is True
    assert train.env_kwargs(train.parse_args([]))["obs_history"] == 0
    assert "core_config" not in train.env_kwargs(train.parse_args([]))
    assert train.env_kwargs(train.parse_args(["--k0", "1,20,3"]))["core_config"] == {"k0": [1.0, 20.0, 3.0]}
    with pytest.raises(SystemExit, match="--k0"):
        train.env_kwargs(train.parse_args(["--k0", "fast"]))


def test_exported_provenance_flags_rebuild_the_same_config():
    train = load_script("train")
    sweep = load_script("sweep")
    argv = [
        "--seed",
        "2",
        "--scenario",
        "broad",
        "--obs-history",
        "4",
        "--k0",
        "tuned",
        "--net-arch",
        "256",
        "256",
        "--target-kl",
        "0.02",
        "--observe-fault",
        "true",
    ]
    saved = json.loads(json.dumps(vars(train.parse_args(argv))))
    flags = sweep.train_flags(saved).split()
    again = vars(train.parse_args(flags))
    for k in ("seed", "scenario", "obs_history", "k0", "net_arch", "target_kl", "observe_fault"):
        assert again[k] == saved[k], k


def _board(lb, kinds_scores, reference="ref", diverged_from=None):
    """A leaderboard board over fake methods: kind -> per-entry scores (an entry diverged
    when its score is at least ``diverged_from``)."""
    keys = [(f"e{i}", i) for i in range(4)]
    methods = []
    for label, kind, scores in kinds_scores:
        run = {
            k: {
                "name": k[0],
                "seed": k[1],
                "score": s,
                "rmse_position": s / 10,
                "chattering": 1.0,
                "saturation": 0.0,
                "effort": 1.0,
                "diverged": diverged_from is not None and s >= diverged_from,
                "fault": "kinematic_loe" if k[1] % 2 else None,
            }
            for k, s in zip(keys, scores)
        }
        methods.append(lb.Method(label, kind, {"t": [run]}, classical=label.startswith("tuned")))
    args = lb.Args(resamples=200)
    return lb.rank_suite(methods, "t", reference, args)


def test_the_reference_best_is_the_best_classical_row_and_headroom_closed_is_paired():
    lb = load_script("leaderboard")
    rows = [
        ("tuned / ASMC", "baseline", [3, 3, 3, 3]),
        ("tuned / SMC", "baseline", [2, 2, 2, 2]),
        ("mppi gains / SMC", "baseline", [1.9, 1.9, 1.9, 1.9]),  # not classical: never the reference
        ("oracle gains / SMC [privileged]", "privileged", [1, 1, 1, 1]),
        ("agent", "sweep", [1.5, 1.5, 2, 2]),
    ]
    board = _board(lb, rows, reference="best")
    assert board["reference"] == "tuned / SMC" and board["bound"].startswith("oracle gains")
    by = {r["label"]: r for r in board["rows"]}
    assert by["agent"]["headroom_closed"]["point"] == pytest.approx(0.25)  # (0.5 + 0.5) / 4
    assert by["tuned / ASMC"]["headroom_closed"]["point"] == pytest.approx(-1.0)
    assert by["oracle gains / SMC [privileged]"]["headroom_closed"]["point"] == pytest.approx(1.0)
    # Per fault kind (faults on the odd seeds): each kind has one entry closed half-way and one not at all.
    split = by["agent"]["headroom_closed_by"]
    assert split["none"]["point"] == pytest.approx(0.25) and split["kinematic_loe"]["point"] == pytest.approx(0.25)
    md = lb.markdown(board)
    assert "headroom closed" in md and "25 %" in md


def test_the_headroom_in_divergences_the_bound_avoids_is_counted():
    """Entries the reference diverges on and the bound finishes, and their share of the
    headroom Σ(ref − bound)."""
    lb = load_script("leaderboard")
    rows = [
        ("tuned / SMC", "baseline", [12, 2, 11, 2]),  # diverges on entries 0 and 2
        ("oracle gains / SMC [privileged]", "privileged", [1, 1, 11, 1]),  # on entry 2 too
        ("agent", "sweep", [2, 2, 2, 2]),
    ]
    board = _board(lb, rows, reference="best", diverged_from=10)
    dh = board["divergence_headroom"]
    assert (dh["reference_diverged"], dh["bound_diverged"], dh["both_diverged"], dh["avoided"]) == (2, 1, 1, 1)
    assert dh["share_of_headroom"] == pytest.approx(11 / 13)  # gaps 11, 1, 0, 1
    assert "the 1 entries the reference diverges on and the bound finishes hold 85 % of the headroom" in lb.markdown(
        board
    )


def test_privileged_rows_are_listed_after_the_fair_ones_and_unranked():
    lb = load_script("leaderboard")
    board = _board(
        lb, [("ref", "baseline", [2, 2, 2, 2]), ("cheat", "privileged", [0.1] * 4), ("agent", "sweep", [1, 1, 3, 1])]
    )
    assert [r["label"] for r in board["rows"]] == ["agent", "ref", "cheat"]
    md = lb.markdown(board)
    lines = [line for line in md.splitlines() if line.startswith("| ") and "method" not in line]
    assert lines[0].startswith("| 1 | agent") and lines[1].startswith("| 2 | ref")
    assert lines[2].startswith("| priv. | cheat")


def test_leaderboard_updates_the_readme_between_markers(tmp_path):
    lb = load_script("leaderboard")
    readme = tmp_path / "README.md"
    readme.write_text("intro\n<!-- leaderboard:t -->\nold table\n<!-- /leaderboard:t -->\nrest\n")
    lb.update_tables(str(readme), {"t": "| new |\n"}, "cmd")
    text = readme.read_text()
    assert "old table" not in text and "| new |" in text and text.startswith("intro") and text.endswith("rest\n")
    with pytest.raises(SystemExit, match="markers"):
        lb.update_tables(str(readme), {"ood": "x"}, "cmd")
    assert np.isfinite(_board(lb, [("ref", "baseline", [1, 2, 3, 4])])["rows"][0]["score_mean"]["point"])


def test_train_recipe_fills_the_flags_not_given_and_the_given_ones_win():
    train = load_script("train")
    a = train.parse_args(["--recipe", "residual-score"])
    assert (a.action_mode, a.reward_mode, a.k0, a.zero_init_head, a.log_std_init) == (
        "gains",
        "score",
        "tuned",
        True,
        -2.0,
    )
    assert (a.value_warmup_steps, a.residual_bound) == (50_000, 1.0)
    kw = train.env_kwargs(a)
    assert kw["reward_mode"] == "score" and kw["core_config"] == {"k0": list(baselines.tuned_gains("asmc"))}
    b = train.parse_args(["--recipe", "residual-score", "--log-std-init", "-1.5", "--value-warmup-steps=0"])
    assert (b.log_std_init, b.value_warmup_steps, b.reward_mode) == (-1.5, 0, "score")
    plain = train.parse_args([])
    assert (plain.recipe, plain.reward_mode, plain.zero_init_head, plain.value_warmup_steps) == (
        None,
        "shaped",
        False,
        0,
    )
    assert (plain.residual_bound, plain.action_rate_penalty, plain.eval_entries, plain.log_std_init) == (
        1.0,
        0.0,
        0,
        -1.0,
    )
    with pytest.raises(SystemExit, match="--recipe"):
        train.parse_args(["--recipe", "fast"])
    # a run's saved config, turned back into flags by sweep.py, is the same config
    sweep = load_script("sweep")
    saved = json.loads(json.dumps(vars(b)))
    assert vars(train.parse_args(sweep.train_flags(saved).split())) == saved


@pytest.mark.parametrize(
    "argv, message",
    [
        (["--recipe", "residual-score", "--action-mode", "torques"], "needs --action-mode gains"),
        (["--residual-bound", "0.5", "--action-mode", "torques"], "needs --action-mode gains"),
        (["--residual-bound", "1.5"], "must lie in"),
        (["--residual-bound", "0"], "must lie in"),
        (["--value-warmup-steps", "-1"], ">= 0"),
        (["--algo", "a2c"], "--algo"),
    ],
)
def test_train_rejects_flags_that_cannot_mean_what_they_say(argv, message):
    train = load_script("train")
    with pytest.raises(SystemExit, match=message):
        train.check_args(train.parse_args(argv))


def test_leaderboard_names_the_recipe_of_a_sweep(tmp_path):
    lb = load_script("leaderboard")
    for sweep, extra in (("old", {}), ("new", {"recipe": "residual-score", "reward_mode": "score"})):
        for seed in (0, 1):
            run = tmp_path / sweep / "runs" / f"r{seed}"
            (run / "suites" / "t").mkdir(parents=True)
            args = dict(algo="ppo", action_mode="gains", total_timesteps=1000, seed=seed, k0="tuned", **extra)
            (run / "config.json").write_text(json.dumps({"args": args}))
            eps = [{"name": "e0", "seed": 0, "score": 1.0}]
            (run / "suites" / "t" / "results.json").write_text(json.dumps({"policies": {"p": {"episodes": eps}}}))
    rows = lb.sweep_rows([str(tmp_path / "old"), str(tmp_path / "new")], ["t"])
    assert sorted(r.label for r in rows) == [
        "PPO gains / ASMC (1k) K0=tuned",
        "PPO gains / ASMC (1k) K0=tuned, residual-score",
    ]
    assert all(len(r.runs["t"]) == 2 for r in rows)


def test_grid_probe_rows_are_the_grid_chosen_in_sample_and_the_tuned_row_is_the_tuned_smc(tmp_path):
    """grid_probe.py on 4 test entries: the a = 0 constant scores exactly the tuned SMC
    row, and every richer in-sample choice (one constant, one per fault kind, one per
    entry) scores no worse than the one before; with a headroom cache, the fraction closed
    is (tuned − row) / (tuned − oracle) on the same entries."""
    import ddmr_env
    from ddmr_env.suites import load_suite

    gp = load_script("grid_probe")
    p = gp.probe("test", 4)
    assert len(p["exponents"]) == 27 and all(len(s) == 4 for s in p["scores"])
    tuned = ddmr_env.evaluate("tuned", suite=load_suite("test")[:4], progress=False, inner_controller="smc")
    j = p["exponents"].index([0.0, 0.0, 0.0])
    assert p["scores"][j] == [e["score"] for e in tuned["episodes"]]
    oracle = np.array(p["scores"]).min(axis=0) - 0.1
    a = gp.analyse(p, oracle)
    means = [a["rows"][r]["mean"] for r in ("tuned", "best constant", "best constant per fault kind", "per-entry best")]
    assert means == sorted(means, reverse=True) and means[-1] < means[0]
    gap = means[0] - oracle.mean()
    assert a["rows"]["per-entry best"]["headroom_closed"] == pytest.approx((means[0] - means[-1]) / gap)
    assert a["rows"]["tuned"]["headroom_closed"] == 0.0
    text = gp.markdown(a)
    assert "| tuned |" in text and "headroom closed" in text


def test_grid_probe_choose_on_scores_here_the_constants_chosen_there():
    """--choose-on: the one constant and the per-kind constants of the other suite's probe,
    scored on this suite's entries (a kind the other suite lacks gets its one constant);
    out of sample they can be worse than this suite's own choice, never better."""
    import itertools

    gp = load_script("grid_probe")
    exps = [[float(x) for x in a] for a in itertools.product((-0.3, 0.0, 0.3), repeat=3)]
    rng = np.random.default_rng(0)

    def fake(suite, kinds):
        s = rng.uniform(1.0, 2.0, size=(27, len(kinds)))
        return {"suite": suite, "kinds": kinds, "exponents": exps, "scores": s.tolist(), "diverged": (s > 1.9).tolist()}

    there = fake("v", ["bias", "bias", "stuck"])
    here = fake("h", ["bias", "stuck", "torque_loe", "torque_loe"])
    c = gp.choices(there)
    sv = np.array(there["scores"])
    assert c["one"] == exps[int(np.argmin(sv.mean(1)))]
    assert c["per_kind"]["stuck"] == exps[int(np.argmin(sv[:, 2]))]
    a = gp.analyse(here, None, c)
    sh = np.array(here["scores"])
    one = a["rows"]["best constant, chosen on v"]["mean"]
    assert one == pytest.approx(sh[exps.index(c["one"])].mean())
    picks = [c["per_kind"]["bias"], c["per_kind"]["stuck"], c["one"], c["one"]]
    want = np.mean([sh[exps.index(e), k] for k, e in enumerate(picks)])
    assert a["rows"]["best constant per fault kind, chosen on v"]["mean"] == pytest.approx(want)
    assert one >= a["rows"]["best constant"]["mean"]


@pytest.mark.slow
def test_grid_probe_rescue_of_a_latch_changes_only_the_episodes_whose_gate_opens():
    """grid_probe.py --rescue-of the shipped latch on test and ood entries: where the
    policy's peak position error stays below the gate's ramp (g = 0 throughout) every
    constant rescue replays the policy's episode exactly; where the gate opens the
    constants differ. The richer in-sample choices are no worse than the coarser ones,
    and falling back per kind to a constant is never worse than the policy."""
    import pathlib

    import ddmr_env
    from ddmr_env.policy import load_policy
    from ddmr_env.suites import load_suite

    gp = load_script("grid_probe")
    latch = pathlib.Path(__file__).resolve().parents[1] / "training" / "models" / "ars_latch"
    pol = load_policy(latch)
    closed_below = pol.threshold - pol.width / 2
    seen = {"closed": 0, "open": 0}
    for suite in ("test", "ood"):
        p = gp.probe(suite, 3, str(latch))
        own = ddmr_env.evaluate(pol, suite=load_suite(suite)[:3], progress=False, **pol.env_kwargs)["episodes"]
        assert p["policy"]["scores"] == [e["score"] for e in own]
        s = np.array(p["scores"])
        for k, e in enumerate(own):
            if e["max_position_error"] < closed_below:
                seen["closed"] += 1
                assert set(s[:, k]) == {e["score"]}
            elif e["max_position_error"] > pol.threshold + pol.width:
                seen["open"] += 1
                assert len(set(s[:, k])) > 1
        a = gp.analyse(p, np.array(p["tuned_smc"]["scores"]) - 1.0)
        rows = a["rows"]
        means = [rows[r]["mean"] for r in ("best constant", "best constant per fault kind", "per-entry best")]
        assert means == sorted(means, reverse=True)
        assert (
            rows["the policy, per kind the better of it and the kind's constant"]["mean"] <= rows["the policy"]["mean"]
        )
        assert rows["tuned"]["headroom_closed"] == 0.0
        assert "the policy" in gp.markdown(a)
    assert seen["closed"] and seen["open"]


def test_a_policy_folder_outside_training_models_is_ranked_but_not_called_shipped(tmp_path):
    import shutil

    lb = load_script("leaderboard")
    shipped = lb.ROOT + "/training/models/ars_gains"
    assert lb.shipped_row(shipped, []).label == "shipped ars_gains"
    other = tmp_path / "ood_ensemble"
    other.mkdir()
    shutil.copy(shipped + "/policy.json", other / "policy.json")
    row = lb.shipped_row(str(other), [])
    assert row.label == "policy ood_ensemble" and row.kind == "shipped"
