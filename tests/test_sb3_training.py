"""``ddmr_env.sb3_training`` (docs/env.md "Training aids"): checkpoint selection by the
validation score, the residual warm start (zero mean head, value warm-up, the bound on
the residual), the gain-rate penalty; and train.py's recipe, and sweep.py's
``--export-best``, built on them. Small and fast: a few thousand env steps at most."""

from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np
import pytest
import torch

pytest.importorskip("stable_baselines3")

from stable_baselines3 import PPO, SAC, TD3  # noqa: E402
from stable_baselines3.common.vec_env import VecEnvWrapper, VecNormalize  # noqa: E402

import ddmr_env  # noqa: E402
from conftest import assert_bitwise_equal  # noqa: E402
from ddmr_env import load_suite  # noqa: E402
from ddmr_env.baselines import tuned_gains  # noqa: E402
from ddmr_env.sb3 import DDMRVecEnv  # noqa: E402
from ddmr_env.sb3_training import (  # noqa: E402
    ActionRatePenalty,
    BoundedActions,
    ScoreHistory,
    ValidationScoreCallback,
    ValueWarmup,
    actor_parameters,
    deterministic_actor,
    frozen_obs_normalizer,
    zero_mean_head,
)
from test_training import load_script  # noqa: E402

TUNED_K0 = {"core_config": {"k0": list(tuned_gains("asmc"))}}
METRIC_KEYS = ("score", "rmse_position", "post_fault_rmse", "effort", "chattering", "saturation", "return", "diverged")
SMALL = dict(seed=0, device="cpu")


def _stepped_vecnormalize(venv, steps=40, seed=0):
    """A VecNormalize whose statistics have moved off (0, 1), so that it matters."""
    vn = VecNormalize(venv)
    vn.seed(seed)
    vn.reset()
    rng = np.random.default_rng(seed)
    for _ in range(steps):
        vn.step(rng.uniform(-1, 1, (venv.num_envs,) + venv.action_space.shape).astype(np.float32))
    return vn


def _model(algo, venv, **kw):
    if algo is PPO:
        return PPO("MlpPolicy", venv, n_steps=64, batch_size=64, n_epochs=1, **SMALL, **kw)
    kw.setdefault("policy_kwargs", {"net_arch": [64, 64]})
    return algo("MlpPolicy", venv, learning_starts=32, batch_size=32, buffer_size=2000, **SMALL, **kw)


def _metrics(result):
    return [{k: e[k] for k in METRIC_KEYS} for e in result["episodes"]]


# --- the zero mean head -----------------------------------------------------------------


@pytest.mark.parametrize("bound", [1.0, 0.4])
@pytest.mark.parametrize("algo", [PPO, SAC, TD3], ids=["ppo", "sac", "td3"])
def test_untrained_zero_head_policy_is_exactly_the_tuned_baseline(algo, bound):
    """With K0 = the tuned gains and the mean head zeroed, a freshly built policy acts
    a = 0 whatever it observes (normalised observations included), so its deterministic
    evaluation is the tuned constant-gains baseline, every metric bit for bit."""
    entries = load_suite("validation")[:2]
    kw = dict(TUNED_K0, reward_mode="score")
    venv = DDMRVecEnv(2, **kw)
    if bound < 1:
        venv = BoundedActions(venv, bound)
    vn = _stepped_vecnormalize(venv)
    model = _model(algo, vn, **({"policy_kwargs": {"log_std_init": -2.0}} if algo is PPO else {}))
    before = ddmr_env.evaluate(model, entries[:1], progress=False, obs_transform=frozen_obs_normalizer(vn), **kw)
    zero_mean_head(model, log_std=None if algo is TD3 else -2.0)
    got = ddmr_env.evaluate(model, entries, progress=False, obs_transform=frozen_obs_normalizer(vn), **kw)
    tuned = ddmr_env.evaluate("tuned", entries, progress=False, reward_mode="score")
    assert_bitwise_equal(_metrics(got), _metrics(tuned))
    # not vacuous: the same policy before the head was zeroed moves the gains
    assert _metrics(before)[0]["score"] != _metrics(tuned)[0]["score"]
    if algo is SAC:  # SB3's SAC ignores log_std_init without gSDE: the warm start sets it
        actor = model.policy.actor
        assert torch.all(actor.log_std.weight == 0) and torch.all(actor.log_std.bias == -2.0)
    if algo is TD3:
        for p, q in zip(model.policy.actor.parameters(), model.policy.actor_target.parameters()):
            assert torch.equal(p, q)


