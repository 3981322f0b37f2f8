"""Scenarios: everything about one episode's world (docs/env.md "Scenarios").

[`Scenario`][ddmr_env.scenario.Scenario] mirrors the Rust ``ddmr::Scenario`` struct field for field; the Rust
side validates it, so an unknown or out-of-range field raises ``ValueError`` naming it.
Scenarios cross to the core as dicts (converted in ``src/python/convert.rs``, which also
refuses NaN and inf with the field's path), never as JSON text.
"""

from __future__ import annotations

import copy
import json
import math
from dataclasses import dataclass, field
from typing import Any, Dict, Mapping, Optional, Union

from . import _core
from ._suggest import suggestion

#: Names accepted wherever a scenario is expected. ``random``, ``ood``, ``broad`` and
#: ``torque`` are samplers (a fresh draw every reset, from the reset's seed); the others
#: are fixed presets.
PRESETS = tuple(_core.PRESETS)
SAMPLERS = tuple(_core.SAMPLERS)

ScenarioLike = Union[str, "Scenario", Mapping[str, Any]]


def to_json(obj: Any, what: str) -> str:
    """``json.dumps`` that refuses NaN/inf with an error naming the field (JSON has no
    NaN, so the Rust side could only report a syntax error)."""

    def walk(o: Any, path: str) -> None:
        if isinstance(o, float) and not math.isfinite(o):
            raise ValueError(f"{path} = {o!r} must be finite")
        if isinstance(o, Mapping):
            for k, v in o.items():
                walk(v, f"{path}.{k}" if path else str(k))
        elif isinstance(o, (list, tuple)):
            for i, v in enumerate(o):
                walk(v, f"{path}[{i}]")
        elif not isinstance(o, (str, int, float, type(None))):
            raise ValueError(f"{path or 'value'} = {o!r} is not a number, string, bool, list or dict")

    walk(obj, what)
    try:
        return json.dumps(obj, allow_nan=False)
    except TypeError as e:
        raise ValueError(f"{what}: {e}") from None


