"""How the native batch's cost grows with N: ns per physics step per robot and resident
memory per env for N = 1 ... 65 536 on 1 and 2 threads (issue 11).

Every (N, threads) point runs in a fresh subprocess, so that its memory is its own: the
child reads its resident set size (VmRSS, /proc/self/status) after the imports, builds
``ddmr_env._core.Batch(config, scenario, N, num_threads=T)`` with its output buffers,
resets it and steps it once, reads VmRSS again (memory per env = the difference / N), then
times blocks of control steps with zero actions (50 physics steps per robot each,
observation, reward and autoreset included; warm-up first; median of the blocks).
Writes a Markdown table (``--out``, default benchmarks/scaling.md) and a plot
(benchmarks/scaling.png, matplotlib Agg).

Usage (from the repository root, after ``make build``):
    .venv/bin/python benchmarks/scaling.py            # full: N = 1 ... 65536, ~5-10 min on 2 cores
    .venv/bin/python benchmarks/scaling.py --quick    # N = 1, 64, 4096, short blocks (< 1 min)
"""

from __future__ import annotations

import json
import os
import platform
import shlex
import statistics
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Optional, Sequence, Tuple

import tyro

HERE = Path(__file__).resolve().parent
SIZES = (1, 4, 16, 64, 256, 1024, 4096, 16384, 65536)
QUICK_SIZES = (1, 64, 4096)
PHYS_PER_CONTROL = 50  # control period 50 ms / RK4 step 1 ms (the default config)


@dataclass
class Args:
    quick: bool = False
    """N = 1, 64, 4096 with short blocks (smoke test)"""
    out: str = str(HERE / "scaling.md")
    """Markdown table to write"""
    plot: Optional[str] = None
    """PNG plot (default: the --out path with .png)"""
    scenario: str = "paper"
    """scenario of every env"""
    gain_source: str = "fixed"
    """SimConfig gain_source"""
    target: Optional[float] = None
    """seconds per timed block (default 1.0, quick 0.15)"""
    blocks: Optional[int] = None
    """timed blocks per point (default 5, quick 3)"""
    child: Optional[Tuple[int, int]] = None
    """internal: measure the one point (N, THREADS) in this process and print it as JSON
    (what each point's subprocess runs)"""


def parse_args(argv: Optional[Sequence[str]] = None) -> Args:
    """``Args`` from the command line (tyro: every field is a ``--flag``, its docstring the help)."""
    return tyro.cli(Args, args=argv, description=__doc__.split("\n\n")[0])


def rss_bytes() -> int:
    with open("/proc/self/status") as f:
        for line in f:
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) * 1024
    raise RuntimeError("no VmRSS in /proc/self/status")


def child(n: int, threads: int, scenario: str, gain_source: str, target_s: float, blocks: int) -> dict:
    """One point, in this (fresh) process."""
    import numpy as np

    from ddmr_env import _core

    rss0 = rss_bytes()
    b = _core.Batch(json.dumps({"gain_source": gain_source}), scenario, n, num_threads=threads)
    d, a = b.observation_dim, b.action_dim
    obs = np.zeros((n, d), np.float32)
    final_obs = np.zeros((n, d), np.float32)
    reward = np.zeros(n)
    terminated = np.zeros(n, bool)
    truncated = np.zeros(n, bool)
    reset = np.zeros(n, bool)
    actions = np.zeros((n, a))
    seeds = np.arange(n, dtype=np.uint64)
    b.reset_all(seeds, obs)

    def step():
        b.step(actions, seeds, obs, reward, terminated, truncated, reset, final_obs)

    step()
    rss1 = rss_bytes()
    t = time.perf_counter()
    step()  # warm-up and calibration
    per_step = time.perf_counter() - t
    k = max(1, int(round(target_s / per_step)))
    ns = []
    for _ in range(blocks):
        t = time.perf_counter()
        for _ in range(k):
            step()
        ns.append((time.perf_counter() - t) * 1e9 / (k * n * PHYS_PER_CONTROL))
    return {
        "n": n,
        "threads": threads,
        "ns": statistics.median(ns),
        "ns_min": min(ns),
        "control_steps_per_block": k,
        "blocks": blocks,
        "rss_before": rss0,
        "rss_after": rss1,
        "bytes_per_env": (rss1 - rss0) / n,
    }


def run_point(n: int, threads: int, args: Args) -> dict:
    cmd = [
        sys.executable,
        str(Path(__file__).resolve()),
        "--child",
        str(n),
        str(threads),
        "--scenario",
        args.scenario,
        "--gain-source",
        args.gain_source,
        "--target",
        str(args.target),
        "--blocks",
        str(args.blocks),
    ]
    out = subprocess.run(cmd, check=True, capture_output=True, text=True).stdout
    return json.loads(out.strip().splitlines()[-1])


def cpu_model() -> str:
    try:
        with open("/proc/cpuinfo") as f:
            for line in f:
                if line.lower().startswith("model name"):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or "unknown"


def cpu_busy() -> tuple[float, float] | None:
    """(busy, total) CPU seconds of the machine from /proc/stat."""
    try:
        with open("/proc/stat") as f:
            v = [int(x) for x in f.readline().split()[1:]]
    except (OSError, ValueError):
        return None
    hz = os.sysconf("SC_CLK_TCK")
    return (sum(v[:8]) - v[3] - v[4]) / hz, sum(v[:8]) / hz


