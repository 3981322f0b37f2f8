"""``DDMRVecEnv``: the native batch as a stable-baselines3 ``VecEnv``.

Importing this module needs stable-baselines3 (``pip install "ddmr-env[sb3]"``); without
it the import fails with that line.
"""

from __future__ import annotations

import warnings
from typing import Any, Dict, List, Optional, Sequence, Type

import gymnasium as gym
import numpy as np
import numpy.typing as npt
from gymnasium import spaces
from ._optional import missing

try:
    from stable_baselines3.common.vec_env.base_vec_env import VecEnv, VecEnvIndices, VecEnvStepReturn
except ImportError as e:
    raise missing("stable-baselines3", "sb3", "ddmr_env.sb3") from e

from ._engine import BatchEngine
from ._suggest import check_kwargs, keyword_names
from .env import ENV_KWARGS, OBS_CLIP


class DDMRVecEnv(VecEnv):
    """N ``DDMRFault-v0`` envs stepped in one Rust call, with SB3's semantics: finished
    envs reset inside ``step_wait``, the last observation is
    ``infos[i]["terminal_observation"]`` and ``infos[i]["TimeLimit.truncated"]`` marks a
    time-limit end. ``seed(s)`` seeds env i with ``s + i`` for the next ``reset()``.

    ``DDMRVecEnv(num_envs, **env_kwargs)`` takes every ``DDMRFaultEnv`` kwarg plus
    ``max_episode_steps`` (default None: the whole episode, ``round(episode_seconds /
    control_period)`` steps; a shorter limit warns), ``render_mode`` (None or
    ``"rgb_array"``: ``get_images()`` gives each env's frame and ``render()`` tiles them,
    so SB3's ``VecVideoRecorder`` records at ``metadata["render_fps"]`` = 1 /
    control_period), ``num_threads`` (1 = serial on the calling thread, the
    default: SB3 alternates env steps with policy inference, and at SB3's usual 4-16
    envs a sleeping thread pool's wake-up costs more than parallel stepping saves;
    0 = all cores, for large N) and ``full_info``
    (False: per-step infos are empty dicts except at episode ends; True: each info
    holds the single env's keys).
    """

    def __init__(
        self,
        num_envs: int = 1,
        max_episode_steps: Optional[int] = None,
        num_threads: int = 1,
        full_info: bool = False,
        **env_kwargs: Any,
    ) -> None:
        check_kwargs(type(self).__name__, env_kwargs, keyword_names(DDMRVecEnv.__init__) + ENV_KWARGS)
        self._engine = BatchEngine(num_envs, "same_step", max_episode_steps, num_threads, full_info, **env_kwargs)
        e = self._engine
        obs_space = spaces.Box(-OBS_CLIP, OBS_CLIP, (e.obs_dim,), np.float32)
        act_space = spaces.Box(-1.0, 1.0, (e.act_dim,), np.float32)
        # Set before VecEnv.__init__, which queries get_attr("render_mode").
        self.render_mode = e.render_mode
        self.observation_names = list(e.core.observation_names)
        self._kwargs = dict(env_kwargs, max_episode_steps=e.max_episode_steps, render_mode=e.render_mode)
        super().__init__(e.n, obs_space, act_space)
        # VecEnv.__init__ set render_modes from render_mode (SB3 shows rgb_array frames
        # in "human" through OpenCV); VecVideoRecorder reads the frame rate here.
        # (SB3 annotates metadata as dict[str, list[str]], yet reads render_fps from it.)
        self.metadata["render_fps"] = 1.0 / e.control_period  # type: ignore[assignment]
        self._actions: Optional[np.ndarray] = None
        self._pending_seed: Any = None

    # --- VecEnv API ------------------------------------------------------------------
    def reset(self) -> npt.NDArray[np.float32]:
        e = self._engine
        e.reset(self._pending_seed)
        self._pending_seed = None
        self.reset_infos = [{} for _ in range(e.n)]
        obs: npt.NDArray[np.float32] = e.obs.copy()
        return obs

    def step_async(self, actions: np.ndarray) -> None:
        self._actions = actions

    def step_wait(self) -> VecEnvStepReturn:
        e = self._engine
        if self._actions is None:
            raise ValueError("step_wait() before step_async(actions)")
        done_idx = e.step(self._actions)
        dones = e.terminated | e.truncated
        if e.full_info:
            infos: List[Dict[str, Any]] = e.row_infos(e.info)
        else:
            infos = [{} for _ in range(e.n)]
        for i in done_idx:
            i = int(i)
            if e.full_info:
                infos[i] = e.row_info(e.final_info, i)
            infos[i]["terminal_observation"] = e.final_obs[i].copy()
            infos[i]["TimeLimit.truncated"] = bool(e.truncated[i] and not e.terminated[i])
        return e.obs.copy(), e.reward.astype(np.float32), dones, infos

    def close(self) -> None:
        pass

    def seed(self, seed: Optional[int] = None) -> Sequence[Optional[int]]:
        self._pending_seed = seed
        if seed is None:
            return [None] * self.num_envs
        return [int(seed) + i for i in range(self.num_envs)]

    def get_attr(self, attr_name: str, indices: VecEnvIndices = None) -> List[Any]:
        idx = self._get_indices(indices)
        known = {
            "render_mode": self.render_mode,
            "observation_names": self.observation_names,
            "observation_space": self.observation_space,
            "action_space": self.action_space,
        }
        if attr_name == "metadata":
            return [self.metadata for _ in idx]
        if attr_name in known:
            return [known[attr_name] for _ in idx]
        if attr_name in self._kwargs:
            return [self._kwargs[attr_name] for _ in idx]
        raise AttributeError(f"DDMRVecEnv sub-envs have no attribute {attr_name!r}")

    def set_attr(self, attr_name: str, value: Any, indices: VecEnvIndices = None) -> None:
        raise AttributeError(f"DDMRVecEnv cannot set {attr_name!r} on its native sub-envs; build a new DDMRVecEnv")

    def env_method(
        self, method_name: str, *method_args: Any, indices: VecEnvIndices = None, **method_kwargs: Any
    ) -> List[Any]:
        idx = self._get_indices(indices)
        if method_name == "metrics":
            return [self._engine.core.metrics(int(i)) for i in idx]
        if method_name == "scenario_json":
            return [self._engine.core.scenario_json(int(i)) for i in idx]
        raise AttributeError(
            f"DDMRVecEnv sub-envs have no method {method_name!r}; available: 'metrics', 'scenario_json'"
        )

    def env_is_wrapped(
        self, wrapper_class: Type[gym.Wrapper[Any, Any, Any, Any]], indices: VecEnvIndices = None
    ) -> List[bool]:
        return [False for _ in self._get_indices(indices)]

    def get_images(self) -> Sequence[Optional[np.ndarray]]:
        """Each env's (512, 512, 3) uint8 frame with ``render_mode="rgb_array"``; else
        None per env (with a warning), as SB3's ``DummyVecEnv``."""
        if self.render_mode != "rgb_array":
            warnings.warn(
                f"the render_mode must be 'rgb_array' to get images, not {self.render_mode!r}; "
                "pass render_mode='rgb_array' to DDMRVecEnv"
            )
            return [None for _ in range(self.num_envs)]
        return self._engine.frames()
