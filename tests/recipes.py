"""Every documented recipe, run from its own install line in a bare venv (`make recipes`).

A recipe is written in README.md or docs/*.md as fenced blocks, each right after a
marker comment ``<!-- recipe: NAME -->`` (invisible on GitHub and on the docs site):
a ``sh`` block whose first command is the install line the section gives
(``pip install "ddmr-env[EXTRA]"``, or ``pip install ".[EXTRA]"`` from a clone) and
then the commands, and optionally ``python`` blocks (run as files with the venv's
python). Blocks of one NAME run in the order they appear.

For each recipe this script creates a fresh venv, installs the wheel built by
``make wheel-test`` in place of the package name (``pip install "dist/ddmr_env-…whl[EXTRA]"``:
exactly the requirement the docs give, nothing else), and runs the blocks with ``bash -e`` in a scratch folder holding a copy of
``training/`` (the scripts a clone has; the package comes from the wheel, never from the
source tree). The documented commands are run as written except for BUDGETS below:
textual replacements that shrink the training budgets, each of which must match the
docs (so a doc that changes fails here instead of drifting). EXPECT lists files each
recipe must leave. The venv is deleted afterwards.

The installer: ``--installer pip`` runs the install line with the venv's own pip, as
written. The default, ``uv``, runs the same requirement through ``uv pip install``
(uv from PyPI, installed once into the scratch folder's ``.tools`` venv): the same
resolution (the highest versions that satisfy it), but torch and its CUDA libraries
(about 5 GB unpacked, PyPI's only Linux build) are hard-linked from uv's cache instead
of downloaded and unpacked again for every recipe. pip keeps no cache on the 2-core CI
machine: there the quickstart recipe took 635 s with pip and 256 s with uv, most of the
difference the install, too long for five recipes in ``make test``.

    python3 tests/recipes.py --wheel-dir target/wheel-test/dist [--only zoo sweep] [--installer pip] [--list]

Stdlib only: it runs before any venv exists.
"""

from __future__ import annotations

import argparse
import glob
import os
import re
import shutil
import subprocess
import sys
import time
from typing import Dict, List, Optional, Tuple

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
DOCS = ["README.md"] + sorted(
    os.path.join("docs", f) for f in os.listdir(os.path.join(ROOT, "docs")) if f.endswith(".md")
)

MARKER = re.compile(r"^<!-- recipe: ([a-z0-9_-]+) -->\s*$")
INSTALL = re.compile(r'^pip install "(ddmr-env|\.)\[([a-z0-9,]+)\]"(\s+#.*)?$')

#: Tiny budgets: (documented text, what the test runs instead). Each must occur in the recipe.
BUDGETS: Dict[str, List[Tuple[str, str]]] = {
    "quickstart": [],
    "zoo": [
        (
            "-f logs\n",
            "-f logs --seed 0 --eval-freq -1 -n 256 --hyperparams n_envs:2 n_steps:64 batch_size:64 n_epochs:1\n",
        ),
        ("--no-render -n 400", "--no-render -n 30"),
        ("-n 400 -o videos", "-n 20 -o videos"),
    ],
    "cleanrl": [
        ("--total-timesteps 200000", "--total-timesteps 1024 --num-envs 2 --num-steps 256 --eval-suite paper"),
    ],
    "sweep": [],
    "rllib": [],
}

#: Files (globs, relative to the scratch folder) each recipe must have written.
EXPECT: Dict[str, List[str]] = {
    "quickstart": [],
    "zoo": ["logs/ppo/DDMRFault-v0_1/DDMRFault-v0.zip", "videos/*.mp4"],
    "cleanrl": ["runs/DDMRFault-v0__cleanrl_ppo__1__*/eval.json"],
    "sweep": ["runs/sweeps/smoke/runs/*/suites/paper/results.json"],
    "rllib": ["runs/rllib_ppo__*/config.json"],
}


