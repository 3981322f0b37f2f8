"""The figures of training/evaluate.py: a library module of plotting functions (no
command line), imported by evaluate.py from beside it.

``write_figures`` draws, per suite, ``metrics.png`` (bar chart of the aggregates) and,
for the suite's first episodes, ``trajectories.png``, ``errors.png``, ``torques.png``,
``gains.png`` and ``velocities.png`` (one line per policy). A policy is anything with
``label``, ``kind`` (``"baseline"`` or a model kind), ``controller`` and
``gain_source`` (evaluate.py's ``PolicySpec``); ``results`` maps each label to its
``ddmr_env.evaluate`` result with ``"traces"``.
"""

import math
import os
from typing import Any, Dict, List, Optional

import numpy as np

from ddmr_env._atomic import atomic_path

_CTRL_COLOR = {"asmc": "tab:blue", "smc": "tab:orange", "pid": "tab:green"}
_MODEL_COLORS = ("tab:red", "tab:purple", "tab:brown", "tab:pink", "tab:olive", "tab:cyan", "black", "tab:gray")


def _styles(specs: List[Any]) -> Dict[str, dict]:
    """Baselines: colour = controller; dashed = K0, dotted = tuned, solid = NN tuner from K0,
    dash-dot = NN tuner from tuned. Models: own colours, thicker."""
    st, k = {}, 0
    for s in specs:
        if s.kind == "baseline":
            st[s.label] = dict(
                color=_CTRL_COLOR.get(s.controller, "gray"),
                ls={"fixed": "--", "tuned": ":", "nn_tuner": "-", "nn_tuner_tuned": "-."}.get(s.gain_source, "-"),
                lw=1.1,
            )
        else:
            st[s.label] = dict(color=_MODEL_COLORS[k % len(_MODEL_COLORS)], ls="-", lw=1.8)
            k += 1
    return st


def _episode_title(e: dict, entry: dict) -> str:
    f = entry["scenario"].get("fault")
    if f is None:
        fault = "no fault"
    else:
        kind = f["kind"]
        if kind == "stuck":
            what = f"{f.get('stuck_wheel', '?')} wheel"
        elif kind == "bias":
            what = f"bias=({f.get('bias_R', float('nan')):.2f}, {f.get('bias_L', float('nan')):.2f}) N m"
        else:
            what = f"k=({f.get('k_R', float('nan')):.2f}, {f.get('k_L', float('nan')):.2f})"
        fault = f"{kind} {what} at {f['onset']:.1f} s"
    return f"{e['name']}: {e['reference']}\n{fault}"


def _onset(entry: dict) -> Optional[float]:
    f = entry["scenario"].get("fault")
    return None if f is None else float(f["onset"])


def _grid(n_eps: int, rows: int, height: float = 2.3):
    import matplotlib.pyplot as plt

    width = max(10.0, 4.2 * n_eps + 0.6)
    fig, axes = plt.subplots(rows, n_eps, figsize=(width, height * rows + 1.3), squeeze=False, sharex="col")
    return fig, axes


def _finish(fig, axes, specs, styles, title, path):
    """One figure-level legend (policies + reference/onset markers) under the panels."""
    import matplotlib.pyplot as plt
    from matplotlib.lines import Line2D

    handles = [Line2D([], [], **styles[s.label]) for s in specs]
    labels = [s.label for s in specs]
    for row in axes:
        for ax in row:
            for h, l in zip(*ax.get_legend_handles_labels()):
                if l not in labels:
                    handles.append(h)
                    labels.append(l)
    ncol = max(1, min(len(labels), int(fig.get_figwidth() / 2.2)))
    legend_in = 0.25 + 0.22 * math.ceil(len(labels) / ncol)
    fig.suptitle(title, fontsize=12)
    fig.legend(handles, labels, loc="lower center", ncol=ncol, fontsize=9, frameon=False)
    fig.tight_layout(rect=(0, legend_in / fig.get_figheight(), 1, 0.97))
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=110)
    plt.close(fig)


