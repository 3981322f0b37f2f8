"""The headroom table: how much any controller could still win on each suite entry.

    python training/headroom.py                       # -> runs/headroom/ (about 75 min on 2 cores)
    python training/headroom.py --suites test --limit 10 --convergence-entries 0   # a quick look
    python training/headroom.py --update-readme README.md --update-docs docs/headroom.md

Per suite (``test``, ``ood``, ``torque`` by default), on identical entries:

* the classical rows (tuned constant gains under ASMC, SMC, PID and the NN tuner from the
  tuned ASMC gains); the **best classical row** is the one with the lowest mean score;
* the **grid probe**: per entry, the best of 27 constant gains K = K_best ⊙ 10^a,
  a ∈ {−0.3, 0, 0.3}³, around the best row's gains (hindsight constant gains);
* ``mppi`` (fair, ranked): the model-predictive baseline on the nominal model, gains
  mode around the best row's inner loop;
* ``oracle`` in gains mode (the best row's inner loop) and in torques mode (privileged
  bounds, never ranked): ``ddmr_env.planners``. In gains mode its hindsight grid is the
  grid probe's, so it never scores above the probe on any entry.

The table gives, per row, the mean score with its bootstrap 95 % CI, position RMSE,
chattering, saturation and divergences; the **headroom** is the paired difference best
classical − oracle on identical entries, with its CI; and the same split by fault kind,
fault size (min(k_R, k_L) of the loss-of-effectiveness faults) and onset. The checks of
docs/headroom.md are computed here: the fraction of entries on which the oracle (gains)
scores below the best classical row, divergences the oracle adds, and the fraction on which
it beats the per-entry best of the grid. **Convergence**: on the first
``--convergence-entries`` entries of the first suite, the oracle (gains) again with twice
the samples, with twice the horizon and replanning every step; the relative change of the
mean score is reported.

Every row is cached in ``OUT/SUITE/ROW.json`` with the settings it ran with: rerunning
after an interruption continues where it stopped, and a changed setting reruns that row.
"""

from __future__ import annotations

import itertools
import json
import os
import sys
import time
from dataclasses import dataclass, field
from typing import Any, Callable, Dict, List, Optional, Tuple

import numpy as np

from ddmr_env._atomic import write_json, write_text

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)


@dataclass
class Args:
    suites: List[str] = field(default_factory=lambda: ["test", "ood", "torque"])
    """suites to bound"""
    out: str = "runs/headroom"
    """output folder (rows cached per suite)"""
    limit: Optional[int] = None
    """only the first LIMIT entries of each suite"""
    samples: Optional[int] = None
    """planner samples per iteration (None: the core's default)"""
    horizon: Optional[int] = None
    """planner horizon in control steps (None: the core's default)"""
    iterations: Optional[int] = None
    """planner iterations per control step (None: the core's default)"""
    mppi_samples: int = 8
    """the fair MPPI's samples per iteration (its model, not its budget, limits it)"""
    mppi_iterations: int = 2
    """the fair MPPI's iterations per control step"""
    num_threads: int = 0
    """episodes planned at once (0: the CPUs)"""
    convergence_entries: int = 10
    """entries of the first suite for the convergence check (0: skip it)"""
    grid: float = 0.3
    """half-width in decades of the constant-gain grid probe"""
    resamples: int = 2000
    """bootstrap resamples"""
    update_readme: Optional[str] = None
    """replace the text between ``<!-- headroom -->`` and ``<!-- /headroom -->`` in this
    Markdown file with the one-sentence-per-suite summary"""
    update_docs: Optional[str] = None
    """replace the text between the same markers in this Markdown file with the full tables"""
    seed: int = 0
    """bootstrap seed"""
    bound_only: bool = False
    """run only what the leaderboard's "headroom closed" needs, the classical rows and the
    gains-mode oracle, cached as a full run caches them (a later full run reuses them);
    no grid probe, MPPI, torques oracle, tables or convergence check"""


CLASSICAL: List[Tuple[str, str]] = [("tuned", "asmc"), ("tuned", "smc"), ("tuned", "pid"), ("nn_tuner_tuned", "asmc")]


def _key(e: dict) -> Tuple[str, int]:
    return (e["name"], int(e["seed"]))


