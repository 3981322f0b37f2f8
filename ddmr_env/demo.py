"""A short demo: one paper-scenario episode under the NN tuner (ASMC), rendered.

It prints one labelled block: which controller ran, on what, and the episode's metrics.

``python -m ddmr_env.demo [--out DIR] [--gain-source fixed|nn_tuner] [--controller asmc|smc|pid]``
writes ``DIR/frame_final.png`` (the top-down render), ``DIR/trajectory.png`` and prints
the episode's metrics.
"""

from __future__ import annotations

from typing import Any, Dict, List, Optional

import argparse  # not tyro like the scripts: this module ships in the package, whose base deps lack tyro
import os

import gymnasium as gym
import numpy as np

from . import _core
from ._atomic import atomic_path, write_json


def main(argv: Optional[List[str]] = None) -> Dict[str, Any]:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--out", default="runs/demo")
    p.add_argument("--gain-source", default="nn_tuner", choices=["fixed", "nn_tuner"])
    p.add_argument("--controller", default="asmc", choices=list(_core.INNER_CONTROLLERS))
    p.add_argument("--seed", type=int, default=0)
    args = p.parse_args(argv)
    import ddmr_env  # noqa: F401  (registers the env)
    from ddmr_env.env import DDMRFaultEnv
    from PIL import Image

    os.makedirs(args.out, exist_ok=True)
    env = gym.make(
        "DDMRFault-v0",
        scenario="paper",
        gain_source=args.gain_source,
        inner_controller=args.controller,
        render_mode="rgb_array",
    )
    obs, info = env.reset(seed=args.seed)
    poses, refs = [info["pose"]], [info["ref_pose"]]
    frames = 0
    frame: Any = None
    while True:
        obs, r, term, trunc, info = env.step(np.zeros(env.action_space.shape, np.float32))
        poses.append(info["pose"])
        refs.append(info["ref_pose"])
        frame = env.render()
        frames += 1
        if frames == 120:  # just after the fault at 6 s
            with atomic_path(os.path.join(args.out, "frame_6s.png")) as tmp:
                Image.fromarray(frame).save(tmp)
        if term or trunc:
            break
    with atomic_path(os.path.join(args.out, "frame_final.png")) as tmp:
        Image.fromarray(frame).save(tmp)
    base = env.unwrapped
    assert isinstance(base, DDMRFaultEnv)
    m = base.metrics()
    env.close()  # type: ignore[no-untyped-call]  # (gymnasium leaves Env.close unannotated)

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    P, R = np.array(poses), np.array(refs)
    fig, ax = plt.subplots(figsize=(8, 3.5))
    ax.plot(R[:, 0], R[:, 1], "k--", lw=1, label="reference")
    ax.plot(P[:, 0], P[:, 1], lw=1.5, label=f"robot: {describe(args.gain_source, args.controller)}")
    k = int(6.0 / 0.05)
    if k < len(P):
        ax.plot(P[k, 0], P[k, 1], "rx", ms=8, label="fault onset (6 s)")
    if m["diverged"]:  # the run stops where it diverged: say so there
        t_div = (len(P) - 1) * base.control_period
        ax.plot(P[-1, 0], P[-1, 1], "X", color="black", ms=9, label=f"diverged at {t_div:.2f} s")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_aspect("equal")
    # below the axes, not over the path
    ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.55), ncol=2, fontsize=8, frameon=False)
    ax.set_title("Paper scenario: 50 % kinematic LOE at 6 s")
    fig.tight_layout()
    with atomic_path(os.path.join(args.out, "trajectory.png")) as tmp:
        fig.savefig(tmp, dpi=120, bbox_inches="tight")
    plt.close(fig)
    write_json(os.path.join(args.out, "metrics.json"), m, indent=2)
    print(f"== {describe(args.gain_source, args.controller)}: paper scenario, seed {args.seed} ==")
    print(f"episode of {frames} control steps ({frames * base.control_period:g} s); its metrics:")
    for key, v in m.items():
        print(f"  {key:20s} {v}")
    print(f"wrote {args.out}/frame_final.png, frame_6s.png, trajectory.png, metrics.json\n")
    return m


#: What each gain source is, in words (the printed block's and the figure's label).
GAIN_SOURCES = {"fixed": "fixed gains K0", "nn_tuner": "the paper's NN gain tuner from K0"}


def describe(gain_source: str, controller: str) -> str:
    """``"the paper's NN gain tuner from K0 over the ASMC velocity loop"``."""
    return f"{GAIN_SOURCES[gain_source]} over the {controller.upper()} velocity loop"


if __name__ == "__main__":
    main()
