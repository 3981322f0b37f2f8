"""Run an exported policy in NumPy: no torch, no stable-baselines3.

``training/export_policy.py`` writes an SB3 PPO model with its ``VecNormalize``
statistics as one JSON file (format ``ddmr-mlp-policy/1``, docs/env.md "Exported
policies"); the shipped agent is ``training/models/ppo_gains/policy.json``::

    from ddmr_env.policy import load_policy
    pol = load_policy("training/models/ppo_gains/policy.json")
    env = ddmr_env.DDMRFaultEnv(scenario="paper", **pol.env_kwargs)
    action, _ = pol.predict(obs)                    # SB3's deterministic action
    ddmr_env.evaluate(pol, suite="test", **pol.env_kwargs)

The action is SB3's ``predict(obs, deterministic=True)``:
``clip(MLP(clip((obs − mean) / sqrt(var + ε), −c, c)), low, high)``, computed in
float64 from the float32 weights (within 1e-6 of SB3's float32 arithmetic; the Rust
example ``examples/policy.rs`` computes the same float64 values).

An ensemble (format ``ddmr-ensemble-policy/1``, ``training/ars.py --export-ensemble``)
holds several such policies, trained alike with different seeds, and acts with the mean
of their actions: ``load_policy`` returns an ``EnsemblePolicy`` for it, with the same
``action``, ``predict`` and ``env_kwargs``.

A gated policy (format ``ddmr-gated-policy/1``, ``training/gate.py`` and
``training/ars.py --nominal``) holds two such policies, a ``nominal`` one and a
``rescue`` one, and blends their actions by the size of the tracking error the robot
measures: ``a = (1 − g) a_nominal + g a_rescue`` with
``g = clip((‖(x_e, y_e)‖ − threshold) / width + 1/2, 0, 1)`` (`gate_weight`), so
the nominal policy acts alone while the position error stays below
``threshold − width/2`` and the rescue alone above ``threshold + width/2``. With the gate
feature ``position_error_peak`` the gate reads the largest position error of the episode
so far instead (a latch: once the rescue has taken over, it keeps the robot); that gate
keeps a state, SB3's recurrent convention: ``action, state = pol.predict(obs, state,
episode_start)``, which ``ddmr_env.evaluate`` follows. A latching gate can also give its
rescue a memory (``gate.memory``, `memory_advance`): the rescue then reads the
observation, the running mean of the observations since the gate opened and the number
of those steps.
"""

from __future__ import annotations

import json
import math
import os
from typing import Any, Dict, List, Mapping, Optional, Tuple, Union

import numpy as np
import numpy.typing as npt

FORMAT = "ddmr-mlp-policy/1"
ENSEMBLE_FORMAT = "ddmr-ensemble-policy/1"
GATED_FORMAT = "ddmr-gated-policy/1"
#: What a gate can read: ``position_error``, ‖(x_e, y_e)‖ [m] from the observation's
#: first two entries (the robot-frame tracking error, in both action modes), or
#: ``position_error_peak``, the largest ‖(x_e, y_e)‖ of the episode's observations so far
#: (the current one included; the policy then keeps it as its state).
GATE_FEATURES = ("position_error", "position_error_peak")
ACTIVATIONS = ("tanh", "relu", "identity")
#: A memory rescue's step count is read as count / MEMORY_COUNT_SCALE (control steps:
#: 100 = 5 s at the 0.05 s control period), its normalisation's ``var`` entry this squared.
MEMORY_COUNT_SCALE = 100.0

Array = npt.NDArray[np.float64]


def _array(data: Mapping[str, Any], key: str, where: str, ndim: int) -> Array:
    if key not in data:
        raise ValueError(f"{where}: missing {key!r}")
    a = np.asarray(data[key], dtype=np.float64)
    if a.ndim != ndim or not np.all(np.isfinite(a)):
        raise ValueError(f"{where}.{key}: expected a finite {ndim}-D array, got shape {a.shape}")
    return a