def test_zero_mean_head_needs_a_box_symmetric_about_zero():
    class Shifted(VecEnvWrapper):
        def __init__(self, venv):
            from gymnasium import spaces

            super().__init__(venv, action_space=spaces.Box(-1.0, 0.5, (3,), np.float32))

        def reset(self):
            return self.venv.reset()

        def step_wait(self):
            return self.venv.step_wait()

    model = PPO("MlpPolicy", Shifted(DDMRVecEnv(1)), n_steps=64, batch_size=64, **SMALL)
    with pytest.raises(ValueError, match="symmetric"):
        zero_mean_head(model)


@pytest.mark.parametrize("algo", [PPO, SAC, TD3], ids=["ppo", "sac", "td3"])
def test_deterministic_actor_is_predict_bit_for_bit(algo):
    model = _model(algo, BoundedActions(DDMRVecEnv(1), 0.4))
    act = deterministic_actor(model)
    rng = np.random.default_rng(1)
    obs = np.clip(rng.normal(0, 3, (300, 20)), -10, 10).astype(np.float32)
    for o in obs:
        want, _ = model.predict(o, deterministic=True)
        got = act(o)
        assert got.shape == want.shape == (3,) and got.dtype == want.dtype
        assert_bitwise_equal(got, want)
    assert np.abs(np.array([act(o) for o in obs])).max() <= np.float32(0.4)


# --- selection by the validation score ----------------------------------------------------


def test_score_history_keeps_the_lowest_mean_score():
    h = ScoreHistory("validation", ["a", "b"])
    assert h.best is None
    seq = [(100, 3.0), (200, 2.0), (300, 2.5), (400, 2.0), (500, 1.5), (600, 1.9)]
    flags = [h.add(step, score, [score - 0.5, score + 0.5], -score, 0) for step, score in seq]
    assert flags == [True, True, False, False, True, False]  # a tie keeps the earlier checkpoint
    assert h.best["step"] == 500 and h.best["mean_score"] == 1.5
    d = h.to_dict()
    assert d["best"] == {"step": 500, "mean_score": 1.5}
    assert [e["new_best"] for e in d["evaluations"]] == flags
    h.truncate(400)
    assert [e["step"] for e in h.evaluations] == [100, 200, 300, 400] and h.best["step"] == 200
    with pytest.raises(ValueError, match="NaN"):
        h.add(700, float("nan"), [1.0, float("nan")])


def test_score_history_round_trips_through_json(tmp_path):
    h = ScoreHistory("validation", ["a"])
    h.add(10, 1.25, [1.25], -3.5, 1)
    h.save(str(tmp_path / "eval" / "scores.json"))
    back = ScoreHistory.load(str(tmp_path / "eval" / "scores.json"))
    assert back == h and not (tmp_path / "eval" / "scores.json.tmp").exists()


class FakeScores(ValidationScoreCallback):
    """Evaluations with a scripted mean score; records the policy's parameters at each."""

    def __init__(self, scores, **kw):
        super().__init__({}, n_entries=1, **kw)
        self.scores = list(scores)
        self.params = []

    def evaluate_policy(self):
        s = self.scores[len(self.params)]
        self.params.append({k: v.clone() for k, v in self.model.policy.state_dict().items()})
        return {
            "episodes": [{"score": s}],
            "aggregate": {"score": {"mean": s}, "return": {"mean": -s}, "diverged": {"count": 0}},
        }


