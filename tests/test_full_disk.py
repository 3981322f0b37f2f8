"""A full disk loses no run (issue 24): every file the project writes is written to a
temporary file and renamed into place (``ddmr_env._atomic``), and ``train.py --resume``
takes the latest *complete* checkpoint, saying which later ones it skipped and why.

The disk is simulated: ``open`` is patched so that files under the run folder live on
a "disk" that fills up once armed, and a write past its free space writes what fits
and fails with ENOSPC, as a real full disk does.
"""

from __future__ import annotations

import builtins
import errno
import importlib.util
import io
import json
import os
import shutil
import sys
import threading
import zipfile
from pathlib import Path

import pytest

from ddmr_env import _atomic

ROOT = Path(__file__).resolve().parents[1]
TRAINING = ROOT / "training"

# A small PPO run: 2 envs x 256 steps = 512 env steps per rollout, a checkpoint each.
ROLLOUT, TOTAL = 512, 2048


def load_script(name: str):
    modname = f"_ddmr_full_disk_{name}"
    if modname in sys.modules:
        return sys.modules[modname]
    spec = importlib.util.spec_from_file_location(modname, TRAINING / f"{name}.py")
    mod = importlib.util.module_from_spec(spec)
    sys.modules[modname] = mod
    spec.loader.exec_module(mod)
    return mod


class Disk:
    """The folder ``root`` on a disk with ``free`` bytes left (None: not full yet)."""

    def __init__(self, root: str, arm) -> None:
        self.root = os.path.abspath(root) + os.sep
        self.free = None
        self.arm = arm  # called at each open for writing; returns the free bytes to start with, or None
        self.lock = threading.Lock()
        self.failed: list = []

    def holds(self, file) -> bool:
        return not isinstance(file, int) and os.path.abspath(os.fsdecode(file)).startswith(self.root)

    def take(self, n: int, name: str) -> int:
        """How many of n bytes fit; records the failure when not all do."""
        with self.lock:
            if self.free is None:
                return n
            fit = min(n, self.free)
            self.free -= fit
            if fit < n:
                self.failed.append(name)
            return fit


class DiskFile(io.FileIO):
    def __init__(self, disk: Disk, file, mode: str, **kw) -> None:
        super().__init__(file, mode, **kw)
        self.disk = disk
        with disk.lock:
            if disk.free is None:
                disk.free = disk.arm()

    def write(self, b) -> int:
        data = bytes(b)
        fit = self.disk.take(len(data), os.fsdecode(self.name))
        if fit:
            super().write(data[:fit])
        if fit < len(data):
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC), self.name)
        return fit


def disk_open(disk: Disk, real_open):
    def fake_open(file, mode="r", buffering=-1, encoding=None, errors=None, newline=None, closefd=True, opener=None):
        if not any(c in mode for c in "wax+") or not disk.holds(file):
            return real_open(file, mode, buffering, encoding, errors, newline, closefd, opener)
        raw = DiskFile(disk, file, mode.replace("b", "").replace("t", ""), closefd=closefd, opener=opener)
        buf = io.BufferedRandom(raw) if "+" in mode else io.BufferedWriter(raw)
        if "b" in mode:
            return buf
        return io.TextIOWrapper(buf, encoding=encoding, errors=errors, newline=newline)

    return fake_open


def train_argv(runs: Path) -> list:
    return [
        "--total-timesteps",
        str(TOTAL),
        "--num-envs",
        "2",
        "--n-steps",
        "256",
        "--batch-size",
        "64",
        "--n-epochs",
        "1",
        "--eval-freq",
        "0",
        "--checkpoint-freq",
        str(ROLLOUT),
        "--runs-dir",
        str(runs),
        "--run-name",
        "r",
        "--progress-bar",
        "false",
    ]