def _cached(path: str, settings: Dict[str, Any], run: Callable[[], List[dict]]) -> List[dict]:
    """The episodes of one row, from ``path`` if it ran with ``settings``, else run now and saved."""
    if os.path.exists(path):
        with open(path) as f:
            d = json.load(f)
        if d.get("settings") == settings:
            return list(d["episodes"])
    t0, c0, load = time.time(), time.process_time(), os.getloadavg()[0]
    eps = run()
    wall, cpu = time.time() - t0, time.process_time() - c0
    os.makedirs(os.path.dirname(path), exist_ok=True)
    # CPU seconds of every thread of this process: on a machine shared with other jobs the
    # wall time overstates the row's cost, CPU / threads is what free cores would take.
    record = {"settings": settings, "wall_seconds": wall, "cpu_seconds": cpu, "load_before": load, "episodes": eps}
    write_json(path, record, default=float)
    print(f"  {os.path.basename(path)}: {len(eps)} episodes in {wall:.0f} s ({cpu:.0f} CPU s)", file=sys.stderr)
    return eps


def _wall(path: str) -> Tuple[float, float]:
    """A row's wall and CPU seconds (NaN where not recorded)."""
    with open(path) as f:
        d = json.load(f)
    return float(d.get("wall_seconds", float("nan"))), float(d.get("cpu_seconds", float("nan")))


def planner_kwargs(args: Args, scale_samples: int = 1, scale_horizon: int = 1) -> Dict[str, Any]:
    from ddmr_env.planners import PLANNER_DEFAULTS

    return {
        "planner_samples": (args.samples or PLANNER_DEFAULTS["samples"]) * scale_samples,
        "planner_horizon": (args.horizon or PLANNER_DEFAULTS["horizon"]) * scale_horizon,
        "planner_iterations": args.iterations or PLANNER_DEFAULTS["iterations"],
    }


def resolved(planner: str, pk: Dict[str, Any]) -> Dict[str, Any]:
    """Every setting ``planner`` runs with (the core's defaults, the planner's overrides,
    ``pk``): a row's cache key, so that a changed default reruns it."""
    from ddmr_env.planners import PLANNER_DEFAULTS, PLANNER_OVERRIDES, planner_settings

    return dict(PLANNER_DEFAULTS, **PLANNER_OVERRIDES[planner], **planner_settings(**pk))


def run_suite(args: Args, suite: str) -> Dict[str, Any]:
    import ddmr_env
    from ddmr_env.baselines import tuned_gains
    from ddmr_env.suites import load_suite

    out = os.path.join(args.out, suite)
    entries = load_suite(suite)[: args.limit] if args.limit else load_suite(suite)
    faults = {_key(e): e["scenario"].get("fault") for e in entries}
    base_settings = {"limit": args.limit, "suite": suite, "ddmr_env": ddmr_env.__version__}
    rows: Dict[str, List[dict]] = {}
    for src, ctrl in CLASSICAL:
        label = f"{src} / {ctrl.upper()}"
        rows[label] = _cached(
            os.path.join(out, f"{src}_{ctrl}.json"),
            base_settings,
            lambda: ddmr_env.evaluate(src, suite=entries, progress=False, inner_controller=ctrl)["episodes"],
        )
    best_label = min(CLASSICAL_LABELS(), key=lambda lb: float(np.mean([e["score"] for e in rows[lb]])))
    best_src, best_ctrl = next((s, c) for s, c in CLASSICAL if f"{s} / {c.upper()}" == best_label)
    g0 = np.array(tuned_gains(best_ctrl))

    def grid() -> List[dict]:
        per: Dict[Tuple[str, int], dict] = {}
        for a in itertools.product((-args.grid, 0.0, args.grid), repeat=3):
            g = tuple(float(x) for x in g0 * 10.0 ** np.array(a))
            r = ddmr_env.evaluate("fixed", suite=entries, progress=False, inner_controller=best_ctrl, fixed_gains=g)
            for e in r["episodes"]:
                k = _key(e)
                if k not in per or e["score"] < per[k]["score"]:
                    per[k] = dict(e, gains=list(g))
        return [per[_key(e)] for e in rows[best_label]]

    if not args.bound_only:
        rows["grid best (hindsight)"] = _cached(
            os.path.join(out, f"grid_{best_ctrl}.json"), dict(base_settings, grid=args.grid, ctrl=best_ctrl), grid
        )

    plans = [
        ("mppi", "gains", f"mppi gains / {best_ctrl.upper()}"),
        ("oracle", "gains", f"oracle gains / {best_ctrl.upper()} [privileged]"),
        ("oracle", "torques", "oracle torques [privileged]"),
    ]
    if args.bound_only:
        plans = [p for p in plans if p[:2] == ("oracle", "gains")]
    walls = {}
    for planner, mode, label in plans:
        path = os.path.join(out, f"{planner}_{mode}_{best_ctrl}.json")
        pk = planner_kwargs(args)
        if planner == "mppi":
            pk.update(planner_samples=args.mppi_samples, planner_iterations=args.mppi_iterations)
        rows[label] = _cached(
            path,
            dict(base_settings, planner=planner, mode=mode, ctrl=best_ctrl, resolved=resolved(planner, pk)),
            lambda: ddmr_env.evaluate(
                planner,
                suite=entries,
                progress=sys.stderr.isatty(),
                action_mode=mode,
                inner_controller=best_ctrl,
                num_threads=args.num_threads or None,
                **pk,
            )["episodes"],
        )
        walls[label] = _wall(path)
    for eps in rows.values():
        for e in eps:
            e["_fault"] = faults.get(_key(e))
    return {"suite": suite, "rows": rows, "best": best_label, "ctrl": best_ctrl, "walls": walls, "n": len(entries)}


