"""The figures of training/evaluate.py: a library module of plotting functions (no
command line), imported by evaluate.py from beside it.

``write_figures`` draws, per suite, ``metrics.png`` (bar chart of the aggregates: colour
the velocity loop or the model, hatching the gain source, both in its legend) and, for
the suite's first episodes, the key policies (the models, the best classical baseline,
K0 and the NN tuner: :func:`key_policies`) in ``trajectories.png`` and ``torques.png``
(small multiples: a row per policy), ``errors.png``, ``gains.png`` and ``velocities.png``
(a line per key policy), and the other policies in ``others.png``. A diverged run's last
point carries a cross; every figure is saved whole (constrained layout, tight box). A policy is anything with
``label``, ``kind`` (``"baseline"`` or a model kind), ``controller`` and
``gain_source`` (evaluate.py's ``PolicySpec``); ``results`` maps each label to its
``ddmr_env.evaluate`` result with ``"traces"``.
"""

import math
import os
import textwrap
from typing import Any, Dict, List, Optional

import numpy as np

from ddmr_env._atomic import atomic_path

_CTRL_COLOR = {"asmc": "tab:blue", "smc": "tab:orange", "pid": "tab:green"}
_MODEL_COLORS = ("tab:red", "tab:purple", "tab:brown", "tab:pink", "tab:olive", "tab:cyan", "black", "tab:gray")


def _styles(specs: List[Any]) -> Dict[str, dict]:
    """Baselines: colour = controller; dashed = K0, dotted = tuned, solid = NN tuner from K0,
    dash-dot = NN tuner from tuned (the legend names each line). Models: own colours, thicker."""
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


def _label_cell(
    ax: Any, top: bool, left: bool, bottom: bool, first: Any, entries: Any, j: int, ylabel: str, xlabel: str
) -> None:
    """A small-multiples cell's labels: the episode on the top row, the policy on the left column, the axis below."""
    if top:
        ax.set_title(_episode_title(first["trace_episodes"][j], entries[j]), fontsize=9)
    if left:
        ax.set_ylabel(ylabel, fontsize=8)
    if bottom:
        ax.set_xlabel(xlabel)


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


def _first(n: int) -> str:
    return "the first episode" if n == 1 else f"first {n} episodes"


def _onset(entry: dict) -> Optional[float]:
    f = entry["scenario"].get("fault")
    return None if f is None else float(f["onset"])


#: The colours of the key figures' roles (one colour per row of the small multiples).
_ROLE_COLORS = ("tab:red", "tab:blue", "0.35", "tab:green", "tab:purple", "tab:brown", "tab:pink", "tab:olive")


def _score(results, label) -> float:
    m = results[label]["aggregate"]["score"]["mean"]
    return float("inf") if m is None or not math.isfinite(m) else float(m)


def key_policies(specs: List[Any], results: Dict[str, dict]):
    """``(key, rest, roles)``: the policies a reader compares first — every model (the
    shipped agent), the best classical baseline (lowest mean score), K0 (``fixed``) and the
    NN tuner (``nn_tuner``), these two under the best one's velocity loop when they ran —
    then the rest, and ``{label: "role: label"}`` for the key ones."""
    models = [s for s in specs if s.kind != "baseline"]
    base = [s for s in specs if s.kind == "baseline"]
    key, roles = list(models), {s.label: f"agent: {s.label}" for s in models}
    if base:
        best = min(base, key=lambda s: _score(results, s.label))
        key.append(best)
        roles[best.label] = f"best classical: {best.label}"
        for gs, role in (("fixed", "K0"), ("nn_tuner", "NN tuner")):
            same = [s for s in base if s.gain_source == gs and s.controller == best.controller]
            pick = (same or [s for s in base if s.gain_source == gs])[:1]
            for s in pick:
                if s.label not in roles:
                    key.append(s)
                    roles[s.label] = f"{role}: {s.label}"
    rest = [s for s in specs if s.label not in roles]
    return key, rest, roles


def _grid(rows: int, cols: int, height: float = 2.3, width: float = 4.2, sharex: Any = "col"):
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(
        rows,
        cols,
        figsize=(max(10.0, width * cols + 0.6), height * rows + 1.6),
        squeeze=False,
        sharex=sharex,
        layout="constrained",
    )
    return fig, axes


def _save(fig, path):
    """Saved whole: the layout is constrained and the box tight, so no title, label or
    legend is cut off."""
    import matplotlib.pyplot as plt

    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=110, bbox_inches="tight")
    plt.close(fig)