@dataclass(frozen=True)
class Scenario:
    """One episode's world. Units: m, rad, s, kg, N m.

    Attributes:
        reference: trajectory, ``{"kind": "sinusoid" | "circle" | "figure_eight" |
            "lemniscate" | "rounded_square", ...its parameters}``.
        params: robot parameters by Table 1's names ``mc, mw, R, L, d, Ic, Im, Iw``.
        fault: ``{"kind": "kinematic_loe" | "torque_loe" | "bias" | "stuck", "k_R",
            "k_L", "onset", "bias_R", "bias_L", "stuck_wheel"}`` or ``None``.
        disturbance: ``{"amplitude": [a1, a2], "frequency": [w1, w2], "phase": [p1, p2]}``
            added to (u1, u2) [N m], or ``None``.
        sensor_noise: standard deviations ``{"position", "heading", "velocity",
            "angular_velocity"}`` of the measurement noise and its low-pass ``"filter":
            {"pose_hz", "velocity_hz"}`` (default 5 and 20 Hz; ``None``: raw samples), or
            ``None`` (exact sensors).
        torque_limit: per-wheel torque limit [N m] or ``None`` (unlimited).
        initial_state: ``{"x", "y", "theta", "v", "w"}`` (absolute).
    """

    reference: Mapping[str, Any]
    params: Mapping[str, float]
    fault: Optional[Mapping[str, Any]]
    disturbance: Optional[Mapping[str, Any]]
    sensor_noise: Optional[Mapping[str, float]]
    torque_limit: Optional[float]
    initial_state: Mapping[str, float] = field(default_factory=dict)

    def __post_init__(self) -> None:
        # Validate and fill defaults through the Rust struct (single source of truth).
        canon = _core.normalize_scenario(self._fields())
        for k, v in canon.items():
            object.__setattr__(self, k, v)

    def _fields(self) -> Dict[str, Any]:
        """The fields as they are (no copy), for the core to read."""
        return {k: getattr(self, k) for k in self.__dataclass_fields__}

    def _raw(self) -> Dict[str, Any]:
        return {
            "reference": copy.deepcopy(dict(self.reference)),
            "params": copy.deepcopy(dict(self.params)),
            "fault": None if self.fault is None else copy.deepcopy(dict(self.fault)),
            "disturbance": None if self.disturbance is None else copy.deepcopy(dict(self.disturbance)),
            "sensor_noise": None if self.sensor_noise is None else copy.deepcopy(dict(self.sensor_noise)),
            "torque_limit": self.torque_limit,
            "initial_state": copy.deepcopy(dict(self.initial_state)),
        }

    # --- conversions -----------------------------------------------------------------
    def to_dict(self) -> Dict[str, Any]:
        """A deep copy as plain JSON-able dicts."""
        return self._raw()

    def to_json(self) -> str:
        return to_json(self._raw(), "")

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> "Scenario":
        """A complete scenario from a dict (every top-level field required)."""
        unknown = set(d) - set(cls.__dataclass_fields__)
        if unknown:
            raise ValueError(
                f"unknown scenario field(s) {sorted(unknown)}; allowed: {sorted(cls.__dataclass_fields__)}"
            )
        return cls(**{k: d[k] for k in d})

    @classmethod
    def from_json(cls, s: str) -> "Scenario":
        return cls.from_dict(json.loads(s))

    @classmethod
    def from_core_json(cls, s: str) -> "Scenario":
        """A scenario from the JSON the core wrote (``Sim.scenario_json``)."""
        return cls.from_core_dict(json.loads(s))

    @classmethod
    def from_core_dict(cls, d: Mapping[str, Any]) -> "Scenario":
        """A scenario from a dict the core made (``Sim.scenario()``, ``_core.preset``):
        complete and validated already, so it is not sent back to Rust to be checked again."""
        obj = object.__new__(cls)
        for k in cls.__dataclass_fields__:
            object.__setattr__(obj, k, d[k])
        return obj

    @classmethod
    def preset(cls, name: str) -> "Scenario":
        """``"paper"`` (docs/model.md exactly), ``"nominal"`` (paper without the fault) or
        ``"paper_torque_loe"`` (the paper's 50 % LOE in the torques instead of the kinematics)."""
        if name not in PRESETS:
            raise ValueError(f"unknown scenario preset {name!r}; allowed: {list(PRESETS)}{suggestion(name, PRESETS)}")
        return cls.from_core_dict(_core.preset(name))

    @classmethod
    def sample(cls, kind: str, seed: int) -> "Scenario":
        """The scenario that ``reset(seed=...)`` draws from the ``random``/``ood`` sampler
        for the Rust-side seed ``seed``."""
        if kind not in SAMPLERS:
            raise ValueError(f"unknown sampler {kind!r}; allowed: {list(SAMPLERS)}{suggestion(kind, SAMPLERS)}")
        return cls.from_core_dict(_core.sample_scenario(kind, int(seed)))

    def replace(self, **overrides: Any) -> "Scenario":
        """A copy with fields overridden; nested dicts merge (``fault={"onset": 3}``)."""
        return self.with_overrides(overrides)

    def with_overrides(self, overrides: Mapping[str, Any]) -> "Scenario":
        return Scenario.from_core_dict(_core.override_scenario(self._fields(), dict(overrides)))


def resolve_scenario(spec: ScenarioLike) -> Union[str, Dict[str, Any]]:
    """What the Rust core takes: a preset or sampler name, or a complete scenario as a dict.

    A dict starts from the ``"paper"`` preset and overrides the fields it names.
    """
    if isinstance(spec, Scenario):
        return spec._fields()
    if isinstance(spec, str):
        if spec in SAMPLERS or spec in PRESETS:
            return spec
        raise ValueError(
            f"scenario={spec!r} is not a known name; allowed: {list(PRESETS + SAMPLERS)}, "
            f"a ddmr_env.Scenario, or a dict of Scenario fields{suggestion(spec, PRESETS + SAMPLERS)}"
        )
    if isinstance(spec, Mapping):
        return _core.override_scenario("paper", dict(spec))
    raise ValueError(f"scenario must be a name, a ddmr_env.Scenario or a dict, got {type(spec).__name__}")
