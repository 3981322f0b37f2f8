"""The leaderboard: classical baselines (paper K0, tuned, NN tuner from each), the shipped
agent and every method of one or more sweeps, on identical suite entries, with the
statistics a reviewer asks for.

    python training/leaderboard.py --sweeps runs/sweeps/ppo_gains_1M         # -> runs/leaderboard/
    python training/leaderboard.py --sweeps A B --suites test ood --reference "tuned / ASMC"

Rows:

* baselines, run here through ``ddmr_env.evaluate`` (deterministic, one "run" each):
  ``fixed`` (K0), ``tuned``, ``nn_tuner`` (from K0), ``nn_tuner_tuned`` under ASMC, and
  ``tuned`` under SMC and PID (the strongest constant gains of each velocity loop);
* the shipped agent ``training/models/ppo_gains`` (one run), evaluated here;
* with ``--headroom runs/headroom``, the planners of ``training/headroom.py``: the fair
  ``mppi`` (ranked) and the ``oracle`` in gains and torques mode ([privileged]);
* each sweep method = (algorithm, action mode, budget), one run per training seed, from
  the ``suites/<suite>/results.json`` that ``training/sweep.py`` wrote for each trial.

Statistics (``ddmr_env.stats``), per suite, on the episode score (a cost, lower is
better; docs/model.md "Metrics"):

* mean score with its bootstrap 95 % CI over suite entries (per entry, the mean over
  the method's runs);
* IQM over (runs × entries) with a stratified-bootstrap 95 % CI over runs (Agarwal et
  al. 2021); "–" for single-run rows, whose variability is only over entries;
* the paired difference in score against ``--reference`` on identical entries: mean
  and bootstrap 95 % CI, wins/losses;
* the probability of improvement P(method < reference) averaged over entries;
* mean position RMSE, chattering, saturation and the divergences.

Writes ``OUT/leaderboard.md`` (one table per suite), ``OUT/leaderboard.json`` and the
figures ``OUT/profile_<suite>.png`` (performance profiles of the score) and
``OUT/iqm_<suite>.png``.
"""

from __future__ import annotations

import glob
import json
import math
import os
import runpy
import sys
import time
from dataclasses import dataclass, field
from typing import Dict, List, Optional

import numpy as np

from ddmr_env._atomic import atomic_path, write_json, write_text

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)


@dataclass
class Args:
    sweeps: List[str] = field(default_factory=list)
    """sweep experiment folders (training/sweep.py's STORAGE/NAME)"""
    suites: List[str] = field(default_factory=lambda: ["test", "ood"])
    """suites to rank on (each sweep trial must have been evaluated on them)"""
    reference: str = "best"
    """the row every other is compared with (paired differences, probability of improvement):
    a row's label, or ``best``: the best classical row of each suite (lowest mean score among
    the classical baselines, per suite)"""
    shipped: Optional[str] = os.path.join(ROOT, "training", "models", "ppo_gains")
    """the shipped agent's folder (None: leave it out); a folder outside training/models is ranked as ``policy NAME``"""
    out: str = "runs/leaderboard"
    """output folder"""
    resamples: int = 2000
    """bootstrap resamples"""
    headroom: Optional[str] = None
    """the folder ``training/headroom.py`` wrote (``runs/headroom``): adds its planner rows,
    the fair ``mppi`` (ranked) and the ``oracle`` in both action modes ([privileged])"""
    update_docs: Optional[str] = None
    """also replace each suite's table in this Markdown file between the markers
    ``<!-- leaderboard:SUITE -->`` and ``<!-- /leaderboard:SUITE -->`` (how
    docs/leaderboard.md's tables are made: ``make leaderboard``)"""
    seed: int = 0
    """bootstrap seed"""


@dataclass
class Method:
    label: str
    kind: str  # baseline | shipped | sweep
    runs: Dict[str, List[dict]]  # suite -> per run: {entry key: episode dict}
    note: str = ""
    classical: bool = False  # a classical controller (candidate for the best classical row)


def _key(e: dict) -> tuple:
    return (e["name"], int(e["seed"]))