def _finish(fig, axes, handles, labels, title, path):
    """The title and one figure-level legend (every encoding the panels use) below them."""
    for row in axes:
        for ax in row:
            for h, l in zip(*ax.get_legend_handles_labels()):
                if l not in labels:
                    handles.append(h)
                    labels.append(l)
    ncol = max(1, min(len(labels), int(fig.get_figwidth() / 2.6)))
    fig.suptitle(title, fontsize=12)
    fig.legend(handles, labels, loc="outside lower center", ncol=ncol, fontsize=9, frameon=False)
    _save(fig, path)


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


#: How a diverged run's last point is marked (the run stops there).
DIVERGED_STYLE = dict(marker="X", color="black", ms=9, ls="none", zorder=5)
DIVERGED_LABEL = "diverged (the run ends here)"


def _diverged(results, label, j) -> bool:
    return bool(results[label]["trace_episodes"][j].get("diverged"))


def _mark_divergence(ax, x, y):
    """A cross on the last point of a diverged run, so it does not just stop."""
    ax.plot([x[-1]], [y[-1]], label=DIVERGED_LABEL, **DIVERGED_STYLE)


def _draw_path(ax, tr, style, onset, diverged):
    ax.plot(tr["pose"][:, 0], tr["pose"][:, 1], **style)
    if onset is not None:
        k = int(np.searchsorted(tr["t"], onset))
        if k < len(tr["t"]):
            ax.plot(tr["pose"][k, 0], tr["pose"][k, 1], "x", color="red", ms=7, mew=2, label="robot at fault onset")
    if diverged:
        _mark_divergence(ax, tr["pose"][:, 0], tr["pose"][:, 1])


def _path_axes(ax, ref):
    ax.plot(ref[0, 0], ref[0, 1], "ko", ms=4, label="reference start")
    ax.grid(alpha=0.3)
    span = np.ptp(ref[:, :2], axis=0)
    if span.min() > 0 and span.max() / span.min() < 4:  # equal axes unless the path is long and flat
        ax.set_aspect("equal", adjustable="datalim")


def _role_styles(key: List[Any]) -> Dict[str, dict]:
    return {s.label: dict(color=_ROLE_COLORS[i % len(_ROLE_COLORS)], ls="-", lw=1.6) for i, s in enumerate(key)}


def plot_trajectories(path, specs, results, entries, roles, suite):
    """Small multiples: one row per key policy, one column per episode, each panel that
    policy's path against the reference."""
    from matplotlib.lines import Line2D

    first = results[specs[0].label]
    n_eps = len(first["traces"])
    fig, axes = _grid(len(specs), n_eps, height=2.6, sharex=False)
    styles = _role_styles(specs)
    for i, s in enumerate(specs):
        for j in range(n_eps):
            ax = axes[i][j]
            ref = first["traces"][j]["ref_pose"]
            ax.plot(ref[:, 0], ref[:, 1], color="0.55", ls="--", lw=1.2, label="reference path")
            tr = results[s.label]["traces"][j]
            _draw_path(ax, tr, styles[s.label], _onset(entries[j]), _diverged(results, s.label, j))
            _path_axes(ax, ref)
            _label_cell(ax, i == 0, j == 0, i == len(specs) - 1, first, entries, j, f"{roles[s.label]}\ny [m]", "x [m]")
    handles = [Line2D([], [], **styles[s.label]) for s in specs]
    labels = [f"robot path, {roles[s.label]}" for s in specs]
    _finish(fig, axes, handles, labels, f"Trajectories on suite '{suite}' ({_first(n_eps)})", path)


def plot_series(path, specs, results, entries, roles, suite, rows, title):
    """rows: list of (y label, fn(trace) -> y array, log scale?); one line per key policy."""
    from matplotlib.lines import Line2D

    first = results[specs[0].label]
    n_eps = len(first["traces"])
    fig, axes = _grid(len(rows), n_eps)
    styles = _role_styles(specs)
    for j in range(n_eps):
        onset = _onset(entries[j])
        for i, (ylabel, fn, logy) in enumerate(rows):
            ax = axes[i][j]
            for s in specs:
                tr = results[s.label]["traces"][j]
                y = fn(tr)
                ax.plot(tr["t"], y, **styles[s.label])
                if _diverged(results, s.label, j):
                    _mark_divergence(ax, tr["t"], y)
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
    handles = [Line2D([], [], **styles[s.label]) for s in specs]
    labels = [roles[s.label] for s in specs]
    _finish(fig, axes, handles, labels, f"{title} on suite '{suite}' ({_first(n_eps)})", path)