def _gain_axis(ax):
    """Log scale when the plotted gains span more than 3x (an agent's K0/10..10 K0), else
    linear without offset (the NN tuner moves K by fractions of a percent)."""
    from matplotlib.ticker import ScalarFormatter

    ys = np.concatenate([ln.get_ydata() for ln in ax.get_lines() if len(ln.get_ydata()) > 2] or [np.ones(1)])
    ys = ys[np.isfinite(ys) & (ys > 0)]
    if len(ys) and ys.max() / ys.min() > 3:
        ax.set_yscale("log")
    else:
        fmt = ScalarFormatter(useOffset=False)
        fmt.set_scientific(False)
        ax.yaxis.set_major_formatter(fmt)


def _mark_onset(ax, onset, label=True):
    if onset is not None:
        ax.axvline(onset, color="red", ls=":", lw=1, label="fault onset" if label else None)


def plot_trajectories(path, specs, results, entries, styles, suite):
    first = results[specs[0].label]
    n_eps = len(first["traces"])
    fig, axes = _grid(n_eps, 1, height=3.4)
    for j in range(n_eps):
        ax = axes[0][j]
        ref = first["traces"][j]["ref_pose"]
        ax.plot(ref[:, 0], ref[:, 1], color="0.3", ls=":", lw=1.6, label="reference")
        onset = _onset(entries[j])
        for s in specs:
            tr = results[s.label]["traces"][j]
            ax.plot(tr["pose"][:, 0], tr["pose"][:, 1], **styles[s.label])
            if onset is not None:
                k = int(np.searchsorted(tr["t"], onset))
                if k < len(tr["t"]):
                    ax.plot(
                        tr["pose"][k, 0],
                        tr["pose"][k, 1],
                        "x",
                        color="red",
                        ms=6,
                        label="fault onset" if s is specs[0] else None,
                    )
        ax.plot(ref[0, 0], ref[0, 1], "ko", ms=4, label="reference start")
        ax.set_title(_episode_title(results[specs[0].label]["trace_episodes"][j], entries[j]), fontsize=9)
        ax.set_xlabel("x [m]")
        ax.set_ylabel("y [m]")
        span = np.ptp(ref[:, :2], axis=0)
        if span.min() > 0 and span.max() / span.min() < 4:  # equal axes unless the path is long and flat
            ax.set_aspect("equal", adjustable="datalim")
        ax.grid(alpha=0.3)
    _finish(fig, axes, specs, styles, f"Trajectories on suite '{suite}' (first {n_eps} episodes)", path)


def plot_series(path, specs, results, entries, styles, suite, rows, title):
    """rows: list of (y label, fn(trace) -> y array, log scale?)."""
    first = results[specs[0].label]
    n_eps = len(first["traces"])
    fig, axes = _grid(n_eps, len(rows))
    for j in range(n_eps):
        onset = _onset(entries[j])
        for i, (ylabel, fn, logy) in enumerate(rows):
            ax = axes[i][j]
            for s in specs:
                tr = results[s.label]["traces"][j]
                ax.plot(tr["t"], fn(tr), **styles[s.label])
            _mark_onset(ax, onset)
            if logy:
                _gain_axis(ax)
            if j == 0:
                ax.set_ylabel(ylabel)
            if i == 0:
                ax.set_title(_episode_title(first["trace_episodes"][j], entries[j]), fontsize=9)
            if i == len(rows) - 1:
                ax.set_xlabel("t [s]")
            ax.grid(alpha=0.3)
    _finish(fig, axes, specs, styles, f"{title} on suite '{suite}' (first {n_eps} episodes)", path)