def baseline_rows(suites: List[str]) -> List[Method]:
    import ddmr_env

    rows = []
    plan = [
        ("fixed", "asmc", "paper K0"),
        ("tuned", "asmc", "tuned constant K"),
        ("nn_tuner", "asmc", "paper's NN tuner from K0"),
        ("nn_tuner_tuned", "asmc", "NN tuner from tuned K"),
        ("tuned", "smc", "tuned constant K"),
        ("tuned", "pid", "tuned constant K"),
    ]
    for src, ctrl, note in plan:
        runs = {}
        for s in suites:
            r = ddmr_env.evaluate(src, suite=s, progress=False, inner_controller=ctrl)
            runs[s] = [{_key(e): e for e in r["episodes"]}]
        rows.append(Method(f"{src} / {ctrl.upper()}", "baseline", runs, note, classical=True))
    return rows


def shipped_row(path: str, suites: List[str]) -> Method:
    import ddmr_env

    ev = runpy.run_path(os.path.join(HERE, "evaluate.py"))
    spec = ev["load_model"](path, ev["Args"]())
    runs = {}
    for s in suites:
        r = ddmr_env.evaluate(spec.policy, suite=s, progress=False, obs_transform=spec.obs_transform, **spec.env_kwargs)
        runs[s] = [{_key(e): e for e in r["episodes"]}]
    # A policy folder outside training/models (an ensemble of a diagnostic recipe, say) is
    # ranked the same way but not called shipped.
    name = os.path.basename(path.rstrip("/"))
    models = os.path.join(ROOT, "training", "models")
    if os.path.commonpath([os.path.abspath(path), models]) == models:
        return Method(f"shipped {name}", "shipped", runs, "training/models")
    return Method(f"policy {name}", "shipped", runs, os.path.dirname(path.rstrip("/")) or ".")


def sweep_rows(sweeps: List[str], suites: List[str]) -> List[Method]:
    groups: Dict[tuple, Dict[str, List[dict]]] = {}
    seeds: Dict[tuple, List[int]] = {}
    for sw in sweeps:
        for cfg_path in sorted(glob.glob(os.path.join(sw, "runs", "*", "config.json"))):
            run = os.path.dirname(cfg_path)
            with open(cfg_path) as f:
                a = json.load(f)["args"]
            # One row per sweep and variant: runs of different sweeps (other hyperparameters)
            # are never pooled.
            key = (
                os.path.basename(os.path.normpath(sw)),
                a["algo"],
                a["action_mode"],
                a.get("inner_controller", "asmc"),
                int(a["total_timesteps"]),
                a.get("scenario", "random"),
                int(a.get("obs_history", 0) or 0),
                str(a.get("k0", "paper")),
                bool(a.get("observe_fault", False)),
                str(a.get("recipe") or ""),
                str(a.get("reward_mode", "shaped")),
            )
            if int(a["seed"]) in seeds.get(key, []):
                print(f"skipping {run}: seed {a['seed']} of this method is already in", file=sys.stderr)
                continue
            res = {}
            for s in suites:
                p = os.path.join(run, "suites", s, "results.json")
                if not os.path.exists(p):
                    break
                with open(p) as f:
                    pol = next(iter(json.load(f)["policies"].values()))
                res[s] = {_key(e): e for e in pol["episodes"]}
            else:
                for s in suites:
                    groups.setdefault(key, {}).setdefault(s, []).append(res[s])
                seeds.setdefault(key, []).append(int(a["seed"]))
                continue
            print(f"skipping {run}: not evaluated on every suite of {suites}", file=sys.stderr)
    rows = []
    labels: Dict[str, int] = {}
    for key, runs in sorted(groups.items()):
        sweep, algo, mode, ctrl, budget, scenario, hist, k0, priv, recipe, reward_mode = key
        # Torques mode has no velocity loop under the agent: no controller in its name.
        label = f"{algo.upper()} {mode}{f' / {ctrl.upper()}' if mode == 'gains' else ''} ({budget // 1000}k)"
        extras = [
            x
            for x in (
                f"K0={k0}" if k0 != "paper" and mode == "gains" else "",
                f"H={hist}" if hist else "",
                scenario if scenario != "random" else "",
                recipe or (f"reward={reward_mode}" if reward_mode != "shaped" else ""),
            )
            if x
        ]
        if extras:
            label += " " + ", ".join(extras)
        if priv:
            label += " [privileged]"
        labels[label] = labels.get(label, 0) + 1
        rows.append(
            Method(label, "privileged" if priv else "sweep", runs, f"sweep {sweep}, seeds {sorted(seeds[key])}")
        )
    for m, key in zip(rows, sorted(groups)):
        if labels[m.label] > 1:
            m.label += f" ({key[0]})"
    return rows


