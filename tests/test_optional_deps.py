"""An optional module or script run without its extra fails with the install line to run
(Gymnasium's DependencyNotInstalled), not a bare ModuleNotFoundError. The missing
package is simulated in a child process: a finder first on ``sys.meta_path`` raises
ModuleNotFoundError for it and its submodules, as an absent package does (``None`` in
``sys.modules`` would also break libraries that probe for it, e.g. scipy for torch)."""

from __future__ import annotations

import os
import subprocess
import sys

import pytest

from conftest import ROOT
from ddmr_env._optional import EXTRAS, DependencyNotInstalled, install_line, missing

CHILD = """
import importlib.abc, runpy, sys
blocked = sys.argv[1].split(",")
class NotInstalled(importlib.abc.MetaPathFinder):
    def find_spec(self, name, path=None, target=None):
        if any(name == b or name.startswith(b + ".") for b in blocked):
            raise ModuleNotFoundError(f"No module named {name!r}", name=name)
        return None
sys.meta_path.insert(0, NotInstalled())
kind, target = sys.argv[2], sys.argv[3]
sys.argv = [target] + sys.argv[4:]
if kind == "import":
    __import__(target)
elif kind == "module":
    runpy.run_module(target, run_name="__main__", alter_sys=True)
else:
    runpy.run_path(target, run_name="__main__")
"""

# (blocked modules, how to run, what, its arguments, the extra its message must name)
CASES = [
    ("stable_baselines3", "import", "ddmr_env.sb3", [], "sb3"),
    ("torch", "import", "ddmr_env.sb3_training", [], "sb3"),
    ("rl_zoo3", "module", "ddmr_env.zoo", ["train", "--algo", "ppo", "--env", "DDMRFault-v0"], "zoo"),
    ("moviepy", "module", "ddmr_env.zoo", ["record_video", "--algo", "ppo", "--env", "DDMRFault-v0"], "zoo"),
    ("stable_baselines3", "script", "training/train.py", ["--help"], "sb3"),
    ("torch", "script", "training/cleanrl_ppo.py", ["--help"], "cleanrl"),
    ("torch.utils.tensorboard", "script", "training/cleanrl_ppo.py", ["--help"], "cleanrl"),
    ("torch", "script", "training/distill.py", ["--out", "{tmp}/distill", "--episodes", "1"], "sb3"),
    ("ray", "script", "training/sweep.py", ["--smoke", "--storage", "{tmp}/sweeps"], "sweep"),
    ("stable_baselines3", "script", "training/sweep.py", ["--smoke", "--storage", "{tmp}/sweeps"], "sweep"),
    ("optuna", "script", "training/tune_baselines.py", ["--smoke", "--storage", "{tmp}/tune"], "sweep"),
    ("ray", "script", "training/rllib_ppo.py", ["--smoke", "--out", "{tmp}/rllib"], "rllib"),
    ("tyro", "script", "training/evaluate.py", ["--help"], "demo"),
    ("jax", "script", "benchmarks/jax_loop.py", ["--help"], "bench"),
]


@pytest.mark.parametrize("blocked,kind,target,args,extra", CASES, ids=[f"{c[2]}-without-{c[0]}" for c in CASES])
def test_missing_extra_names_its_install_line(tmp_path, blocked, kind, target, args, extra):
    if kind == "script":
        target = os.path.join(ROOT, target)
    args = [a.replace("{tmp}", str(tmp_path)) for a in args]
    out = subprocess.run(
        [sys.executable, "-c", CHILD, blocked, kind, target, *args],
        cwd=tmp_path,
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert out.returncode != 0, out.stdout[-2000:]
    assert "DependencyNotInstalled" in out.stderr, out.stderr[-3000:]
    assert f'pip install "ddmr-env[{extra}]"' in out.stderr, out.stderr[-3000:]


def test_the_error_is_gymnasiums_and_an_import_error():
    import gymnasium.error

    e = missing("stable-baselines3", "sb3", "ddmr_env.sb3")
    assert isinstance(e, DependencyNotInstalled)
    assert isinstance(e, gymnasium.error.DependencyNotInstalled) and isinstance(e, ImportError)
    assert str(e).startswith("ddmr_env.sb3 needs stable-baselines3, which is not installed: ")
    assert 'run `pip install "ddmr-env[sb3]"`' in str(e)
    assert "--index-url https://download.pytorch.org/whl/cpu" in str(e)  # torch comes with it
    assert "download.pytorch.org" not in str(missing("jax", "bench", "benchmarks/jax_loop.py"))
    with pytest.raises(ValueError, match="unknown extra 'sb4'"):
        install_line("sb4")


def test_every_named_extra_exists_in_pyproject():
    tomllib = pytest.importorskip("tomllib")
    with open(os.path.join(ROOT, "pyproject.toml"), "rb") as f:
        extras = tomllib.load(f)["project"]["optional-dependencies"]
    assert set(EXTRAS) == set(extras) - {"test"}
    # the test extra is the union of the others, except bench (JAX is optional in the tests)
    names = {e: {r.split("[")[0].split(">")[0].split("=")[0].lower() for r in reqs} for e, reqs in extras.items()}
    for extra in set(EXTRAS) - {"bench"}:
        assert names[extra] <= names["test"], (extra, names[extra] - names["test"])
