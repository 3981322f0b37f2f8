"""``EnvConfig``: everything that configures the simulation besides the scenario, declared
once. Its fields are the Rust ``SimConfig``'s (``src/sim/config.rs``), their defaults read
from the core (``_core.default_config()``); the env, the vector envs, ``evaluate`` and the
planners take one, or its fields as keyword overrides, and check it at construction
(by the core's validator: a bad value raises ``ValueError`` naming the field).

    cfg = EnvConfig(inner_controller="smc", episode_seconds=10.0)
    env = DDMRFaultEnv(config=cfg, scenario="paper")          # the same as
    env = DDMRFaultEnv(inner_controller="smc", episode_seconds=10.0, scenario="paper")
    cfg.replace(obs_history=10)                               # a changed copy

What crosses into Rust is ``cfg.core``: a dict of the fields that differ from the core's
defaults (no JSON text). Python resolves only what the core does not know: ``gain_source``
``"tuned"`` / ``"nn_tuner_tuned"`` become ``"fixed"`` / ``"nn_tuner"`` with the shipped
tuned gains of ``inner_controller`` as ``fixed_gains`` ([`ddmr_env.baselines`][ddmr_env.baselines]).
"""

from __future__ import annotations

import dataclasses
import functools
from dataclasses import dataclass, field
from typing import Any, Dict, Mapping, Optional, Sequence, TypedDict, Union

import numpy as np

from . import _core
from ._suggest import check_kwargs, suggestion
from .baselines import resolve_gain_source

#: The Rust ``SimConfig``'s defaults (``ddmr::sim::SimConfig::default``): ``EnvConfig``'s
#: defaults are read from it, not typed a second time.
CORE_DEFAULTS: Dict[str, Any] = _core.default_config()


def _number(value: Any) -> Any:
    """A float for anything float() takes (numpy scalars, ints, numeric strings); anything
    else unchanged, for the core's validator to reject by name."""
    try:
        return float(value)
    except (TypeError, ValueError, OverflowError):
        return value


def _plain(value: Any) -> Any:
    """numpy scalars as Python scalars; anything else unchanged."""
    return value.item() if isinstance(value, np.generic) else value


def _tree(value: Any) -> Any:
    """Mappings as dicts, tuples and arrays as lists, numpy scalars as Python ones, nested:
    the plain values the core's converter reads."""
    if isinstance(value, Mapping):
        return {k: _tree(v) for k, v in value.items()}
    if isinstance(value, (list, tuple, np.ndarray)):
        return [_tree(v) for v in value]
    return _plain(value)


#: Fields of the core's SimConfig that ``EnvConfig`` does not declare (filled in by
#: ``_with_core_fields``: a new velocity loop's config section, say). Empty today.
UNDECLARED: list[str] = []


def _with_core_fields(cls: Any) -> Any:
    """``cls`` with its fields in the core's order and every SimConfig field it does not
    declare added as ``Optional[Mapping[str, Any]] = None`` (None: the core's default), so
    that a field added to the core (a new loop's config) is an env kwarg without a change
    here; a declared field the core does not have is an error at import."""
    declared = dict(cls.__dict__.get("__annotations__", {}))
    stray = [k for k in declared if k not in CORE_DEFAULTS and not k.startswith("_")]
    if stray:
        raise AssertionError(f"EnvConfig declares {stray}, which the core's SimConfig does not have")
    ordered: Dict[str, Any] = {}
    for k in CORE_DEFAULTS:
        if k not in declared:
            UNDECLARED.append(k)
            setattr(cls, k, None)
        ordered[k] = declared.get(k, "Optional[Mapping[str, Any]]")
    ordered.update({k: v for k, v in declared.items() if k.startswith("_")})
    cls.__annotations__ = ordered
    return cls