def test_callback_saves_the_lowest_scoring_checkpoint_and_its_history(tmp_path):
    """A scripted sequence of validation scores: best/ ends up holding the policy of the
    lowest score (not the last, not the first), with its VecNormalize statistics, and
    eval/scores.json records every evaluation."""
    vn = VecNormalize(DDMRVecEnv(2, episode_seconds=2.0))
    model = PPO("MlpPolicy", vn, n_steps=64, batch_size=64, n_epochs=1, **SMALL)
    cb = FakeScores(
        [5.0, 3.0, 4.0, 3.0, 6.0],
        eval_freq=64,
        best_dir=str(tmp_path / "best"),
        history_path=str(tmp_path / "eval" / "scores.json"),
    )
    model.learn(5 * 128, callback=cb)
    rec = json.loads((tmp_path / "eval" / "scores.json").read_text())
    assert [e["step"] for e in rec["evaluations"]] == [128, 256, 384, 512, 640]
    assert [e["mean_score"] for e in rec["evaluations"]] == [5.0, 3.0, 4.0, 3.0, 6.0]
    assert [e["new_best"] for e in rec["evaluations"]] == [True, True, False, False, False]
    assert rec["best"] == {"step": 256, "mean_score": 3.0}
    saved = PPO.load(tmp_path / "best" / "best_model.zip", device="cpu")
    assert saved.num_timesteps == 256
    for k, v in saved.policy.state_dict().items():
        assert torch.equal(v, cb.params[1][k]), k
    assert not all(torch.equal(v, cb.params[0][k]) for k, v in saved.policy.state_dict().items())
    assert (tmp_path / "best" / "vecnormalize.pkl").is_file()
    # a resumed run keeps the history up to its checkpoint and the best among it
    again = FakeScores([], eval_freq=64, history_path=str(tmp_path / "eval" / "scores.json"))
    again.restore(384)
    assert [e["step"] for e in again.history.evaluations] == [128, 256, 384]
    assert again.history.best["step"] == 256


def test_validation_evaluation_leaves_the_training_statistics_and_run_untouched():
    """The callback's evaluation uses its own envs and a frozen copy of the statistics:
    the training VecNormalize (observation and return statistics, running returns) is
    bitwise unchanged by it, and a run with evaluations trains exactly like one without."""

    def run(with_eval):
        vn = VecNormalize(DDMRVecEnv(2, episode_seconds=2.0, **TUNED_K0))
        model = PPO("MlpPolicy", vn, n_steps=64, batch_size=64, n_epochs=2, **SMALL)
        cbs = [ValidationScoreCallback(TUNED_K0, eval_freq=64, n_entries=2)] if with_eval else []
        model.learn(384, callback=cbs)
        return model, vn, cbs

    model, vn, (cb,) = run(True)
    assert [e["step"] for e in cb.history.evaluations] == [128, 256, 384]
    before = (vn.obs_rms.mean.copy(), vn.obs_rms.var.copy(), vn.obs_rms.count, vn.ret_rms.var.copy(), vn.returns.copy())
    cb.evaluate_and_select()
    after = (vn.obs_rms.mean, vn.obs_rms.var, vn.obs_rms.count, vn.ret_rms.var, vn.returns)
    for x, y in zip(before, after):
        assert_bitwise_equal(x, y)
    assert vn.training and vn.norm_reward
    # the same policy evaluated again gives the same record: it is deterministic
    cb.evaluate_and_select()
    assert cb.history.evaluations[-1]["scores"] == cb.history.evaluations[-2]["scores"]
    plain, plain_vn, _ = run(False)
    for (k, v), w in zip(model.policy.state_dict().items(), plain.policy.state_dict().values()):
        assert torch.equal(v, w), k
    assert_bitwise_equal(vn.obs_rms.mean, plain_vn.obs_rms.mean)
    assert_bitwise_equal(vn.ret_rms.var, plain_vn.ret_rms.var)


# --- value warm-up ------------------------------------------------------------------------


def _snapshot(params):
    return [p.detach().clone() for p in params]


def _same(a, b):
    return all(torch.equal(x, y) for x, y in zip(a, b))


@pytest.mark.parametrize("algo", [PPO, SAC], ids=["ppo", "sac"])
def test_value_warmup_freezes_the_actor_then_lets_it_train(algo):
    """Updates at ≤ W steps move the critic only; the first update past W moves the actor."""
    venv = DDMRVecEnv(2, episode_seconds=2.0, **TUNED_K0)
    if algo is PPO:
        model = PPO("MlpPolicy", venv, n_steps=128, batch_size=64, n_epochs=2, **SMALL)
        warm, more = 512, 256  # rollouts of 256 steps: updates at 256, 512 frozen, 768 free
    else:
        model = SAC("MlpPolicy", venv, learning_starts=64, batch_size=32, policy_kwargs={"net_arch": [32, 32]}, **SMALL)
        warm, more = 256, 64
    actor = actor_parameters(model)
    critic = [p for p in model.policy.parameters() if all(p is not q for q in actor)]
    assert actor and critic
    a0, c0 = _snapshot(actor), _snapshot(critic)
    model.learn(warm, callback=ValueWarmup(warm))
    assert _same(_snapshot(actor), a0), "the actor moved during the value warm-up"
    assert not _same(_snapshot(critic), c0), "the critic did not train during the warm-up"
    model.learn(more, callback=ValueWarmup(warm), reset_num_timesteps=False)
    assert not _same(_snapshot(actor), a0), "the actor did not train after the warm-up"
    assert all(p.requires_grad for p in actor)


