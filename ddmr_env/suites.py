"""Frozen evaluation suites (docs/env.md "Suites"), shipped as data in
``ddmr_env/suites/*.json`` so that a change to the sampler never changes a published
number. Each entry is ``{"name", "seed", "scenario"}``: ``seed`` is the env's
``reset(seed=...)`` (it fixes the NN tuner's weights and the sensor noise), ``scenario``
a complete [`Scenario`][ddmr_env.scenario.Scenario].

* ``paper``: the paper scenario (1 entry).
* ``test``: 100 draws of the ``random`` (training) sampler.
* ``validation``: 20 further draws of ``random``, disjoint from ``test`` (for
  ``EvalCallback`` during training).
* ``ood``: 100 draws of the harder ``ood`` sampler: k ∈ [0.1, 0.3], stuck and bias
  faults, reference parameters outside the training ranges, up to 3× disturbances.
* ``torque``: 100 draws of the ``torque`` sampler: ``random``'s distribution with a torque
  LOE (k ∈ [0.2, 0.9]) in every entry, the fault the velocity loops see.
* ``validation_ood``: 100 further draws of ``ood``, disjoint from ``ood``: model selection
  for a method trained on ``ood``'s own distribution (which then is no longer out of
  distribution for it).
* ``validation_ood_large``: 300 further draws of ``ood``, disjoint from both: a
  selection suite with √3 less sampling noise than ``validation_ood``'s.

``training/make_suites.py`` wrote them; rerunning it must reproduce the files.
"""

from __future__ import annotations

import json
import numbers
import os
from dataclasses import MISSING
from typing import Any, Dict, Iterable, List, Mapping, Optional, Tuple, Union

import gymnasium as gym

from ._suggest import suggestion
from .env import ActType, ObsType
from .scenario import Scenario

SUITE_DIR = os.path.join(os.path.dirname(__file__), "suites")
SUITES = ("paper", "test", "validation", "ood", "torque", "validation_ood", "validation_ood_large")

SuiteLike = Union[str, Iterable[Mapping[str, Any]]]


def load_suite(suite: SuiteLike) -> List[Dict[str, Any]]:
    """A suite by name, from a JSON file path, or as given (a list of entries).

    Every entry is checked here, so that a bad file fails before any episode runs: an
    error names the file, the entry (index and name) and the field. A suite with no
    entries is an error too.
    """
    where = "suite"
    if isinstance(suite, str):
        path = suite
        if suite in SUITES:
            path = os.path.join(SUITE_DIR, f"{suite}.json")
        elif not os.path.exists(suite):
            raise ValueError(
                f"unknown suite {suite!r}; allowed: {list(SUITES)} or a path to a suite JSON file"
                f"{suggestion(suite, SUITES)}"
            )
        where = f"suite file {path}"
        try:
            with open(path) as f:
                raw: Any = json.load(f)
        except json.JSONDecodeError as e:
            raise ValueError(f"{where}: not valid JSON: {e}") from None
        if not isinstance(raw, list):
            raise ValueError(f"{where}: must hold a JSON list of entries, not a {type(raw).__name__}")
        entries: List[Any] = raw
    else:
        entries = list(suite)
    if not entries:
        raise ValueError(f"{where} has no entries; a suite needs at least one")
    return [_entry(e, k, where) for k, e in enumerate(entries)]


#: The fields a suite entry's scenario must give (the dataclass's fields without a default).
_REQUIRED = tuple(
    n for n, f in Scenario.__dataclass_fields__.items() if f.default is MISSING and f.default_factory is MISSING
)


def _entry(e: Any, k: int, where: str) -> Dict[str, Any]:
    """Suite entry ``k`` as ``{"name", "seed", "scenario"}``, checked; errors name
    ``where`` (the file), the entry and the field."""
    if not isinstance(e, Mapping):
        raise ValueError(f"{where}: entry {k} must be a dict with 'scenario' (and optionally 'seed', 'name')")
    name = e.get("name", f"episode-{k:03d}")
    at = f"{where}: entry {k} ({name!r})"
    if not isinstance(name, str):
        raise ValueError(f"{at}: field 'name' must be a string, not {name!r}")
    if "scenario" not in e:
        raise ValueError(f"{at}: missing field 'scenario'")
    seed = e.get("seed", k)
    if isinstance(seed, bool) or not isinstance(seed, numbers.Integral) or seed < 0:
        raise ValueError(f"{at}: field 'seed' must be an integer >= 0 (the env's reset seed), not {seed!r}")
    sc = e["scenario"]
    if isinstance(sc, Scenario):
        sc = sc.to_dict()
    elif not isinstance(sc, Mapping):
        raise ValueError(f"{at}: field 'scenario' must be a dict of Scenario fields, not {type(sc).__name__}")
    else:
        missing = [f for f in _REQUIRED if f not in sc]
        if missing:
            raise ValueError(f"{at}: field 'scenario' lacks {', '.join(repr(f) for f in missing)}")
        try:
            Scenario.from_dict(sc)
        except (ValueError, TypeError) as err:
            raise ValueError(f"{at}: field 'scenario': {err}") from None
    return {"name": name, "seed": int(seed), "scenario": sc}


class SuiteEnv(gym.Wrapper[ObsType, ActType, ObsType, ActType]):
    """A ``DDMRFaultEnv`` whose successive resets walk through a suite (entry i uses its
    own scenario and seed), so that SB3's ``EvalCallback(SuiteEnv(...),
    n_eval_episodes=len(suite))`` evaluates exactly that suite every time."""

    def __init__(self, suite: SuiteLike = "validation", **env_kwargs: Any) -> None:
        from .env import DDMRFaultEnv

        self.entries = load_suite(suite)
        env_kwargs.setdefault("scenario", "paper")
        super().__init__(DDMRFaultEnv(**env_kwargs))
        self._next = 0

    def reset(
        self, *, seed: Optional[int] = None, options: Optional[Dict[str, Any]] = None
    ) -> Tuple[ObsType, Dict[str, Any]]:
        e = self.entries[self._next % len(self.entries)]
        self._next += 1
        opts = dict(options or {})
        opts["scenario"] = Scenario.from_dict(e["scenario"])
        return self.env.reset(seed=e["seed"], options=opts)


def fault_bins(fault: Optional[Mapping[str, Any]]) -> Dict[str, str]:
    """The groups an entry's fault (its scenario's ``"fault"``, or None) falls in, as the
    headroom table and the leaderboard split them: ``"fault kind"``, ``"fault size
    min(k)"`` (the loss-of-effectiveness faults' min(k_R, k_L) in three bins) and
    ``"onset"``."""
    k = None
    if fault is not None and fault["kind"] in ("kinematic_loe", "torque_loe"):
        k = float(min(fault["k_R"], fault["k_L"]))
    onset = None if fault is None else float(fault["onset"])
    return {
        "fault kind": "none" if fault is None else str(fault["kind"]),
        "fault size min(k)": (
            "n/a" if k is None else ("k < 0.3" if k < 0.3 else "0.3 ≤ k < 0.6" if k < 0.6 else "k ≥ 0.6")
        ),
        "onset": (
            "no fault"
            if onset is None
            else ("onset < 6 s" if onset < 6 else "6 ≤ onset < 10 s" if onset < 10 else "onset ≥ 10 s")
        ),
    }
