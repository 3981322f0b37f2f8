"""Soak run: many physics steps, resets and pickles through the public API, with the
process's resident memory at the start and the end (a leak shows as growth).

    python benchmarks/soak.py [--physics-steps 10000000] [--num-envs 64]

Drives a native vector env (``DDMRFaultVectorEnv``, ``random`` scenarios, autoreset)
with random actions until ``--physics-steps`` physics steps have run in all; every 200
vector steps it pickles and restores the vector env and a single env, resets a single env
with reset options, and provokes and catches a bad action. Prints resident memory (VmRSS)
after warm-up and at the end, and the counts. Not part of the test suite.
"""

import pickle
import sys
import time
from dataclasses import dataclass
from typing import Optional, Sequence

import numpy as np
import tyro

import ddmr_env
from ddmr_env import DDMRFaultEnv, DDMRFaultVectorEnv


@dataclass
class Args:
    physics_steps: int = 10_000_000
    """physics steps to run in all (summed over the envs; 50 per env and vector step)"""
    num_envs: int = 64
    """sub-environments of the native vector env"""
    seed: int = 0
    """seeds the envs' resets and the random actions"""


def parse_args(argv: Optional[Sequence[str]] = None) -> Args:
    """``Args`` from the command line (tyro: every field is a ``--flag``, its docstring the help)."""
    return tyro.cli(Args, args=argv, description=__doc__.split("\n\n")[0])


def rss_mib() -> float:
    with open("/proc/self/status") as f:
        for line in f:
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) / 1024.0
    return float("nan")


def main(argv: Optional[Sequence[str]] = None) -> None:
    args = parse_args(argv)

    control_period, physics_dt = 0.05, 0.001
    per_step = int(round(control_period / physics_dt))  # physics steps per vector step and env
    venv = DDMRFaultVectorEnv(args.num_envs, scenario="random", control_period=control_period, physics_dt=physics_dt)
    single = DDMRFaultEnv(scenario="random")
    rng = np.random.default_rng(args.seed)
    venv.reset(seed=args.seed)
    single.reset(seed=args.seed)
    # warm-up: first allocations, caches, imports
    for _ in range(50):
        venv.step(rng.uniform(-1, 1, venv.action_space.shape).astype(np.float32))
    rss0 = rss_mib()
    t0 = time.perf_counter()
    steps = resets = pickles = errors = 0
    vsteps = 0
    while steps < args.physics_steps:
        _, r, term, trunc, _ = venv.step(rng.uniform(-1, 1, venv.action_space.shape).astype(np.float32))
        assert np.all(np.isfinite(r))
        resets += int(np.sum(term | trunc))
        steps += args.num_envs * per_step
        vsteps += 1
        if vsteps % 200 == 0:
            venv = pickle.loads(pickle.dumps(venv))
            single = pickle.loads(pickle.dumps(single))
            pickles += 2
            single.reset(seed=vsteps, options={"initial_state": {"x": 0.3, "theta": 0.5}})
            resets += 1
            single.step(single.action_space.sample())
            try:
                single.step(np.full(single.action_space.shape, np.nan, np.float32))
            except ValueError:
                errors += 1
    dt = time.perf_counter() - t0
    rss1 = rss_mib()
    print(
        f"ddmr_env {ddmr_env.__version__}: {steps:,} physics steps ({vsteps:,} vector steps of "
        f"{args.num_envs} envs), {resets:,} resets, {pickles:,} pickle round trips, {errors:,} bad "
        f"actions caught, in {dt:.1f} s"
    )
    print(f"resident memory: {rss0:.1f} MiB after warm-up, {rss1:.1f} MiB at the end ({rss1 - rss0:+.1f} MiB)")


if __name__ == "__main__":
    main(sys.argv[1:])