class _Deterministic:
    """SB3's ``predict`` and a callable on top of ``action`` (float64)."""

    def action(self, obs: npt.ArrayLike) -> Array:
        raise NotImplementedError

    def predict(
        self,
        observation: npt.ArrayLike,
        state: Any = None,
        episode_start: Any = None,
        deterministic: bool = True,
    ) -> Tuple[npt.NDArray[np.float32], Optional[Array]]:
        """SB3's ``predict`` signature, so ``ddmr_env.evaluate`` and SB3-style loops take
        it as a model: ``(action, state)``, the state None but for a stateful gated policy
        (``GatedPolicy``). Only the deterministic action exists here."""
        if not deterministic:
            raise ValueError("an exported policy is deterministic only (its Gaussian's std is not exported)")
        a, state = self._step(observation, state, episode_start)
        return a.astype(np.float32), state

    def _step(self, obs: npt.ArrayLike, state: Any, episode_start: Any) -> Tuple[Array, Optional[Array]]:
        """The action and the next state (None: memoryless)."""
        return self.action(obs), None

    def __call__(self, obs: npt.ArrayLike) -> npt.NDArray[np.float32]:
        return self.predict(obs)[0]


class MlpPolicy(_Deterministic):
    """A deterministic MLP policy with observation normalisation (see the module doc).

    Attributes:
        env_kwargs: the ``DDMRFaultEnv`` kwargs it was trained with (action mode,
            velocity loop, observation history, K0, ...): pass them to the env.
        source: provenance (the SB3 model, its sha256, the SB3 version).
        obs_dim, act_dim: input and output sizes.
    """

    def __init__(self, data: Mapping[str, Any]) -> None:
        if data.get("format") != FORMAT:
            raise ValueError(f"not an exported policy: format {data.get('format')!r}, expected {FORMAT!r}")
        #: The exported dict it was built from.
        self.data: Mapping[str, Any] = data
        obs = data.get("observation")
        if not isinstance(obs, Mapping):
            raise ValueError("missing 'observation'")
        self.obs_dim = int(obs["dim"])
        self._mean = _array(obs, "mean", "observation", 1)
        var = _array(obs, "var", "observation", 1)
        eps = float(obs.get("epsilon", 0.0))
        if self._mean.shape != (self.obs_dim,) or var.shape != (self.obs_dim,) or np.any(var + eps <= 0):
            raise ValueError(f"observation: mean and var must have {self.obs_dim} entries and var + epsilon > 0")
        self._scale = np.sqrt(var + eps)
        self._clip: Optional[float] = None if obs.get("clip") is None else float(obs["clip"])
        self._layers: List[Tuple[Array, Array, str]] = []
        width = self.obs_dim
        for k, layer in enumerate(data.get("layers") or []):
            w = _array(layer, "weight", f"layers[{k}]", 2)
            b = _array(layer, "bias", f"layers[{k}]", 1)
            act = layer.get("activation")
            if act not in ACTIVATIONS:
                raise ValueError(f"layers[{k}].activation = {act!r}; allowed: {list(ACTIVATIONS)}")
            if w.shape != (b.size, width):
                raise ValueError(f"layers[{k}]: weight shape {w.shape}, expected ({b.size}, {width})")
            self._layers.append((w, b, act))
            width = b.size
        if not self._layers:
            raise ValueError("the policy has no layers")
        action = data.get("action") or {}
        self.act_dim = int(action.get("dim", width))
        self._low = _array(action, "low", "action", 1)
        self._high = _array(action, "high", "action", 1)
        if width != self.act_dim or self._low.shape != (width,) or self._high.shape != (width,):
            raise ValueError(f"the last layer gives {width} outputs; action.dim/low/high say {self.act_dim}")
        self.env_kwargs: Dict[str, Any] = dict(data.get("env_kwargs") or {})
        self.source: Dict[str, Any] = dict(data.get("source") or {})

    def normalize(self, obs: npt.ArrayLike) -> Array:
        """The frozen VecNormalize: clip((obs − mean) / sqrt(var + ε), −clip, clip)."""
        x = (np.asarray(obs, dtype=np.float64) - self._mean) / self._scale
        return x if self._clip is None else np.clip(x, -self._clip, self._clip)

    def action(self, obs: npt.ArrayLike) -> Array:
        """The action for one observation (shape (obs_dim,)) or a batch (n, obs_dim)."""
        o = np.asarray(obs, dtype=np.float64)
        if o.shape[-1:] != (self.obs_dim,) or o.ndim not in (1, 2):
            raise ValueError(f"observation has shape {o.shape}; expected ({self.obs_dim},) or (n, {self.obs_dim})")
        if not np.all(np.isfinite(o)):
            raise ValueError("observation has NaN or inf entries")
        x = self.normalize(o)
        for w, b, act in self._layers:
            x = x @ w.T + b
            if act == "tanh":
                x = np.tanh(x)
            elif act == "relu":
                x = np.maximum(x, 0.0)
        return np.clip(x, self._low, self._high)