class Recipe:
    def __init__(self, name: str) -> None:
        self.name = name
        self.blocks: List[Tuple[str, str, str]] = []  # (lang, text, where)

    @property
    def extra(self) -> str:
        return self.install()[1]

    def install(self) -> Tuple[str, str]:
        lang, text, where = self.blocks[0]
        first = text.splitlines()[0].strip() if text.strip() else ""
        m = INSTALL.match(first)
        if lang != "sh" or not m:
            raise SystemExit(
                f"recipe {self.name} ({where}): its first block must be sh starting with "
                f'pip install "ddmr-env[EXTRA]" or pip install ".[EXTRA]", not {first!r}'
            )
        return m.group(1), m.group(2)


def extract(paths: Optional[List[str]] = None) -> Dict[str, Recipe]:
    """The recipes of README.md and docs/*.md, by name, blocks in document order."""
    recipes: Dict[str, Recipe] = {}
    for rel in paths or DOCS:
        with open(os.path.join(ROOT, rel), encoding="utf-8") as f:
            lines = f.read().splitlines()
        i = 0
        while i < len(lines):
            m = MARKER.match(lines[i])
            if not m:
                i += 1
                continue
            j = i + 1
            fence = lines[j].strip() if j < len(lines) else ""
            if not fence.startswith("```") or fence[3:] not in ("sh", "python"):
                raise SystemExit(f"{rel}:{i + 1}: a recipe marker must be followed by a ```sh or ```python block")
            k = j + 1
            while k < len(lines) and lines[k].strip() != "```":
                k += 1
            if k == len(lines):
                raise SystemExit(f"{rel}:{j + 1}: unclosed block")
            text = "\n".join(lines[j + 1 : k]) + "\n"
            recipes.setdefault(m.group(1), Recipe(m.group(1))).blocks.append((fence[3:], text, f"{rel}:{i + 1}"))
            i = k + 1
    return recipes


def check(recipes: Dict[str, Recipe]) -> None:
    """Every recipe has its budgets and expectations here, and every budget matches its docs."""
    if set(recipes) != set(BUDGETS) or set(BUDGETS) != set(EXPECT):
        raise SystemExit(
            f"recipes in the docs {sorted(recipes)} vs tests/recipes.py BUDGETS {sorted(BUDGETS)} / "
            f"EXPECT {sorted(EXPECT)}: keep them the same"
        )
    for name, r in recipes.items():
        r.install()
        text = "".join(t for _, t, _ in r.blocks)
        for old, _ in BUDGETS[name]:
            if old not in text:
                raise SystemExit(f"recipe {name}: the budget replacement {old!r} no longer matches its docs")


def script(r: Recipe, wheel: str, work: str, pip: str = "pip") -> List[Tuple[str, str]]:
    """The files to run, in order: (kind, path) with kind "sh" or "python"; ``pip`` is the
    command that runs the install line (``pip`` or ``uv pip``)."""
    out = []
    for n, (lang, text, where) in enumerate(r.blocks):
        if n == 0:
            first, rest = text.split("\n", 1)
            _, extra = r.install()
            text = f'{pip} install "{wheel}[{extra}]"\n' + rest
        for old, new in BUDGETS[r.name]:
            text = text.replace(old, new)
        path = os.path.join(work, f"block{n}.{'sh' if lang == 'sh' else 'py'}")
        with open(path, "w") as f:
            f.write((f"# {where}\nset -euxo pipefail\n" if lang == "sh" else f"# {where}\n") + text)
        out.append((lang, path))
    return out


def uv_command(base: str) -> str:
    """``uv pip`` from a tools venv in the scratch folder (created once)."""
    tools = os.path.join(base, ".tools")
    uv = os.path.join(tools, "bin", "uv")
    if not os.path.exists(uv):
        subprocess.run([sys.executable, "-m", "venv", tools], check=True)
        subprocess.run([os.path.join(tools, "bin", "python"), "-m", "pip", "install", "--quiet", "uv"], check=True)
    return f"{uv} pip"