def plot(points: dict, sizes, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(10, 4))
    for t, style in ((1, "o-"), (2, "s--")):
        ns = [points[(n, t)]["ns"] for n in sizes]
        ax1.plot(sizes, ns, style, label=f"{t} thread{'s' if t > 1 else ''}")
        kib = [points[(n, t)]["bytes_per_env"] / 1024 for n in sizes]
        ax2.plot(sizes, kib, style, label=f"{t} thread{'s' if t > 1 else ''}")
    for ax in (ax1, ax2):
        ax.set_xscale("log", base=2)
        ax.set_xlabel("N (envs in the batch)")
        ax.grid(True, which="both", alpha=0.3)
        ax.legend()
    ax1.set_yscale("log")
    ax1.set_ylabel("ns per physics step per robot")
    ax1.set_title("time (median of blocks)")
    ax2.set_yscale("log")
    ax2.set_ylabel("KiB resident per env (ΔRSS / N)")
    ax2.set_title("memory (fresh process per point)")
    fig.suptitle("ddmr_env._core.Batch, paper scenario, zero actions")
    fig.tight_layout()
    from ddmr_env._atomic import atomic_path

    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=110)
    plt.close(fig)


def main(argv: Optional[Sequence[str]] = None) -> int:
    args = parse_args(argv)
    if args.target is None:
        args.target = 0.15 if args.quick else 1.0
    if args.blocks is None:
        args.blocks = 3 if args.quick else 5
    if args.child:
        n, t = args.child
        print(json.dumps(child(n, t, args.scenario, args.gain_source, args.target, args.blocks)))
        return 0

    sizes = QUICK_SIZES if args.quick else SIZES
    t0 = time.perf_counter()
    load0, cpu0, own0 = os.getloadavg(), cpu_busy(), os.times()
    points = {}
    for n in sizes:
        for t in (1, 2):
            points[(n, t)] = r = run_point(n, t, args)
            print(
                f"N = {n:6d}, T = {t}: {r['ns']:8.1f} ns per robot-step, {r['bytes_per_env'] / 1024:7.2f} KiB per env",
                file=sys.stderr,
                flush=True,
            )
    wall = time.perf_counter() - t0
    load1, cpu1, own1 = os.getloadavg(), cpu_busy(), os.times()
    # children's CPU counts in os.times()'s children fields
    own = (own1.children_user + own1.children_system + own1.user + own1.system) - (
        own0.children_user + own0.children_system + own0.user + own0.system
    )
    others = ((cpu1[0] - cpu0[0]) - own) / wall if cpu0 and cpu1 else float("nan")

    cmd = shlex.join(getattr(sys, "orig_argv", [sys.executable] + sys.argv))
    import numpy as np

    import ddmr_env

    lines = [
        f"## Native batch scaling ({'quick' if args.quick else 'full'})",
        "",
        f"- Command: `{cmd}`, {time.strftime('%Y-%m-%d %H:%M:%S %Z')}, whole run {wall:.0f} s",
        f"- Machine: {cpu_model()}, {os.cpu_count()} logical cores, {platform.system()} {platform.release()}",
        f"- Software: Python {platform.python_version()}, numpy {np.__version__}, ddmr_env {ddmr_env.__version__}",
        f"- Load: os.getloadavg() start {load0[0]:.2f}/{load0[1]:.2f}/{load0[2]:.2f}, end "
        f"{load1[0]:.2f}/{load1[1]:.2f}/{load1[2]:.2f}; other processes used {others:.2f} of the "
        f"{os.cpu_count()} cores on average (/proc/stat minus this run)"
        + (" — **machine busy: numbers noisy, the 2-thread column least reliable**" if others > 0.25 else ""),
        f'- What: `_core.Batch(\'{{"gain_source": "{args.gain_source}"}}\', "{args.scenario}", N, '
        "num_threads=T)`, `step` with zero actions into preallocated buffers (no info rows), "
        f"{PHYS_PER_CONTROL} physics steps per robot per control step, autoreset included; a fresh "
        f"process per point; {args.blocks} timed blocks of ~{args.target:g} s after a warm-up step, median "
        "(min in parentheses). Memory per env = (VmRSS after building, resetting and stepping the batch "
        "once − VmRSS before) / N.",
        "",
        "| N | T=1 ns / robot-step | T=2 ns / robot-step | 2-vs-1 | KiB per env (T=1) | ΔRSS (T=1) |",
        "|---:|---:|---:|---:|---:|---:|",
    ]
    for n in sizes:
        a, b = points[(n, 1)], points[(n, 2)]
        d_mib = (a["rss_after"] - a["rss_before"]) / 2**20
        lines.append(
            f"| {n} | {a['ns']:,.1f} ({a['ns_min']:,.1f}) | {b['ns']:,.1f} ({b['ns_min']:,.1f}) | "
            f"{a['ns'] / b['ns']:.2f}× | {a['bytes_per_env'] / 1024:,.2f} | {d_mib:,.1f} MiB |"
        )
    text = "\n".join(lines) + "\n"
    print(text)
    out = Path(args.out)
    from ddmr_env._atomic import write_text

    write_text(out, text)
    png = Path(args.plot) if args.plot else out.with_suffix(".png")
    plot(points, sizes, png)
    print(f"wrote {out} and {png} ({wall:.0f} s)", file=sys.stderr)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