class EnsemblePolicy(_Deterministic):
    """The mean action of several exported policies (format ``ddmr-ensemble-policy/1``:
    ``members``, a list of ``ddmr-mlp-policy/1`` dicts with the same observation and
    action sizes and the same ``env_kwargs``). The mean of actions each inside the
    action box is inside it.

    Attributes:
        members: the ``MlpPolicy`` of each member.
        env_kwargs, source, obs_dim, act_dim: as ``MlpPolicy``'s (the members').
    """

    def __init__(self, data: Mapping[str, Any]) -> None:
        if data.get("format") != ENSEMBLE_FORMAT:
            raise ValueError(f"not an ensemble: format {data.get('format')!r}, expected {ENSEMBLE_FORMAT!r}")
        #: The exported dict it was built from.
        self.data: Mapping[str, Any] = data
        members = data.get("members")
        if not isinstance(members, list) or not members:
            raise ValueError("an ensemble needs a non-empty 'members' list")
        if data.get("combine", "mean") != "mean":
            raise ValueError(f"combine = {data.get('combine')!r}; allowed: ['mean']")
        self.members: List[MlpPolicy] = []
        for k, m in enumerate(members):
            if not isinstance(m, Mapping):
                raise ValueError(f"members[{k}]: expected an exported policy dict, got {type(m).__name__}")
            try:
                self.members.append(MlpPolicy(m))
            except ValueError as e:
                raise ValueError(f"members[{k}]: {e}") from None
        first = self.members[0]
        for k, m in enumerate(self.members[1:], 1):
            same_box = np.array_equal(m._low, first._low) and np.array_equal(m._high, first._high)
            if (m.obs_dim, m.act_dim) != (first.obs_dim, first.act_dim) or m.env_kwargs != first.env_kwargs:
                raise ValueError(
                    f"members[{k}]: observation/action sizes ({m.obs_dim}, {m.act_dim}) or env_kwargs differ "
                    f"from members[0]'s ({first.obs_dim}, {first.act_dim}): an ensemble's members must be "
                    "trained for the same env"
                )
            if not same_box:
                raise ValueError(f"members[{k}]: action low/high differ from members[0]'s")
        self.obs_dim, self.act_dim = first.obs_dim, first.act_dim
        self.env_kwargs: Dict[str, Any] = dict(first.env_kwargs)
        self.source: Dict[str, Any] = dict(data.get("source") or {})

    def action(self, obs: npt.ArrayLike) -> Array:
        """The mean of the members' actions (float64), for one observation or a batch."""
        total = self.members[0].action(obs)
        for m in self.members[1:]:
            total = total + m.action(obs)
        return total / len(self.members)


def position_error(obs: npt.ArrayLike) -> Array:
    """‖(x_e, y_e)‖ [m], the observation's first two entries, for one observation (a
    0-d array) or a batch (n,)."""
    o = np.asarray(obs, dtype=np.float64)
    return np.asarray(np.hypot(o[..., 0], o[..., 1]))


def gate_weight(obs: npt.ArrayLike, threshold: float, width: float, peak: Optional[npt.ArrayLike] = None) -> Array:
    """The rescue policy's weight g ∈ [0, 1] for one observation (a scalar) or a batch
    (n,): ``clip((e − threshold) / width + 1/2, 0, 1)``, e = ‖(x_e, y_e)‖ the position
    error in the observation's first two entries [m], or with ``peak`` (the largest error
    seen before, one per observation) e = max(‖(x_e, y_e)‖, peak)."""
    e = position_error(obs)
    if peak is not None:
        e = np.maximum(e, np.asarray(peak, dtype=np.float64))
    return np.asarray(np.clip((e - threshold) / width + 0.5, 0.0, 1.0))