def run(r: Recipe, wheel: str, base: str, installer: str = "pip") -> float:
    work = os.path.join(base, r.name)
    shutil.rmtree(work, ignore_errors=True)
    os.makedirs(work)
    shutil.copytree(
        os.path.join(ROOT, "training"), os.path.join(work, "training"), ignore=shutil.ignore_patterns("__pycache__")
    )
    venv = os.path.join(work, "venv")
    log_path = os.path.join(base, f"{r.name}.log")
    t0 = time.time()
    env = {k: v for k, v in os.environ.items() if k not in ("VIRTUAL_ENV", "PYTHONPATH", "PYTHONHOME")}
    env["PATH"] = os.path.join(venv, "bin") + os.pathsep + env.get("PATH", "")
    env["VIRTUAL_ENV"] = venv
    env["MPLBACKEND"] = "Agg"
    pip = "pip"
    if installer == "uv":
        pip = uv_command(base)
        env.setdefault("UV_NATIVE_TLS", "1")  # the system's CA store, as pip uses here (PIP_CERT)
        env.setdefault("UV_LINK_MODE", "hardlink")
    with open(log_path, "w") as log:
        steps = [[sys.executable, "-m", "venv", venv]]
        for lang, path in script(r, wheel, work, pip):
            steps.append(["bash", path] if lang == "sh" else [os.path.join(venv, "bin", "python"), path])
        for cmd in steps:
            log.write(f"$ {' '.join(cmd)}\n")
            log.flush()
            out = subprocess.run(cmd, cwd=work, env=env, stdout=log, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL)
            if out.returncode != 0:
                log.close()
                with open(log_path) as f:
                    tail = f.read()[-4000:]
                raise SystemExit(f"recipe {r.name}: {' '.join(cmd)} exited {out.returncode}; {log_path} ends:\n{tail}")
    missing = [p for p in EXPECT[r.name] if not glob.glob(os.path.join(work, p))]
    if missing:
        raise SystemExit(f"recipe {r.name}: ran, but wrote none of {missing} (log: {log_path})")
    shutil.rmtree(venv, ignore_errors=True)
    return time.time() - t0


def main(argv: Optional[List[str]] = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--wheel-dir", default=os.path.join(ROOT, "target", "wheel-test", "dist"))
    ap.add_argument("--work", default=os.path.join(ROOT, "target", "recipes"), help="scratch folder (logs stay there)")
    ap.add_argument("--only", nargs="*", default=None, help="run only these recipes")
    ap.add_argument("--list", action="store_true", help="print each recipe's blocks and exit")
    ap.add_argument(
        "--installer",
        choices=["uv", "pip"],
        default=os.environ.get("RECIPES_INSTALLER", "uv"),
        help="what runs each install line (default uv, or $RECIPES_INSTALLER): see the module docstring",
    )
    args = ap.parse_args(argv)
    recipes = extract()
    check(recipes)
    if args.list:
        for r in recipes.values():
            print(f"== {r.name} (extra {r.extra})")
            for lang, text, where in r.blocks:
                print(f"-- {lang} from {where}\n{text}")
        return
    wheels = glob.glob(os.path.join(args.wheel_dir, "ddmr_env-*.whl"))
    if len(wheels) != 1:
        raise SystemExit(f"expected one ddmr_env wheel in {args.wheel_dir} (make wheel-test builds it), found {wheels}")
    os.makedirs(args.work, exist_ok=True)
    names = args.only if args.only is not None else list(recipes)
    for name in names:
        if name not in recipes:
            raise SystemExit(f"no recipe {name!r}; the recipes are {sorted(recipes)}")
    t_all = time.time()
    for name in names:
        r = recipes[name]
        print(f"recipe {name}: {args.installer} install [{r.extra}] in a bare venv, then its commands ...", flush=True)
        dt = run(r, os.path.abspath(wheels[0]), os.path.abspath(args.work), args.installer)
        print(f"recipe {name}: passed in {dt:.0f} s", flush=True)
    print(f"{len(names)} recipes passed in {time.time() - t_all:.0f} s")


if __name__ == "__main__":
    main()
