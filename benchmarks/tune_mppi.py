"""Chooses the fair MPPI's trust region: its mean score on the first entries of the
`validation` suite for each ``deviation_cost``, beside the tuned constant gains.

    python benchmarks/tune_mppi.py                      # 8 entries, costs 0 3 30 (about 2 min on 2 cores)
    python benchmarks/tune_mppi.py --costs 0 1 10 100 --entries 20

The shipped default (``ddmr_env.planners.PLANNER_OVERRIDES["mppi"]``) is the best of the
printed costs; the frozen `test`, `ood` and `torque` suites are never used to choose it.
"""

from __future__ import annotations

import statistics
import time
from dataclasses import dataclass, field
from typing import List


@dataclass
class Args:
    entries: int = 8
    """first entries of the validation suite"""
    costs: List[float] = field(default_factory=lambda: [0.0, 3.0, 30.0])
    """deviation costs to try"""
    inner_controller: str = "smc"
    """velocity loop (the best classical row's on test and ood)"""
    samples: int = 8
    """planner samples per iteration (the headroom table's MPPI budget)"""
    iterations: int = 2
    """planner iterations per control step"""


def main(argv: "List[str] | None" = None) -> None:
    import tyro

    import ddmr_env
    from ddmr_env.suites import load_suite

    args = tyro.cli(Args, args=argv)
    ent = load_suite("validation")[: args.entries]
    t = ddmr_env.evaluate("tuned", suite=ent, progress=False, inner_controller=args.inner_controller)
    print("| row | mean score | diverged | wall [s] |\n|---|---:|---:|---:|")
    print(f"| tuned / {args.inner_controller.upper()} | {statistics.mean(e['score'] for e in t['episodes']):.4f} | "
          f"{t['aggregate']['diverged']['count']} | |")  # fmt: skip
    for dc in args.costs:
        t0 = time.time()
        r = ddmr_env.evaluate(
            "mppi",
            suite=ent,
            progress=False,
            inner_controller=args.inner_controller,
            planner_deviation_cost=dc,
            planner_samples=args.samples,
            planner_iterations=args.iterations,
        )
        print(
            f"| mppi, deviation_cost {dc:g} | {r['aggregate']['score']['mean']:.4f} | "
            f"{r['aggregate']['diverged']['count']} | {time.time() - t0:.0f} |",
            flush=True,
        )


if __name__ == "__main__":
    main()
