"""A gated policy from two exported ones: the gate's settings chosen on validation suites.

    python training/gate.py --nominal training/models/ars_mlp_ensemble \\
        --rescue runs/ars_ood/ood_ensemble --out runs/ars_gate/gated

The gated policy (format ``ddmr-gated-policy/1``, ``ddmr_env.policy.GatedPolicy``) acts
with ``(1 − g) a_nominal + g a_rescue``, g = clip((‖(x_e, y_e)‖ − threshold) / width +
1/2, 0, 1): the nominal policy while the measured position error is small, the rescue
policy once it is large; with the feature ``position_error_peak`` the gate reads the
largest error of the episode so far instead (a latch). Every (feature, threshold, width)
of the grid (``--features`` × ``--thresholds`` × ``--width-ratios`` · threshold) is
scored as ``training/ars.py`` scores a checkpoint on ``--eval-suite`` (suites joined by
``+``: the mean over them of the mean score ÷ the tuned gains' mean score there; 1.0 is
the tuned gains) and the lowest is written to
``OUT/policy.json``, with every candidate's scores in ``OUT/scores.json`` and the choice in
``OUT/provenance.txt``. Only validation suites should choose: the held-out ``test`` and
``ood`` are for the leaderboard (``training/leaderboard.py --shipped OUT``).
"""

from __future__ import annotations

import itertools
import json
import math
import os
import sys
from dataclasses import dataclass, field
from typing import Any, Dict, List, Optional, Sequence

from ddmr_env._optional import missing

try:
    import tyro
except ImportError as e:
    raise missing("tyro", "demo", "training/gate.py") from e

from ddmr_env._atomic import write_text
from ddmr_env.policy import GATE_FEATURES, GatedPolicy, gated_policy_dict, load_policy

HERE = os.path.dirname(os.path.abspath(__file__))
if HERE not in sys.path:
    sys.path.insert(0, HERE)
import ars  # noqa: E402  (training/ars.py: the checkpoint score)


@dataclass
class Args:
    nominal: str = "training/models/ars_mlp_ensemble"
    """the policy that acts while the position error is small (an exported policy or ensemble)"""
    rescue: str = "runs/ars_ood/ood_ensemble"
    """the policy that acts once it is large (``make ars-ood``'s ensemble by default)"""
    out: str = "runs/ars_gate/gated"
    """folder for policy.json (the chosen gated policy), scores.json and provenance.txt"""
    features: List[str] = field(default_factory=lambda: ["position_error", "position_error_peak"])
    """the gate features to try (``ddmr_env.policy.GATE_FEATURES``: the position error now, or its peak so far)"""
    thresholds: List[float] = field(default_factory=lambda: [0.3, 0.5, 0.6, 0.7, 0.8, 1.0])
    """the gate's thresholds to try [m]"""
    width_ratios: List[float] = field(default_factory=lambda: [0.5, 2.0])
    """the gate's widths to try, as multiples of the threshold"""
    eval_suite: str = "validation+validation_ood"
    """the suites that choose (``+`` joins them, as ``training/ars.py --eval-suite``)"""
    validation_entries: int = 0
    """score on each suite's first n entries only (0: all; smaller for smoke runs)"""


def gate_grid(args: Args) -> Dict[str, Any]:
    """Scores every (feature, threshold, width) and writes the best gated policy; returns scores.json's dict."""
    if not args.features or not args.thresholds or not args.width_ratios:
        raise SystemExit("--features, --thresholds and --width-ratios need at least one value each")
    unknown = [f for f in args.features if f not in GATE_FEATURES]
    if unknown:
        raise SystemExit(f"--features: unknown {unknown[0]!r}; allowed: {list(GATE_FEATURES)}")
    bad = [x for x in args.thresholds + args.width_ratios if not (math.isfinite(x) and x > 0)]
    if bad:
        raise SystemExit(f"--thresholds and --width-ratios must be finite and positive, got {bad[0]}")
    nominal, rescue = load_policy(args.nominal), load_policy(args.rescue)
    for name, p in (("--nominal", nominal), ("--rescue", rescue)):
        if isinstance(p, GatedPolicy):
            raise SystemExit(f"{name}: a gated policy cannot be a part of another")
    score_args = ars.parse_args(["--eval-suite", args.eval_suite, "--validation-entries", str(args.validation_entries)])
    kwargs = dict(nominal.env_kwargs)
    source = {"trainer": "training/gate.py", "nominal": args.nominal, "rescue": args.rescue}
    parts = {}
    for name, p in (("nominal", nominal), ("rescue", rescue)):
        parts[name] = ars.validation_score(p, score_args, kwargs)
    rows: List[Dict[str, Any]] = []
    best: Optional[Dict[str, Any]] = None
    for feature, threshold, ratio in itertools.product(args.features, args.thresholds, args.width_ratios):
        width = threshold * ratio
        data = gated_policy_dict(
            dict(nominal.data),
            dict(rescue.data),
            threshold,
            width,
            source,
            "the gate chosen by training/gate.py",
            feature=feature,
        )
        try:
            pol = GatedPolicy(data)
        except ValueError as e:
            raise SystemExit(f"gate.py: {e}") from None
        val = ars.validation_score(pol, score_args, kwargs)
        row = {"feature": feature, "threshold": threshold, "width": width, **val}
        rows.append(row)
        print(
            f"{feature}  threshold {threshold:g} m  width {width:g} m  {args.eval_suite} score {val['mean_score']:.4f}"
        )
        if best is None or val["mean_score"] < best["score"]["mean_score"]:
            best = {"data": data, "score": row}
    assert best is not None
    ars._write_policy(os.path.join(args.out, "policy.json"), best["data"])
    scores = {"suite": args.eval_suite, "chosen": best["score"], "candidates": rows, "parts": parts}
    write_text(os.path.join(args.out, "scores.json"), json.dumps(scores) + "\n")
    ch = best["score"]
    lines = [
        "command: python training/gate.py "
        + " ".join(
            [f"--nominal {args.nominal}", f"--rescue {args.rescue}", f"--out {args.out}"]
            + ["--features " + " ".join(args.features)]
            + ["--thresholds " + " ".join(f"{t:g}" for t in args.thresholds)]
            + ["--width-ratios " + " ".join(f"{r:g}" for r in args.width_ratios)]
            + [f"--eval-suite {args.eval_suite}", f"--validation-entries {args.validation_entries}"]
        ),
        f"chosen: {ch['feature']}, threshold {ch['threshold']:g} m, width {ch['width']:g} m: {args.eval_suite} score "
        f"{ch['mean_score']:.4f} (1.0: the tuned gains), {ch['diverged']} diverged",
        f"nominal alone {parts['nominal']['mean_score']:.4f}, rescue alone {parts['rescue']['mean_score']:.4f}",
        "candidates: "
        + ", ".join(f"{r['feature']} {r['threshold']:g}/{r['width']:g}: {r['mean_score']:.4f}" for r in rows),
    ]
    write_text(os.path.join(args.out, "provenance.txt"), "\n".join(lines) + "\n")
    print(f"wrote {os.path.join(args.out, 'policy.json')}: " + lines[1][len("chosen: ") :])
    return scores


def main(argv: Optional[Sequence[str]] = None) -> int:
    args = tyro.cli(Args, args=argv, description=__doc__.split("\n\n")[0])
    gate_grid(args)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