def planner_rows(folder: str, suites: List[str]) -> List[Method]:
    """The planner rows of a headroom run: one per ``{planner}_{mode}_{ctrl}.json`` present
    for every suite (the headroom script caches one per suite)."""
    found: Dict[str, Dict[str, List[dict]]] = {}
    for s in suites:
        for p in sorted(glob.glob(os.path.join(folder, s, "*.json"))):
            name = os.path.basename(p)[: -len(".json")]
            parts = name.split("_")
            if parts[0] not in ("oracle", "mppi") or len(parts) != 3:
                continue
            with open(p) as f:
                eps = json.load(f)["episodes"]
            found.setdefault(name, {})[s] = [{_key(e): e for e in eps}]
    rows = []
    for name, runs in sorted(found.items()):
        if set(runs) != set(suites):
            print(f"skipping planner {name}: not run on every suite of {suites}", file=sys.stderr)
            continue
        planner, mode, ctrl = name.split("_")
        label = f"{planner} {mode}{f' / {ctrl.upper()}' if mode == 'gains' else ''}"
        if planner == "oracle":
            rows.append(Method(label + " [privileged]", "privileged", runs, "clairvoyant planner, a bound"))
        else:
            rows.append(Method(label, "baseline", runs, "fair MPPI on the nominal model"))
    return rows


def _matrix(m: Method, suite: str, keys: List[tuple], metric: str) -> np.ndarray:
    """runs × entries of ``metric`` (diverged as 0/1; NaN where undefined)."""
    out = np.full((len(m.runs[suite]), len(keys)), np.nan)
    for i, run in enumerate(m.runs[suite]):
        for j, k in enumerate(keys):
            e = run.get(k)
            if e is not None and e.get(metric) is not None:
                out[i, j] = float(e[metric])
    return out


def _fmt_ci(d: dict, fmt: str = ".2f") -> str:
    if any(not math.isfinite(d.get(k, float("nan"))) for k in ("point", "lo", "hi")):
        return f"{d['point']:{fmt}}" if math.isfinite(d.get("point", float("nan"))) else "–"
    return f"{d['point']:{fmt}} [{d['lo']:{fmt}}, {d['hi']:{fmt}}]"


