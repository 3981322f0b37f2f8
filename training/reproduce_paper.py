"""Reproduces the paper's Table 3 and Figures 5-11 through the Python env.

    python training/reproduce_paper.py [--out runs/paper] [--seed 0]

Table 3: RMSE of x_r − x and y_r − y (10 ms samples including t = 0) on the paper
scenario (sinusoid, 50 % kinematic LOE on both wheels at 6 s, the paper's
disturbances), for ASMC, SMC and PID, each with the NN gain tuner and with the fixed
gains K0, at T = 15 s and 20 s — each a ``gymnasium.make("DDMRFault-v0",
scenario="paper", gain_source=..., inner_controller=..., episode_seconds=T)`` episode
reset with ``--seed`` and read through ``env.unwrapped.metrics()``. Written as
``OUT/table.md`` (and printed) beside the paper's values.

Figures 5-11 (ASMC, SMC and PID with the NN tuner, T = 20 s, overlaid as in the paper),
from episodes at a 10 ms control period (the action is ignored under the NN tuner, so
the physics is the same as at the default 50 ms; the script checks that the metrics
agree bitwise): ``fig5_trajectory.png``, ``fig6_linear_velocity.png``,
``fig7_angular_velocity.png``, ``fig8_torques.png``, ``fig9_errors.png``,
``fig10_rms_error.png``, ``fig11_gains.png``; plus ``traces_T20.csv`` with the series
behind them.

``main(argv)`` returns ``{"table": path, "figures": {...}, "rows": [...], "csv": path}``.
"""

import argparse
import ast
import csv
import dataclasses
import inspect
import math
import os
import sys
import time
import typing
from dataclasses import dataclass
from typing import Dict, List, Optional

import numpy as np


@dataclass
class Args:
    out: str = "runs/paper"
    """output directory for table.md, the figures and the CSV"""
    seed: int = 0
    """``env.reset(seed=...)`` of every episode; it sets the NN tuner's initial weights
    (the fixed-gain rows do not depend on it: the paper scenario has no randomness)"""
    table_control_period: float = 0.05
    """control period [s] of the Table 3 episodes (the env's default)"""
    figure_control_period: float = 0.01
    """control period [s] of the figure episodes: one sample per 10 ms"""


def _field_docs(cls) -> Dict[str, str]:
    try:
        tree = ast.parse(inspect.getsource(cls))
    except (OSError, TypeError):
        return {}
    body = tree.body[0].body
    docs = {}
    for a, b in zip(body, body[1:]):
        if isinstance(a, ast.AnnAssign) and isinstance(a.target, ast.Name) and isinstance(b, ast.Expr) \
                and isinstance(getattr(b, "value", None), ast.Constant) and isinstance(b.value.value, str):
            docs[a.target.id] = " ".join(b.value.value.split())
    return docs


def parse_args(argv: Optional[List[str]] = None) -> Args:
    p = argparse.ArgumentParser(
        description=__doc__.split("\n\n")[0], formatter_class=argparse.ArgumentDefaultsHelpFormatter
    )
    docs = _field_docs(Args)
    hints = typing.get_type_hints(Args)
    for f in dataclasses.fields(Args):
        p.add_argument("--" + f.name.replace("_", "-"), dest=f.name, type=hints[f.name], default=f.default,
                       help=docs.get(f.name, ""))
    return Args(**vars(p.parse_args(argv)))


CONTROLLERS = ("asmc", "smc", "pid")
GAIN_SOURCES = ("nn_tuner", "fixed")
HORIZONS = (15.0, 20.0)
#: Table 3 of the paper (NN-tuned gains): (RMSE X, RMSE Y) [m].
PAPER = {"asmc": (0.3293, 0.2097), "smc": (0.3852, 0.2397), "pid": (0.4084, 0.2266)}
FAULT_ONSET = 6.0
COLORS = {"asmc": "tab:blue", "smc": "tab:orange", "pid": "tab:green"}