# --- action wrappers ----------------------------------------------------------------------


def test_bounded_actions_is_the_env_with_the_action_clipped_to_the_bound():
    plain, bounded = DDMRVecEnv(2), BoundedActions(DDMRVecEnv(2), 0.3)
    assert np.all(bounded.action_space.low == np.float32(-0.3)) and np.all(bounded.action_space.high == np.float32(0.3))
    plain.seed(5)
    bounded.seed(5)
    assert_bitwise_equal(plain.reset(), bounded.reset())
    rng = np.random.default_rng(0)
    for _ in range(20):
        a = rng.uniform(-1, 1, (2, 3)).astype(np.float32)
        assert_bitwise_equal(plain.step(np.clip(a, -0.3, 0.3))[:3], bounded.step(a)[:3])
    with pytest.raises(ValueError, match="residual bound"):
        BoundedActions(DDMRVecEnv(1), 1.5)


def test_action_rate_penalty_charges_the_change_of_the_action_from_zero_at_each_reset():
    w = 0.05
    plain, pen = DDMRVecEnv(2, episode_seconds=0.2), ActionRatePenalty(DDMRVecEnv(2, episode_seconds=0.2), w)
    plain.seed(3)
    pen.seed(3)
    plain.reset()
    pen.reset()
    rng = np.random.default_rng(0)
    prev = np.zeros((2, 3))
    ends = 0
    for t in range(10):  # episodes of 4 steps: two resets inside the loop
        a = rng.uniform(-1.2, 1.2, (2, 3)).astype(np.float32)
        _, r0, d0, _ = plain.step(a)
        _, r1, d1, _ = pen.step(a)
        applied = np.clip(a.astype(np.float64), -1, 1)
        want = np.array([w * np.sum((applied[i] - prev[i]) ** 2) for i in range(2)])
        np.testing.assert_allclose(r0 - r1, want, rtol=1e-5, atol=1e-7)
        assert r1.dtype == np.float32 and np.array_equal(d0, d1)
        prev = np.where(d0[:, None], 0.0, applied)
        ends += int(d0.sum())
    assert ends == 4


# --- train.py: the recipe end to end --------------------------------------------------------


def _train(tmp_path, *extra):
    train = load_script("train")
    argv = [
        "--recipe",
        "residual-score",
        "--num-envs",
        "2",
        "--eval-entries",
        "2",
        "--checkpoint-freq",
        "512",
        "--runs-dir",
        str(tmp_path),
        "--run-name",
        "r",
        "--progress-bar",
        "false",
        *extra,
    ]
    run = Path(train.main(argv))
    return run, json.loads((run / "config.json").read_text()), json.loads((run / "eval" / "scores.json").read_text())


def _first_eval_is_the_tuned_baseline(rec):
    entries = load_suite("validation")[:2]
    tuned = ddmr_env.evaluate("tuned", entries, progress=False)
    assert rec["entries"] == [e["name"] for e in entries]
    assert rec["evaluations"][0]["scores"] == [e["score"] for e in tuned["episodes"]]


def test_train_recipe_ppo_smoke(tmp_path):
    """--recipe residual-score (PPO): the resolved config, the score record and best/. The
    first evaluation is the untrained policy, the tuned baseline exactly; the second too,
    since the only update before it fell in the value warm-up; the third has moved."""
    run, cfg, rec = _train(
        tmp_path,
        "--total-timesteps",
        "1536",
        "--n-steps",
        "256",
        "--batch-size",
        "64",
        "--n-epochs",
        "1",
        "--eval-freq",
        "512",
        "--value-warmup-steps",
        "512",
    )
    a = cfg["args"]
    assert (a["recipe"], a["reward_mode"], a["k0"], a["zero_init_head"], a["log_std_init"]) == (
        "residual-score",
        "score",
        "tuned",
        True,
        -2.0,
    )
    assert a["value_warmup_steps"] == 512 and a["residual_bound"] == 1.0  # the given flag wins over the recipe
    assert cfg["env_kwargs"]["reward_mode"] == "score"
    assert cfg["env_kwargs"]["core_config"] == {"k0": list(tuned_gains("asmc"))}
    assert [e["step"] for e in rec["evaluations"]] == [512, 1024, 1536]
    _first_eval_is_the_tuned_baseline(rec)
    assert rec["evaluations"][1]["scores"] == rec["evaluations"][0]["scores"]
    assert rec["evaluations"][2]["scores"] != rec["evaluations"][0]["scores"]
    assert (run / "best" / "best_model.zip").is_file() and (run / "best" / "vecnormalize.pkl").is_file()
    best = PPO.load(run / "best" / "best_model.zip", device="cpu")
    assert best.num_timesteps == rec["best"]["step"]
    assert float(best.policy.log_std.detach().max()) < -1.5  # started at -2