def rank_suite(methods: List[Method], suite: str, ref_label: str, args: Args) -> dict:
    from ddmr_env import stats

    keys = sorted(set.intersection(*(set(k for run in m.runs[suite] for k in run) for m in methods)))
    if not keys:
        raise SystemExit(f"the rows share no entry of suite {suite!r}")
    if ref_label == "best":
        classical = [m for m in methods if m.classical]
        if not classical:
            raise SystemExit("--reference best needs the classical baseline rows")
        ref = min(classical, key=lambda m: float(np.mean(np.nanmean(_matrix(m, suite, keys, "score"), axis=0))))
        ref_label = ref.label
    else:
        found = next((m for m in methods if m.label == ref_label), None)
        if found is None:
            raise SystemExit(f"--reference {ref_label!r} is not a row; rows: {[m.label for m in methods]}")
        ref = found
    ref_score = _matrix(ref, suite, keys, "score")
    ref_entry = np.nanmean(ref_score, axis=0)
    # The bound of "headroom closed": the gains-mode oracle (training/headroom.py), if present.
    oracle = next((m for m in methods if m.label.startswith("oracle gains")), None)
    bound = np.nanmean(_matrix(oracle, suite, keys, "score"), axis=0) if oracle is not None else None
    rows = []
    for m in methods:
        sc = _matrix(m, suite, keys, "score")
        per_entry = np.nanmean(sc, axis=0)
        mean = stats.mean_ci(per_entry, n_resamples=args.resamples, seed=args.seed)
        if sc.shape[0] > 1:
            iqm = stats.stratified_bootstrap_ci(sc, n_resamples=args.resamples, seed=args.seed)
        else:
            iqm = {"point": stats.iqm(sc), "lo": float("nan"), "hi": float("nan")}
        pd = stats.paired_difference(
            per_entry, np.nanmean(ref_score, axis=0), n_resamples=args.resamples, seed=args.seed
        )
        poi = stats.probability_of_improvement(sc, ref_score, lower_is_better=True)
        div = _matrix(m, suite, keys, "diverged")
        closed = (
            stats.headroom_closed(ref_entry, per_entry, bound, n_resamples=args.resamples, seed=args.seed)
            if bound is not None
            else None
        )
        rows.append(
            {
                "label": m.label,
                "kind": m.kind,
                "note": m.note,
                "runs": int(sc.shape[0]),
                "entries": len(keys),
                "score_mean": {"point": mean["mean"], "lo": mean["lo"], "hi": mean["hi"]},
                "score_iqm": iqm,
                "paired_vs_reference": pd,
                "poi_vs_reference": float(poi),
                "rmse_position": float(np.nanmean(_matrix(m, suite, keys, "rmse_position"))),
                "chattering": float(np.nanmean(_matrix(m, suite, keys, "chattering"))),
                "saturation": float(np.nanmean(_matrix(m, suite, keys, "saturation"))),
                "effort": float(np.nanmean(_matrix(m, suite, keys, "effort"))),
                "diverged": int(np.nansum(div)),
                "diverged_of": int(div.size),
                "headroom_closed": closed,
                "headroom_closed_by": _closed_by(m, ref, bound, suite, keys, args) if bound is not None else {},
                "_scores": sc,
            }
        )
    # Privileged rows (they observe the fault) are listed after the fair ones, unranked.
    rows.sort(key=lambda r: (r["kind"] == "privileged", r["score_mean"]["point"]))
    divergence_headroom = None
    if oracle is not None and bound is not None:
        # How much of the headroom is divergences: entries the reference diverges on (in
        # most of its runs) and the bound finishes.
        ref_div = np.nanmean(_matrix(ref, suite, keys, "diverged"), axis=0) > 0.5
        bound_div = np.nanmean(_matrix(oracle, suite, keys, "diverged"), axis=0) > 0.5
        gap = ref_entry - bound
        avoided = ref_div & ~bound_div
        divergence_headroom = {
            "reference_diverged": int(ref_div.sum()),
            "bound_diverged": int(bound_div.sum()),
            "both_diverged": int((ref_div & bound_div).sum()),
            "avoided": int(avoided.sum()),
            "share_of_headroom": float(gap[avoided].sum() / gap.sum()) if gap.sum() != 0 else float("nan"),
        }
    return {
        "suite": suite,
        "entries": len(keys),
        "reference": ref_label,
        "bound": oracle.label if oracle is not None else None,
        "divergence_headroom": divergence_headroom,
        "rows": rows,
    }


def _closed_by(m: Method, ref: Method, bound: np.ndarray, suite: str, keys: List[tuple], args: Args) -> dict:
    """Headroom closed per fault kind and per fault size (paired on the entries of each
    group; the groups of ``ddmr_env.suites.fault_bins``), keyed ``"kind: group"``."""
    from ddmr_env import stats
    from ddmr_env.suites import fault_bins, load_suite

    try:
        faults = {_key(e): e["scenario"].get("fault") for e in load_suite(suite)}
        bins = [fault_bins(faults.get(k)) for k in keys]
    except ValueError:  # not a shipped suite: the episodes' fault kinds only
        first = ref.runs[suite][0]
        bins = [{"fault kind": first[k].get("fault") or "none", "fault size min(k)": "n/a"} for k in keys]
    per = np.nanmean(_matrix(m, suite, keys, "score"), axis=0)
    ref_entry = np.nanmean(_matrix(ref, suite, keys, "score"), axis=0)
    out = {}
    for split in ("fault kind", "fault size min(k)"):
        names = np.array([b[split] for b in bins])
        for g in sorted(set(names)):
            i = names == g
            if split == "fault size min(k)" and g == "n/a":
                continue
            out[g] = stats.headroom_closed(ref_entry[i], per[i], bound[i], n_resamples=args.resamples, seed=args.seed)
    return out