def make_env(controller: str, gain_source: str, episode_seconds: float, control_period: float):
    """The paper scenario under one controller and gain source, at the given horizon."""
    import gymnasium as gym

    import ddmr_env  # noqa: F401  (registers DDMRFault-v0)

    steps = int(round(episode_seconds / control_period))
    return gym.make(
        "DDMRFault-v0", scenario="paper", inner_controller=controller, gain_source=gain_source,
        episode_seconds=episode_seconds, control_period=control_period, max_episode_steps=steps,
    )


def run_episode(controller: str, gain_source: str, episode_seconds: float, control_period: float,
                seed: int, record: bool = False):
    """One episode (the action is ignored: zeros); returns (metrics, trace or None).

    The trace holds t, pose, ref_pose, errors, velocity, gains, torques and the
    reference feed-forward (v_r, w_r) read from the observation (noise-free here)."""
    env = make_env(controller, gain_source, episode_seconds, control_period)
    names = env.unwrapped.observation_names
    iv, iw = names.index("v_r"), names.index("w_r")
    zero = np.zeros(env.action_space.shape, np.float32)
    obs, info = env.reset(seed=seed)
    keys = ("t", "pose", "ref_pose", "errors", "velocity", "gains", "torques")
    trace = {k: [info[k]] for k in keys} if record else None
    ff = [(obs[iv], 2.0 * obs[iw])] if record else None  # w_r is observed ÷ 2 (ENV.md layout)
    while True:
        obs, _, term, trunc, info = env.step(zero)
        if record:
            for k in keys:
                trace[k].append(info[k])
            ff.append((obs[iv], 2.0 * obs[iw]))
        if term or trunc:
            break
    m = dict(env.unwrapped.metrics())
    env.close()
    if record:
        trace = {k: np.asarray(v, float) for k, v in trace.items()}
        trace["ref_velocity"] = np.asarray(ff, float)
    return m, trace


# --- table ------------------------------------------------------------------------------
def pct(ours: float, paper: float) -> float:
    return 100.0 * (ours - paper) / paper


def table3(args: Args) -> List[dict]:
    rows = []
    for c in CONTROLLERS:
        for g in GAIN_SOURCES:
            for T in HORIZONS:
                m, _ = run_episode(c, g, T, args.table_control_period, args.seed)
                rows.append(dict(controller=c, gain_source=g, T=T, **m))
    return rows


def table_markdown(rows: List[dict], args: Args, checks: List[str]) -> str:
    out = [
        "# Table 3 of the paper vs this environment",
        "",
        "Paper scenario (sinusoid x_r = t, y_r = sin t; 50 % kinematic LOE on both wheels at 6 s; "
        "Δ1 = 0.25 sin 3t, Δ2 = 0.75 cos 2t), RK4 1 ms, RMSE over 10 ms samples including t = 0, "
        f"computed through `gymnasium.make(\"DDMRFault-v0\", scenario=\"paper\", ...)` with "
        f"control_period = {args.table_control_period} s and `env.unwrapped.metrics()`.",
        "",
        f"**Reset seed: `env.reset(seed={args.seed})`.** The seed sets the NN tuner's initial weights, so "
        "the `nn_tuner` rows depend on it (the Python env draws the core's seed from `np_random(seed)`, so "
        "these rows need not equal `cargo run --example paper -- --seed N` digit for digit). The `fixed` "
        "rows do not depend on it: the paper scenario holds no randomness.",
        "",
        "The paper's columns are its Table 3 (NN-tuned gains, horizon unstated); they are repeated on every "
        "row for comparison. diff % = (ours − paper) / paper.",
        "",
        "| controller / gains / T | paper X | ours X | diff % | paper Y | ours Y | diff % | "
        "post-fault RMSE [m] | effort [N²m²s] | chattering [N m/s] |",
        "|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|",
    ]
    for r in rows:
        px, py = PAPER[r["controller"]]
        out.append(
            f"| {r['controller'].upper()} / {r['gain_source']} / {r['T']:g} s | {px:.4f} | {r['rmse_x']:.4f} | "
            f"{pct(r['rmse_x'], px):+.1f} | {py:.4f} | {r['rmse_y']:.4f} | {pct(r['rmse_y'], py):+.1f} | "
            f"{r['post_fault_rmse']:.4f} | {r['effort']:.2f} | {r['chattering']:.2f} |"
            + (" DIVERGED" if r["diverged"] else "")
        )
    out.append("")
    find = {(r["controller"], r["gain_source"], r["T"]): r for r in rows}
    for g in GAIN_SOURCES:
        for T in HORIZONS:
            a, s, p = (find[(c, g, T)]["rmse_x"] for c in CONTROLLERS)
            holds = a < s < p
            out.append(
                f"- Ordering ASMC < SMC < PID on X ({g}, T = {T:g} s): {'holds' if holds else 'does NOT hold'} "
                f"(ASMC {a:.4f}, SMC {s:.4f}, PID {p:.4f}; SMC − ASMC = {s - a:+.2e}, PID − SMC = {p - s:+.2e}; "
                f"paper: {PAPER['smc'][0] - PAPER['asmc'][0]:+.4f}, {PAPER['pid'][0] - PAPER['smc'][0]:+.4f})."
            )
    out.extend(checks)
    return "\n".join(out) + "\n"


