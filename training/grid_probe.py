"""Distribution shift or learner? Constant gains re-tuned on each suite itself.

    python training/grid_probe.py                          # test and ood, about 2 min on 2 cores
    python training/grid_probe.py --suites ood --headroom runs/headroom
    python training/grid_probe.py --suites test ood --rescue-of training/models/ars_latch --headroom runs/headroom --out runs/grid_probe_latch
    python training/grid_probe.py --suites ood --choose-on validation_ood --rescue-of training/models/ars_latch --headroom runs/headroom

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

With ``--rescue-of POLICY`` (an exported gated policy, e.g. ``training/models/ars_latch``)
the constants act instead as that policy's **rescue**: its nominal part and its gate
unchanged, the constant gains wherever the gate hands over (g blends them as it blends
the learned rescue). The rows are then the constant rescue chosen in-sample once, per
fault kind and per entry; the tuned SMC and the policy itself are rows too, and per fault
kind the policy is set beside the kind's best constant rescue, with the row "the policy,
per kind the better of it and the kind's constant" (the share a learner would gain by
falling back to the right constant on the kinds where it loses). How far the per-entry
best constant rescue gets is a ceiling for any rescue that picks one constant per
episode after the gate; where the policy loses to one constant for a whole fault kind,
that kind is the learner's miss, not the gate's. ``--choose-on validation_ood`` also
chooses the constants on another suite and scores them here: out of sample, which says
how much of the in-sample rows is the choice fitting the suite's own entries.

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
    choose_on: Optional[str] = None
    """another suite (``validation_ood`` for ``ood``): the one constant and the per-kind
    constants are also chosen on it and scored on each of ``--suites``, out of sample (a
    kind it lacks gets its one constant)"""
    rescue_of: Optional[str] = None
    """an exported gated policy (folder or policy.json): the constants become its rescue
    after its gate, its nominal part unchanged; the policy and the tuned SMC are rows"""


def _kind(entry: dict) -> str:
    fault = entry["scenario"].get("fault")
    return str(fault["kind"]) if fault else "none"


def constant_rescue(gated: Dict[str, Any], a: Any) -> Dict[str, Any]:
    """``gated`` (a ``ddmr-gated-policy/1`` dict) with its rescue replaced by the constant
    action ``a`` (an exported policy of one identity layer: zero weights, bias a)."""
    from ddmr_env.policy import FORMAT, gated_policy_dict, policy_from_dict

    nominal = gated["nominal"]
    first = nominal["members"][0] if "members" in nominal else nominal
    dim, n_act = int(first["observation"]["dim"]), len(a)
    plain = {
        "format": FORMAT,
        "description": f"the constant action a = {list(a)}",
        "source": {"algorithm": "training/grid_probe.py --rescue-of"},
        "env_kwargs": first["env_kwargs"],
        "observation": {"dim": dim, "mean": [0.0] * dim, "var": [1.0] * dim, "epsilon": 0.0, "clip": None},
        "layers": [{"weight": [[0.0] * dim] * n_act, "bias": [float(x) for x in a], "activation": "identity"}],
        "action": first["action"],
    }
    g = gated["gate"]
    out = gated_policy_dict(nominal, plain, g["threshold"], g["width"], {}, "a constant rescue", g["feature"])
    policy_from_dict(out)  # checks it
    return out


def probe(suite: str, limit: Optional[int], rescue_of: Optional[str] = None) -> Dict[str, Any]:
    """Every constant of the grid on every entry of ``suite``: scores (27, n), diverged;
    with ``rescue_of`` (a gated policy's folder or JSON) the constants are its rescue,
    and the policy's own and the tuned SMC's scores are recorded too."""
    import ddmr_env
    from ddmr_env.baselines import tuned_gains
    from ddmr_env.policy import GatedPolicy, load_policy, policy_from_dict
    from ddmr_env.suites import load_suite

    entries = load_suite(suite)[:limit] if limit else load_suite(suite)
    g0 = np.array(tuned_gains("smc"))
    gated = None
    if rescue_of is not None:
        pol = load_policy(rescue_of)
        if not isinstance(pol, GatedPolicy):
            raise SystemExit(f"--rescue-of {rescue_of}: not a gated policy (format ddmr-gated-policy/1)")
        gated = dict(pol.data)
    exps, scores, diverged = [], [], []
    for a in itertools.product((-SPAN, 0.0, SPAN), repeat=3):
        if gated is None:
            g = tuple(float(x) for x in g0 * 10.0 ** np.array(a))
            eps = ddmr_env.evaluate("fixed", suite=entries, progress=False, inner_controller="smc", fixed_gains=g)
        else:
            arm = policy_from_dict(constant_rescue(gated, a))
            eps = ddmr_env.evaluate(arm, suite=entries, progress=False, **arm.env_kwargs)
        exps.append([float(x) for x in a])
        scores.append([float(e["score"]) for e in eps["episodes"]])
        diverged.append([bool(e["diverged"]) for e in eps["episodes"]])
    out: Dict[str, Any] = {
        "suite": suite,
        "names": [f"{e['name']}#{e['seed']}" for e in entries],
        "kinds": [_kind(e) for e in entries],
        "exponents": exps,
        "scores": scores,
        "diverged": diverged,
    }
    if gated is not None:
        own = ddmr_env.evaluate(pol, suite=entries, progress=False, **pol.env_kwargs)["episodes"]
        tuned = ddmr_env.evaluate("tuned", suite=entries, progress=False, inner_controller="smc")["episodes"]
        out["rescue_of"] = rescue_of
        out["policy"] = {"scores": [float(e["score"]) for e in own], "diverged": [bool(e["diverged"]) for e in own]}
        out["tuned_smc"] = {
            "scores": [float(e["score"]) for e in tuned],
            "diverged": [bool(e["diverged"]) for e in tuned],
        }
    return out


def cached_scores(headroom: str, suite: str, names: List[str], row: str = "oracle_gains_smc") -> Optional[np.ndarray]:
    """A headroom cache's scores of one row (``DIR/SUITE/ROW.json``; by default the
    gains-mode oracle) on ``names`` (``name#seed``), or None where it lacks them."""
    path = os.path.join(headroom, suite, f"{row}.json")
    if not os.path.exists(path):
        return None
    with open(path) as f:
        eps = {f"{e['name']}#{e['seed']}": float(e["score"]) for e in json.load(f)["episodes"]}
    if not all(n in eps for n in names):
        return None
    return np.array([eps[n] for n in names])


def choices(p: Dict[str, Any]) -> Dict[str, Any]:
    """The probe's one best constant and its best constant per fault kind (exponents)."""
    s, kinds = np.array(p["scores"]), np.array(p["kinds"])
    per_kind = {k: p["exponents"][int(np.argmin(s[:, kinds == k].mean(axis=1)))] for k in sorted(set(p["kinds"]))}
    return {"suite": p["suite"], "one": p["exponents"][int(np.argmin(s.mean(axis=1)))], "per_kind": per_kind}


def analyse(p: Dict[str, Any], oracle: Optional[np.ndarray], chosen: Optional[Dict[str, Any]] = None) -> Dict[str, Any]:
    """The rows and the per-kind table of a probe; ``chosen`` (``choices`` of another
    suite's probe) adds the constants chosen there, scored here."""
    s, d = np.array(p["scores"]), np.array(p["diverged"])
    exps = [tuple(e) for e in p["exponents"]]
    cols = np.arange(s.shape[1])
    tuned = exps.index((0.0, 0.0, 0.0))
    # The reference of "headroom closed": the tuned SMC, which is the a = 0 constant unless
    # the constants are a gated policy's rescue (then it was run on its own).
    gated = "policy" in p
    ref = np.array(p["tuned_smc"]["scores"]) if gated else s[tuned]
    own = np.array(p["policy"]["scores"]) if gated else None
    mine = choices(p)  # this suite's own (in-sample) choices
    best = exps.index(tuple(mine["one"]))
    kinds = np.array(p["kinds"])
    per_kind = np.empty(s.shape[1], dtype=int)
    kind_rows = {}
    either = np.empty(s.shape[1])  # with a policy: per kind the policy or its constant

    def closed(idx: np.ndarray, sc: np.ndarray) -> Optional[float]:
        if oracle is None:
            return None
        return float(np.sum(ref[idx] - sc)) / float(np.sum(ref[idx] - oracle[idx]))

    for k in sorted(set(p["kinds"])):
        idx = np.flatnonzero(kinds == k)
        j = exps.index(tuple(mine["per_kind"][k]))
        per_kind[idx] = j
        kind_rows[k] = {
            "n": int(len(idx)),
            "tuned": float(ref[idx].mean()),
            "best_constant": exps[j],
            "best_constant_score": float(s[j, idx].mean()),
            "per_entry_best": float(s[:, idx].min(axis=0).mean()),
        }
        if own is not None:
            kind_rows[k]["policy"] = float(own[idx].mean())
            kind_rows[k]["policy_closed"] = closed(idx, own[idx])
            kind_rows[k]["best_constant_closed"] = closed(idx, s[j, idx])
            either[idx] = own[idx] if own[idx].mean() <= s[j, idx].mean() else s[j, idx]
    entry_best = np.argmin(s, axis=0)
    picks = {
        "best constant": np.full(s.shape[1], best),
        "best constant per fault kind": per_kind,
        "per-entry best": entry_best,
    }
    scored: Dict[str, tuple] = {"tuned": (ref, np.array(p["tuned_smc"]["diverged"]) if gated else d[tuned])}
    if own is not None:
        scored["the policy"] = (own, np.array(p["policy"]["diverged"]))
    scored.update({name: (s[j, cols], d[j, cols]) for name, j in picks.items()})
    if chosen is not None:
        one = p["exponents"].index(chosen["one"])
        kind_pick = np.array([p["exponents"].index(chosen["per_kind"].get(k, chosen["one"])) for k in p["kinds"]])
        scored[f"best constant, chosen on {chosen['suite']}"] = (s[one], d[one])
        scored[f"best constant per fault kind, chosen on {chosen['suite']}"] = (s[kind_pick, cols], d[kind_pick, cols])
    rows = {}
    for name, (sc, dv) in scored.items():
        row = {"mean": float(sc.mean()), "diverged": int(dv.sum())}
        if oracle is not None:
            row["headroom_closed"] = float(np.mean(ref - sc)) / float(np.mean(ref - oracle))
        rows[name] = row
    if own is not None:
        row = {"mean": float(either.mean()), "diverged": None}
        if oracle is not None:
            row["headroom_closed"] = float(np.mean(ref - either)) / float(np.mean(ref - oracle))
        rows["the policy, per kind the better of it and the kind's constant"] = row
    if oracle is not None:
        rows["oracle gains (bound)"] = {"mean": float(oracle.mean()), "diverged": None, "headroom_closed": 1.0}
    return {
        "suite": p["suite"],
        "entries": int(s.shape[1]),
        "rescue_of": p.get("rescue_of"),
        "best_constant": exps[best],
        "rows": rows,
        "kinds": kind_rows,
    }


def markdown(a: Dict[str, Any]) -> str:
    closed = any("headroom_closed" in r for r in a["rows"].values())
    head = "| row (chosen in-sample unless said; never ranked) | mean score | diverged |" + (
        " headroom closed |" if closed else ""
    )
    what = "constants K_tuned(SMC) ⊙ 10^a"
    if a.get("rescue_of"):
        what += f" as the rescue of {a['rescue_of']} after its gate; tuned = the tuned SMC"
    lines = [
        f"### `{a['suite']}` ({a['entries']} entries; {what})",
        "",
        head,
        "|---|---:|---:|" + ("---:|" if closed else ""),
    ]
    for name, r in a["rows"].items():
        div = "–" if r["diverged"] is None else str(r["diverged"])
        cell = f" {100 * r['headroom_closed']:.0f} % |" if closed else ""
        label = f"{name} a = {a['best_constant']}" if name == "best constant" else name
        lines.append(f"| {label} | {r['mean']:.3f} | {div} |{cell}")
    gated = bool(a.get("rescue_of"))
    lines += [
        "",
        "| fault kind | n | tuned | best constant a | its mean | per-entry best |"
        + (" the policy | closed: policy / constant |" if gated else ""),
        "|---|---:|---:|---|---:|---:|" + ("---:|---|" if gated else ""),
    ]
    for k, r in a["kinds"].items():
        extra = ""
        if gated:
            pc, cc = r["policy_closed"], r["best_constant_closed"]
            both = "–" if pc is None or cc is None else f"{100 * pc:.0f} % / {100 * cc:.0f} %"
            extra = f" {r['policy']:.3f} | {both} |"
        lines.append(
            f"| {k} | {r['n']} | {r['tuned']:.3f} | {tuple(r['best_constant'])} | "
            f"{r['best_constant_score']:.3f} | {r['per_entry_best']:.3f} |" + extra
        )
    return "\n".join(lines)


def main(argv: Optional[List[str]] = None) -> Dict[str, Any]:
    import tyro

    args = tyro.cli(Args, args=argv)
    os.makedirs(args.out, exist_ok=True)
    probes, report, parts = {}, {}, []
    chosen = None
    if args.choose_on:
        probes[args.choose_on] = probe(args.choose_on, args.limit, args.rescue_of)
        chosen = choices(probes[args.choose_on])
    for suite in args.suites:
        p = probe(suite, args.limit, args.rescue_of)
        probes[suite] = p
        oracle = cached_scores(args.headroom, suite, p["names"]) if args.headroom else None
        report[suite] = analyse(p, oracle, chosen)
        parts.append(markdown(report[suite]))
    write_json(os.path.join(args.out, "grid_probe.json"), {"probes": probes, "report": report})
    text = "\n\n".join(parts)
    write_text(os.path.join(args.out, "grid_probe.md"), text + "\n")
    print(text)
    return report


if __name__ == "__main__":
    main()