def CLASSICAL_LABELS() -> List[str]:
    return [f"{s} / {c.upper()}" for s, c in CLASSICAL]


def _ci(d: Dict[str, float], fmt: str = ".3f") -> str:
    return f"{d['mean']:{fmt}} [{d['lo']:{fmt}}, {d['hi']:{fmt}}]"


def analyse(res: Dict[str, Any], args: Args) -> Dict[str, Any]:
    from ddmr_env import stats

    rows, best = res["rows"], res["best"]
    keys = [_key(e) for e in rows[best]]
    by = {lb: {_key(e): e for e in eps} for lb, eps in rows.items()}

    def col(lb: str, m: str) -> np.ndarray:
        return np.array([float(by[lb][k][m]) for k in keys])

    table = []
    for lb in rows:
        sc = col(lb, "score")
        table.append(
            {
                "label": lb,
                "score": stats.mean_ci(sc, n_resamples=args.resamples, seed=args.seed),
                "rmse_position": float(np.mean(col(lb, "rmse_position"))),
                "chattering": float(np.mean(col(lb, "chattering"))),
                "saturation": float(np.mean(col(lb, "saturation"))),
                "diverged": int(np.sum(col(lb, "diverged"))),
                "wall_seconds": res["walls"].get(lb, (None, None))[0],
                "cpu_seconds": res["walls"].get(lb, (None, None))[1],
            }
        )
    og = next(lb for lb in rows if lb.startswith("oracle gains"))
    ot = next(lb for lb in rows if lb.startswith("oracle torques"))
    mp = next(lb for lb in rows if lb.startswith("mppi"))
    b, o, t, g = col(best, "score"), col(og, "score"), col(ot, "score"), col("grid best (hindsight)", "score")
    bd, od = col(best, "diverged"), col(og, "diverged")
    headroom = {
        "gains": stats.paired_difference(b, o, n_resamples=args.resamples, seed=args.seed),
        "torques": stats.paired_difference(b, t, n_resamples=args.resamples, seed=args.seed),
        "mppi_vs_best": stats.paired_difference(col(mp, "score"), b, n_resamples=args.resamples, seed=args.seed),
        "best_of_oracles": stats.paired_difference(b, np.minimum(o, t), n_resamples=args.resamples, seed=args.seed),
        # The tightest bound we have per entry: the best of every privileged controller
        # (both oracles and the hindsight grid), each a controller that ran the episode.
        "bound": stats.paired_difference(
            b, np.minimum(np.minimum(o, t), g), n_resamples=args.resamples, seed=args.seed
        ),
    }
    checks = {
        "oracle_gains_below_best_fraction": float(np.mean(o < b)),
        "oracle_gains_new_divergences": int(np.sum((od > 0) & (bd == 0))),
        "oracle_gains_beats_grid_fraction": float(np.mean(o < g)),
        "oracle_gains_mean_minus_grid": float(np.mean(o - g)),
        "grid_headroom": stats.paired_difference(b, g, n_resamples=args.resamples, seed=args.seed),
    }
    splits: Dict[str, List[Dict[str, Any]]] = {}
    from ddmr_env.suites import fault_bins

    bins = [fault_bins(by[best][k].get("_fault")) for k in keys]
    for split in ("fault kind", "fault size min(k)", "onset"):
        groups = sorted({bn[split] for bn in bins})
        lst = []
        for gname in groups:
            idx = np.array([bn[split] == gname for bn in bins])
            lst.append(
                {
                    "group": gname,
                    "n": int(idx.sum()),
                    "best": float(np.mean(b[idx])),
                    "oracle_gains": float(np.mean(o[idx])),
                    "oracle_torques": float(np.mean(t[idx])),
                    "headroom_gains": stats.paired_difference(
                        b[idx], o[idx], n_resamples=args.resamples, seed=args.seed
                    ),
                    "headroom_torques": stats.paired_difference(
                        b[idx], t[idx], n_resamples=args.resamples, seed=args.seed
                    ),
                    "headroom_bound": float(np.mean(b[idx] - np.minimum(np.minimum(o[idx], t[idx]), g[idx]))),
                }
            )
        splits[split] = lst
    return {"table": table, "headroom": headroom, "checks": checks, "splits": splits, "best": best, "n": len(keys)}


