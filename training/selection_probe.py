"""How much does choosing the checkpoint cost? Every kept checkpoint scored on a target suite.

    python training/selection_probe.py --runs runs/ars_latch_k/runs --headroom runs/headroom
    python training/selection_probe.py --runs runs/ars_latch_k/runs --rules validation+validation_ood validation+validation_ood_large --every 2

An ARS run with ``--keep-checkpoints`` (training/ars.py) keeps every checkpoint's policy,
and with ``--eval-suite`` naming several suites its ``scores.json`` holds each
checkpoint's mean score on each of them (``by_suite``) beside the tuned gains' mean
there. This probe evaluates every kept checkpoint of every run under ``--runs`` on
``--suite`` (``ood``: a diagnostic, never a choice) and reports, per selection rule,
the checkpoint it picks in each run and what those picks score on ``--suite``, the
runs pooled as the leaderboard pools seeds (each entry's mean over the runs):

* a rule is suites joined by ``+`` (``validation+validation_ood``: the recipe's): the
  checkpoint with the lowest mean over those suites of its mean score ÷ the tuned gains',
  as training/ars.py scores a checkpoint (ties: the earliest);
* ``start``: iteration 0 (the run's start: its ``--init`` or the tuned gains);
* ``last``: the last checkpoint;
* ``suite-best``: in each run the checkpoint best on ``--suite`` itself, chosen in-sample
  (a ceiling for any rule, not a method).

It also reports, per suite of the runs' ``by_suite``, the correlation across checkpoints
of its mean score with ``--suite``'s, within runs (each run's checkpoints centred on the
run's own means, then pooled): how well that suite ranks the checkpoints of one run.

``--every K`` restricts the choice to iterations that are multiples of K (``2``: the
checkpoints of the recipe's ``--eval-every 2``). With ``--headroom DIR`` (``make
headroom``'s cache, ``DIR/SUITE/{tuned_smc,oracle_gains_smc}.json``) each row gets the
share of the headroom it closes, Σ(tuned − rule) / Σ(tuned − oracle) over the entries,
with its paired bootstrap CI (``ddmr_env.stats.headroom_closed``, as the leaderboard).

Each checkpoint's evaluation is cached in ``OUT/evals/`` (one JSON per run and
iteration), so a rerun only adds what is new. Writes ``OUT/selection_probe.json`` and
``OUT/selection_probe.md``.
"""

from __future__ import annotations

import json
import os
import sys
from dataclasses import dataclass, field
from typing import Any, Dict, List, Optional

import numpy as np

from ddmr_env import evaluate, stats
from ddmr_env._atomic import write_json, write_text
from ddmr_env.policy import load_policy

# grid_probe.py is a module beside this script (its headroom-cache reader).
_HERE = os.path.dirname(os.path.abspath(__file__))
if _HERE not in sys.path:
    sys.path.insert(0, _HERE)
from grid_probe import cached_scores  # noqa: E402

#: Rules that are not suites.
SPECIAL = ("start", "last", "suite-best")


@dataclass
class Args:
    runs: str = "runs/ars_latch_k/runs"
    """a folder of ARS run folders, each with ``checkpoints/`` (``--keep-checkpoints``) and ``scores.json``"""
    suite: str = "ood"
    """the suite every checkpoint is scored on"""
    rules: List[str] = field(
        default_factory=lambda: [
            "validation+validation_ood",
            "validation+validation_ood_large",
            "validation+validation_ood+validation_ood_large",
            "validation_ood_large",
            "start",
            "last",
            "suite-best",
        ]
    )
    """selection rules: suites joined by ``+`` (each must be in the runs' ``by_suite``), or ``start``, ``last``, ``suite-best``"""
    every: int = 1
    """choose only among iterations that are multiples of EVERY"""
    headroom: Optional[str] = None
    """a headroom cache (runs/headroom): adds the share of the headroom each rule closes"""
    out: str = "runs/selection_probe"
    """output folder"""
    resamples: int = 2000
    """bootstrap resamples of the headroom's CI"""


