"""The classical baselines by name, and the shipped tuned gains.

``gain_source`` names (docs/env.md "Baselines"):

* ``"fixed"``: constant gains, the paper's K0 = (2, 150, 5) or ``fixed_gains``;
* ``"nn_tuner"``: the paper's NN tuner (eq. 47-63) started from K0 (or ``fixed_gains``);
* ``"tuned"``: constant gains tuned for the chosen ``inner_controller`` by
  ``training/tune_baselines.py`` (shipped in ``tuned_gains.json`` beside this file);
* ``"nn_tuner_tuned"``: the NN tuner started from those tuned gains.

The last two resolve to the first two with ``fixed_gains`` set, so every baseline runs
on exactly the same env as an agent.
"""

from __future__ import annotations

import json
import os
from functools import lru_cache
from typing import Any, Dict, Optional, Sequence, Tuple

from .. import _core
from .._suggest import choice_error

#: The baselines Python adds, by the core gain source each resolves to (with the shipped
#: tuned gains as ``fixed_gains``).
TUNED_SOURCES = {"tuned": "fixed", "nn_tuner_tuned": "nn_tuner"}

#: Baseline names accepted by ``gain_source`` and ``ddmr_env.evaluate``: the core's
#: (``_core.GAIN_SOURCES`` but ``"agent"``) and Python's tuned ones.
BASELINES = tuple(g for g in _core.GAIN_SOURCES if g != "agent") + tuple(TUNED_SOURCES)

TUNED_GAINS_PATH = os.path.join(os.path.dirname(__file__), "tuned_gains.json")


@lru_cache(maxsize=None)
def load_tuned(path: str = TUNED_GAINS_PATH) -> Dict[str, Any]:
    """The tuned-gains file: ``{"version", "score_version", "provenance", "controllers":
    {name: {"gains": [Kx, Ky, Ktheta], "validation_score": ..., ...}}}``."""
    if not os.path.exists(path):
        raise ValueError(f"no tuned gains at {path}: run `python training/tune_baselines.py` to make them")
    with open(path) as f:
        data: Dict[str, Any] = json.load(f)
    return data


def tuned_gains(inner_controller: str, path: str = TUNED_GAINS_PATH) -> Tuple[float, float, float]:
    """The shipped tuned constant gains (Kx, Ky, Kθ) of ``inner_controller``."""
    ctrls = load_tuned(path)["controllers"]
    if not isinstance(inner_controller, str) or inner_controller not in ctrls:
        raise ValueError(f"no tuned gains for inner_controller={inner_controller!r} in {path}; it has {sorted(ctrls)}")
    k = ctrls[inner_controller]["gains"]
    return (float(k[0]), float(k[1]), float(k[2]))


def resolve_gain_source(
    gain_source: str, inner_controller: str, fixed_gains: Optional[Sequence[float]]
) -> Tuple[str, Optional[Tuple[float, float, float]]]:
    """``(core gain_source, fixed_gains)`` for a public ``gain_source`` name. The names
    come from the core (``_core.GAIN_SOURCES``) and ``TUNED_SOURCES``; the values of
    ``fixed_gains`` (positive, finite) and which core source takes them are the Rust
    validator's to check."""
    allowed = tuple(_core.GAIN_SOURCES) + tuple(TUNED_SOURCES)
    if gain_source not in allowed:
        raise choice_error("gain_source", gain_source, list(allowed))
    if fixed_gains is not None:
        if gain_source in TUNED_SOURCES:
            raise ValueError(
                f"fixed_gains is used only with gain_source 'fixed' (the gains) or 'nn_tuner' (its start); "
                f"got gain_source={gain_source!r}, which brings its own tuned gains"
            )
        if isinstance(fixed_gains, (str, bytes)):
            raise ValueError(f"fixed_gains={fixed_gains!r} must be three numbers (Kx, Ky, Ktheta), not a string")
        try:
            g = tuple(float(k) for k in fixed_gains)
        except (TypeError, ValueError):
            raise ValueError(f"fixed_gains={fixed_gains!r} must be three numbers (Kx, Ky, Ktheta)") from None
        if len(g) != 3:
            raise ValueError(f"fixed_gains={fixed_gains!r} must be three numbers (Kx, Ky, Ktheta), got {len(g)}")
        return gain_source, g  # positivity and finiteness: the Rust validator
    if gain_source in TUNED_SOURCES:
        return TUNED_SOURCES[gain_source], tuned_gains(inner_controller)
    return gain_source, None
