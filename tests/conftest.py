"""Shared helpers for the ddmr_env test suite.

The Rust reference numbers (examples/paper.rs) are produced once per session by the
``paper_reference`` fixture, which runs ``cargo run --release --example paper`` into a
temporary directory and parses ``table.md`` plus the 10 ms CSVs it writes.
"""

from __future__ import annotations

import csv
import math
import os
import re
import shutil
import subprocess
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils import seeding

import ddmr_env  # noqa: F401  (registers DDMRFault-v0)
from ddmr_env.env import core_seed

ROOT = Path(__file__).resolve().parents[1]
ENV_ID = "ddmr_env:DDMRFault-v0"

ACTION_MODES = ("gains", "torques")
INNER_CONTROLLERS = ("asmc", "smc", "pid")
GAIN_SOURCES = ("agent", "fixed", "nn_tuner")

INFO_KEYS = (
    "t",
    "pose",
    "ref_pose",
    "errors",
    "velocity",
    "gains",
    "torques",
    "fault",
    "params",
    "reward_terms",
    "diverged",
)
REWARD_TERM_ORDER = ("position", "heading", "torque", "smoothness", "torque_rate", "divergence")

#: Generous: a cold `cargo build --release` of the crate and the example.
CARGO_TIMEOUT_S = 900


def make(**kwargs):
    """gymnasium.make with the env's id (TimeLimit etc. included)."""
    return gym.make(ENV_ID, **kwargs)


def core_seed_for(seed: int) -> int:
    """The Rust-side seed that ``DDMRFaultEnv.reset(seed=seed)`` hands the core:
    ``np_random`` seeded by Gymnasium, then the env's one rule ``ddmr_env.env.core_seed``.
    Used only to run the Rust example with the very seed the env uses (it matters for
    the NN tuner's initial weights).
    """
    return core_seed(seeding.np_random(seed)[0])


def rollout(env, seed, actions, options=None):
    """Reset with ``seed`` then step ``actions`` until the episode ends; returns the
    list of (obs, reward, terminated, truncated, info) including the reset as step 0
    (reward/terminated/truncated None)."""
    obs, info = env.reset(seed=seed, options=options)
    out = [(obs.copy(), None, None, None, info)]
    for a in actions:
        obs, r, term, trunc, info = env.step(a)
        out.append((obs.copy(), r, term, trunc, info))
        if term or trunc:
            break
    return out


def assert_bitwise_equal(a, b, path="root"):
    """Recursive, bitwise equality of nested info dicts / tuples / arrays / floats
    (NaN == NaN only if both are NaN with the same bits; -0.0 != 0.0)."""
    if isinstance(a, np.ndarray) or isinstance(b, np.ndarray):
        a_arr, b_arr = np.asarray(a), np.asarray(b)
        assert a_arr.dtype == b_arr.dtype, f"{path}: dtype {a_arr.dtype} != {b_arr.dtype}"
        assert a_arr.shape == b_arr.shape, f"{path}: shape {a_arr.shape} != {b_arr.shape}"
        assert a_arr.tobytes() == b_arr.tobytes(), f"{path}: arrays differ\n{a_arr}\n{b_arr}"
        return
    if isinstance(a, dict):
        assert isinstance(b, dict), f"{path}: {type(a)} vs {type(b)}"
        assert a.keys() == b.keys(), f"{path}: keys {sorted(a)} != {sorted(b)}"
        for k in a:
            assert_bitwise_equal(a[k], b[k], f"{path}[{k!r}]")
        return
    if isinstance(a, (list, tuple)):
        assert isinstance(b, (list, tuple)) and len(a) == len(b), f"{path}: {a!r} vs {b!r}"
        for i, (x, y) in enumerate(zip(a, b)):
            assert_bitwise_equal(x, y, f"{path}[{i}]")
        return
    if isinstance(a, (bool, np.bool_)) or a is None or isinstance(a, str):
        assert a == b and type(a) is type(b), f"{path}: {a!r} != {b!r}"
        return
    if isinstance(a, (float, np.floating)):
        assert isinstance(b, (float, np.floating)), f"{path}: {a!r} vs {b!r}"
        fa, fb = float(a), float(b)
        same = (math.isnan(fa) and math.isnan(fb)) or (np.float64(fa).tobytes() == np.float64(fb).tobytes())
        assert same, f"{path}: {fa!r} != {fb!r}"
        return
    assert a == b, f"{path}: {a!r} != {b!r}"


def assert_rollouts_equal(ra, rb):
    assert len(ra) == len(rb), f"rollout lengths {len(ra)} != {len(rb)}"
    for i, (sa, sb) in enumerate(zip(ra, rb)):
        for name, x, y in zip(("obs", "reward", "terminated", "truncated", "info"), sa, sb):
            assert_bitwise_equal(x, y, f"step {i} {name}")


# --- the Rust example's reference numbers --------------------------------------------

_ROW = re.compile(r"^\|\s*(?P<ctrl>[A-Z]+)\s*/\s*(?P<gs>\w+)\s*/\s*(?P<T>[\d.]+)\s*s\s*\|(?P<rest>.*)$")


def parse_table(text: str) -> dict:
    """Rows of the main table of examples/paper.rs's table.md, keyed by
    (controller, gain_source, T) -> dict of the printed strings."""
    rows = {}
    for line in text.splitlines():
        m = _ROW.match(line.strip())
        if not m:
            continue
        cells = [c.strip() for c in m.group("rest").split("|")]
        # paper X | ours X | diff % | paper Y | ours Y | diff % | post-fault | effort | chattering | (flag)
        rows[(m.group("ctrl").lower(), m.group("gs"), float(m.group("T")))] = {
            "rmse_x": cells[1],
            "rmse_y": cells[4],
            "post_fault_rmse": cells[6],
            "effort": cells[7],
            "chattering": cells[8],
            "diverged": "DIVERGED" in line,
        }
    return rows


def read_csv(path: Path) -> list:
    with open(path, newline="") as f:
        return [{k: float(v) for k, v in row.items()} for row in csv.DictReader(f)]


@pytest.fixture(scope="session")
def paper_seed() -> int:
    """Python-side seed of the paper comparison episodes."""
    return 0


@pytest.fixture(scope="session")
def paper_reference(tmp_path_factory, paper_seed):
    """Runs the Rust example once per session with the env's core seed; returns
    (table rows, {(ctrl, gs): csv rows}, out dir)."""
    cargo = shutil.which("cargo") or str(Path.home() / ".cargo" / "bin" / "cargo")
    if not Path(cargo).exists() and shutil.which("cargo") is None:
        pytest.skip("cargo not available: cannot compute the Rust reference numbers")
    out = tmp_path_factory.mktemp("paper")
    seed = core_seed_for(paper_seed)
    cmd = [cargo, "run", "--release", "--quiet", "--example", "paper", "--", "--out", str(out), "--seed", str(seed)]
    proc = subprocess.run(
        cmd,
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=CARGO_TIMEOUT_S,
        env={**os.environ, "CARGO_TERM_COLOR": "never"},
    )
    assert proc.returncode == 0, f"{' '.join(cmd)} failed:\n{proc.stdout}\n{proc.stderr}"
    table_text = (out / "table.md").read_text()
    rows = parse_table(table_text)
    assert len(rows) == 12, f"expected 12 table rows, parsed {len(rows)}:\n{table_text}"
    csvs = {}
    for c in INNER_CONTROLLERS:
        for g in ("fixed", "nn_tuner"):
            p = out / f"{c}_{g}_T20.csv"
            assert p.exists(), f"example did not write {p}"
            csvs[(c, g)] = read_csv(p)
    return rows, csvs, out