def checkpoints(run: str) -> Dict[int, Dict[str, Any]]:
    """A run's kept checkpoints: iteration → its ``scores.json`` evaluation (with
    ``by_suite``) and the path of its policy; a checkpoint without a kept policy is left out."""
    with open(os.path.join(run, "scores.json")) as f:
        history = json.load(f)["evaluations"]
    out = {}
    for h in history:
        path = os.path.join(run, "checkpoints", f"{h['iteration']:04d}", "policy.json")
        if os.path.exists(path):
            out[int(h["iteration"])] = {**h, "policy": path}
    if not out:
        raise SystemExit(f"{run}: no kept checkpoint (train it with training/ars.py --keep-checkpoints)")
    return out


def rule_score(h: Dict[str, Any], rule: str, run: str) -> float:
    """A checkpoint's selection score under a suites rule (as training/ars.py scores one)."""
    by = h.get("by_suite") or {}
    ratios = []
    for s in rule.split("+"):
        if s not in by:
            raise SystemExit(f"--rules {rule!r}: {run}'s scores.json has no {s!r} (its suites: {sorted(by)})")
        ratios.append(by[s]["mean_score"] / by[s]["tuned_mean_score"])
    return float(np.mean(ratios))


def scored(run: str, it: int, policy: str, suite: str, cache: str) -> Dict[str, Any]:
    """A checkpoint's per-entry scores on ``suite`` (cached in ``cache``)."""
    path = os.path.join(cache, f"{os.path.basename(run)}_{it:04d}_{suite}.json")
    if os.path.exists(path):
        with open(path) as f:
            return dict(json.load(f))
    pol = load_policy(policy)
    res = evaluate(pol, suite=suite, progress=False, **pol.env_kwargs)
    out = {
        "names": [f"{e['name']}#{e['seed']}" for e in res["episodes"]],
        "scores": [float(e["score"]) for e in res["episodes"]],
        "diverged": [bool(e["diverged"]) for e in res["episodes"]],
    }
    write_json(path, out)
    return out


def pick(cks: Dict[int, Dict[str, Any]], evals: Dict[int, Dict[str, Any]], rule: str, run: str) -> int:
    """The iteration a rule picks among ``cks``."""
    its = sorted(cks)
    if rule == "start":
        return its[0]
    if rule == "last":
        return its[-1]
    if rule == "suite-best":
        return min(its, key=lambda i: (float(np.mean(evals[i]["scores"])), i))
    return min(its, key=lambda i: (rule_score(cks[i], rule, run), i))


def _bound(headroom: str, suite: str, names: List[str]) -> Optional[Dict[str, np.ndarray]]:
    """The headroom's reference (the tuned SMC) and bound (the oracle) on ``names``, or None."""
    ref, bound = (cached_scores(headroom, suite, names, row) for row in ("tuned_smc", "oracle_gains_smc"))
    return None if ref is None or bound is None else {"ref": ref, "bound": bound}


