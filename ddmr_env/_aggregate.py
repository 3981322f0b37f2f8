"""The aggregate of a suite's episodes (``ddmr_env.evaluation.aggregate``), apart from
``evaluation`` so that ``evaluate`` and the planners (``ddmr_env.planners``, which
``evaluate`` calls) share it without importing each other."""

from __future__ import annotations

import math
from typing import Any, Dict, List

import numpy as np

from . import _core
from .stats import mean_ci

#: Metrics aggregated over a suite, and whether larger is worse (for the worst case):
#: every number the core's episode metrics declare (``_core.METRICS``, from
#: ``EpisodeMetrics::entries`` in ``src/metrics.rs``) but the duration; larger is worse
#: for all but the return. ``diverged`` is counted apart.
METRICS: Dict[str, bool] = {k: k != "return" for k in _core.METRICS if k not in ("diverged", "duration")}


def aggregate(episodes: List[Dict[str, Any]], confidence: float = 0.95, seed: int = 0) -> Dict[str, Any]:
    """Per metric over the episodes where it is defined (post-fault metrics need a
    fault): ``mean``, the bootstrap (BCa) ``confidence`` interval ``lo``, ``hi`` of the
    mean (``ddmr_env.stats.mean_ci``), ``ci95`` = (hi − lo) / 2, ``worst`` and ``n``;
    plus ``diverged`` = {count, n}."""
    agg: Dict[str, Any] = {}
    for key, larger_is_worse in METRICS.items():
        vals = np.array([e[key] for e in episodes if e.get(key) is not None and not math.isnan(e[key])], float)
        n = len(vals)
        if n == 0:
            agg[key] = {
                "mean": float("nan"),
                "lo": float("nan"),
                "hi": float("nan"),
                "ci95": float("nan"),
                "worst": float("nan"),
                "n": 0,
            }
            continue
        ci = mean_ci(vals, confidence=confidence, seed=seed)
        worst = float(vals.max() if larger_is_worse else vals.min())
        half = (ci["hi"] - ci["lo"]) / 2 if n > 1 else float("nan")
        agg[key] = {
            "mean": float(ci["mean"]),
            "lo": float(ci["lo"]),
            "hi": float(ci["hi"]),
            "ci95": float(half),
            "worst": worst,
            "n": n,
        }
    agg["diverged"] = {"count": int(sum(bool(e["diverged"]) for e in episodes)), "n": len(episodes)}
    return agg
