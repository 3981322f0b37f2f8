"""Writes the frozen evaluation suites ddmr_env/suites/{paper,test,validation,ood,torque,validation_ood,validation_ood_large}.json.

    python training/make_suites.py [--check]

Each entry is a draw of the Rust sampler for a fixed draw seed, plus the reset seed the
evaluation uses. Draw seeds: test 1_000_000+i, validation 2_000_000+i, ood 3_000_000+i;
torque 4_000_000+i; validation_ood 5_000_000+i; validation_ood_large 6_000_000+i; reset seeds are the same numbers. ``--check`` verifies the shipped files instead of
writing them (the test suite runs it).
"""

import json
import os
import sys
from dataclasses import dataclass
from typing import Optional, Sequence

import tyro

from ddmr_env import _core
from ddmr_env._atomic import write_text

HERE = os.path.dirname(os.path.abspath(__file__))
OUT = os.path.join(HERE, "..", "ddmr_env", "suites")

PLAN = {
    "test": ("random", 1_000_000, 100),
    "validation": ("random", 2_000_000, 20),
    "ood": ("ood", 3_000_000, 100),
    "torque": ("torque", 4_000_000, 100),
    "validation_ood": ("ood", 5_000_000, 100),
    "validation_ood_large": ("ood", 6_000_000, 300),
}


@dataclass
class Args:
    check: bool = False
    """compare the shipped files with what the sampler draws now instead of writing them (exit 1 if any differs)"""


def parse_args(argv: Optional[Sequence[str]] = None) -> Args:
    """``Args`` from the command line (tyro: every field is a ``--flag``, its docstring the help)."""
    return tyro.cli(Args, args=argv, description=__doc__.split("\n\n")[0])


def build() -> dict:
    suites = {"paper": [{"name": "paper", "seed": 0, "scenario": _core.preset("paper")}]}
    for name, (sampler, start, n) in PLAN.items():
        suites[name] = [
            {
                "name": f"{name}-{i:03d}",
                "seed": start + i,
                "draw": {"sampler": sampler, "seed": start + i},
                "scenario": _core.sample_scenario(sampler, start + i),
            }
            for i in range(n)
        ]
    return suites


def main(argv: Optional[Sequence[str]] = None) -> int:
    args = parse_args(argv)
    suites = build()
    bad = 0
    for name, entries in suites.items():
        path = os.path.join(OUT, f"{name}.json")
        text = json.dumps(entries, indent=1) + "\n"
        if args.check:
            with open(path) as f:
                if f.read() != text:
                    print(f"{path} differs from what the sampler draws now")
                    bad += 1
        else:
            os.makedirs(OUT, exist_ok=True)
            write_text(path, text)
            print(f"wrote {path} ({len(entries)} entries)")
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