def probe(args: Args) -> Dict[str, Any]:
    if args.every < 1:
        raise SystemExit(f"--every {args.every}: must be at least 1")
    runs = sorted(
        os.path.join(args.runs, d)
        for d in (os.listdir(args.runs) if os.path.isdir(args.runs) else [])
        if os.path.exists(os.path.join(args.runs, d, "scores.json"))
    )
    if not runs:
        raise SystemExit(f"--runs {args.runs}: no run folder with a scores.json")
    cache = os.path.join(args.out, "evals")
    os.makedirs(cache, exist_ok=True)
    per_run = {}
    names: Optional[List[str]] = None
    for run in runs:
        cks = {i: h for i, h in checkpoints(run).items() if i % args.every == 0}
        if not cks:
            raise SystemExit(f"{run}: no kept checkpoint at a multiple of --every {args.every}")
        evals = {i: scored(run, i, h["policy"], args.suite, cache) for i, h in cks.items()}
        for e in evals.values():
            if names is None:
                names = e["names"]
            elif e["names"] != names:
                raise SystemExit(f"{run}: its evaluations are of other entries than the first run's")
        per_run[run] = (cks, evals)
    assert names is not None
    bound = _bound(args.headroom, args.suite, names) if args.headroom else None
    rows = []
    for rule in args.rules:
        if rule not in SPECIAL:
            for run, (cks, _) in per_run.items():
                rule_score(next(iter(cks.values())), rule, run)  # names a missing suite
        picks = {os.path.basename(r): pick(c, e, rule, r) for r, (c, e) in per_run.items()}
        sc = np.array([per_run[r][1][picks[os.path.basename(r)]]["scores"] for r in per_run])
        dv = np.array([per_run[r][1][picks[os.path.basename(r)]]["diverged"] for r in per_run])
        row: Dict[str, Any] = {
            "rule": rule,
            "picks": picks,
            "mean_score": float(sc.mean()),
            "per_run_mean": {os.path.basename(r): float(s.mean()) for r, s in zip(per_run, sc)},
            "diverged": int(dv.sum()),
            "episodes": int(dv.size),
        }
        if bound is not None:
            row["headroom_closed"] = stats.headroom_closed(
                bound["ref"], sc.mean(0), bound["bound"], n_resamples=args.resamples, seed=0
            )
        rows.append(row)
    return {
        "suite": args.suite,
        "runs": [os.path.basename(r) for r in runs],
        "every": args.every,
        "rows": rows,
        "correlation": within_run_correlation(per_run),
    }


def within_run_correlation(per_run: Dict[str, Any]) -> Dict[str, float]:
    """Per suite of ``by_suite``: the Pearson correlation over checkpoints of its mean score
    with the target suite's, each run centred on its own means (NaN with no variation)."""
    suites = None
    for cks, _ in per_run.values():
        for h in cks.values():
            have = set(h.get("by_suite") or {})
            suites = have if suites is None else suites & have
    out = {}
    for s in sorted(suites or []):
        xs, ys = [], []
        for cks, evals in per_run.values():
            its = sorted(cks)
            x = np.array([cks[i]["by_suite"][s]["mean_score"] for i in its])
            y = np.array([np.mean(evals[i]["scores"]) for i in its])
            xs.append(x - x.mean())
            ys.append(y - y.mean())
        x, y = np.concatenate(xs), np.concatenate(ys)
        den = float(np.sqrt((x**2).sum() * (y**2).sum()))
        out[s] = float((x * y).sum() / den) if den > 0 else float("nan")
    return out


def markdown(p: Dict[str, Any]) -> str:
    closed = any("headroom_closed" in r for r in p["rows"])
    lines = [
        f"Checkpoints every {p['every']} iteration(s) of {len(p['runs'])} runs, scored on `{p['suite']}` "
        "(each entry's mean over the runs' picks).",
        "",
        "| rule | picks (iteration per run) | mean score | per run | diverged |"
        + (" headroom closed [95 % CI] |" if closed else ""),
        "|---|---|---:|---|---:|" + ("---|" if closed else ""),
    ]
    for r in p["rows"]:
        hc = r.get("headroom_closed")
        cell = f" {100 * hc['point']:.0f} % [{100 * hc['lo']:.0f}, {100 * hc['hi']:.0f}] |" if hc else ""
        lines.append(
            f"| `{r['rule']}` | {', '.join(str(v) for v in r['picks'].values())} | {r['mean_score']:.3f} "
            f"| {' / '.join(f'{v:.2f}' for v in r['per_run_mean'].values())} | {r['diverged']}/{r['episodes']} |" + cell
        )
    if p.get("correlation"):
        cells = ", ".join(f"`{s}` {c:+.2f}" for s, c in p["correlation"].items())
        lines += ["", f"Correlation across each run's checkpoints with `{p['suite']}`'s mean score: {cells}."]
    return "\n".join(lines)


def main(argv: Optional[List[str]] = None) -> Dict[str, Any]:
    import tyro

    args = tyro.cli(Args, args=argv, description=__doc__.split("\n\n")[0])
    p = probe(args)
    write_json(os.path.join(args.out, "selection_probe.json"), p)
    text = markdown(p)
    write_text(os.path.join(args.out, "selection_probe.md"), text + "\n")
    print(text)
    return p


if __name__ == "__main__":
    main()
