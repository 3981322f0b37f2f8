"""Typing: a client script using the env, the vector envs, evaluate and the exported
policy passes mypy --strict against the package's annotations, and mypy does catch a
wrong call (so the annotations are real, not Any). ``make typecheck`` (in make test)
runs mypy --strict on the package and stubtest on ``_core``."""

import subprocess
import sys
import textwrap

import pytest

pytest.importorskip("mypy")

GOOD = """
from typing import Any, Dict, Tuple

import gymnasium as gym
import numpy as np
import numpy.typing as npt

import ddmr_env
from ddmr_env import DDMRFaultEnv, DDMRFaultVectorEnv
from ddmr_env.policy import load_policy


def rollout(env: gym.Env[npt.NDArray[np.float32], npt.NDArray[np.float32]], seed: int) -> float:
    obs, info = env.reset(seed=seed)
    total = 0.0
    while True:
        obs, reward, terminated, truncated, info = env.step(env.action_space.sample())
        total += float(reward)
        if terminated or truncated:
            return total


env = DDMRFaultEnv(scenario="paper", gain_source="fixed", fixed_gains=(4.0, 30.0, 10.0))
ret: float = rollout(env, 0)
metrics: Dict[str, Any] = env.metrics()
vec = DDMRFaultVectorEnv(4, autoreset_mode="same_step", render_mode="rgb_array")
obs, info = vec.reset(seed=0)
out: Tuple[Any, ...] = vec.step(np.zeros((4, 3), np.float32))
pol = load_policy("policy.json")
action, _ = pol.predict(obs[0])
result: Dict[str, Any] = ddmr_env.evaluate("tuned", suite="paper", progress=False)
"""

BAD = """
import numpy as np
from ddmr_env import DDMRFaultEnv
from ddmr_env.policy import load_policy

env = DDMRFaultEnv(episode_seconds="20")
n: int = env.metrics()
pol = load_policy(3)
"""


def test_client_script_is_strict_clean_and_mistakes_are_caught(tmp_path):
    (tmp_path / "good.py").write_text(textwrap.dedent(GOOD))
    (tmp_path / "bad.py").write_text(textwrap.dedent(BAD))
    out = subprocess.run(
        [
            sys.executable,
            "-m",
            "mypy",
            "--strict",
            "--no-incremental",
            "--config-file",
            "/dev/null",
            "good.py",
            "bad.py",
        ],
        cwd=tmp_path,
        capture_output=True,
        text=True,
        timeout=600,
    )
    lines = [l for l in out.stdout.splitlines() if ": error:" in l]
    good = [l for l in lines if l.startswith("good.py")]
    bad = [l for l in lines if l.startswith("bad.py")]
    assert good == [], "\n".join(good)
    assert any("episode_seconds" in l or 'Argument "episode_seconds"' in l for l in bad), out.stdout
    assert any("bad.py:7:" in l and "assignment" in l for l in bad), out.stdout
    assert any("bad.py:8:" in l and "arg-type" in l for l in bad), out.stdout
    assert len(bad) == 3, out.stdout