def plot_metrics(path, specs, results, suite):
    import matplotlib.pyplot as plt

    metrics = (
        ("rmse_position", "position RMSE [m]"),
        ("rmse_heading", "heading RMSE [rad]"),
        ("max_position_error", "max position error [m]"),
        ("post_fault_rmse", "post-fault RMSE [m]"),
        ("recovery_time", "recovery time [s]"),
        ("effort", "effort [N² m² s]"),
        ("chattering", "chattering [N m/s]"),
        ("return", "return"),
    )
    styles = _styles(specs)
    fig, axes = plt.subplots(2, 4, figsize=(16, 7.5))
    x = np.arange(len(specs))
    for ax, (key, title) in zip(axes.ravel(), metrics):
        aggs = [results[s.label]["aggregate"][key] for s in specs]
        mean = np.array([a["mean"] for a in aggs])
        ci = np.array([0.0 if math.isnan(a["ci95"]) else a["ci95"] for a in aggs])
        worst = np.array([a["worst"] for a in aggs])
        colors = [styles[s.label]["color"] for s in specs]
        hatches = ["//" if styles[s.label]["ls"] == "--" else "" for s in specs]
        bars = ax.bar(x, np.nan_to_num(mean), yerr=ci, color=colors, alpha=0.75, capsize=3, edgecolor="black", lw=0.5)
        for b, h in zip(bars, hatches):
            b.set_hatch(h)
        ax.plot(x, worst, "kv" if key == "return" else "k^", ms=5, label="worst episode")
        ax.set_xticks(x)
        ax.set_xticklabels([s.label for s in specs], rotation=40, ha="right", fontsize=8)
        n = max(a["n"] for a in aggs)
        ax.set_title(f"{title} (n={n})", fontsize=10)
        ax.grid(axis="y", alpha=0.3)
    axes[0][0].legend(fontsize=8)
    div = ", ".join(
        f"{s.label}: {results[s.label]['aggregate']['diverged']['count']}"
        for s in specs
        if results[s.label]["aggregate"]["diverged"]["count"]
    )
    fig.suptitle(
        f"Suite '{suite}': mean ± 95 % CI per policy (▲ worst episode)"
        + (f" — divergences: {div}" if div else " — no divergences"),
        fontsize=12,
    )
    fig.tight_layout(rect=(0, 0, 1, 0.96))
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=110)
    plt.close(fig)


def _pos_err(tr):
    return np.hypot(tr["ref_pose"][:, 0] - tr["pose"][:, 0], tr["ref_pose"][:, 1] - tr["pose"][:, 1])


def write_figures(out_dir, specs, results, suite, plot_episodes: int) -> Dict[str, str]:
    """Writes the suite's figures into ``out_dir``: ``metrics.png`` and, for the first
    ``plot_episodes`` episodes, the time-series figures; returns ``{name: path}``."""
    import matplotlib

    matplotlib.use("Agg")
    import ddmr_env

    figs: Dict[str, str] = {}
    styles = _styles(specs)
    if specs:
        p = os.path.join(out_dir, "metrics.png")
        plot_metrics(p, specs, results, suite)
        figs["metrics"] = p
    if not specs or plot_episodes <= 0:
        return figs
    entries = ddmr_env.load_suite(suite)[:plot_episodes]
    p = os.path.join(out_dir, "trajectories.png")
    plot_trajectories(p, specs, results, entries, styles, suite)
    figs["trajectories"] = p
    panels = {
        "errors": (
            "Tracking errors",
            [
                ("position error [m]", _pos_err, False),
                ("heading error θ_e [rad]", lambda tr: tr["errors"][:, 2], False),
            ],
        ),
        "torques": (
            "Applied wheel torques",
            [
                ("τ_R [N m]", lambda tr: tr["torques"][:, 0], False),
                ("τ_L [N m]", lambda tr: tr["torques"][:, 1], False),
            ],
        ),
        "gains": (
            "Kinematic gains",
            [
                ("K_x", lambda tr: tr["gains"][:, 0], True),
                ("K_y", lambda tr: tr["gains"][:, 1], True),
                ("K_θ", lambda tr: tr["gains"][:, 2], True),
            ],
        ),
        "velocities": (
            "Robot velocities",
            [
                ("v [m/s]", lambda tr: tr["velocity"][:, 0], False),
                ("w [rad/s]", lambda tr: tr["velocity"][:, 1], False),
            ],
        ),
    }
    for name, (title, rows) in panels.items():
        p = os.path.join(out_dir, f"{name}.png")
        plot_series(p, specs, results, entries, styles, suite, rows, title)
        figs[name] = p
    return figs