#: The two wheels' colours in the torque small multiples.
_WHEEL_COLORS = {"R": "tab:blue", "L": "tab:orange"}


def plot_torques(path, specs, results, entries, roles, suite):
    """Small multiples: one row per key policy, one column per episode, both wheels'
    torques in each panel (a chattering loop's torques would hide every other line)."""
    from matplotlib.lines import Line2D

    first = results[specs[0].label]
    n_eps = len(first["traces"])
    fig, axes = _grid(len(specs), n_eps, height=2.0)
    for i, s in enumerate(specs):
        for j in range(n_eps):
            ax = axes[i][j]
            tr = results[s.label]["traces"][j]
            for w, col in enumerate(("R", "L")):
                y = tr["torques"][:, w]
                ax.plot(tr["t"], y, color=_WHEEL_COLORS[col], lw=0.9, alpha=0.85)
                if _diverged(results, s.label, j):
                    _mark_divergence(ax, tr["t"], y)
            _mark_onset(ax, _onset(entries[j]))
            ax.grid(alpha=0.3)
            _label_cell(
                ax, i == 0, j == 0, i == len(specs) - 1, first, entries, j, f"{roles[s.label]}\nτ [N m]", "t [s]"
            )
    handles = [Line2D([], [], color=_WHEEL_COLORS[w], lw=1.5) for w in ("R", "L")]
    labels = ["τ_R, right wheel", "τ_L, left wheel"]
    _finish(fig, axes, handles, labels, f"Applied wheel torques on suite '{suite}' ({_first(n_eps)})", path)


def plot_others(path, specs, results, entries, styles, suite):
    """The policies the key figures leave out: trajectories and position errors, one line
    per policy (colour: velocity loop; line style: gain source)."""
    from matplotlib.lines import Line2D

    first = results[specs[0].label]
    n_eps = len(first["traces"])
    fig, axes = _grid(2, n_eps, height=3.0, sharex=False)
    for j in range(n_eps):
        onset = _onset(entries[j])
        ref = first["traces"][j]["ref_pose"]
        ax, ax_e = axes[0][j], axes[1][j]
        ax.plot(ref[:, 0], ref[:, 1], color="0.55", ls="--", lw=1.2, label="reference path")
        for s in specs:
            tr = results[s.label]["traces"][j]
            div = _diverged(results, s.label, j)
            _draw_path(ax, tr, styles[s.label], onset, div)
            e = _pos_err(tr)
            ax_e.plot(tr["t"], e, **styles[s.label])
            if div:
                _mark_divergence(ax_e, tr["t"], e)
        _path_axes(ax, ref)
        _mark_onset(ax_e, onset)
        ax_e.grid(alpha=0.3)
        ax.set_title(_episode_title(first["trace_episodes"][j], entries[j]), fontsize=9)
        ax.set_xlabel("x [m]")
        ax_e.set_xlabel("t [s]")
        if j == 0:
            ax.set_ylabel("y [m]")
            ax_e.set_ylabel("position error [m]")
    handles = [Line2D([], [], **styles[s.label]) for s in specs]
    labels = [s.label for s in specs]
    title = f"The other policies on suite '{suite}' ({_first(n_eps)}; colour: velocity loop, line: gain source)"
    _finish(fig, axes, handles, labels, title, path)


#: The bar charts' hatching: the baseline's gain source (models: none).
_HATCH = {"fixed": "//", "tuned": "", "nn_tuner": "..", "nn_tuner_tuned": "xx"}
_HATCH_NAME = {
    "fixed": "K0 (fixed)",
    "tuned": "tuned constant gains",
    "nn_tuner": "NN tuner from K0",
    "nn_tuner_tuned": "NN tuner from tuned gains",
}