def convergence(args: Args, suite: str, ctrl: str) -> Dict[str, Any]:
    import ddmr_env
    from ddmr_env.suites import load_suite

    n = args.convergence_entries
    entries = load_suite(suite)[:n]
    out: Dict[str, Any] = {"suite": suite, "entries": n, "rows": {}}
    variants = (("default", 1, 1, {}), ("2x samples", 2, 1, {}), ("2x horizon", 1, 2, {}))
    variants += (("replanning every step", 1, 1, {"planner_replan_every": 1}),)
    # The optimiser's own spread: the same settings with other perturbations.
    variants += (("another seed", 1, 1, {"planner_seed": 1}),)
    for name, ks, kh, extra in variants:
        pk = dict(planner_kwargs(args, ks, kh), **extra)
        settings = dict(suite=suite, n=n, ctrl=ctrl, ddmr_env=ddmr_env.__version__, resolved=resolved("oracle", pk))
        eps = _cached(
            os.path.join(args.out, "convergence", f"{name.replace(' ', '_')}.json"),
            settings,
            lambda: ddmr_env.evaluate(
                "oracle",
                suite=entries,
                action_mode="gains",
                inner_controller=ctrl,
                num_threads=args.num_threads or None,
                **pk,
            )["episodes"],
        )
        out["rows"][name] = {"settings": resolved("oracle", pk), "score": float(np.mean([e["score"] for e in eps]))}
    d = out["rows"]["default"]["score"]
    for r in out["rows"].values():
        r["change"] = (r["score"] - d) / d
    return out


def sentence(suite: str, a: Dict[str, Any]) -> str:
    h, ht, hb = a["headroom"]["gains"], a["headroom"]["torques"], a["headroom"]["bound"]
    best = next(r for r in a["table"] if r["label"] == a["best"])["score"]["mean"]
    kinds = sorted(a["splits"]["fault kind"], key=lambda g: -g["headroom_gains"]["mean"])
    where = ", ".join(f"{g['group']} ({g['headroom_gains']['mean']:+.2f}, n = {g['n']})" for g in kinds[:2])
    return (
        f"**`{suite}`**: a clairvoyant gain schedule lowers the best classical row's mean score "
        f"({a['best']}, {best:.3f}) by {h['mean']:.3f} [{h['lo']:.3f}, {h['hi']:.3f}] "
        f"({100 * h['mean'] / best:.0f} %), free torques by {ht['mean']:.3f} [{ht['lo']:.3f}, {ht['hi']:.3f}] "
        f"({100 * ht['mean'] / best:.0f} %), the best privileged controller per entry (either "
        f"oracle or the hindsight grid) by {hb['mean']:.3f} ({100 * hb['mean'] / best:.0f} %); "
        f"the gain-schedule headroom is largest on {where}."
    )


def _secs(x: Optional[float]) -> str:
    return "" if x is None or not np.isfinite(x) else f"{x:.0f}"