def memory_advance(
    obs: npt.ArrayLike, state: Optional[npt.ArrayLike], threshold: float, width: float
) -> Tuple[Array, Array, Array]:
    """A latching gate with a memory rescue, one step: ``(g, x, next_state)`` for ``obs``
    (one observation (D,) or a batch (n, D)) after ``state`` (None: the episode starts at
    ``obs``; else ``(..., 2 + D)``: the peak position error before ``obs``, the count c of
    steps the gate has been open, the mean m of their observations).

    g is `gate_weight` with that peak. Where g > 0 the step counts: c ← c + 1 and
    m ← m + (obs − m) / c (the mean of the observations since the gate opened, ``obs``
    included); where g = 0, c = 0 and m = obs. The rescue reads x = (obs, m, c), 2 D + 1
    entries; the next state holds max(peak, ‖(x_e, y_e)‖), c and m."""
    o = np.asarray(obs, dtype=np.float64)
    e = position_error(o)
    d = o.shape[-1]
    if state is None:
        peak, count, mean = np.zeros_like(e), np.zeros_like(e), np.zeros_like(o)
    else:
        s = np.asarray(state, dtype=np.float64)
        if s.shape != e.shape + (2 + d,):
            raise ValueError(
                f"state: shape {s.shape}, expected {e.shape + (2 + d,)} (peak error, open steps and "
                "the mean observation since the gate opened, per observation)"
            )
        peak, count, mean = s[..., 0], s[..., 1], s[..., 2:]
    g = gate_weight(o, threshold, width, peak)
    opened = g > 0.0
    count = np.where(opened, count + 1.0, 0.0)
    mean = np.where(opened[..., None], mean + (o - mean) / np.maximum(count, 1.0)[..., None], o)
    x = np.concatenate([o, mean, count[..., None]], axis=-1)
    nxt = np.concatenate([np.maximum(peak, e)[..., None], count[..., None], mean], axis=-1)
    return g, x, nxt


def _gate_settings(gate: Any) -> Tuple[str, float, float]:
    if not isinstance(gate, Mapping):
        raise ValueError("a gated policy needs a 'gate' dict (feature, threshold, width)")
    if gate.get("feature") not in GATE_FEATURES:
        raise ValueError(f"gate.feature = {gate.get('feature')!r}; allowed: {list(GATE_FEATURES)}")
    try:
        threshold, width = float(gate["threshold"]), float(gate["width"])
    except (KeyError, TypeError, ValueError):
        raise ValueError("gate.threshold and gate.width must be numbers") from None
    if not (math.isfinite(threshold) and threshold >= 0.0):
        raise ValueError(f"gate.threshold = {threshold}: must be finite and >= 0 [m]")
    if not (math.isfinite(width) and width > 0.0):
        raise ValueError(f"gate.width = {width}: must be finite and > 0 [m]")
    return str(gate["feature"]), threshold, width


