"""rl-zoo3 with the shipped hyperparameters (train / enjoy / record_video at a tiny
budget) and the CleanRL-style script training/cleanrl_ppo.py, each run unmodified as a
user runs it."""

import inspect
import json
import os
import subprocess
import sys

import pytest
import yaml

from ddmr_env import hyperparams
from ddmr_env.zoo import zoo_argv

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
ZOO_KEYS = {"n_envs", "n_timesteps", "policy", "normalize"}  # read by rl-zoo3, not SB3


def _run(args, cwd, timeout=600):
    out = subprocess.run([sys.executable, *args], cwd=cwd, capture_output=True, text=True, timeout=timeout)
    assert out.returncode == 0, f"{args} failed:\n{out.stdout[-3000:]}\n{out.stderr[-3000:]}"
    return out


@pytest.mark.parametrize("algo", hyperparams.ALGOS)
def test_hyperparameter_files_name_real_sb3_arguments(algo):
    sb3 = pytest.importorskip("stable_baselines3")
    with open(hyperparams.path(algo)) as f:
        conf = yaml.load(f, Loader=yaml.UnsafeLoader)
    hp = conf["DDMRFault-v0"]
    cls = getattr(sb3, algo.upper())
    params = set(inspect.signature(cls.__init__).parameters)
    unknown = set(hp) - ZOO_KEYS - params
    assert not unknown, f"{algo}.yml: not {cls.__name__} arguments: {unknown}"
    assert hp["normalize"] is True and hp["policy"] == "MlpPolicy"
    eval(hp["policy_kwargs"], {"dict": dict})  # the zoo evals this string


def test_zoo_argv_adds_the_packaged_conf_file():
    assert zoo_argv("train", ["--algo", "sac"])[-2:] == ["--conf-file", hyperparams.path("sac")]
    assert zoo_argv("train", ["--env", "DDMRFault-v0"])[-1] == hyperparams.path("ppo")  # zoo default algo
    assert zoo_argv("train", ["--algo", "ppo", "--conf-file", "mine.yml"]) == [
        "--algo",
        "ppo",
        "--conf-file",
        "mine.yml",
    ]
    assert zoo_argv("enjoy", ["--algo", "ppo"]) == ["--algo", "ppo"]
    with pytest.raises(ValueError, match="unknown command"):
        zoo_argv("push_to_hub", [])
    with pytest.raises(ValueError, match="no hyperparameter file"):
        hyperparams.path("dqn")


@pytest.mark.slow  # rl-zoo3 training runs: 11-25 s each
def test_rl_zoo3_trains_enjoys_and_records_with_the_shipped_ppo_file(tmp_path):
    pytest.importorskip("rl_zoo3")
    pytest.importorskip("moviepy")
    tiny = ["-n", "256", "--hyperparams", "n_envs:2", "n_steps:64", "batch_size:64", "n_epochs:1"]
    _run(
        [
            "-m",
            "rl_zoo3.train",
            "--algo",
            "ppo",
            "--env",
            "DDMRFault-v0",
            "--gym-packages",
            "ddmr_env",
            "--conf-file",
            hyperparams.path("ppo"),
            "-f",
            "logs",
            "--seed",
            "0",
            "--eval-freq",
            "-1",
            *tiny,
        ],
        cwd=tmp_path,
    )
    run = tmp_path / "logs" / "ppo" / "DDMRFault-v0_1"
    assert (run / "DDMRFault-v0.zip").exists() and (run / "DDMRFault-v0" / "vecnormalize.pkl").exists()
    with open(run / "DDMRFault-v0" / "config.yml") as f:
        used = dict(yaml.load(f, Loader=yaml.UnsafeLoader))
    assert used["target_kl"] == 0.02 and used["gamma"] == 0.98  # from the packaged file
    assert used["n_steps"] == 64  # the command line's override
    out = _run(
        [
            "-m",
            "rl_zoo3.enjoy",
            "--algo",
            "ppo",
            "--env",
            "DDMRFault-v0",
            "--gym-packages",
            "ddmr_env",
            "-f",
            "logs",
            "--no-render",
            "-n",
            "30",
            "--deterministic",
        ],
        cwd=tmp_path,
    )
    assert "Loading running average" in out.stdout
    _run(
        [
            "-m",
            "ddmr_env.zoo",
            "record_video",
            "--algo",
            "ppo",
            "--env",
            "DDMRFault-v0",
            "-f",
            "logs",
            "-n",
            "20",
            "-o",
            "videos",
        ],
        cwd=tmp_path,
    )
    videos = list((tmp_path / "videos").glob("*.mp4"))
    assert videos and videos[0].stat().st_size > 1000


@pytest.mark.slow  # rl-zoo3 training runs: 11-25 s each
@pytest.mark.parametrize("algo", ["sac", "td3"])
def test_rl_zoo3_trains_off_policy_with_the_shipped_file(tmp_path, algo):
    pytest.importorskip("rl_zoo3")
    _run(
        [
            "-m",
            "ddmr_env.zoo",
            "train",
            "--algo",
            algo,
            "--env",
            "DDMRFault-v0",
            "-f",
            "logs",
            "--seed",
            "0",
            "--eval-freq",
            "-1",
            "-n",
            "200",
            "--hyperparams",
            "n_envs:1",
            "learning_starts:100",
            "batch_size:32",
            "policy_kwargs:dict(net_arch=[32,32])",
        ],
        cwd=tmp_path,
    )
    run = tmp_path / "logs" / algo / "DDMRFault-v0_1"
    assert (run / "DDMRFault-v0.zip").exists()
    with open(run / "DDMRFault-v0" / "config.yml") as f:
        used = dict(yaml.load(f, Loader=yaml.UnsafeLoader))
    assert used["buffer_size"] == 300000 and used["gamma"] == 0.98


@pytest.mark.slow  # the CleanRL script end to end
def test_cleanrl_script_runs_unmodified_at_a_tiny_budget(tmp_path):
    pytest.importorskip("torch")
    pytest.importorskip("tyro")
    out = _run(
        [
            os.path.join(ROOT, "training", "cleanrl_ppo.py"),
            "--total-timesteps",
            "1024",
            "--num-envs",
            "2",
            "--num-steps",
            "256",
            "--eval-suite",
            "paper",
            "--runs-dir",
            str(tmp_path / "runs"),
        ],
        cwd=tmp_path,
    )
    runs = list((tmp_path / "runs").iterdir())
    assert len(runs) == 1 and runs[0].name.startswith("DDMRFault-v0__cleanrl_ppo__1__")
    assert any(p.name.startswith("events.out.tfevents") for p in runs[0].iterdir())
    assert (runs[0] / "agent.pt").exists()
    with open(runs[0] / "eval.json") as f:
        ev = json.load(f)
    assert ev["suite"] == "paper" and ev["global_step"] == 1024
    assert ev["aggregate"]["score"]["n"] == 1
    # episodes ended during training and were logged from the batched final_info
    assert "episodic_return=" in out.stdout