def markdown(suite: str, a: Dict[str, Any]) -> str:
    lines = [
        f"### `{suite}` ({a['n']} entries; best classical row: {a['best']})",
        "",
        "| row | mean score [95 % CI] | position RMSE [m] | chattering [N m/s] | saturation | diverged | wall [s] | CPU [s] |",
        "|---|---|---:|---:|---:|---:|---:|---:|",
    ]
    for r in a["table"]:
        w, cpu = r["wall_seconds"], r["cpu_seconds"]
        lines.append(
            f"| {r['label']} | {_ci(r['score'])} | {r['rmse_position']:.4f} | {r['chattering']:.0f} "
            f"| {r['saturation']:.3f} | {r['diverged']} | {_secs(w)} | {_secs(cpu)} |"
        )
    h = a["headroom"]
    c = a["checks"]
    lines += [
        "",
        f"- Headroom (best classical − oracle, paired): gains {_ci(h['gains'])}, "
        f"torques {_ci(h['torques'])}, best of the two per entry {_ci(h['best_of_oracles'])}; "
        f"grid probe (best classical − per-entry best constant gains) {_ci(c['grid_headroom'])}; "
        f"best privileged controller per entry (oracles and grid) {_ci(h['bound'])}.",
        f"- Fair MPPI − best classical (paired): {_ci(h['mppi_vs_best'])} "
        f"({h['mppi_vs_best']['wins']} wins / {h['mppi_vs_best']['losses']} losses).",
        f"- Oracle (gains) below the best classical row on {100 * c['oracle_gains_below_best_fraction']:.0f} % "
        f"of entries; divergences it adds: {c['oracle_gains_new_divergences']}; it beats the per-entry best "
        f"of the grid on {100 * c['oracle_gains_beats_grid_fraction']:.0f} % of entries (mean oracle − grid "
        f"{c['oracle_gains_mean_minus_grid']:+.3f}).",
        "",
        "| split | group | n | best classical | oracle gains | oracle torques | headroom gains [95 % CI] "
        "| headroom torques [95 % CI] | headroom, best privileged |",
        "|---|---|---:|---:|---:|---:|---|---|---:|",
    ]
    for split, groups in a["splits"].items():
        for g in groups:
            lines.append(
                f"| {split} | {g['group']} | {g['n']} | {g['best']:.3f} | {g['oracle_gains']:.3f} "
                f"| {g['oracle_torques']:.3f} | {_ci(g['headroom_gains'])} | {_ci(g['headroom_torques'])} "
                f"| {g['headroom_bound']:.3f} |"
            )
    return "\n".join(lines)


def _replace(path: str, text: str) -> None:
    with open(path) as f:
        s = f.read()
    a, b = "<!-- headroom -->", "<!-- /headroom -->"
    if a not in s or b not in s:
        raise SystemExit(f"{path} has no {a} ... {b} markers")
    i, j = s.index(a) + len(a), s.index(b)
    write_text(path, s[:i] + "\n" + text + "\n" + s[j:])


def main(argv: Optional[List[str]] = None) -> Dict[str, Any]:
    import tyro

    args = tyro.cli(Args, args=argv)
    os.makedirs(args.out, exist_ok=True)
    report: Dict[str, Any] = {"suites": {}}
    parts, sentences = [], []
    if args.bound_only:
        for suite in args.suites:
            res = run_suite(args, suite)
            og = next(lb for lb in res["rows"] if lb.startswith("oracle gains"))
            o, b = (np.mean([e["score"] for e in res["rows"][lb]]) for lb in (og, res["best"]))
            print(f"{suite}: {res['best']} {b:.3f}, {og} {o:.3f}")
        return report
    for suite in args.suites:
        print(f"suite {suite}", file=sys.stderr)
        res = run_suite(args, suite)
        a = analyse(res, args)
        report["suites"][suite] = a
        parts.append(markdown(suite, a))
        sentences.append("- " + sentence(suite, a))
    if args.convergence_entries > 0 and args.suites:
        ctrl = run_suite(args, args.suites[0])["ctrl"]
        conv = convergence(args, args.suites[0], ctrl)
        report["convergence"] = conv
        lines = [
            f"Convergence of the oracle (gains / {ctrl.upper()}) on the first {conv['entries']} entries of "
            f"`{conv['suite']}`:",
            "",
            "| settings | samples | horizon | iterations | replan every | seed | mean score | change |",
            "|---|---:|---:|---:|---:|---:|---:|---:|",
        ]
        for name, r in conv["rows"].items():
            s = r["settings"]
            lines.append(
                f"| {name} | {s['samples']} | {s['horizon']} | {s['iterations']} | {s['replan_every']} "
                f"| {s['seed']} | {r['score']:.4f} | {100 * r['change']:+.1f} % |"
            )
        parts.append("\n".join(lines))
    full = "\n\n".join(parts)
    summary = "\n".join(sentences)
    write_text(os.path.join(args.out, "headroom.md"), summary + "\n\n" + full + "\n")

    def plain(o: Any) -> Any:
        if isinstance(o, dict):
            return {k: plain(v) for k, v in o.items() if not k.startswith("_")}
        if isinstance(o, (list, tuple)):
            return [plain(v) for v in o]
        if isinstance(o, (np.floating, np.integer)):
            return o.item()
        return o

    write_json(os.path.join(args.out, "headroom.json"), plain(report), indent=1, default=float)
    if args.update_readme:
        _replace(args.update_readme, summary)
    if args.update_docs:
        _replace(args.update_docs, summary + "\n\n" + full)
    print(summary)
    print(full)
    return report


if __name__ == "__main__":
    main()