# --- figures ----------------------------------------------------------------------------
def _onset(ax):
    ax.axvline(FAULT_ONSET, color="red", ls=":", lw=1.2, label="fault onset (6 s)")


def _save(fig, path):
    import matplotlib.pyplot as plt

    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def _series(path, traces, title, panels, ref=None, ylim_from=None, final_in_legend=False):
    """One subplot per panel, the three controllers overlaid, the fault onset marked.

    panels: list of (y label, fn(trace) -> y); ref: optional list (per panel) of
    fn(trace) -> reference y (drawn once, from the ASMC trace, dashed black);
    ylim_from: scale the y axis to the samples at t >= ylim_from [s] and name the
    off-scale peaks before it (the start-up transient would flatten everything else);
    final_in_legend: add each curve's value at the end of the run to its label."""
    import matplotlib.pyplot as plt
    from matplotlib.ticker import ScalarFormatter

    fig, axes = plt.subplots(len(panels), 1, figsize=(10, 2.6 * len(panels) + 0.9), sharex=True, squeeze=False)
    axes = axes[:, 0]
    for i, (ylabel, fn) in enumerate(panels):
        ax = axes[i]
        if ref is not None and ref[i] is not None:
            tr = traces["asmc"]
            ax.plot(tr["t"], ref[i](tr), color="black", ls="--", lw=1.0, label="reference")
        lo, hi, off = np.inf, -np.inf, []
        for c, tr in traces.items():
            y = fn(tr)
            label = f"{c.upper()} + NN tuner" + (f" (at T: {y[-1]:.4f})" if final_in_legend else "")
            ax.plot(tr["t"], y, color=COLORS[c], lw=1.0, label=label)
            if ylim_from is not None:
                late = tr["t"] >= ylim_from
                lo, hi = min(lo, y[late].min()), max(hi, y[late].max())
                k = int(np.argmax(np.abs(y)))
                off.append((c, y[k], tr["t"][k]))
        if ylim_from is not None:
            pad = 0.08 * (hi - lo)
            lo, hi = lo - pad, hi + pad
            ax.set_ylim(lo, hi)
            notes = [f"{c.upper()} {yk:+.1f} at t = {tk:.2f} s" for c, yk, tk in off if not lo <= yk <= hi]
            if notes:
                ax.text(0.01, 0.97, "off scale: " + "; ".join(notes), transform=ax.transAxes, fontsize=8,
                        va="top", bbox=dict(facecolor="white", alpha=0.8, lw=0))
        _onset(ax)
        # Plain tick labels: the tuner moves K by fractions of a percent, an offset would hide K.
        fmt = ScalarFormatter(useOffset=False)
        fmt.set_scientific(False)
        ax.yaxis.set_major_formatter(fmt)
        ax.set_ylabel(ylabel)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8, loc="lower right" if final_in_legend else "best", ncol=2)
    axes[-1].set_xlabel("t [s]")
    axes[-1].set_xlim(0, max(tr["t"][-1] for tr in traces.values()))
    axes[0].set_title(title)
    _save(fig, path)