def markdown(board: dict) -> str:
    s, ref = board["suite"], board["reference"]
    lines = [
        f"### `{s}` ({board['entries']} entries; reference: {ref})",
        "",
        "| # | method | runs | mean score [95 % CI] | IQM score [95 % CI] | Δ score vs ref [95 % CI] (W/L) "
        "| P(better than ref) | headroom closed [95 % CI] | position RMSE [m] | chattering [N m/s] "
        "| saturation | diverged |",
        "|---:|---|---:|---|---|---|---:|---|---:|---:|---:|---:|",
    ]
    rank = 0
    for r in board["rows"]:
        pd = r["paired_vs_reference"]
        if r["kind"] == "privileged":
            i = "priv."
        else:
            rank += 1
            i = rank
        delta = (
            "0 (ref)"
            if r["label"] == ref
            else (f"{pd['mean']:+.2f} [{pd['lo']:+.2f}, {pd['hi']:+.2f}] ({pd['wins']}/{pd['losses']})")
        )
        lines.append(
            f"| {i} | {r['label']} | {r['runs']} | {_fmt_ci(r['score_mean'])} | {_fmt_ci(r['score_iqm'])} | {delta} "
            f"| {r['poi_vs_reference']:.2f} | {_pct(r['headroom_closed'])} | {r['rmse_position']:.3f} "
            f"| {r['chattering']:.0f} "
            f"| {r['saturation']:.3f} | {r['diverged']}/{r['diverged_of']} |"
        )
    if board.get("bound"):
        lines += [
            "",
            f"Headroom closed = Σ(ref − method) / Σ(ref − bound) over the entries, bound = {board['bound']} "
            "(paired percentile-bootstrap CI over entries).",
        ]
        dh = board.get("divergence_headroom")
        if dh and dh["reference_diverged"]:
            lines[-1] += (
                f" The reference diverges on {dh['reference_diverged']} entries, the bound on {dh['bound_diverged']} "
                f"({dh['both_diverged']} of them both); the {dh['avoided']} entries the reference diverges on and the "
                f"bound finishes hold {100 * dh['share_of_headroom']:.0f} % of the headroom."
            )
        lines[-1] += " By fault kind and by fault size min(k), learned rows:"
        lines.append("")
        kinds = sorted({k for r in board["rows"] for k in r["headroom_closed_by"]})
        lines.append("| method | " + " | ".join(kinds) + " |")
        lines.append("|---|" + "---|" * len(kinds))
        for r in board["rows"]:
            if r["kind"] in ("sweep", "shipped"):
                by = r["headroom_closed_by"]
                lines.append(f"| {r['label']} | " + " | ".join(_pct(by.get(k)) for k in kinds) + " |")
    return "\n".join(lines) + "\n"


def _pct(d: Optional[dict]) -> str:
    if d is None or not math.isfinite(d.get("point", float("nan"))):
        return "–"
    if not (math.isfinite(d["lo"]) and math.isfinite(d["hi"])):
        return f"{100 * d['point']:.0f} %"
    return f"{100 * d['point']:.0f} % [{100 * d['lo']:.0f}, {100 * d['hi']:.0f}]"


def figures(board: dict, out: str, args: Args) -> Dict[str, str]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from ddmr_env import stats

    s = board["suite"]
    rows = board["rows"]
    allsc = np.concatenate([r["_scores"].ravel() for r in rows])
    allsc = allsc[np.isfinite(allsc)]
    taus = np.linspace(0.0, float(np.quantile(allsc, 0.95)) * 1.1, 200)
    fig, ax = plt.subplots(figsize=(7, 4.2))
    for r in rows:
        sc = np.where(np.isfinite(r["_scores"]), r["_scores"], np.inf)
        band = None
        if sc.shape[0] > 1:
            pt, lo, hi = stats.performance_profile_ci(sc, taus, n_resamples=500, seed=args.seed)
            band = (lo, hi)
        else:
            pt = stats.performance_profile(sc, taus)
        (line,) = ax.plot(
            taus,
            pt,
            label=r["label"],
            lw=1.6 if r["kind"] != "baseline" else 1.1,
            ls="-" if r["kind"] != "baseline" else "--",
        )
        if band is not None:
            ax.fill_between(taus, *band, alpha=0.2, color=line.get_color())
    ax.set_xlabel("score τ (lower is better)")
    ax.set_ylabel("fraction of (run, entry) with score ≤ τ")
    ax.set_title(f"Performance profiles on `{s}`")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7, loc="lower right")
    fig.tight_layout()
    prof = os.path.join(out, f"profile_{s}.png")
    with atomic_path(prof) as tmp:
        fig.savefig(tmp, dpi=110)
    plt.close(fig)

    fig, ax = plt.subplots(figsize=(7, 0.45 * len(rows) + 1.2))
    y = np.arange(len(rows))
    pts = [r["score_iqm"]["point"] for r in rows]
    lo = [r["score_iqm"]["point"] - r["score_iqm"]["lo"] if math.isfinite(r["score_iqm"]["lo"]) else 0 for r in rows]
    hi = [r["score_iqm"]["hi"] - r["score_iqm"]["point"] if math.isfinite(r["score_iqm"]["hi"]) else 0 for r in rows]
    ax.barh(y, pts, xerr=[lo, hi], color=["tab:gray" if r["kind"] == "baseline" else "tab:red" for r in rows])
    ax.set_yticks(y, [r["label"] for r in rows], fontsize=8)
    ax.invert_yaxis()
    ax.set_xlabel("IQM episode score (lower is better), 95 % stratified-bootstrap CI")
    ax.set_title(f"`{s}`")
    fig.tight_layout()
    iqm = os.path.join(out, f"iqm_{s}.png")
    with atomic_path(iqm) as tmp:
        fig.savefig(tmp, dpi=110)
    plt.close(fig)
    return {"profile": prof, "iqm": iqm}


