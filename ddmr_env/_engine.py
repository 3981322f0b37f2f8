"""The Python side of the native batch: buffers allocated once, per-env seeding that
replays what N single envs would draw, and the batched info arrays built from Rust's
rows by the info schema (``_core.INFO_SCHEMA``, declared once in ``src/info.rs``).
Shared by [`ddmr_env.DDMRFaultVectorEnv`][ddmr_env.vector.DDMRFaultVectorEnv] and [`ddmr_env.sb3.DDMRVecEnv`][ddmr_env.sb3.DDMRVecEnv]."""

from __future__ import annotations

from typing import Any, Callable, Dict, List, Optional, Sequence, Tuple, Union

import numpy as np
import numpy.typing as npt
from gymnasium.utils import seeding

from . import _core
from ._suggest import choice_error
from .config import make_config
from .env import core_seed, warn_short_limit
from .render import BatchRenderer

from .scenario import ScenarioLike, resolve_scenario

#: render_mode values of the vector envs: no rendering, or one RGB frame per env.
RENDER_MODES = (None, "rgb_array")

_Column = Callable[[npt.NDArray[np.float64]], Any]


def _column(width: int, ty: str) -> _Column:
    """How a field's columns (an (N, width) slice of the rows) read as a batched array."""
    if ty == "float":
        return (lambda c: c[:, 0].copy()) if width == 1 else (lambda c: c.copy())
    if ty == "bool":
        return (lambda c: c[:, 0] > 0.5) if width == 1 else (lambda c: c > 0.5)
    if ty == "optional_float":
        return _optional_floats
    if ty == "fault_kind":
        return _fault_kinds
    raise AssertionError(f"unknown info type {ty!r} in _core.INFO_SCHEMA")


def _optional_floats(c: npt.NDArray[np.float64]) -> npt.NDArray[np.object_]:
    """An object array of floats, None where the row holds NaN."""
    out = c[:, 0].astype(object)
    out[np.isnan(c[:, 0])] = None
    return out


# The fault kinds by a "fault_kind" column's index; None (no fault) last, for NaN.
_KINDS = np.array(list(_core.FAULT_KINDS) + [None], dtype=object)


def _fault_kinds(c: npt.NDArray[np.float64]) -> npt.NDArray[np.object_]:
    """An object array of fault-kind names, None where the row holds NaN (no fault)."""
    idx = np.where(np.isnan(c[:, 0]), len(_KINDS) - 1, c[:, 0]).astype(np.intp)
    out: npt.NDArray[np.object_] = _KINDS[idx]
    return out


def _layout() -> List[Tuple[str, str, int, int, _Column]]:
    """(group, name, first column, width, reader) per field of ``_core.INFO_SCHEMA``;
    group "" for a top-level key."""
    out, col = [], 0
    for key, width, ty in _core.INFO_SCHEMA:
        group, _, name = key.rpartition(".")
        out.append((group, name, col, int(width), _column(int(width), ty)))
        col += int(width)
    assert col == _core.INFO_WIDTH, "INFO_SCHEMA's widths must add up to INFO_WIDTH"
    return out


_LAYOUT = _layout()