def plot_metrics(path, specs, results, suite):
    import matplotlib.pyplot as plt
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch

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
    fig, axes = plt.subplots(2, 4, figsize=(16, 8.5), layout="constrained")
    x = np.arange(len(specs))
    for ax, (key, title) in zip(axes.ravel(), metrics):
        aggs = [results[s.label]["aggregate"][key] for s in specs]
        mean = np.array([a["mean"] for a in aggs])
        ci = np.array([0.0 if math.isnan(a["ci95"]) else a["ci95"] for a in aggs])
        worst = np.array([a["worst"] for a in aggs])
        colors = [styles[s.label]["color"] for s in specs]
        hatches = [_HATCH.get(s.gain_source, "") if s.kind == "baseline" else "" for s in specs]
        bars = ax.bar(x, np.nan_to_num(mean), yerr=ci, color=colors, alpha=0.75, capsize=3, edgecolor="black", lw=0.5)
        for b, h in zip(bars, hatches):
            b.set_hatch(h)
        ax.plot(x, worst, "kv" if key == "return" else "k^", ms=5)
        ax.set_xticks(x)
        ax.set_xticklabels([s.label for s in specs], rotation=40, ha="right", fontsize=8)
        n = max(a["n"] for a in aggs)
        ax.set_title(f"{title} (n={n})", fontsize=10)
        ax.grid(axis="y", alpha=0.3)
    # One legend for every encoding: colour (velocity loop, or the model), hatching (the
    # baseline's gain source), the markers (worst episode).
    handles: List[Any] = []
    seen = set()
    for s in specs:
        c = styles[s.label]["color"]
        name = s.label if s.kind != "baseline" else f"{s.controller.upper()} velocity loop"
        if name not in seen:
            seen.add(name)
            handles.append(Patch(facecolor=c, alpha=0.75, edgecolor="black", label=f"colour: {name}"))
    for gs in dict.fromkeys(s.gain_source for s in specs if s.kind == "baseline"):
        handles.append(
            Patch(
                facecolor="white",
                edgecolor="black",
                hatch=_HATCH.get(gs, ""),
                label=f"hatch: {_HATCH_NAME.get(gs, gs)}",
            )
        )
    handles.append(Line2D([], [], marker="^", color="black", ls="none", label="▲ worst episode (▼ for the return)"))
    handles.append(Line2D([], [], color="black", lw=1, label="error bar: 95 % bootstrap CI of the mean"))
    fig.legend(handles=handles, loc="outside lower center", ncol=4, fontsize=9, frameon=False)
    div = [
        f"{s.label}: {results[s.label]['aggregate']['diverged']['count']}"
        for s in specs
        if results[s.label]["aggregate"]["diverged"]["count"]
    ]
    # (wrapped: a long line would widen the saved figure, not be cut)
    div_text = textwrap.fill("divergences — " + ", ".join(div), 160) if div else "no divergences"
    fig.suptitle(f"Suite '{suite}': mean per policy\n{div_text}", fontsize=12)
    _save(fig, path)


def _pos_err(tr):
    return np.hypot(tr["ref_pose"][:, 0] - tr["pose"][:, 0], tr["ref_pose"][:, 1] - tr["pose"][:, 1])


def write_figures(out_dir, specs, results, suite, plot_episodes: int) -> Dict[str, str]:
    """Writes the suite's figures into ``out_dir``: ``metrics.png`` (every policy) and,
    for the first ``plot_episodes`` episodes, the time-series figures of the key policies
    (:func:`key_policies`) and ``others.png`` for the rest; returns ``{name: path}``.
    ``suite`` is a suite name or a suite JSON path (the titles name its file)."""
    import matplotlib

    matplotlib.use("Agg")
    import ddmr_env

    suite_path, suite = suite, os.path.splitext(os.path.basename(suite))[0]
    figs: Dict[str, str] = {}
    if specs:
        p = os.path.join(out_dir, "metrics.png")
        plot_metrics(p, specs, results, suite)
        figs["metrics"] = p
    if not specs or plot_episodes <= 0:
        return figs
    entries = ddmr_env.load_suite(suite_path)[:plot_episodes]
    key, rest, roles = key_policies(specs, results)
    p = os.path.join(out_dir, "trajectories.png")
    plot_trajectories(p, key, results, entries, roles, suite)
    figs["trajectories"] = p
    panels = {
        "errors": (
            "Tracking errors",
            [
                ("position error [m]", _pos_err, False),
                ("heading error θ_e [rad]", lambda tr: tr["errors"][:, 2], False),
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
        plot_series(p, key, results, entries, roles, suite, rows, title)
        figs[name] = p
    p = os.path.join(out_dir, "torques.png")
    plot_torques(p, key, results, entries, roles, suite)
    figs["torques"] = p
    if rest:
        p = os.path.join(out_dir, "others.png")
        plot_others(p, rest, results, entries, _styles(specs), suite)
        figs["others"] = p
    return figs