class GatedPolicy(_Deterministic):
    """A nominal and a rescue policy blended by the measured position error (format
    ``ddmr-gated-policy/1``: ``gate`` = {``feature``: one of `GATE_FEATURES`,
    ``threshold``, ``width``} in metres, ``nominal`` and ``rescue`` each an exported policy
    or ensemble dict, with the same observation and action sizes, action box and
    ``env_kwargs``). The blend of two actions inside the box is inside it.

    With ``feature = "position_error_peak"`` the policy is stateful (``stateful``): its
    state is the largest position error of the episode so far, one per observation of a
    batch; with ``gate.memory`` true as well (``memory``) the rescue reads 2 D + 1
    inputs (`memory_advance`: the observation, the mean observation since the gate
    opened, the count of those steps) and the state is (peak, count, mean), 2 + D per
    observation. ``predict(obs, state, episode_start)`` takes and returns it as SB3's recurrent
    policies do (``state=None`` or ``episode_start`` true: the episode starts at ``obs``);
    ``action(obs, state)`` reads it without updating it. Calling such a policy as
    ``policy(obs)`` raises: without its state it would forget the peak.

    Attributes:
        nominal, rescue: the two policies.
        feature, threshold, width: the gate's settings (`gate_weight`; [m]).
        stateful: the gate keeps the episode's peak error.
        memory: the rescue reads the memory of `memory_advance`.
        env_kwargs, source, obs_dim, act_dim: as ``MlpPolicy``'s.
    """

    def __init__(self, data: Mapping[str, Any]) -> None:
        if data.get("format") != GATED_FORMAT:
            raise ValueError(f"not a gated policy: format {data.get('format')!r}, expected {GATED_FORMAT!r}")
        #: The exported dict it was built from.
        self.data: Mapping[str, Any] = data
        self.feature, self.threshold, self.width = _gate_settings(data.get("gate"))
        self.stateful = self.feature == "position_error_peak"
        memory = data["gate"].get("memory", False)
        if not isinstance(memory, bool):
            raise ValueError(f"gate.memory = {memory!r}: must be true or false")
        self.memory = memory
        if self.memory and not self.stateful:
            raise ValueError("gate.memory needs gate.feature = 'position_error_peak' (the memory starts at the latch)")
        parts: List[Union[MlpPolicy, EnsemblePolicy]] = []
        for key in ("nominal", "rescue"):
            part = data.get(key)
            if not isinstance(part, Mapping):
                raise ValueError(f"a gated policy needs a {key!r} policy dict")
            try:
                parts.append(policy_from_dict(part, gated=False))  # type: ignore[arg-type]
            except ValueError as e:
                raise ValueError(f"{key}: {e}") from None
        self.nominal, self.rescue = parts
        n, r = self.nominal, self.rescue
        want = 2 * n.obs_dim + 1 if self.memory else n.obs_dim
        if (want, n.act_dim) != (r.obs_dim, r.act_dim) or n.env_kwargs != r.env_kwargs:
            raise ValueError(
                f"rescue: observation/action sizes ({r.obs_dim}, {r.act_dim}) or env_kwargs differ from "
                f"({want}, {n.act_dim}), the nominal policy's"
                + (" with the memory (2 D + 1 inputs)" if self.memory else "")
                + ": both must be trained for the same env"
            )
        if not (np.array_equal(_box(n)[0], _box(r)[0]) and np.array_equal(_box(n)[1], _box(r)[1])):
            raise ValueError("rescue: action low/high differ from the nominal policy's")
        self.obs_dim, self.act_dim = n.obs_dim, n.act_dim
        self.env_kwargs: Dict[str, Any] = dict(n.env_kwargs)
        self.source: Dict[str, Any] = dict(data.get("source") or {})

    def weight(self, obs: npt.ArrayLike, state: Optional[npt.ArrayLike] = None) -> Array:
        """The rescue policy's weight g for one observation or a batch (a stateful gate:
        with ``state`` the peak error before ``obs`` (with a memory, the whole state), None
        at an episode's start)."""
        if self.memory:
            return memory_advance(obs, state, self.threshold, self.width)[0]
        return gate_weight(obs, self.threshold, self.width, state if self.stateful else None)

    def action(self, obs: npt.ArrayLike, state: Optional[npt.ArrayLike] = None) -> Array:
        """(1 − g) a_nominal + g a_rescue (float64), for one observation or a batch."""
        if self.memory:
            g, x, _ = memory_advance(obs, state, self.threshold, self.width)
            a_res = self.rescue.action(x)
        else:
            g, a_res = self.weight(obs, state), self.rescue.action(obs)
        return np.asarray((1.0 - g[..., None]) * self.nominal.action(obs) + g[..., None] * a_res)

    def _step(self, obs: npt.ArrayLike, state: Any, episode_start: Any) -> Tuple[Array, Optional[Array]]:
        """``predict``'s ``(action, state)``: the state None for a memoryless gate and the
        peak position error so far (one per observation) for ``position_error_peak``, with
        a memory (peak, count, mean) per observation (`memory_advance`); ``episode_start``
        (bools, one per observation) restarts the peak, and the memory, where true."""
        if not self.stateful:
            return self.action(obs), None
        if self.memory:
            if state is not None and episode_start is not None:
                st = np.asarray(state, dtype=np.float64)
                start = np.asarray(episode_start, dtype=bool).reshape(st.shape[:-1] if st.ndim else ())
                state = np.where(start[..., None], 0.0, st)  # zeros: as at an episode's start
            g, x, nxt = memory_advance(obs, state, self.threshold, self.width)
            a = (1.0 - g[..., None]) * self.nominal.action(obs) + g[..., None] * self.rescue.action(x)
            return np.asarray(a), nxt
        e = position_error(obs)
        peak = np.zeros_like(e) if state is None else np.asarray(state, dtype=np.float64)
        if peak.shape != e.shape:
            raise ValueError(f"state: shape {peak.shape}, expected {e.shape} (one peak error per observation)")
        if episode_start is not None:
            start = np.asarray(episode_start, dtype=bool).reshape(e.shape)
            peak = np.where(start, 0.0, peak)
        return self.action(obs, peak), np.asarray(np.maximum(peak, e))

    def __call__(self, obs: npt.ArrayLike) -> npt.NDArray[np.float32]:
        if self.stateful:
            raise TypeError(
                "this gated policy keeps the episode's peak error: call predict(obs, state, episode_start), "
                "not policy(obs)"
            )
        return self.predict(obs)[0]


