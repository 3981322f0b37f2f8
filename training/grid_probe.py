"""Distribution shift or learner? Constant gains re-tuned on each suite itself.

    python training/grid_probe.py                          # test and ood, about 2 min on 2 cores
    python training/grid_probe.py --suites ood --headroom runs/headroom

The tuned gains were tuned on ``validation`` (the ``random`` distribution, like ``test``).
This probe runs the 27 constant gains K = K_tuned ⊙ 10^a, a ∈ {−0.3, 0, 0.3}³, of the
headroom's grid probe (training/headroom.py) under the tuned SMC's inner loop on every
entry of each suite and reports, chosen **in-sample** on the suite itself (so: diagnostics,
never ranked):

* ``tuned``: a = 0, the best classical row of ``test`` and ``ood``;
* ``best constant``: the one constant gain with the lowest mean score over the suite,
  i.e. the tuned gains re-tuned on the suite's own distribution;
* ``best constant per fault kind``: per fault kind the constant with the lowest mean over
  that kind's entries (a controller told the fault's kind, not its size or onset);
* ``per-entry best``: the headroom's hindsight grid (the best constant of each entry).

How much of the gap between ``tuned`` and the oracle bound the in-sample constants close
says how much of a suite's headroom a learner could take without any fault detection
once it is trained on that suite's distribution: on ``ood``, trained on ``random`` and
``broad``, the rest of what it misses is distribution shift. With ``--headroom DIR``
(``make headroom``'s or ``make ars-headroom``'s cache) every row also gets the fraction of
the headroom it closes, (tuned − row) / (tuned − oracle), on the same entries.

Writes ``OUT/grid_probe.json`` (every constant's per-entry scores and divergences) and
``OUT/grid_probe.md`` (the tables).
"""

from __future__ import annotations

import itertools
import json
import os
from dataclasses import dataclass, field
from typing import Any, Dict, List, Optional

import numpy as np

from ddmr_env._atomic import write_json, write_text

#: The grid's exponents, as in training/headroom.py's grid probe.
SPAN = 0.3


@dataclass
class Args:
    suites: List[str] = field(default_factory=lambda: ["test", "ood"])
    """suites to probe"""
    out: str = "runs/grid_probe"
    """output folder"""
    limit: Optional[int] = None
    """only the first LIMIT entries of each suite"""
    headroom: Optional[str] = None
    """a headroom cache (runs/headroom): adds the fraction of the headroom each row closes"""


def _kind(entry: dict) -> str:
    fault = entry["scenario"].get("fault")
    return str(fault["kind"]) if fault else "none"


def probe(suite: str, limit: Optional[int]) -> Dict[str, Any]:
    """Every constant of the grid on every entry of ``suite``: scores (27, n), diverged."""
    import ddmr_env
    from ddmr_env.baselines import tuned_gains
    from ddmr_env.suites import load_suite

    entries = load_suite(suite)[:limit] if limit else load_suite(suite)
    g0 = np.array(tuned_gains("smc"))
    exps, scores, diverged = [], [], []
    for a in itertools.product((-SPAN, 0.0, SPAN), repeat=3):
        g = tuple(float(x) for x in g0 * 10.0 ** np.array(a))
        eps = ddmr_env.evaluate("fixed", suite=entries, progress=False, inner_controller="smc", fixed_gains=g)
        exps.append([float(x) for x in a])
        scores.append([float(e["score"]) for e in eps["episodes"]])
        diverged.append([bool(e["diverged"]) for e in eps["episodes"]])
    return {
        "suite": suite,
        "names": [f"{e['name']}#{e['seed']}" for e in entries],
        "kinds": [_kind(e) for e in entries],
        "exponents": exps,
        "scores": scores,
        "diverged": diverged,
    }


def _oracle(headroom: str, suite: str, names: List[str]) -> Optional[np.ndarray]:
    """The gains-mode oracle's scores on ``names`` from a headroom cache, or None."""
    path = os.path.join(headroom, suite, "oracle_gains_smc.json")
    if not os.path.exists(path):
        return None
    with open(path) as f:
        eps = {f"{e['name']}#{e['seed']}": float(e["score"]) for e in json.load(f)["episodes"]}
    if not all(n in eps for n in names):
        return None
    return np.array([eps[n] for n in names])