class BatchEngine:
    def __init__(
        self,
        num_envs: int,
        autoreset_mode: str,
        max_episode_steps: Optional[int],
        num_threads: int,
        full_info: bool,
        scenario: ScenarioLike = "random",
        **env_kwargs: Any,
    ) -> None:
        if not isinstance(num_envs, (int, np.integer)) or num_envs < 1:
            raise ValueError(f"num_envs={num_envs!r} must be an integer >= 1")
        if max_episode_steps is not None and (
            not isinstance(max_episode_steps, (int, np.integer)) or max_episode_steps < 1
        ):
            raise ValueError(f"max_episode_steps={max_episode_steps!r} must be an integer >= 1 or None")
        if not isinstance(num_threads, (int, np.integer)) or num_threads < 0:
            raise ValueError(f"num_threads={num_threads!r} must be an integer >= 0 (0: all cores)")
        render_mode = env_kwargs.pop("render_mode", None)
        if render_mode not in RENDER_MODES:
            raise choice_error("render_mode", render_mode, list(RENDER_MODES))
        self.render_mode: Optional[str] = render_mode
        #: The envs' configuration (``EnvConfig``: ``config=``, ``core_config=`` and the field kwargs).
        self.config = make_config(**env_kwargs)
        #: Control steps of a whole episode, episode_seconds / control_period.
        self.horizon_steps = self.config.horizon
        if max_episode_steps is None:
            max_episode_steps = self.horizon_steps
        elif max_episode_steps < self.horizon_steps:
            warn_short_limit(int(max_episode_steps), self.horizon_steps, "max_episode_steps")
        self.max_episode_steps = int(max_episode_steps)
        self.scenario_spec = resolve_scenario(scenario)
        self.core = _core.Batch(
            self.config.core,
            self.scenario_spec,
            int(num_envs),
            autoreset_mode,
            self.max_episode_steps,
            int(num_threads),
        )
        cfg = self.core.config()
        #: Seconds per control step (a video's frame period) and of a whole episode.
        self.control_period = float(cfg["control_period"])
        self.episode_seconds = float(cfg["episode_seconds"])
        n, d, a = int(num_envs), self.core.observation_dim, self.core.action_dim
        self.n, self.obs_dim, self.act_dim = n, d, a
        self.full_info = full_info
        w = _core.INFO_WIDTH
        self.obs = np.zeros((n, d), np.float32)
        self.final_obs = np.zeros((n, d), np.float32)
        self.reward = np.zeros(n, np.float64)
        self.terminated = np.zeros(n, bool)
        self.truncated = np.zeros(n, bool)
        self.reset_flags = np.zeros(n, bool)
        # The info rows are also what a frame is drawn from.
        rows = full_info or render_mode is not None
        self.info = np.zeros((n, w), np.float64) if rows else None
        self.final_info = np.zeros((n, w), np.float64) if rows else None
        self.renderer: Optional[BatchRenderer] = None
        self.next_seeds = np.zeros(n, np.uint64)
        self.rngs: List[Any] = [seeding.np_random(None)[0] for _ in range(n)]
        self._primed = False

    # --- seeding ---------------------------------------------------------------------
    def seed(self, seed: Union[None, int, Sequence[Optional[int]]]) -> List[Any]:
        if seed is None or isinstance(seed, (int, np.integer)):
            seeds = [None if seed is None else int(seed) + i for i in range(self.n)]
        else:
            seeds = list(seed)
            if len(seeds) != self.n:
                raise ValueError(f"got {len(seeds)} seeds for {self.n} envs")
        self.rngs = [seeding.np_random(s)[0] for s in seeds]
        return seeds

    def reset(self, seed: Union[None, int, Sequence[Optional[int]]] = None) -> None:
        if seed is not None:
            self.seed(seed)
            self._primed = False
        if self._primed:
            # Each env's next core seed was drawn ahead (for autoreset): a reset without
            # a seed uses it, as a single env's reset() would draw it now.
            core = self.next_seeds.copy()
        else:
            core = np.array([core_seed(r) for r in self.rngs], dtype=np.uint64)
        self.core.reset_all(core, self.obs, self.info)
        for i in range(self.n):
            self.next_seeds[i] = core_seed(self.rngs[i])
        self._primed = True
        if self.render_mode is not None:
            if self.renderer is None:
                self.renderer = BatchRenderer(self)
            self.renderer.start_all()

    def step(self, actions: npt.ArrayLike) -> npt.NDArray[np.intp]:
        a = np.asarray(actions, dtype=np.float64)
        if a.shape != (self.n, self.act_dim):
            if a.shape == (self.n,) and self.act_dim == 1:
                a = a.reshape(self.n, 1)
            else:
                raise ValueError(f"actions have shape {a.shape}; expected ({self.n}, {self.act_dim})")
        a = np.ascontiguousarray(a)
        self.core.step(
            a,
            self.next_seeds,
            self.obs,
            self.reward,
            self.terminated,
            self.truncated,
            self.reset_flags,
            self.final_obs,
            self.info,
            self.final_info,
        )
        done = np.flatnonzero(self.reset_flags)
        for i in done:
            self.next_seeds[i] = core_seed(self.rngs[i])
        if self.renderer is not None:
            self.renderer.after_step(self.reset_flags)
        return done

    def frames(self) -> List[npt.NDArray[np.uint8]]:
        """One RGB frame per env (``render_mode="rgb_array"``), as the single env draws it."""
        if self.render_mode is None:
            raise ValueError("this vector env was built without render_mode; pass render_mode='rgb_array'")
        if self.renderer is None:
            self.renderer = BatchRenderer(self)
        return self.renderer.frames()

    # --- info ------------------------------------------------------------------------
    @staticmethod
    def info_dict(rows: Optional[npt.NDArray[np.float64]], with_masks: bool = True) -> Dict[str, Any]:
        """The single env's info keys as batched arrays (Gymnasium vector style), from
        info rows by ``_core.INFO_SCHEMA``; with ``with_masks``, a ``_key`` mask beside
        every top-level key."""
        assert rows is not None, "the info rows are kept only with full_info or a render_mode"
        out: Dict[str, Any] = {}
        for group, name, col, width, read in _LAYOUT:
            target = out.setdefault(group, {}) if group else out
            target[name] = read(rows[:, col : col + width])
        if with_masks:
            ones = np.ones(rows.shape[0], bool)
            for k in list(out):
                out["_" + k] = ones
        return out

    @staticmethod
    def row_infos(rows: Optional[npt.NDArray[np.float64]]) -> List[Dict[str, Any]]:
        """Each env's info as the single env gives it (tuples and nested dicts)."""
        assert rows is not None, "the info rows are kept only with full_info or a render_mode"
        infos: List[Dict[str, Any]] = _core.info_dicts(rows)
        return infos

    @staticmethod
    def row_info(rows: Optional[npt.NDArray[np.float64]], i: int) -> Dict[str, Any]:
        """Env i's info as the single env gives it."""
        assert rows is not None, "the info rows are kept only with full_info or a render_mode"
        info: Dict[str, Any] = _core.info_dict(rows[i])
        return info

    # --- pickling --------------------------------------------------------------------
    def __getstate__(self) -> Dict[str, Any]:
        d = self.__dict__.copy()
        d["core"] = self.core.get_state()
        d["renderer"] = None  # rebuilt at the next reset; a restored batch draws from then on
        return d

    def __setstate__(self, d: Dict[str, Any]) -> None:
        state = d.pop("core")
        self.__dict__.update(d)
        self.core = _core.Batch.from_state(state)
