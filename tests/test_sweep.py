"""Ray Tune sweeps: ``training/sweep.py --smoke`` end to end, its resume after a kill,
``training/tune_baselines.py --smoke`` and ``training/leaderboard.py`` on the result."""

from __future__ import annotations

import glob
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

pytest.importorskip("ray.tune")
pytest.importorskip("optuna")

ROOT = Path(__file__).resolve().parents[1]
SWEEP = ROOT / "training" / "sweep.py"

# Ray Tune sweeps and the baseline search: about 75 s together (make test-fast skips them).
pytestmark = pytest.mark.slow


def _sweep_cmd(storage, *extra):
    return [
        sys.executable,
        str(SWEEP),
        "--smoke",
        "--concurrency",
        "1",
        "--storage",
        str(storage),
        "--name",
        "t",
        *extra,
    ]


def _run_dirs(storage):
    return sorted(glob.glob(str(Path(storage) / "t" / "runs" / "DDMRFault-v0__*__b1024")))


def _wait_for(pred, timeout, proc):
    t0 = time.time()
    while time.time() - t0 < timeout:
        if pred():
            return True
        if proc.poll() is not None:
            return False
        time.sleep(0.05)
    return False


@pytest.fixture(scope="module")
def killed_and_resumed(tmp_path_factory):
    """A smoke sweep killed (the whole process group, Ray included) once the second
    trial has written its first checkpoint, then the same command run again."""
    storage = tmp_path_factory.mktemp("sweeps")
    proc = subprocess.Popen(
        _sweep_cmd(storage),
        cwd=ROOT,
        start_new_session=True,
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
    )
    second = lambda: glob.glob(str(Path(storage) / "t" / "runs" / "*__s1__b1024" / "checkpoints" / "model_*_steps.zip"))  # noqa: E731
    reached = _wait_for(second, 300, proc)
    if proc.poll() is None:
        os.killpg(proc.pid, signal.SIGKILL)
    # Whether the second training had already finished when the kill came (a race with
    # its last 512 steps): it then must not be trained again, else it must resume.
    finished = bool(glob.glob(str(Path(storage) / "t" / "runs" / "*__s1__b1024" / "model.zip")))
    out1 = proc.communicate()[0]
    assert reached, f"the sweep ended before its second trial checkpointed:\n{out1[-3000:]}"
    res = subprocess.run(_sweep_cmd(storage), cwd=ROOT, capture_output=True, text=True, timeout=600)
    return storage, res, finished


def test_smoke_sweep_resumes_after_a_kill_and_finishes_every_trial(killed_and_resumed):
    storage, res, _ = killed_and_resumed
    assert res.returncode == 0, res.stdout[-3000:] + res.stderr[-3000:]
    assert "resuming the sweep" in res.stdout
    assert "2 trials" in res.stdout and "0 errored" in res.stdout
    runs = _run_dirs(storage)
    assert [os.path.basename(r).split("__")[3] for r in runs] == ["s0", "s1"]
    for r in runs:
        # Each trial writes train.py's run folder plus its evaluation.
        for f in ("config.json", "model.zip", "vecnormalize.pkl"):
            assert os.path.exists(os.path.join(r, f)), (r, f)
        with open(os.path.join(r, "suites", "paper", "results.json")) as f:
            pol = next(iter(json.load(f)["policies"].values()))
        assert len(pol["episodes"]) == 1 and pol["episodes"][0]["score"] > 0


def test_interrupted_training_continued_from_its_checkpoint(killed_and_resumed):
    storage, _, _ = killed_and_resumed
    log = Path(storage) / "t" / "runs" / "DDMRFault-v0__ppo__gains__s1__b1024.log"
    text = log.read_text()
    # The killed trial's training either ran on to the end (its worker outlives the
    # driver for a moment) and the restored trial only evaluated it, or it died and the
    # restored trial resumed it from its checkpoint: never trained twice, never from zero.
    assert text.count("trained 1024 steps") <= 1, text[-2000:]
    assert text.count("--resume") == 0 and text.count("resuming") <= 1, text[-2000:]
    from stable_baselines3 import PPO

    model = PPO.load(Path(_run_dirs(storage)[1]) / "model.zip", device="cpu")
    assert model.num_timesteps == 1024
    with open(Path(_run_dirs(storage)[1]) / "config.json") as f:
        assert json.load(f)["args"]["total_timesteps"] == 1024


def test_tune_baselines_smoke_and_leaderboard(tmp_path, killed_and_resumed):
    storage, _, _ = killed_and_resumed
    res = subprocess.run(
        [
            sys.executable,
            str(ROOT / "training" / "tune_baselines.py"),
            "--smoke",
            "--controllers",
            "smc",
            "--storage",
            str(tmp_path / "tb"),
        ],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert res.returncode == 0, res.stdout[-3000:] + res.stderr[-3000:]
    assert "smc: K = (" in res.stdout and "after 2 trials" in res.stdout
    out = tmp_path / "lb"
    res = subprocess.run(
        [
            sys.executable,
            str(ROOT / "training" / "leaderboard.py"),
            "--sweeps",
            str(Path(storage) / "t"),
            "--suites",
            "paper",
            "--shipped",
            "None",
            "--out",
            str(out),
        ],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert res.returncode == 0, res.stdout[-3000:] + res.stderr[-3000:]
    md = (out / "leaderboard.md").read_text()
    assert "PPO gains / ASMC (1k)" in md and "tuned / ASMC" in md and "0 (ref)" in md
    board = json.loads((out / "leaderboard.json").read_text())["boards"][0]
    ppo = next(r for r in board["rows"] if r["label"].startswith("PPO"))
    assert ppo["runs"] == 2
    assert (out / "profile_paper.png").exists() and (out / "iqm_paper.png").exists()