def _running_rms(e):
    return np.sqrt(np.cumsum(e * e) / np.arange(1, len(e) + 1))


def figures(traces: Dict[str, dict], out: str) -> Dict[str, str]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    p: Dict[str, str] = {}
    sub = "paper scenario: 50 % kinematic LOE on both wheels at 6 s, T = 20 s, 10 ms samples"

    # Figure 5: trajectory tracking.
    fig, ax = plt.subplots(figsize=(11, 4.2))
    ref = traces["asmc"]["ref_pose"]
    ax.plot(ref[:, 0], ref[:, 1], color="black", ls="--", lw=1.2, label="reference (x_r = t, y_r = sin t)")
    for c, tr in traces.items():
        ax.plot(tr["pose"][:, 0], tr["pose"][:, 1], color=COLORS[c], lw=1.2, label=f"{c.upper()} + NN tuner")
        k = int(np.searchsorted(tr["t"], FAULT_ONSET - 1e-9))
        ax.plot(tr["pose"][k, 0], tr["pose"][k, 1], "x", color=COLORS[c], ms=9, mew=2)
    ax.plot([], [], "kx", ms=9, mew=2, label="robot at fault onset (6 s)")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_title(f"Fig. 5 — trajectory tracking\n{sub}")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8, loc="lower left", ncol=3)
    p["fig5"] = os.path.join(out, "fig5_trajectory.png")
    _save(fig, p["fig5"])

    p["fig6"] = os.path.join(out, "fig6_linear_velocity.png")
    _series(p["fig6"], traces, f"Fig. 6 — linear velocity\n{sub}",
            [("v [m/s]", lambda tr: tr["velocity"][:, 0])], ref=[lambda tr: tr["ref_velocity"][:, 0]])
    p["fig7"] = os.path.join(out, "fig7_angular_velocity.png")
    _series(p["fig7"], traces, f"Fig. 7 — angular velocity\n{sub}",
            [("w [rad/s]", lambda tr: tr["velocity"][:, 1])], ref=[lambda tr: tr["ref_velocity"][:, 1]])
    p["fig8"] = os.path.join(out, "fig8_torques.png")
    _series(p["fig8"], traces, f"Fig. 8 — wheel torques\n{sub}",
            [("right wheel τ_R [N m]", lambda tr: tr["torques"][:, 0]),
             ("left wheel τ_L [N m]", lambda tr: tr["torques"][:, 1])], ylim_from=0.1)
    p["fig9"] = os.path.join(out, "fig9_errors.png")
    _series(p["fig9"], traces, f"Fig. 9 — tracking errors\n{sub}",
            [("x_r − x [m]", lambda tr: tr["ref_pose"][:, 0] - tr["pose"][:, 0]),
             ("y_r − y [m]", lambda tr: tr["ref_pose"][:, 1] - tr["pose"][:, 1]),
             ("θ_e = θ_r − θ [rad]", lambda tr: tr["errors"][:, 2])])
    p["fig10"] = os.path.join(out, "fig10_rms_error.png")
    _series(p["fig10"], traces, f"Fig. 10 — running RMS error √(mean of e² over [0, t]); at T it is Table 3's RMSE\n{sub}",
            [("RMS(x_r − x) [m]", lambda tr: _running_rms(tr["ref_pose"][:, 0] - tr["pose"][:, 0])),
             ("RMS(y_r − y) [m]", lambda tr: _running_rms(tr["ref_pose"][:, 1] - tr["pose"][:, 1]))],
            final_in_legend=True)
    p["fig11"] = os.path.join(out, "fig11_gains.png")
    _series(p["fig11"], traces, f"Fig. 11 — kinematic controller gains set by the NN tuner (K0 = (2, 150, 5))\n{sub}",
            [("K_x", lambda tr: tr["gains"][:, 0]), ("K_y", lambda tr: tr["gains"][:, 1]),
             ("K_θ", lambda tr: tr["gains"][:, 2])])
    return p


