"""training/distill.py: the oracle's episodes replay exactly through the student's env,
and the saved student is the epoch the validation score selected."""

import json

import numpy as np
import pytest

pytest.importorskip("stable_baselines3")

from test_training import load_script  # noqa: E402


@pytest.mark.slow  # training/distill.py trains a student end to end
def test_distill_smoke_saves_the_selected_student(tmp_path):
    from stable_baselines3 import PPO
    from stable_baselines3.common.vec_env import VecNormalize

    import ddmr_env
    from ddmr_env.sb3 import DDMRVecEnv
    from ddmr_env.suites import load_suite

    mod = load_script("distill")
    out = tmp_path / "d"
    argv = [
        "--out", str(out), "--episodes", "3", "--epochs", "3", "--episode-seconds", "2",
        "--planner-samples", "2", "--planner-iterations", "1", "--validation-entries", "2", "--num-threads", "1",
    ]  # fmt: skip
    rep = mod.main(argv)
    hist = json.loads((out / "history.json").read_text())
    assert [h["epoch"] for h in hist["epochs"]] == [1, 2, 3]
    scores = [h["validation_score"] for h in hist["epochs"]]
    assert rep["best_validation_score"] == min(scores)
    # The cached teacher is reused: a second run plans nothing and replays the same data.
    t = json.loads((out / "teacher.json").read_text())
    assert len(t["episodes"]) == 3 and all(len(e["actions"]) == 40 for e in t["episodes"])
    args = mod.parse_args(argv)
    assert mod.teacher(args) == t["episodes"]
    # The saved model, with its frozen statistics, scores the selected epoch's validation score.
    kw = mod.env_kwargs(args)
    vn = VecNormalize.load(str(out / "vecnormalize.pkl"), DDMRVecEnv(1, **kw))
    vn.training = False
    model = PPO.load(str(out / "model.zip"), device="cpu")

    def act(o):
        a, _ = model.predict(vn.normalize_obs(np.asarray(o, np.float32)[None]), deterministic=True)
        return a[0]

    r = ddmr_env.evaluate(act, suite=load_suite("validation")[:2], progress=False, **kw)
    assert r["aggregate"]["score"]["mean"] == pytest.approx(rep["best_validation_score"], rel=1e-6)
    cfg = json.loads((out / "config.json").read_text())
    assert cfg["env_kwargs"]["obs_history"] == 10 and cfg["args"]["algo"] == "ppo"


def test_a_replay_that_is_not_the_teachers_episode_is_refused(tmp_path):
    mod = load_script("distill")
    args = mod.parse_args(["--out", str(tmp_path), "--episode-seconds", "2"])
    from ddmr_env import _core

    entry = {"name": "x", "seed": 5, "scenario": json.loads(_core.sample_scenario_json("random", 5))}
    fake = {"entry": entry, "score": 123.0, "actions": [[0.0, 0.0, 0.0]] * 40}
    with pytest.raises(RuntimeError, match="not the teacher's episode"):
        mod.replay(args, fake)
