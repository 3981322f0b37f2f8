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

The claims (``OUT/claims.md``, docs/model.md §12): each qualitative claim of the paper
× each reading of its model (the fault in the kinematics with the default velocity
feedback; the same with ``velocity_feedback="wheels"``; the fault in the torques),
with the NN tuner and with K0, measured by :mod:`ddmr_env.claims`; Table 3 under the
wheel-feedback reading beside the paper's; and why the PID diverges under the torque
LOE (the linearised heading loop's growth rates and the simulated limit cycle).

``main(argv)`` returns ``{"table": path, "figures": {...}, "rows": [...], "csv": path,
"claims": path, "cells": [...]}``.
"""

import csv
import math
import os
import sys
import time
from dataclasses import dataclass, field
from typing import Dict, List, Optional

import numpy as np
import tyro

from ddmr_env._atomic import atomic_open, atomic_path, write_text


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
    adaptation_suites: List[str] = field(default_factory=lambda: ["torque", "test"])
    """suites on which claims.md compares the tuned ASMC with the tuned SMC, paired
    (pass the flag with no value for none)"""


def parse_args(argv: Optional[List[str]] = None) -> Args:
    """``Args`` from the command line (tyro: every field is a ``--flag``, its docstring the help)."""
    return tyro.cli(Args, args=argv, description=__doc__.split("\n\n")[0])


CONTROLLERS = ("asmc", "smc", "pid")
GAIN_SOURCES = ("nn_tuner", "fixed")
HORIZONS = (15.0, 20.0)
#: Table 3 of the paper (NN-tuned gains): (RMSE X, RMSE Y) [m].
PAPER = {"asmc": (0.3293, 0.2097), "smc": (0.3852, 0.2397), "pid": (0.4084, 0.2266)}
FAULT_ONSET = 6.0
COLORS = {"asmc": "tab:blue", "smc": "tab:orange", "pid": "tab:green"}


def make_env(
    controller: str, gain_source: str, episode_seconds: float, control_period: float, reading: str = "kinematic_loe"
):
    """The paper scenario (under ``reading``: ddmr_env.claims.READINGS) with one
    controller and gain source, at the given horizon."""
    import gymnasium as gym

    import ddmr_env  # noqa: F401  (registers DDMRFault-v0)

    from ddmr_env.claims import READINGS
    from ddmr_env.env import episode_steps

    preset, kw = READINGS[reading]
    steps = episode_steps(episode_seconds=episode_seconds, control_period=control_period, **kw)
    return gym.make(
        "DDMRFault-v0",
        scenario=preset,
        inner_controller=controller,
        gain_source=gain_source,
        episode_seconds=episode_seconds,
        control_period=control_period,
        max_episode_steps=steps,
        **kw,
    )


def run_episode(
    controller: str,
    gain_source: str,
    episode_seconds: float,
    control_period: float,
    seed: int,
    record: bool = False,
    reading: str = "kinematic_loe",
):
    """One episode (the action is ignored: zeros); returns (metrics, trace or None).

    The trace holds t, pose, ref_pose, errors, velocity, gains, torques and the
    reference feed-forward (v_r, w_r) read from the observation (noise-free here)."""
    env = make_env(controller, gain_source, episode_seconds, control_period, reading)
    names = env.unwrapped.observation_names
    iv, iw = names.index("v_r"), names.index("w_r")
    zero = np.zeros(env.action_space.shape, np.float32)
    obs, info = env.reset(seed=seed)
    keys = ("t", "pose", "ref_pose", "errors", "velocity", "gains", "torques")
    trace = {k: [info[k]] for k in keys} if record else None
    ff = [(obs[iv], 2.0 * obs[iw])] if record else None  # w_r is observed ÷ 2 (docs/env.md layout)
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


def table3(args: Args, reading: str = "kinematic_loe") -> List[dict]:
    rows = []
    for c in CONTROLLERS:
        for g in GAIN_SOURCES:
            for T in HORIZONS:
                m, _ = run_episode(c, g, T, args.table_control_period, args.seed, reading=reading)
                rows.append(dict(controller=c, gain_source=g, T=T, reading=reading, **m))
    return rows


def table_markdown(rows: List[dict], args: Args, checks: List[str]) -> str:
    out = [
        "# Table 3 of the paper vs this environment",
        "",
        "Paper scenario (sinusoid x_r = t, y_r = sin t; 50 % kinematic LOE on both wheels at 6 s; "
        "Δ1 = 0.25 sin 3t, Δ2 = 0.75 cos 2t), RK4 1 ms, RMSE over 10 ms samples including t = 0, "
        f'computed through `gymnasium.make("DDMRFault-v0", scenario="paper", ...)` with '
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
    ]
    out.extend(table3_body(rows))
    out.extend(checks)
    return "\n".join(out) + "\n"


def table3_body(rows: List[dict]) -> List[str]:
    """Table 3's rows beside the paper's, then the ordering on X and Y with its margins."""
    out = [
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
            for axis, key, i in (("X", "rmse_x", 0), ("Y", "rmse_y", 1)):
                a, s, p = (find[(c, g, T)][key] for c in CONTROLLERS)
                paper = [PAPER[c][i] for c in CONTROLLERS]
                holds = a < s < p
                out.append(
                    f"- Ordering ASMC < SMC < PID on {axis} ({g}, T = {T:g} s): "
                    f"{'holds' if holds else 'does NOT hold'} (ASMC {a:.4f}, SMC {s:.4f}, PID {p:.4f}; "
                    f"SMC − ASMC = {s - a:+.2e}, PID − SMC = {p - s:+.2e}; "
                    f"paper: {paper[1] - paper[0]:+.4f}, {paper[2] - paper[1]:+.4f})."
                )
    return out


# --- figures ----------------------------------------------------------------------------
def _onset(ax):
    ax.axvline(FAULT_ONSET, color="red", ls=":", lw=1.2, label="fault onset (6 s)")


def _save(fig, path):
    import matplotlib.pyplot as plt

    fig.tight_layout()
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=120)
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
                ax.text(
                    0.01,
                    0.97,
                    "off scale: " + "; ".join(notes),
                    transform=ax.transAxes,
                    fontsize=8,
                    va="top",
                    bbox=dict(facecolor="white", alpha=0.8, lw=0),
                )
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
    _series(
        p["fig6"],
        traces,
        f"Fig. 6 — linear velocity\n{sub}",
        [("v [m/s]", lambda tr: tr["velocity"][:, 0])],
        ref=[lambda tr: tr["ref_velocity"][:, 0]],
    )
    p["fig7"] = os.path.join(out, "fig7_angular_velocity.png")
    _series(
        p["fig7"],
        traces,
        f"Fig. 7 — angular velocity\n{sub}",
        [("w [rad/s]", lambda tr: tr["velocity"][:, 1])],
        ref=[lambda tr: tr["ref_velocity"][:, 1]],
    )
    p["fig8"] = os.path.join(out, "fig8_torques.png")
    _series(
        p["fig8"],
        traces,
        f"Fig. 8 — wheel torques\n{sub}",
        [
            ("right wheel τ_R [N m]", lambda tr: tr["torques"][:, 0]),
            ("left wheel τ_L [N m]", lambda tr: tr["torques"][:, 1]),
        ],
        ylim_from=0.1,
    )
    p["fig9"] = os.path.join(out, "fig9_errors.png")
    _series(
        p["fig9"],
        traces,
        f"Fig. 9 — tracking errors\n{sub}",
        [
            ("x_r − x [m]", lambda tr: tr["ref_pose"][:, 0] - tr["pose"][:, 0]),
            ("y_r − y [m]", lambda tr: tr["ref_pose"][:, 1] - tr["pose"][:, 1]),
            ("θ_e = θ_r − θ [rad]", lambda tr: tr["errors"][:, 2]),
        ],
    )
    p["fig10"] = os.path.join(out, "fig10_rms_error.png")
    _series(
        p["fig10"],
        traces,
        f"Fig. 10 — running RMS error √(mean of e² over [0, t]); at T it is Table 3's RMSE\n{sub}",
        [
            ("RMS(x_r − x) [m]", lambda tr: _running_rms(tr["ref_pose"][:, 0] - tr["pose"][:, 0])),
            ("RMS(y_r − y) [m]", lambda tr: _running_rms(tr["ref_pose"][:, 1] - tr["pose"][:, 1])),
        ],
        final_in_legend=True,
    )
    p["fig11"] = os.path.join(out, "fig11_gains.png")
    _series(
        p["fig11"],
        traces,
        f"Fig. 11 — kinematic controller gains set by the NN tuner (K0 = (2, 150, 5))\n{sub}",
        [
            ("K_x", lambda tr: tr["gains"][:, 0]),
            ("K_y", lambda tr: tr["gains"][:, 1]),
            ("K_θ", lambda tr: tr["gains"][:, 2]),
        ],
    )
    return p


def write_traces_csv(path: str, traces: Dict[str, dict]) -> None:
    cols = [
        "controller",
        "t",
        "x",
        "y",
        "theta",
        "x_r",
        "y_r",
        "theta_r",
        "v",
        "w",
        "v_r",
        "w_r",
        "tau_R",
        "tau_L",
        "Kx",
        "Ky",
        "Ktheta",
        "e_x",
        "e_y",
        "theta_e",
    ]
    with atomic_open(path, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(cols)
        for c, tr in traces.items():
            for k in range(len(tr["t"])):
                P, R = tr["pose"][k], tr["ref_pose"][k]
                w.writerow(
                    [
                        c,
                        tr["t"][k],
                        *P,
                        *R,
                        *tr["velocity"][k],
                        *tr["ref_velocity"][k],
                        *tr["torques"][k],
                        *tr["gains"][k],
                        R[0] - P[0],
                        R[1] - P[1],
                        tr["errors"][k][2],
                    ]
                )


# --- claims -----------------------------------------------------------------------------
def claims_report(args: Args, wheel_rows: List[dict]):
    """OUT/claims.md: the claims table, Table 3 under wheel feedback, the PID's divergence."""
    from ddmr_env import claims

    cells = claims.evaluate_claims(seed=args.seed)
    f = claims.pid_divergence_facts(seed=args.seed)
    out = [
        "# The paper's claims, each checked under each reading",
        "",
        "Paper scenario, T = 20 s, 10 ms samples, `env.reset(seed=%d)`; produced by "
        "`python training/reproduce_paper.py` (`ddmr_env.claims`, docs/model.md §12). Readings: "
        "`kinematic_loe` = the default (the 50 %% LOE in the kinematics, every velocity loop feeds back "
        "the dynamic model's v, w); `wheel_feedback` = the same fault with "
        '`core_config={"velocity_feedback": "wheels"}` (ASMC and SMC feed back the faulty wheels\' '
        "velocities, PID the dynamic model's, as the paper's block diagram has it); `torque_loe` = the "
        "preset `paper_torque_loe` (applied torque = 0.5 × commanded from 6 s). Each cell: the verdict, "
        "then the numbers it compares." % args.seed,
        "",
        claims.claims_markdown(cells),
        '## Table 3 under `velocity_feedback = "wheels"`',
        "",
        "The same episodes as `table.md` with the sliding-mode loops fed the faulty wheels' velocities. "
        "The PID rows equal `table.md`'s: its feedback does not change.",
        "",
        *table3_body(wheel_rows),
        "",
        "## Why the PID diverges under `paper_torque_loe` with K0",
        "",
        "The angular PID loop alone (w tracking a constant w_c) is stable for every torque effectiveness "
        "k > 0; its slowest poles: "
        + "; ".join(f"k = {k:g}: {_slowest(p)}" for k, p in f["inner_poles"].items())
        + ".",
        "",
        "The heading loop around it is not. Linearised about straight-line tracking at the path's speed "
        "v_r (`ddmr_env.claims.heading_cascade_matrix`: ẏ_e = v_r θ_e, θ̇_e = −w, w_c = v_r (Ky y_e + Kθ θ_e), "
        "the angular PID, ẇ = k (L/R) u2 / I0), the eigenvalue with the largest real part, at "
        "v_r = 1 and √2 m/s (the paper path's range):",
        "",
        "| gains (Kx, Ky, Kθ) | k = 1 | k = 0.5 | k = 0.2 |",
        "|---|---|---|---|",
    ]
    for name in ("k0", "tuned"):
        g = f[name]
        cells_ = [
            " / ".join(f"{e.real:+.2f} ± {abs(e.imag):.1f}j" for e in f["growth"][(name, k)]) for k in (1.0, 0.5, 0.2)
        ]
        label = "K0 (2, 150, 5)" if name == "k0" else "tuned PID (%.2f, %.1f, %.2f)" % g
        out.append(f"| {label} | " + " | ".join(cells_) + " |")
    sim = f["sim"]
    out += [
        "",
        "With K0 the heading loop is linearly unstable even without a fault: Ky = 150 puts the outer loop's "
        "natural frequency v_r √Ky ≈ 12-17 rad/s at the angular PID's own bandwidth (≈ (L/R) Kp / I0 ≈ 20 rad/s), "
        "and the lag destabilises it. The nonlinearity (sin θ_e) bounds it in a limit cycle: on `nominal`, "
        f"max |θ_e| over [2, 6) s is {sim[('nominal', 'pid')]['max_theta_e_2_6']:.3f} rad for PID against "
        f"{sim[('nominal', 'asmc')]['max_theta_e_2_6']:.4f} (ASMC) and {sim[('nominal', 'smc')]['max_theta_e_2_6']:.4f} "
        f"(SMC), at {f['limit_cycle_hz']:.1f} Hz. This is also why the PID never settles within 0.01 m before "
        "the fault (the `pid_settles_later` claim). Halving the torque gain raises the growth rate (at v_r = 1 "
        f"from {f['growth'][('k0', 1.0)][0].real:.2f} to {f['growth'][('k0', 0.5)][0].real:.2f} 1/s) and the "
        "cycle leaves its basin: under `paper_torque_loe`, max |θ_e| over [6, 10) s is "
        f"{sim[('paper_torque_loe', 'k0')]['max_theta_e_6_10']:.2f} rad and the episode ends diverged at "
        f"t = {sim[('paper_torque_loe', 'k0')]['end']:.2f} s. Physics, not a bug: with the tuned PID gains, "
        "linearly stable at k = 1 (and at k = 0.5 for the slower half of the path), the same scenario "
        f"{'diverges' if sim[('paper_torque_loe', 'tuned')]['diverged'] else 'does not diverge'} (RMSE x "
        f"{sim[('paper_torque_loe', 'tuned')]['rmse_x']:.4f} m). Pinned by tests/test_paper_claims.py.",
    ]
    if args.adaptation_suites:
        out += ["", *adaptation_section(args.adaptation_suites)]
    path = os.path.join(args.out, "claims.md")
    write_text(path, "\n".join(out) + "\n")
    return path, cells


def adaptation_section(suites: List[str]) -> List[str]:
    """The tuned ASMC against the tuned SMC on ``suites``, paired on identical entries."""
    from ddmr_env import evaluate
    from ddmr_env.evaluation import paired

    out = [
        "## Where adaptation matters: tuned ASMC vs tuned SMC",
        "",
        '`ddmr_env.evaluate("tuned", suite, inner_controller=...)`; score and post-fault RMSE as mean '
        "[95 % bootstrap CI]; paired = ASMC − SMC over the same entries, with the entries where ASMC is "
        "lower (better). The `torque` suite puts a torque LOE, which the velocity loops see, in every entry.",
        "",
        "| suite | ASMC score | SMC score | paired score | ASMC post-fault RMSE [m] | SMC post-fault RMSE [m] | "
        "paired post-fault RMSE [m] | chattering ASMC / SMC [N m/s] |",
        "|---|---:|---:|---:|---:|---:|---:|---:|",
    ]
    for suite in suites:
        a = evaluate("tuned", suite, progress=False, inner_controller="asmc")
        b = evaluate("tuned", suite, progress=False, inner_controller="smc")
        ga, gb = a["aggregate"], b["aggregate"]

        def ci(g, k):
            return f"{g[k]['mean']:.3f} [{g[k]['lo']:.3f}, {g[k]['hi']:.3f}]"

        def pd(k):
            d = paired(a, b, k)
            return f"{d['mean']:+.3f} [{d['lo']:+.3f}, {d['hi']:+.3f}], ASMC better in {d['wins']}/{d['n']}"

        out.append(
            f"| `{suite}` | {ci(ga, 'score')} | {ci(gb, 'score')} | {pd('score')} | "
            f"{ci(ga, 'post_fault_rmse')} | {ci(gb, 'post_fault_rmse')} | {pd('post_fault_rmse')} | "
            f"{ga['chattering']['mean']:.0f} / {gb['chattering']['mean']:.0f} |"
        )
    return out


def _slowest(poles) -> str:
    p = sorted(poles, key=lambda z: -z.real)[0]
    return f"{p.real:.2f}" + (f" ± {abs(p.imag):.2f}j" if abs(p.imag) > 1e-9 else "")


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
        max_dev = max(
            max_dev, abs(math.sqrt(np.mean(ex * ex)) - ref["rmse_x"]), abs(math.sqrt(np.mean(ey * ey)) - ref["rmse_y"])
        )
    checks.append(
        f"- Figure episodes (NN tuner, T = 20 s) run at control_period = {args.figure_control_period} s "
        f"({len(traces['asmc']['t'])} samples incl. t = 0): their metrics equal the table's "
        f"{args.table_control_period} s runs bitwise: {'yes' if same else 'NO'}; max |ΔRMSE| against the "
        f"RMSE recomputed from the figure samples = {max_dev:.1e} m."
    )
    checks.append(
        "- Torques in the figures are the applied torques (disturbance included) at the start of the last "
        '1 ms physics step of each sample, as the env\'s `info["torques"]` reports them.'
    )
    t_sim = time.perf_counter() - t1
    t2 = time.perf_counter()
    figs = figures(traces, args.out)
    csv_path = os.path.join(args.out, "traces_T20.csv")
    write_traces_csv(csv_path, traces)
    t_fig = time.perf_counter() - t2

    t3 = time.perf_counter()
    claims_path, cells = claims_report(args, table3(args, reading="wheel_feedback"))
    t_claims = time.perf_counter() - t3

    md = table_markdown(rows, args, checks)
    table_path = os.path.join(args.out, "table.md")
    write_text(table_path, md)
    print(md)
    with open(claims_path) as fh:
        print(fh.read())
    print(
        f"table episodes {t_table:.2f} s, figure episodes {t_sim:.2f} s, figures + CSV {t_fig:.2f} s, "
        f"claims {t_claims:.2f} s"
    )
    print(f"wrote {table_path}, {claims_path}, {csv_path}")
    print("      " + ", ".join(figs.values()))
    return {"table": table_path, "figures": figs, "rows": rows, "csv": csv_path, "claims": claims_path, "cells": cells}


if __name__ == "__main__":
    main(sys.argv[1:])