def test_a_full_disk_mid_checkpoint_loses_nothing_and_resume_reaches_the_budget(tmp_path, capsys):
    from stable_baselines3 import PPO

    train = load_script("train")
    sweep = load_script("sweep")
    run = tmp_path / "runs" / "r"
    ck = run / "checkpoints"

    def arm():
        # The disk fills once the checkpoint at 1024 steps is whole: 12 kB are left, room
        # for the next rollout's logs and VecNormalize statistics, not for its model.
        whole = (ck / "model_1024_steps.zip").exists() and (ck / "model_vecnormalize_1024_steps.pkl").exists()
        return 12_000 if whole else None

    disk = Disk(str(run), arm)
    fake = disk_open(disk, io.open)
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(builtins, "open", fake)
        mp.setattr(io, "open", fake)
        with pytest.raises(OSError) as exc:
            train.main(train_argv(tmp_path / "runs"))
    assert exc.value.errno == errno.ENOSPC
    assert any("1536" in f for f in disk.failed), f"the disk filled elsewhere: {disk.failed}"

    # What the full disk left: the whole checkpoints, nothing cut short, no temporary file.
    models = sorted(p.name for p in ck.glob("model_*_steps.zip"))
    assert models == ["model_1024_steps.zip", "model_512_steps.zip"], models
    for m in models:
        with zipfile.ZipFile(ck / m) as z:
            assert z.testzip() is None
    leftovers = [p.name for p in run.rglob(".*.tmp*")]
    assert not leftovers, f"temporary files left behind: {leftovers}"

    # Checkpoints a run written before atomic saves could hold: one cut short (with its
    # statistics), one without its statistics. Resume must skip both, saying why.
    whole = (ck / "model_1024_steps.zip").read_bytes()
    (ck / "model_1280_steps.zip").write_bytes(whole[: len(whole) // 3])
    shutil.copy(ck / "model_vecnormalize_1024_steps.pkl", ck / "model_vecnormalize_1280_steps.pkl")
    (ck / "model_1408_steps.zip").write_bytes(whole)
    cut = (ck / "model_vecnormalize_1024_steps.pkl").read_bytes()
    (ck / "model_1472_steps.zip").write_bytes(whole)
    (ck / "model_vecnormalize_1472_steps.pkl").write_bytes(cut[: len(cut) // 2])

    log = io.StringIO()
    assert sweep.run_state(str(run), log) == (False, True)
    assert log.getvalue().count("skipping checkpoint") == 3, log.getvalue()

    capsys.readouterr()
    out_dir = train.main(["--resume", str(run), "--progress-bar", "false"])
    out = capsys.readouterr().out
    assert "skipping checkpoint model_1472_steps.zip: model_vecnormalize_1472_steps.pkl is not a whole pickle" in out
    assert "skipping checkpoint model_1408_steps.zip: model_vecnormalize_1408_steps.pkl is missing" in out
    skipped_1280 = [ln for ln in out.splitlines() if ln.startswith("skipping checkpoint model_1280_steps.zip: ")]
    assert len(skipped_1280) == 1 and "cut short" in skipped_1280[0], out
    assert f"resuming {run} from {ck / 'model_1024_steps.zip'} (1024 steps)" in out
    assert out_dir == str(run)
    final = PPO.load(run / "model.zip", device="cpu")
    assert TOTAL <= final.num_timesteps < TOTAL + ROLLOUT
    for n in range(1536, TOTAL + 1, ROLLOUT):
        assert PPO.load(ck / f"model_{n}_steps.zip", device="cpu").num_timesteps == n
        assert (ck / f"model_vecnormalize_{n}_steps.pkl").is_file()
    assert sweep.run_state(str(run), io.StringIO()) == (True, False)
    assert json.loads((run / "config.json").read_text())["args"]["resume"] == str(run)


def test_resume_without_any_complete_checkpoint_says_so(tmp_path):
    train = load_script("train")
    run = tmp_path / "r"
    (run / "checkpoints").mkdir(parents=True)
    args = dict(train.Args().__dict__)
    (run / "config.json").write_text(json.dumps({"args": args}))
    (run / "checkpoints" / "model_512_steps.zip").write_bytes(b"PK\x03\x04 cut")
    with pytest.raises(SystemExit, match="no complete checkpoint"):
        train.main(["--resume", str(run), "--progress-bar", "false"])


# --- the helper ---------------------------------------------------------------------


def test_a_failed_write_leaves_the_old_file_and_no_temporary(tmp_path):
    path = tmp_path / "results.json"
    _atomic.write_json(path, {"v": 1})
    disk = Disk(str(tmp_path), lambda: 5)
    fake = disk_open(disk, io.open)
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(builtins, "open", fake)
        with pytest.raises(OSError) as exc:
            _atomic.write_json(path, {"v": 2, "long": "x" * 100})
    assert exc.value.errno == errno.ENOSPC
    assert json.loads(path.read_text()) == {"v": 1}
    assert sorted(p.name for p in tmp_path.iterdir()) == ["results.json"]


def test_an_unserialisable_document_leaves_the_old_file(tmp_path):
    path = tmp_path / "leaderboard.json"
    _atomic.write_json(path, [1, 2])
    with pytest.raises(TypeError):
        _atomic.write_json(path, {"x": object()})
    assert json.loads(path.read_text()) == [1, 2]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["leaderboard.json"]


def test_atomic_path_keeps_the_extension_hides_the_temporary_and_needs_a_file(tmp_path):
    target = tmp_path / "model_512_steps.zip"
    with _atomic.atomic_path(target) as tmp:
        assert os.path.dirname(tmp) == str(tmp_path)
        name = os.path.basename(tmp)
        assert name.startswith(".model_512_steps.zip.") and name.endswith(".tmp.zip")
        assert not list(tmp_path.glob("model_*_steps.zip")), "a temporary file matches the checkpoint glob"
        Path(tmp).write_bytes(b"data")
    assert target.read_bytes() == b"data"
    with pytest.raises(FileNotFoundError, match="nothing was written"):
        with _atomic.atomic_path(tmp_path / "other.npz"):
            pass
    assert sorted(p.name for p in tmp_path.iterdir()) == ["model_512_steps.zip"]
    # the file gets the usual permissions of a new file, not a private temporary's
    umask = os.umask(0)
    os.umask(umask)
    assert target.stat().st_mode & 0o777 == 0o666 & ~umask