def write_traces_csv(path: str, traces: Dict[str, dict]) -> None:
    cols = ["controller", "t", "x", "y", "theta", "x_r", "y_r", "theta_r", "v", "w", "v_r", "w_r",
            "tau_R", "tau_L", "Kx", "Ky", "Ktheta", "e_x", "e_y", "theta_e"]
    with open(path, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(cols)
        for c, tr in traces.items():
            for k in range(len(tr["t"])):
                P, R = tr["pose"][k], tr["ref_pose"][k]
                w.writerow([c, tr["t"][k], *P, *R, *tr["velocity"][k], *tr["ref_velocity"][k], *tr["torques"][k],
                            *tr["gains"][k], R[0] - P[0], R[1] - P[1], tr["errors"][k][2]])


# --- main -------------------------------------------------------------------------------
def main(argv: Optional[List[str]] = None) -> dict:
    args = parse_args(argv)
    os.makedirs(args.out, exist_ok=True)
    t0 = time.perf_counter()
    rows = table3(args)
    t_table = time.perf_counter() - t0

    t1 = time.perf_counter()
    traces, checks = {}, []
    same = True
    max_dev = 0.0
    find = {(r["controller"], r["gain_source"], r["T"]): r for r in rows}
    for c in CONTROLLERS:
        m, tr = run_episode(c, "nn_tuner", 20.0, args.figure_control_period, args.seed, record=True)
        traces[c] = tr
        ref = find[(c, "nn_tuner", 20.0)]
        keys = ("rmse_x", "rmse_y", "post_fault_rmse", "effort", "chattering", "max_position_error")
        same &= all(m[k] == ref[k] for k in keys)
        # RMSE recomputed from the 10 ms samples (t = 0 included) of the figure run.
        ex = tr["ref_pose"][:, 0] - tr["pose"][:, 0]
        ey = tr["ref_pose"][:, 1] - tr["pose"][:, 1]
        max_dev = max(max_dev, abs(math.sqrt(np.mean(ex * ex)) - ref["rmse_x"]),
                      abs(math.sqrt(np.mean(ey * ey)) - ref["rmse_y"]))
    checks.append(
        f"- Figure episodes (NN tuner, T = 20 s) run at control_period = {args.figure_control_period} s "
        f"({len(traces['asmc']['t'])} samples incl. t = 0): their metrics equal the table's "
        f"{args.table_control_period} s runs bitwise: {'yes' if same else 'NO'}; max |ΔRMSE| against the "
        f"RMSE recomputed from the figure samples = {max_dev:.1e} m."
    )
    checks.append(
        "- Torques in the figures are the applied torques (disturbance included) at the start of the last "
        "1 ms physics step of each sample, as the env's `info[\"torques\"]` reports them."
    )
    t_sim = time.perf_counter() - t1
    t2 = time.perf_counter()
    figs = figures(traces, args.out)
    csv_path = os.path.join(args.out, "traces_T20.csv")
    write_traces_csv(csv_path, traces)
    t_fig = time.perf_counter() - t2

    md = table_markdown(rows, args, checks)
    table_path = os.path.join(args.out, "table.md")
    with open(table_path, "w") as f:
        f.write(md)
    print(md)
    print(f"table episodes {t_table:.2f} s, figure episodes {t_sim:.2f} s, figures + CSV {t_fig:.2f} s")
    print(f"wrote {table_path}, {csv_path}")
    print("      " + ", ".join(figs.values()))
    return {"table": table_path, "figures": figs, "rows": rows, "csv": csv_path}


if __name__ == "__main__":
    main(sys.argv[1:])