def test_train_recipe_sac_smoke(tmp_path):
    run, cfg, rec = _train(
        tmp_path,
        "--algo",
        "sac",
        "--total-timesteps",
        "400",
        "--learning-starts",
        "100",
        "--batch-size",
        "32",
        "--net-arch",
        "32",
        "32",
        "--buffer-size",
        "1000",
        "--eval-freq",
        "200",
        "--value-warmup-steps",
        "200",
        "--residual-bound",
        "0.5",
    )
    assert cfg["args"]["algo"] == "sac" and cfg["args"]["residual_bound"] == 0.5
    assert [e["step"] for e in rec["evaluations"]] == [200, 400]
    _first_eval_is_the_tuned_baseline(rec)
    best = SAC.load(run / "best" / "best_model.zip", device="cpu")
    assert best.action_space.high.tolist() == [0.5] * 3  # the bound travels with the model
    final = SAC.load(run / "model.zip", device="cpu")
    assert not torch.all(final.policy.actor.mu.weight == 0), "the actor never trained after the warm-up"


# --- sweep.py --export-best ---------------------------------------------------------------


def _fake_run(exp, name, scores=None, fallback=None, entries=("validation-000", "validation-001")):
    run = exp / "runs" / name
    (run / "best").mkdir(parents=True)
    (run / "best" / "best_model.zip").write_text(name)
    (run / "best" / "vecnormalize.pkl").write_text(name)
    (run / "config.json").write_text(json.dumps({"args": {"algo": "ppo", "seed": int(name[-1])}}))
    if scores is not None:
        h = ScoreHistory("validation", list(entries))
        for k, s in enumerate(scores):
            h.add(1000 * (k + 1), s, [s] * len(entries))
        h.save(str(run / "eval" / "scores.json"))
    if fallback is not None:  # an older run: evaluate.py's results on validation
        (run / "suites" / "validation").mkdir(parents=True)
        eps = [{"name": n, "score": fallback} for n in entries]
        doc = {"policies": {name: {"aggregate": {"score": {"mean": fallback}}, "episodes": eps}}}
        (run / "suites" / "validation" / "results.json").write_text(json.dumps(doc))
    return run


def test_export_best_picks_the_run_with_the_lowest_validation_score(tmp_path):
    sweep = load_script("sweep")
    exp = tmp_path / "exp"
    # s0's last checkpoint is its worst, s1 has the lowest best, s2 is an older run
    _fake_run(exp, "s0", scores=[1.2, 0.9, 2.0])
    _fake_run(exp, "s1", scores=[1.0, 0.85, 0.95])
    _fake_run(exp, "s2", fallback=0.88)
    dest = tmp_path / "export"
    chosen = sweep.export_best(str(exp), str(dest), "cmd")
    assert os.path.basename(chosen) == "s1"
    assert (dest / "model.zip").read_text() == "s1" and (dest / "vecnormalize.pkl").read_text() == "s1"
    prov = (dest / "provenance.txt").read_text()
    assert "s0: 0.9000 (eval/scores.json, step 2000)" in prov and "s1: 0.8500 (eval/scores.json, step 2000)" in prov
    assert "s2: 0.8800 (training/evaluate.py)" in prov
    assert "validation mean score by step: 1000: 1.0000, 2000: 0.8500, 3000: 0.9500" in prov
    # scores over other entries are not comparable
    _fake_run(exp, "s3", scores=[0.1], entries=("validation-000",))
    with pytest.raises(SystemExit, match="different entries"):
        sweep.export_best(str(exp), str(tmp_path / "export2"), "cmd")
