"""``DDMRFaultVectorEnv``: N environments stepped in one Rust call (Gymnasium VectorEnv)."""

from __future__ import annotations

from typing import Any, Dict, Optional, Sequence, Tuple, Union

import gymnasium as gym
import numpy as np
import numpy.typing as npt
from gymnasium import spaces
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from . import _core
from ._engine import BatchEngine
from ._suggest import check_kwargs, choice_error, keyword_names
from .env import ENV_KWARGS, OBS_CLIP, ActType, ObsType


class DDMRFaultVectorEnv(VectorEnv[ObsType, ActType, npt.NDArray[Any]]):
    """N independent ``DDMRFault-v0`` envs, all stepped in one call into the Rust core,
    in parallel across cores for N >= 4 (the GIL is released meanwhile).

    ``gymnasium.make_vec("DDMRFault-v0", num_envs=N, vectorization_mode="vector_entry_point",
    **env_kwargs)`` builds it; it accepts every ``DDMRFaultEnv`` kwarg (``render_mode`` only
    None or ``"rgb_array"``) plus:

    * ``autoreset_mode``: ``"next_step"`` (Gymnasium's default: the step after an episode
      ends returns the reset observation with reward 0) or ``"same_step"`` (the reset
      observation comes at once; the last one is ``info["final_obs"]``, its info
      ``info["final_info"]``).
    * ``max_episode_steps``: truncation, as the single env's TimeLimit; default (None)
      the whole episode, ``round(episode_seconds / control_period)`` steps. A shorter
      limit warns. ``gymnasium.make_vec`` passes the registered limit (400) unless
      given one, as ``gymnasium.make`` does.
    * ``render_mode``: None or ``"rgb_array"``: ``render()`` then returns a tuple of
      N frames, each env's as the single env draws it (Gymnasium's vector convention).
    * ``num_threads``: 0 = all cores; 1 = serial (for benchmarks).
    * ``full_info``: build the batched info dict every step (default True); False gives
      ``{}`` and the highest throughput.

    Seeding follows ``SyncVectorEnv``: ``reset(seed=s)`` seeds env i with ``s + i``, and
    each env's episodes then replay exactly those of a single env seeded the same way.
    """

    def __init__(
        self,
        num_envs: int = 1,
        autoreset_mode: str = "next_step",
        max_episode_steps: Optional[int] = None,
        num_threads: int = 0,
        full_info: bool = True,
        **env_kwargs: Any,
    ) -> None:
        # The core's modes (_core.AUTORESET_MODES) by Gymnasium's enum member.
        modes = {m: AutoresetMode[m.upper()] for m in _core.AUTORESET_MODES}
        # Also Gymnasium's enum and its string values ("NextStep", "SameStep").
        aliases = {
            AutoresetMode.NEXT_STEP: "next_step",
            AutoresetMode.SAME_STEP: "same_step",
            "NextStep": "next_step",
            "SameStep": "same_step",
        }
        if isinstance(autoreset_mode, (AutoresetMode, str)) and autoreset_mode in aliases:
            autoreset_mode = aliases[autoreset_mode]
        check_kwargs(type(self).__name__, env_kwargs, keyword_names(DDMRFaultVectorEnv.__init__) + ENV_KWARGS)
        if autoreset_mode not in modes:
            raise choice_error("autoreset_mode", autoreset_mode, list(modes))
        self._engine = BatchEngine(num_envs, autoreset_mode, max_episode_steps, num_threads, full_info, **env_kwargs)
        e = self._engine
        self.num_envs = e.n
        self.metadata = {
            "autoreset_mode": modes[autoreset_mode],
            "render_modes": ["rgb_array"],
            "render_fps": 1.0 / e.control_period,
        }
        self.render_mode = e.render_mode
        self.single_action_space = spaces.Box(-1.0, 1.0, (e.act_dim,), np.float32)
        self.single_observation_space = spaces.Box(-OBS_CLIP, OBS_CLIP, (e.obs_dim,), np.float32)
        self.action_space = batch_space(self.single_action_space, e.n)
        self.observation_space = batch_space(self.single_observation_space, e.n)
        self.observation_names = list(e.core.observation_names)

    def reset(
        self,
        *,
        seed: Union[None, int, Sequence[Optional[int]]] = None,
        options: Optional[Dict[str, Any]] = None,
    ) -> Tuple[ObsType, Dict[str, Any]]:
        if options:
            raise ValueError(
                f"DDMRFaultVectorEnv.reset takes no options (got {sorted(options)}); "
                "set the scenario with the constructor's scenario= kwarg"
            )
        e = self._engine
        e.reset(seed)
        info = e.info_dict(e.info) if e.full_info else {}
        return e.obs.copy(), info

    def step(
        self, actions: ActType
    ) -> Tuple[ObsType, npt.NDArray[Any], npt.NDArray[Any], npt.NDArray[Any], Dict[str, Any]]:
        e = self._engine
        done = e.step(actions)
        info: Dict[str, Any] = {}
        if e.full_info:
            info = e.info_dict(e.info)
        if self.metadata["autoreset_mode"] == AutoresetMode.SAME_STEP and len(done):
            final_obs = np.full(e.n, None, dtype=object)
            mask = np.zeros(e.n, bool)
            for i in done:
                final_obs[i] = e.final_obs[i].copy()
                mask[i] = True
            info["final_obs"] = final_obs
            info["_final_obs"] = mask
            if e.full_info:
                fin = e.info_dict(e.final_info, with_masks=False)
                for k in list(fin):
                    fin["_" + k] = mask
                info["final_info"] = fin
                info["_final_info"] = mask
        return e.obs.copy(), e.reward.copy(), e.terminated.copy(), e.truncated.copy(), info

    def render(self) -> Optional[Tuple[Any, ...]]:
        """A tuple of N (512, 512, 3) uint8 frames with ``render_mode="rgb_array"``, else
        None (with a warning), as Gymnasium's vector envs."""
        if self.render_mode is None:
            gym.logger.warn("render() called without a render_mode; pass render_mode='rgb_array'")
            return None
        return tuple(self._engine.frames())

    def metrics(self, i: int) -> Dict[str, Any]:
        """Per-episode metrics of env i's current episode."""
        return self._engine.core.metrics(int(i))

    def close_extras(self, **kwargs: Any) -> None:
        pass