def gated_policy_dict(
    nominal: Mapping[str, Any],
    rescue: Mapping[str, Any],
    threshold: float,
    width: float,
    source: Mapping[str, Any],
    description: str,
    feature: str = "position_error",
    memory: bool = False,
) -> Dict[str, Any]:
    """A ``ddmr-gated-policy/1`` dict of two exported policy dicts (``GatedPolicy`` reads
    it): ``nominal`` and ``rescue`` blended by the position error (``feature``, one of
    `GATE_FEATURES`), the gate's ``threshold`` and ``width`` in metres, ``description``
    said after the formula; ``memory``: the rescue reads `memory_advance`'s 2 D + 1 inputs."""
    if feature not in GATE_FEATURES:
        raise ValueError(f"feature = {feature!r}; allowed: {list(GATE_FEATURES)}")
    e = "|(x_e, y_e)|" if feature == "position_error" else "max of |(x_e, y_e)| over the episode so far"
    if memory:
        description = (
            "the rescue reads (obs, the mean obs since the gate opened, the number of those steps); " + description
        )
    gate: Dict[str, Any] = {"feature": feature, "threshold": threshold, "width": width}
    if memory:
        gate["memory"] = True
    return {
        "format": GATED_FORMAT,
        "description": (
            f"(1 - g) nominal(obs) + g rescue(obs), g = clip((e - threshold) / width + 1/2, 0, 1), e = {e}; "
            + description
        ),
        "gate": gate,
        "source": dict(source),
        "nominal": dict(nominal),
        "rescue": dict(rescue),
    }


def _box(p: Union[MlpPolicy, EnsemblePolicy]) -> Tuple[Array, Array]:
    m = p.members[0] if isinstance(p, EnsemblePolicy) else p
    return m._low, m._high


AnyPolicy = Union[MlpPolicy, EnsemblePolicy, GatedPolicy]


def policy_from_dict(data: Mapping[str, Any], gated: bool = True) -> AnyPolicy:
    """An exported policy from its parsed JSON: ``MlpPolicy``, ``EnsemblePolicy`` or
    ``GatedPolicy`` by its ``format`` (``gated=False`` refuses a gated one: a gate's parts
    are plain policies or ensembles)."""
    fmt = data.get("format") if isinstance(data, Mapping) else None
    if fmt == ENSEMBLE_FORMAT:
        return EnsemblePolicy(data)
    if fmt == GATED_FORMAT:
        if not gated:
            raise ValueError("a gated policy cannot be a part of another gated policy")
        return GatedPolicy(data)
    if not isinstance(data, Mapping):
        raise ValueError(f"an exported policy is a JSON object, got {type(data).__name__}")
    return MlpPolicy(data)


def load_policy(path: Union[str, "os.PathLike[str]"]) -> AnyPolicy:
    """An exported policy from its JSON file, or from a directory holding ``policy.json``."""
    p = os.fspath(path)
    if os.path.isdir(p):
        p = os.path.join(p, "policy.json")
    if not os.path.exists(p):
        raise FileNotFoundError(f"no exported policy at {p} (training/export_policy.py writes one)")
    with open(p) as f:
        try:
            data = json.load(f)
        except json.JSONDecodeError as e:
            raise ValueError(f"{p}: not JSON ({e})") from None
    return policy_from_dict(data)
