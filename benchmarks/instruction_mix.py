"""The batch kernel's executed instructions by mnemonic: callgrind counts mapped to objdump.

    python benchmarks/instruction_mix.py                 # 256 robots, 30 control steps, paper
    python benchmarks/instruction_mix.py --robots 64 --steps 10 --function control_period_x1

Builds ``examples/batch_steps`` (release), runs it under ``valgrind --tool=callgrind
--dump-instr=yes``, keeps the instructions executed inside the function whose name
contains ``--function`` (default: the AVX2 clone of the four-lane batch kernel), maps each
address to its mnemonic with ``objdump -d`` and prints the counts per group-step (a group
is four robots in the batch, one in ``single`` mode) and, for the moves, where their
operand is: a constant (``rip``-relative), the stack (spills), other memory or a register.
Instruction counts do not depend on the machine's load, unlike times. Needs valgrind and
binutils' objdump (system packages, not Python ones); says so when they are missing.
"""

from __future__ import annotations

import collections
import os
import re
import shutil
import subprocess
import sys
import tempfile
from dataclasses import dataclass
from typing import Dict, Tuple

from ddmr_env._optional import missing

try:
    import tyro
except ImportError as e:
    raise missing("tyro", "demo", "benchmarks/instruction_mix.py") from e

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
MOVES = ("vmovapd", "vmovaps", "vmovupd", "vmovups", "vmovsd", "vbroadcastsd")


@dataclass
class Args:
    robots: int = 256
    """robots (N of batch_steps)"""
    steps: int = 30
    """control steps (50 physics steps each)"""
    scenario: str = "paper"
    """paper or random"""
    mode: str = "batch"
    """batch (four robots per group) or single (one robot per group)"""
    function: str = "control_period_x4_avx2"
    """the function whose instructions are counted (a substring of its symbol)"""
    top: int = 30
    """mnemonics listed"""


def self_costs(path: str, function: str) -> Dict[int, int]:
    """Instruction address -> executions inside functions whose name contains ``function``
    (callgrind's compressed format: ``fn=(id) name`` or ``cfn=(id) name`` the first time, positions ``addr line``, relative
    addresses ``+n``/``-n``, ``*`` for the same; the line after ``calls=`` is the call's
    inclusive cost, not the caller's own)."""
    costs: Dict[int, int] = collections.Counter()
    names: Dict[str, str] = {}
    current, addr, skip = "", 0, False
    with open(path) as f:
        for line in f:
            line = line.rstrip("\n")
            m = re.match(r"^fn=\((\d+)\)(?: (.*))?$", line)
            if m:
                if m.group(2):
                    names[m.group(1)] = m.group(2)
                current = names.get(m.group(1), "")
                continue
            m = re.match(r"^cfn=\((\d+)\) (.+)$", line)
            if m:  # a name is given once, where it first appears: maybe as a callee
                names[m.group(1)] = m.group(2)
                continue
            if not line or re.match(r"^(fl|fi|fe|cfn|cfi|cfl|ob|cob|jump|jcnd)=", line):
                continue
            if line.startswith("calls="):
                skip = True
                continue
            t = line.split()
            if not t or t[0][0] not in "+-*0":
                continue
            if t[0].startswith("0x"):
                addr = int(t[0], 16)
            elif t[0][0] in "+-":
                addr += int(t[0])
            if skip:
                skip = False
                continue
            if function in current and len(t) >= 3:
                costs[addr] += int(t[2])
    return costs


def disassembly(binary: str) -> Dict[int, Tuple[str, str]]:
    out = subprocess.run(["objdump", "-d", "--no-show-raw-insn", binary], capture_output=True, text=True, check=True)
    ins: Dict[int, Tuple[str, str]] = {}
    for line in out.stdout.splitlines():
        m = re.match(r"^\s*([0-9a-f]+):\s+(\S+)(.*)$", line)
        if m:
            ins[int(m.group(1), 16)] = (m.group(2), m.group(3).strip())
    return ins


def operand_class(ops: str) -> str:
    if "rip" in ops:
        return "constant"
    if "(%rsp)" in ops or "(%rbp)" in ops:
        return "stack store" if ops.endswith("(%rsp)") or ops.endswith("(%rbp)") else "stack load"
    if "(" in ops:
        return "memory store" if ops.endswith(")") else "memory load"
    return "register"


def main() -> int:
    args = tyro.cli(Args)
    for tool in ("valgrind", "objdump", "cargo"):
        if shutil.which(tool) is None:
            raise SystemExit(f"{tool} not found: this script needs valgrind, binutils' objdump and cargo")
    subprocess.run(["cargo", "build", "--release", "--example", "batch_steps"], cwd=ROOT, check=True)
    binary = os.path.join(ROOT, "target", "release", "examples", "batch_steps")
    with tempfile.TemporaryDirectory() as tmp:
        out = os.path.join(tmp, "callgrind.out")
        run = [binary, str(args.robots), str(args.steps), args.scenario, args.mode]
        subprocess.run(
            ["valgrind", "--tool=callgrind", "--dump-instr=yes", f"--callgrind-out-file={out}", *run],
            check=True,
            capture_output=True,
        )
        costs = self_costs(out, args.function)
    if not costs:
        raise SystemExit(f"no instruction executed in a function matching {args.function!r}")
    ins = disassembly(binary)
    lanes = 4 if args.mode == "batch" else 1
    groups = args.robots * args.steps * 50 / lanes
    mix: Dict[str, int] = collections.Counter()
    moves: Dict[Tuple[str, str], int] = collections.Counter()
    for a, c in costs.items():
        mnemonic, ops = ins.get(a, ("?", ""))
        mix[mnemonic] += c
        if mnemonic in MOVES:
            moves[(mnemonic, operand_class(ops))] += c
    total = sum(mix.values())
    print(f"{' '.join(run[1:])}: {total:,} instructions in {args.function}*, {total / groups:,.0f} per group-step")
    print(
        f"({groups:,.0f} group-steps of {lanes} robot{'s' if lanes > 1 else ''}; {total / groups / lanes:,.0f} per robot-step)"
    )
    print("\n| mnemonic | per group-step | share |\n|---|---:|---:|")
    for mnemonic, c in mix.most_common(args.top):
        print(f"| `{mnemonic}` | {c / groups:,.1f} | {100 * c / total:.1f} % |")
    print("\n| move | operand | per group-step |\n|---|---|---:|")
    for (mnemonic, where), c in moves.most_common():
        print(f"| `{mnemonic}` | {where} | {c / groups:,.1f} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