def update_tables(path: str, tables: Dict[str, str], cmd: str) -> None:
    """Replaces the text between ``<!-- leaderboard:SUITE -->`` and its closing marker."""
    with open(path) as f:
        text = f.read()
    for suite, table in tables.items():
        start, end = f"<!-- leaderboard:{suite} -->", f"<!-- /leaderboard:{suite} -->"
        i, j = text.find(start), text.find(end)
        if i < 0 or j < i:
            raise SystemExit(f"{path} has no {start} … {end} markers")
        text = text[: i + len(start)] + f"\n\n{table}\n" + text[j:]
    write_text(path, text)
    print(f"updated the leaderboard tables of {path} ({cmd})")


def _jsonable(x):
    if isinstance(x, dict):
        return {k: _jsonable(v) for k, v in x.items() if not k.startswith("_")}
    if isinstance(x, (list, tuple)):
        return [_jsonable(v) for v in x]
    if isinstance(x, (float, np.floating)):
        return float(x) if math.isfinite(x) else None
    if isinstance(x, np.integer):
        return int(x)
    return x


def main(argv=None) -> dict:
    import tyro

    args = tyro.cli(Args, args=argv)
    import ddmr_env
    from ddmr_env import _core

    t0 = time.time()
    methods = baseline_rows(args.suites)
    if args.shipped:
        methods.append(shipped_row(args.shipped, args.suites))
    methods += sweep_rows(args.sweeps, args.suites)
    if args.headroom:
        methods += planner_rows(args.headroom, args.suites)
    os.makedirs(args.out, exist_ok=True)
    boards, md = [], []
    cmd = "python training/leaderboard.py " + " ".join(sys.argv[1:] if argv is None else argv)
    md.append(
        f"Made by `{cmd.strip()}` (ddmr_env {ddmr_env.__version__}, score version "
        f"{_core.SCORE['version']}, {args.resamples} bootstrap resamples, seed {args.seed}).\n"
    )
    for s in args.suites:
        b = rank_suite(methods, s, args.reference, args)
        b["figures"] = figures(b, args.out, args)
        boards.append(b)
        md.append(markdown(b))
        md.append(" ".join(f"![{k} {s}]({os.path.basename(p)})" for k, p in b["figures"].items()) + "\n")
    md.append("Rows: " + "; ".join(f"{m.label} ({m.note})" for m in methods) + ".\n")
    if any(m.kind == "privileged" for m in methods):
        md.append(
            "Rows marked [privileged] observe the fault (`observe_fault=True`) or, for the oracle "
            "planner, plan on the true simulator: they are listed for reference (teacher-student, "
            "the headroom bound) and never ranked against the fair rows.\n"
        )
    path = os.path.join(args.out, "leaderboard.md")
    write_text(path, "\n".join(md))
    write_json(
        os.path.join(args.out, "leaderboard.json"), _jsonable({"command": cmd.strip(), "boards": boards}), indent=1
    )
    print("\n".join(md))
    print(f"wrote {path} in {time.time() - t0:.0f} s")
    if args.update_docs:
        update_tables(args.update_docs, {b["suite"]: markdown(b) for b in boards}, cmd.strip())
    return {"markdown": path, "boards": boards}


if __name__ == "__main__":
    main()
