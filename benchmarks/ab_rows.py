"""Before/after timing of bench_env.py's rows 1a, 3a-3c and 4 for whichever ``ddmr_env``
is first on ``sys.path``: one JSON line, meant to be run alternately against two builds on
the same machine (issue 9's "no slower" check).

To compare with an older commit, build it in a worktree and put its package first:

    git worktree add /tmp/old <commit>
    (cd /tmp/old && .venv/bin/maturin build --release --out dist)   # or any venv with maturin
    unzip -o -j /tmp/old/dist/*.whl 'ddmr_env/_core*.so' -d /tmp/old/ddmr_env
    for k in 1 2 3 4; do
      (cd /tmp && PYTHONPATH=/tmp/old .venv/bin/python benchmarks/ab_rows.py) >> old.jsonl
      (cd /tmp && .venv/bin/python benchmarks/ab_rows.py) >> new.jsonl
    done

(paths relative to the repository root where not absolute). Times on a shared VM are
noisy; instruction counts (``valgrind --tool=callgrind``, the inclusive cost of
``Sim::step`` / ``Batch::step``) are the steadier comparison.
"""

import json
import statistics
import time

import gymnasium as gym
import numpy as np

import ddmr_env
from ddmr_env import _core


def row_1a(episodes: int = 6) -> float:
    """ns per physics step of ``Sim.run_episode`` (ASMC, fixed K0, paper)."""
    cfg = json.dumps({"gain_source": "fixed"})
    ts = []
    for _ in range(episodes):
        s = _core.Sim(cfg, "paper")
        s.reset(0)
        t0 = time.perf_counter()
        s.run_episode([0.0, 0.0, 0.0])
        ts.append((time.perf_counter() - t0) / s.time / 1000 * 1e9)
    return statistics.median(ts)


def rows_3(episodes: int = 8) -> dict:
    """µs per step of ``env.step`` (3a) and ``core.step`` (3b), interleaved per episode;
    3c is their difference (the Python overhead)."""
    env = gym.make("DDMRFault-v0", scenario="paper", gain_source="fixed")
    core = env.unwrapped.core
    a32, a64 = np.zeros(3, np.float32), np.zeros(3)
    d3a, d3b = [], []
    for ep in range(episodes):
        env.reset(seed=ep)
        t0 = time.perf_counter()
        for _ in range(400):
            env.step(a32)
        d3a.append((time.perf_counter() - t0) / 400 * 1e6)
        core.reset(ep)
        t0 = time.perf_counter()
        for _ in range(400):
            core.step(a64)
        d3b.append((time.perf_counter() - t0) / 400 * 1e6)
    return {
        "3a_us": statistics.median(d3a),
        "3b_us": statistics.median(d3b),
        "3c_us": statistics.median([x - y for x, y in zip(d3a, d3b)]),
    }


def vector_step_us(n: int, full_info: bool, steps: int) -> float:
    """µs per step of ``DDMRFaultVectorEnv(n, num_threads=1)`` on ``random``."""
    v = ddmr_env.DDMRFaultVectorEnv(n, num_threads=1, full_info=full_info, scenario="random")
    v.reset(seed=0)
    act = np.zeros((n, 3), np.float32)
    for _ in range(3):
        v.step(act)
    t0 = time.perf_counter()
    for _ in range(steps):
        v.step(act)
    return (time.perf_counter() - t0) / steps * 1e6


def main() -> None:
    out = {"ddmr_env": ddmr_env.__file__, "1a_ns": row_1a(), **rows_3()}
    off, on = [], []
    for _ in range(4):
        off.append(vector_step_us(256, False, 20))
        on.append(vector_step_us(256, True, 20))
    out["4_256_us"] = statistics.median(off)
    out["4_256_info_extra_us"] = statistics.median([x - y for x, y in zip(on, off)])
    out["4_4096_us"] = statistics.median([vector_step_us(4096, False, 4) for _ in range(3)])
    print(json.dumps(out))


if __name__ == "__main__":
    main()