def analyse(p: Dict[str, Any], oracle: Optional[np.ndarray]) -> Dict[str, Any]:
    s, d = np.array(p["scores"]), np.array(p["diverged"])
    exps = [tuple(e) for e in p["exponents"]]
    cols = np.arange(s.shape[1])
    tuned = exps.index((0.0, 0.0, 0.0))
    best = int(np.argmin(s.mean(axis=1)))
    kinds = np.array(p["kinds"])
    per_kind = np.empty(s.shape[1], dtype=int)
    kind_rows = {}
    for k in sorted(set(p["kinds"])):
        idx = np.flatnonzero(kinds == k)
        j = int(np.argmin(s[:, idx].mean(axis=1)))
        per_kind[idx] = j
        kind_rows[k] = {
            "n": int(len(idx)),
            "tuned": float(s[tuned, idx].mean()),
            "best_constant": exps[j],
            "best_constant_score": float(s[j, idx].mean()),
            "per_entry_best": float(s[:, idx].min(axis=0).mean()),
        }
    entry_best = np.argmin(s, axis=0)
    picks = {
        "tuned": np.full(s.shape[1], tuned),
        "best constant": np.full(s.shape[1], best),
        "best constant per fault kind": per_kind,
        "per-entry best": entry_best,
    }
    rows = {}
    for name, j in picks.items():
        sc = s[j, cols]
        row = {"mean": float(sc.mean()), "diverged": int(d[j, cols].sum())}
        if oracle is not None:
            gap = float(np.mean(s[tuned] - oracle))
            row["headroom_closed"] = float(np.mean(s[tuned] - sc)) / gap
        rows[name] = row
    if oracle is not None:
        rows["oracle gains (bound)"] = {"mean": float(oracle.mean()), "diverged": None, "headroom_closed": 1.0}
    return {
        "suite": p["suite"],
        "entries": int(s.shape[1]),
        "best_constant": exps[best],
        "rows": rows,
        "kinds": kind_rows,
    }


def markdown(a: Dict[str, Any]) -> str:
    closed = any("headroom_closed" in r for r in a["rows"].values())
    head = "| row (in-sample, never ranked) | mean score | diverged |" + (" headroom closed |" if closed else "")
    lines = [
        f"### `{a['suite']}` ({a['entries']} entries; constants K_tuned(SMC) ⊙ 10^a)",
        "",
        head,
        "|---|---:|---:|" + ("---:|" if closed else ""),
    ]
    for name, r in a["rows"].items():
        div = "–" if r["diverged"] is None else str(r["diverged"])
        cell = f" {100 * r['headroom_closed']:.0f} % |" if closed else ""
        label = f"{name} a = {a['best_constant']}" if name == "best constant" else name
        lines.append(f"| {label} | {r['mean']:.3f} | {div} |{cell}")
    lines += [
        "",
        "| fault kind | n | tuned | best constant a | its mean | per-entry best |",
        "|---|---:|---:|---|---:|---:|",
    ]
    for k, r in a["kinds"].items():
        lines.append(
            f"| {k} | {r['n']} | {r['tuned']:.3f} | {tuple(r['best_constant'])} | "
            f"{r['best_constant_score']:.3f} | {r['per_entry_best']:.3f} |"
        )
    return "\n".join(lines)


def main(argv: Optional[List[str]] = None) -> Dict[str, Any]:
    import tyro

    args = tyro.cli(Args, args=argv)
    os.makedirs(args.out, exist_ok=True)
    probes, report, parts = {}, {}, []
    for suite in args.suites:
        p = probe(suite, args.limit)
        probes[suite] = p
        oracle = _oracle(args.headroom, suite, p["names"]) if args.headroom else None
        report[suite] = analyse(p, oracle)
        parts.append(markdown(report[suite]))
    write_json(os.path.join(args.out, "grid_probe.json"), {"probes": probes, "report": report})
    text = "\n\n".join(parts)
    write_text(os.path.join(args.out, "grid_probe.md"), text + "\n")
    print(text)
    return report


if __name__ == "__main__":
    main()
