"""Why every controller chatters under the `random` sensor noise, and which measurement
filter a practitioner would pick (docs/model.md "Sensors").

    python benchmarks/sensor_noise_study.py          # about 2 min on 2 cores

Part 1: the paper's K0 under ASMC and SMC on the `validation` suite with one noise
channel at a time (the others zeroed), raw samples (no filter): which path makes the
torques switch.
Part 2: for several filter cutoffs, the best constant gains of a coarse log grid
(5 × 4 × 4 points, ASMC) by mean score, and K0 under the same filter: what each filter
costs in lag and buys in smoothness once the gains are tuned for it.
Prints Markdown tables.
"""

from __future__ import annotations

import copy
import itertools

import ddmr_env
import ddmr_env.baselines
from ddmr_env.suites import load_suite


def suite_with(entries, noise=None, filt="keep"):
    out = copy.deepcopy(entries)
    for e in out:
        sn = e["scenario"]["sensor_noise"]
        if noise is not None:
            sn.update(noise)
        if filt != "keep":
            sn["filter"] = filt
    return out


def row(entries, **kw):
    a = ddmr_env.evaluate("fixed", suite=entries, progress=False, **kw)["aggregate"]
    return (
        a["score"]["mean"],
        a["rmse_position"]["mean"],
        a["chattering"]["mean"],
        a["effort"]["mean"],
        a["diverged"]["count"],
    )


def main() -> None:
    test = load_suite("test")
    print(
        "Part 0: ASMC on `test` (100 entries): K0 with raw samples (v0.1's sensors), K0 and the tuned gains "
        "under the default filter\n"
    )
    print("| gains | sensors | score | position RMSE [m] | chattering [N m/s] | diverged |")
    print("|---|---|---:|---:|---:|---:|")
    for label, sensors, kw in (
        ("K0", "raw", {}),
        ("K0", "default filter", {}),
        ("tuned", "default filter", {"fixed_gains": ddmr_env.baselines.tuned_gains("asmc")}),
    ):
        entries = suite_with(test, None, None) if sensors == "raw" else test
        s, rmse, chat, _, div = row(entries, **kw)
        print(f"| {label} | {sensors} | {s:.2f} | {rmse:.3f} | {chat:.0f} | {div} |", flush=True)
    print()
    base = load_suite("validation")
    print("Part 1: K0, raw samples (no filter), one noise channel at a time, `validation` (20 entries)\n")
    print("| controller | noise on | position RMSE [m] | chattering [N m/s] |")
    print("|---|---|---:|---:|")
    zero = {"position": 0.0, "heading": 0.0, "velocity": 0.0, "angular_velocity": 0.0}
    channels = [
        ("none", zero),
        ("position (5 mm)", dict(zero, position=0.005)),
        ("heading (5 mrad)", dict(zero, heading=0.005)),
        ("v, w (5 mm/s, 10 mrad/s)", dict(zero, velocity=0.005, angular_velocity=0.01)),
        ("all (the `random` sensors)", None),
    ]
    for ctrl in ("asmc", "smc"):
        for label, noise in channels:
            s, rmse, chat, _, _ = row(suite_with(base, noise, None), inner_controller=ctrl)
            print(f"| {ctrl.upper()} | {label} | {rmse:.3f} | {chat:.0f} |")
    print("\nPart 2: filters, ASMC; K0 and the best constant K of a 5×4×4 log grid by mean score\n")
    print(
        "| filter (pose, velocity) [Hz] | K0 score | K0 RMSE [m] | K0 chattering | best grid K | score | RMSE [m] "
        "| chattering [N m/s] | diverged |"
    )
    print("|---|---:|---:|---:|---|---:|---:|---:|---:|")
    grid = list(itertools.product([1, 2, 4, 8, 16], [3, 8, 20, 50], [1, 3, 8, 20]))
    for filt in (
        None,
        {"pose_hz": 2.0, "velocity_hz": 20.0},
        {"pose_hz": 5.0, "velocity_hz": 20.0},
        {"pose_hz": 10.0, "velocity_hz": 50.0},
        {"pose_hz": 20.0, "velocity_hz": 50.0},
    ):
        entries = suite_with(base, None, filt)
        k0 = row(entries)
        best = min((row(entries, fixed_gains=k) + (k,) for k in grid), key=lambda r: r[0])
        name = "raw" if filt is None else f"{filt['pose_hz']:g}, {filt['velocity_hz']:g}"
        print(
            f"| {name} | {k0[0]:.2f} | {k0[1]:.3f} | {k0[2]:.0f} | {best[5]} | {best[0]:.2f} | {best[1]:.3f} "
            f"| {best[2]:.0f} | {best[4]} |",
            flush=True,
        )


if __name__ == "__main__":
    main()
