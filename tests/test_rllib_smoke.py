"""training/rllib_ppo.py (PPO on RLlib's new API stack) at a tiny budget: train with one
remote env runner (the path a cluster takes: the env is built from the registered
creator in another process), checkpoint, evaluate with ``ddmr_env.evaluate`` on the
first 2 entries of ``validation``, then resume from the checkpoint for one more
iteration. Skipped when RLlib is not installed (``pip install -e ".[rllib]"``).
"""

from __future__ import annotations

import importlib.util
import json
import math
import sys

import pytest

from conftest import ROOT

ray = pytest.importorskip("ray")
pytest.importorskip("ray.rllib")

SCRIPT = ROOT / "training" / "rllib_ppo.py"
EVAL_EPISODES = 2

# Ray RLlib (the smoke run about 17 s; make test-fast skips the module).
pytestmark = pytest.mark.slow


def load_script():
    """training/rllib_ppo.py as a module (registered in sys.modules for dataclasses)."""
    name = "_ddmr_training_rllib_ppo"
    if name in sys.modules:
        return sys.modules[name]
    spec = importlib.util.spec_from_file_location(name, SCRIPT)
    mod = importlib.util.module_from_spec(spec)
    sys.modules[name] = mod
    try:
        spec.loader.exec_module(mod)
    except BaseException:
        del sys.modules[name]
        raise
    return mod


@pytest.fixture(scope="module")
def local_ray():
    """One local Ray for the module (main() reuses a running Ray and leaves it up)."""
    ray.init(address="local", num_cpus=2, include_dashboard=False, logging_level="WARNING")
    try:
        yield
    finally:
        ray.shutdown()


def read(path):
    with open(path) as f:
        return json.load(f)


def test_smoke_train_checkpoint_evaluate_resume(local_ray, tmp_path):
    mod = load_script()
    run = tmp_path / "run"
    flags = ["--smoke", "--num-env-runners", "1", "--eval-episodes", str(EVAL_EPISODES), "--out", str(run)]
    first = mod.main(flags)

    ckpt = run / mod.CHECKPOINT
    assert ckpt.is_dir() and (ckpt / "algorithm_state.pkl").exists()
    assert (ckpt / "learner_group" / "learner" / "rl_module" / "default_policy").is_dir()

    ev = read(run / "eval.json")
    assert ev["suite"] == f"validation[:{EVAL_EPISODES}]"
    assert len(ev["episodes"]) == EVAL_EPISODES
    for e in ev["episodes"]:
        assert e["rmse_position"] is not None and math.isfinite(e["rmse_position"])
    assert ev["env_kwargs"]["action_mode"] == "gains"

    res = read(run / "result.json")
    assert res["iterations"] == 1
    assert res["timesteps"] > 0
    assert res["eval_episodes"] == EVAL_EPISODES
    assert math.isfinite(res["eval"]["rmse_position"])
    assert res == first
    cfg = read(run / "config.json")
    assert cfg["num_env_runners"] == 1 and cfg["train_batch_size"] == mod.SMOKE["train_batch_size"]

    # Resume: the run's config, the checkpoint's state, one more iteration.
    second = mod.main(["--resume", str(run), "--iterations", "2", "--eval-episodes", str(EVAL_EPISODES)])
    assert second["iterations"] == 2
    assert second["timesteps"] > res["timesteps"]
    assert len((run / "progress.jsonl").read_text().splitlines()) == 2
    assert read(run / "config.json")["iterations"] == 2


def test_json_safe_and_flags():
    mod = load_script()
    assert mod.json_safe({"a": float("nan"), "b": [1.0, float("inf")], "c": 2}) == {"a": None, "b": [1.0, None], "c": 2}
    a = mod.parse_args(["--smoke", "--num-env-runners", "3"])
    assert a.iterations == 1 and a.num_env_runners == 3  # --smoke fills only the flags not given
    a = mod.parse_args(["--action-mode", "torques", "--lambda", "0.9"])
    assert a.action_mode == "torques" and a.lambda_ == 0.9 and a.address is None and a.iterations == 100