@dataclass(frozen=True)
@_with_core_fields
class EnvConfig:
    """The simulation's configuration (every field of the core's ``SimConfig``; docs/env.md
    "Arguments"). Frozen; ``replace`` gives a changed copy. Checked at construction."""

    action_mode: str = CORE_DEFAULTS["action_mode"]
    """``"gains"`` (the agent schedules K = K0 ⊙ 10^a) or ``"torques"``"""
    inner_controller: str = CORE_DEFAULTS["inner_controller"]
    """the velocity loop, one of ``_core.INNER_CONTROLLERS``"""
    gain_source: str = CORE_DEFAULTS["gain_source"]
    """who sets the gains: ``"agent"``, ``"fixed"``, ``"tuned"``, ``"nn_tuner"``, ``"nn_tuner_tuned"``"""
    physics_dt: float = CORE_DEFAULTS["physics_dt"]
    """RK4 step [s]; must divide control_period"""
    control_period: float = CORE_DEFAULTS["control_period"]
    """seconds per agent step"""
    episode_seconds: float = CORE_DEFAULTS["episode_seconds"]
    """episode horizon [s]"""
    k0: Sequence[float] = tuple(CORE_DEFAULTS["k0"])
    """the nominal gains K0 that gains-mode actions scale"""
    fixed_gains: Optional[Sequence[float]] = None
    """(Kx, Ky, Kθ) of ``"fixed"`` and the start of ``"nn_tuner"`` (default K0)"""
    asmc: Optional[Mapping[str, Any]] = None
    """ASMC parameters (eq. 65-76) replacing the core's (those left out at their defaults)"""
    pid: Optional[Mapping[str, Any]] = None
    """PID parameters (eq. 77), ``linear`` and ``angular``"""
    nn_tuner: Optional[Mapping[str, Any]] = None
    """the NN tuner's settings"""
    u2_gain: str = CORE_DEFAULTS["u2_gain"]
    """the u₂ gain of the dynamic model (docs/model.md)"""
    velocity_feedback: str = CORE_DEFAULTS["velocity_feedback"]
    """what the velocity loop feeds back: ``"dynamic"`` or ``"wheels"``"""
    max_torque: float = CORE_DEFAULTS["max_torque"]
    """torques-mode scale [N m]"""
    reward_weights: Optional[Mapping[str, float]] = None
    """w_theta, w_tau, tau_ref [N m], w_delta, w_rate (those left out at their defaults)"""
    reward_mode: str = CORE_DEFAULTS["reward_mode"]
    """``"shaped"`` or ``"score"`` (minus the score's increments)"""
    divergence_bound: float = CORE_DEFAULTS["divergence_bound"]
    """position error [m] that terminates an episode"""
    metric_period: float = CORE_DEFAULTS["metric_period"]
    """seconds between metric samples"""
    recovery_band: float = CORE_DEFAULTS["recovery_band"]
    """position error [m] that counts as recovered"""
    obs_history: int = CORE_DEFAULTS["obs_history"]
    """diagnostic frames appended to the observation"""
    observe_fault: bool = CORE_DEFAULTS["observe_fault"]
    """**privileged**: append the fault channel (k_R, k_L, active)"""
    _core_dict: Dict[str, Any] = field(default_factory=dict, init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        core_source, gains = resolve_gain_source(self.gain_source, self.inner_controller, self.fixed_gains)
        cfg: Dict[str, Any] = {}
        for f in fields():
            v = getattr(self, f)
            if f == "gain_source":
                v = core_source
            elif f == "fixed_gains":
                v = gains
            if v is None and EnvConfig.__dataclass_fields__[f].default is None:
                continue  # an optional field left out: the core's default
            if f == "reward_weights" and isinstance(v, Mapping):
                v = {k: _number(w) for k, w in v.items()}
            elif isinstance(v, (Mapping, list, tuple, np.ndarray)):
                v = _tree(v)
            elif isinstance(CORE_DEFAULTS.get(f), float):
                v = _number(v)
            else:
                v = _plain(v)
            # Only what differs from the core's defaults crosses (the core fills the rest
            # in), so an error quotes the fields the user set, not the whole config.
            if not _is_default(f, v):
                cfg[f] = v
        _core.normalize_config(cfg)  # the core's validator: raises ValueError by field
        object.__setattr__(self, "_core_dict", cfg)

    @property
    def core(self) -> Dict[str, Any]:
        """The dict that crosses into Rust: the fields that differ from the core's
        defaults, ``gain_source`` resolved (a copy)."""
        return dict(self._core_dict)

    def resolved(self) -> Dict[str, Any]:
        """The whole config as the core holds it (every field, defaults filled in): what
        ``Sim.config()`` returns."""
        out: Dict[str, Any] = _core.normalize_config(self._core_dict)
        return out

    @property
    def horizon(self) -> int:
        """Control steps of a whole episode (episode_seconds / control_period, as the
        core counts them)."""
        return int(_core.control_steps(self._core_dict))

    def replace(self, **overrides: Any) -> "EnvConfig":
        """A copy with ``overrides`` (field names, checked) changed."""
        check_kwargs("EnvConfig.replace", overrides, fields())
        return dataclasses.replace(self, **overrides)

    def overrides(self) -> Dict[str, Any]:
        """The fields set to something other than their defaults, by name, as given:
        the kwargs that rebuild this config (``EnvConfig(**cfg.overrides())``)."""
        base = EnvConfig.__dataclass_fields__
        out = {}
        for f in fields():
            v, d = getattr(self, f), base[f].default
            if _tree(v) != _tree(d):
                out[f] = v
        return out


class EnvConfigFields(TypedDict, total=False):
    """``EnvConfig``'s fields as keyword arguments, for type checkers: the type of
    ``DDMRFaultEnv(**overrides)`` (PEP 692), so that ``episode_seconds="20"`` is caught
    statically. A test keeps it equal to ``EnvConfig``'s declared fields, names and types
    (a field the core has and ``EnvConfig`` does not declare, ``UNDECLARED``, is a kwarg at
    run time but not in this type until declared)."""

    action_mode: str
    inner_controller: str
    gain_source: str
    physics_dt: float
    control_period: float
    episode_seconds: float
    k0: Sequence[float]
    fixed_gains: Optional[Sequence[float]]
    asmc: Optional[Mapping[str, Any]]
    pid: Optional[Mapping[str, Any]]
    nn_tuner: Optional[Mapping[str, Any]]
    u2_gain: str
    velocity_feedback: str
    max_torque: float
    reward_weights: Optional[Mapping[str, float]]
    reward_mode: str
    divergence_bound: float
    metric_period: float
    recovery_band: float
    obs_history: int
    observe_fault: bool


def _checked_init(init: Any) -> Any:
    """``init`` raising ``check_kwargs``'s ``TypeError`` (the name, the allowed ones, the
    one probably meant) for an unknown field, instead of Python's bare one."""

    @functools.wraps(init)
    def wrapper(self: EnvConfig, *args: Any, **kwargs: Any) -> None:
        check_kwargs("EnvConfig", kwargs, fields())
        init(self, *args, **kwargs)

    return wrapper


EnvConfig.__init__ = _checked_init(EnvConfig.__init__)  # type: ignore[method-assign]


def fields() -> list[str]:
    """``EnvConfig``'s field names, in the core's order (``SimConfig``'s)."""
    return [f.name for f in dataclasses.fields(EnvConfig) if f.init]


def _is_default(key: str, value: Any) -> bool:
    d = CORE_DEFAULTS.get(key, _NO_DEFAULT)
    return type(value) is type(d) and value == d


_NO_DEFAULT = object()


ConfigLike = Union[EnvConfig, Mapping[str, Any], None]


def make_config(
    config: ConfigLike = None, core_config: Optional[Mapping[str, Any]] = None, **overrides: Any
) -> EnvConfig:
    """One ``EnvConfig`` from a base (an ``EnvConfig``, a dict of its fields, or None for
    the core's defaults) and keyword overrides. ``core_config`` (the older spelling of
    the same fields as a dict) is merged into the overrides; a field given twice is an
    error. Unknown field names raise ``TypeError`` (``EnvConfig``'s own check)."""
    if core_config:
        if not isinstance(core_config, Mapping):
            raise ValueError(f"core_config must be a dict of EnvConfig fields, got {core_config!r}")
        cc = {("reward_weights" if k == "reward" else k): v for k, v in core_config.items()}
        for k in cc:
            if k not in fields():
                raise ValueError(
                    f"core_config has an unknown key {k!r}{suggestion(k, fields())}; its keys are EnvConfig's fields: {fields()}"
                )
        clash = sorted(set(cc) & set(overrides))
        if clash:
            raise ValueError(f"core_config repeats kwargs {clash}; pass each once")
        overrides = {**overrides, **cc}
    if config is None:
        return EnvConfig(**overrides)
    if isinstance(config, EnvConfig):
        return config.replace(**overrides) if overrides else config
    if isinstance(config, Mapping):
        clash = sorted(set(config) & set(overrides))
        if clash:
            raise ValueError(f"config and the kwargs both set {clash}; pass each once")
        return EnvConfig(**{**config, **overrides})
    raise TypeError(f"config must be an EnvConfig, a dict of its fields or None, got {type(config).__name__}")
