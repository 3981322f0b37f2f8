"""The Gymnasium environment ``DDMRFault-v0`` over the Rust core."""

from __future__ import annotations

import dataclasses
import inspect
import sys
from types import FrameType
from typing import TYPE_CHECKING, Any, Dict, List, Mapping, Optional, Tuple

import gymnasium as gym
import numpy as np
import numpy.typing as npt
from gymnasium import spaces

from . import _core
from ._suggest import check_kwargs, choice_error, keyword_names, suggestion
from .config import ConfigLike, EnvConfig, EnvConfigFields, make_config
from .scenario import ScenarioLike, resolve_scenario

if TYPE_CHECKING:
    from typing_extensions import Unpack

    from .render import Renderer
    from .scenario import Scenario

#: Observation and action arrays: float32 vectors (``gym.Env[ObsType, ActType]``).
ObsType = npt.NDArray[np.float32]
ActType = npt.NDArray[np.float32]

#: Observations are clipped into [-OBS_CLIP, OBS_CLIP] (Rust ``sim::OBS_CLIP``).
OBS_CLIP: float = float(_core.OBS_CLIP)


def core_seed(rng: np.random.Generator) -> int:
    """The core's u64 seed for one episode: one draw from the env's ``np_random``
    (Gymnasium's seeding: ``super().reset(seed=seed)``, then this). The single env, every
    slot of the vector envs and the tests use this one rule, so that N single envs and a
    batch of N replay the same episodes."""
    return int(rng.integers(0, 2**63 - 1, dtype=np.int64))


def episode_steps(**env_kwargs: Any) -> int:
    """Control steps of a whole episode of ``DDMRFaultEnv(**env_kwargs)`` (episode_seconds
    / control_period, as the core counts them): the ``max_episode_steps`` that lets
    ``gymnasium.make`` run whole episodes. ``scenario`` and ``render_mode`` are ignored."""
    kw = {k: v for k, v in env_kwargs.items() if k not in ("scenario", "render_mode")}
    return make_config(**kw).horizon


def _time_limit_around(env: "gym.Env[Any, Any]") -> Optional[int]:
    """``max_episode_steps`` of the ``TimeLimit`` wrapping ``env``, if the reset being run
    came through one; else None.

    ``gymnasium.make`` leaves the unwrapped env's ``spec.max_episode_steps`` at None and
    puts the limit (the registered one or the ``max_episode_steps`` it was given) only
    in the ``TimeLimit`` it wraps around the env, which the env cannot see. But every
    wrapper's ``reset`` calls the inner one's, so the ``TimeLimit`` is on the call stack
    of the env's ``reset``: a few frames up, at most one per wrapper."""
    from gymnasium.wrappers import TimeLimit

    frame: Optional[FrameType] = sys._getframe(2)  # the caller of DDMRFaultEnv.reset
    for _ in range(_WRAPPER_FRAMES):
        if frame is None:
            break
        obj = frame.f_locals.get("self")
        if isinstance(obj, TimeLimit) and obj.unwrapped is env:
            limit = getattr(obj, "_max_episode_steps", None)
            if limit is None and obj.spec is not None:
                limit = obj.spec.max_episode_steps
            return None if limit is None else int(limit)
        frame = frame.f_back
    return None


#: How far up the stack of a reset ``_time_limit_around`` looks (wrappers stack a
#: frame or two each: Gymnasium's own make adds four).
_WRAPPER_FRAMES = 48


def warn_short_limit(limit: int, steps: int, where: str) -> None:
    """The one warning for a step limit that cuts episodes short of the horizon."""
    gym.logger.warn(
        f"episode_seconds / control_period = {steps} control steps, but the {where} is {limit}: "
        f"episodes end after {limit} steps; pass max_episode_steps={steps} for full episodes"
    )


def build_config(**env_kwargs: Any) -> str:
    """The env kwargs (``EnvConfig``'s fields, ``config=``, ``core_config=``) as the core's
    canonical ``SimConfig`` JSON: for files and the Rust examples (the Python side passes
    ``EnvConfig.core``, a dict). Validated by the core, as ``EnvConfig`` is."""
    return str(_core.normalize_config_json(make_config(**env_kwargs).core))


class DDMRFaultEnv(gym.Env[ObsType, ActType]):
    r"""Fault-tolerant trajectory tracking of a differential-drive mobile robot.

    ## Description

    The robot of "Adaptive sliding mode based fault tolerant control of wheeled mobile
    robots" (Table 1) tracks a reference path while an actuator fault strikes and
    disturbances act on its control signals. Underneath the agent runs the paper's
    stack: the kinematic backstepping controller (eq. 45-46) feeding a velocity loop
    (ASMC eq. 65-76, SMC, or PID eq. 77) that drives the dynamic model (eq. 44), all
    integrated by RK4 at ``physics_dt`` in the Rust core (``ddmr``). The exact model is
    ``docs/model.md``; the API contract is ``docs/env.md``.

    In ``gains`` mode the agent schedules the kinematic gains K = (Kx, Ky, Kθ) every
    ``control_period`` — the job of the paper's NN tuner, which is available as the
    baseline through ``gain_source="nn_tuner"``; the strongest classical baseline is
    ``gain_source="tuned"`` (constant gains tuned per inner controller,
    ``ddmr_env/baselines/tuned_gains.json``). In ``torques`` mode the agent drives the
    wheels directly.

    ## Action Space

    ``action_mode="gains"``: ``Box(-1, 1, (3,), float32)``; K = K0 ⊙ 10^a with
    K0 = (2, 150, 5), so K ∈ [K0/10, 10 K0] and a = 0 is the paper's nominal gains.

    ``action_mode="torques"``: ``Box(-1, 1, (2,), float32)``; (τ_R, τ_L) = a · max_torque
    [N m] (the scenario's torque limit still applies).

    Finite actions outside the box are clipped. NaN/inf or a wrong shape raise
    ``ValueError``. With ``gain_source`` ``"fixed"``, ``"tuned"``, ``"nn_tuner"`` or
    ``"nn_tuner_tuned"`` the action is validated and ignored (the baselines run on exactly
    the same env).

    ## Observation Space

    ``Box(-10, 10, (20,) or (19,), float32)``; names in ``observation_names``. All from
    measured signals (noisy, through the scenario's low-pass filter); the fault's ground
    truth is never observed.

    | idx | name | meaning | unit / scale |
    |-----|------|---------|--------------|
    | 0-1 | x_e, y_e | tracking error in the robot frame (eq. 45) | m |
    | 2-3 | sin_theta_e, cos_theta_e | heading error | - |
    | 4-5 | v, w | measured velocities | m/s, rad/s ÷ 2 |
    | 6-7 | v_r, w_r | reference feed-forward | m/s, rad/s ÷ 2 |
    | 8-9 | e_v, e_w | velocity errors v_c − v, w_c − w (eq. 64) | m/s, rad/s ÷ 2 |
    | 10-12 | gain_x, gain_y, gain_theta | current gains as log10(K/K0) (gains mode) | - |
    | 10-11 | tau_cmd_R, tau_cmd_L | last commanded torques after the limit, before any fault, ÷ max_torque (torques mode) | - |
    | next 6 | preview_{x,y}_{0.25,0.5,1}s | reference 0.25/0.5/1 s ahead, robot frame | m ÷ 2 |
    | last | time_fraction | t / episode_seconds | - |

    ``obs_history=H`` appends H diagnostic frames, the current control step's and the
    H − 1 before it, newest first, each of 9 measured values: x_e, y_e, sin θ_e, e_v,
    e_w/2, the mean commanded (limited, pre-fault) torques ÷ max_torque, and the
    odometry residuals Δs/T − v̄ [m/s] and (Δθ/T − w̄)/2 [rad/s]: how far the measured
    pose moved over the period against what the measured velocities say
    (``src/diagnostics.rs``). ``observe_fault=True`` appends the **privileged** fault
    channel (k_R, k_L, active; stuck wheel = 0, bias = 1): for teacher-student or
    asymmetric actor-critic work, never for a fair comparison.

    Values are clipped into [-10, 10].

    ## Rewards

    Per control step, the first bracket averaged over its physics steps:

    $$
    \begin{array}{rl}
    r = & -\left[(x_r - x)^2 + (y_r - y)^2 + w_\theta (1 - \cos\theta_e)
          + w_\tau \frac{\tau_R^2 + \tau_L^2}{2\, \tau_{ref}^2}\right] \\
        & - w_\delta \lVert a_t - a_{t-1} \rVert^2
          - w_{rate} \frac{\sum (|\Delta\tau_R| + |\Delta\tau_L|)}{\tau_{ref} \cdot \text{control_period}}
    \end{array}
    $$

    with w_theta = 0.1, w_tau = 0.01, tau_ref = 10 N m, w_delta = 0.01, w_rate = 1e-4
    (``reward_weights``); the last sum runs over the period's physics steps (the torque
    rate: what the ``chattering`` metric measures). The smoothness term is 0 when the
    action is ignored. ``info["reward_terms"]`` (position, heading, torque, smoothness,
    torque_rate, divergence) sums to the reward exactly. Episodes are ranked by the
    ``score`` metric (a cost, docs/model.md "Metrics"), not by the return.
    On divergence the remaining steps are charged at (divergence_bound² + 2 w_theta)
    each, so diverging never pays.

    ``reward_mode="score"`` replaces this shaped reward by minus the step's increment of
    the episode score's terms (position RMSE / 0.1 m over the samples so far, chattering
    and effort so far over ``episode_seconds``, + 10 on divergence; at the episode's last
    step the episode's own score): the undiscounted return is then −score + S0, S0 =
    the reset state's position error / 0.1 m. ``info["reward_terms"]`` holds the
    increments as position, torque_rate (chattering), torque (effort) and divergence,
    heading and smoothness 0.

    ## Starting State

    From the scenario: the paper starts at rest at the origin; ``random`` starts up to
    0.5 m and ±π/4 off the reference's start pose. ``reset(options={"initial_state":
    {...}})`` overrides any of x, y, theta, v, w.

    ## Episode End

    Terminated (``info["diverged"] = True``) when the position error exceeds
    ``divergence_bound`` [m] or the state turns non-finite (the observation stays
    finite). Truncated at ``episode_seconds`` (the registered TimeLimit is 400 steps:
    for longer episodes pass ``max_episode_steps`` to ``gymnasium.make``; the env warns
    at its first reset when a TimeLimit around it is shorter than the episode).

    ## Arguments

    All keywords. ``scenario`` ("random" | "ood" | "broad" | "torque" | "paper" |
    "nominal" | [`ddmr_env.Scenario`][ddmr_env.scenario.Scenario] | dict of fields over
    "paper"), ``render_mode`` (None | "rgb_array" | "human"), ``config`` (an
    [`EnvConfig`][ddmr_env.config.EnvConfig] or a dict of its fields) and, as overrides of
    ``config``, every ``EnvConfig`` field: ``action_mode`` ("gains" | "torques"),
    ``inner_controller`` ("asmc" | "smc" | "pid"), ``gain_source`` ("agent" | "fixed" |
    "tuned" | "nn_tuner" | "nn_tuner_tuned"), ``fixed_gains`` ((Kx, Ky, Kθ): the gains of
    "fixed" and the start of "nn_tuner"; default K0), ``episode_seconds`` [s] = 20,
    ``control_period`` [s] = 0.05, ``physics_dt`` [s] = 0.001 (must divide
    control_period), ``reward_weights`` (dict of w_theta, w_tau, tau_ref [N m], w_delta,
    w_rate), ``reward_mode`` ("shaped" | "score": the reward above, or minus the score's
    increments), ``divergence_bound`` [m] = 5, ``max_torque`` [N m] = 10 (torques-mode
    scale), ``obs_history``, ``observe_fault``, ``k0``, ``asmc``, ``pid``, ``nn_tuner``,
    ``u2_gain``, ``velocity_feedback``, ``metric_period``, ``recovery_band``.
    ``core_config`` (a dict of the same fields, the older spelling) is merged in. Sensor
    noise, its low-pass filter and the torque limit are scenario fields. The resulting
    configuration is ``env.config``.

    ## Version History

    * v0: initial release. Since 0.2: measurement low-pass filter (default on for noisy
      sensors), torque-rate reward term, ``saturation`` and ``score`` metrics,
      ``gain_source`` "tuned" / "nn_tuner_tuned", ``fixed_gains``. Then:
      ``metadata["render_fps"]`` = 1 / ``control_period`` (was 20 whatever the period),
      the TimeLimit warning fires. Then: one ``EnvConfig`` (``config=``), every
      SimConfig field a kwarg, all arguments keyword-only.
    """

    #: Class defaults; each instance sets ``render_fps`` to 1 / control_period, so a
    #: recorded video plays in real time.
    metadata: Dict[str, Any] = {"render_modes": ["rgb_array", "human"], "render_fps": 20}

    def __init__(
        self,
        *,
        scenario: ScenarioLike = "random",
        render_mode: Optional[str] = None,
        config: ConfigLike = None,
        core_config: Optional[Mapping[str, Any]] = None,
        **overrides: Unpack[EnvConfigFields],
    ) -> None:
        # ``overrides``: EnvConfig's fields (the signature below lists them with their defaults).
        check_kwargs(type(self).__name__, overrides, ENV_KWARGS)
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise choice_error("render_mode", render_mode, [None] + self.metadata["render_modes"])
        self.render_mode = render_mode
        #: The env's configuration (frozen; every field of the core's SimConfig).
        self.config: EnvConfig = make_config(config, core_config, **overrides)
        self._scenario_spec = resolve_scenario(scenario)
        self._sim = _core.Sim(self.config.core, self._scenario_spec)
        self._horizon_checked = False
        self.action_mode = self.config.action_mode
        self.gain_source = self.config.gain_source
        self.inner_controller = self.config.inner_controller
        cfg = self._sim.config()
        self.episode_seconds: float = cfg["episode_seconds"]
        self.control_period: float = cfg["control_period"]
        self.metadata = {**type(self).metadata, "render_fps": 1.0 / self.control_period}
        dim = self._sim.action_dim
        self._action_dim = dim
        self.action_space = spaces.Box(-1.0, 1.0, (dim,), np.float32)
        n = self._sim.observation_dim
        self.observation_space = spaces.Box(-OBS_CLIP, OBS_CLIP, (n,), np.float32)
        self.observation_names = list(self._sim.observation_names)
        self._renderer: Optional["Renderer"] = None
        self._trail: List[Any] = []
        self._ref_path: Optional[npt.NDArray[np.float64]] = None
        self._last_info: Dict[str, Any] = {}
        self._episode_scenario: Optional["Scenario"] = None

    # --- Gymnasium API ---------------------------------------------------------------
    def reset(
        self, *, seed: Optional[int] = None, options: Optional[Dict[str, Any]] = None
    ) -> Tuple[ObsType, Dict[str, Any]]:
        super().reset(seed=seed)
        if not self._horizon_checked:
            # Warn once if a TimeLimit around this env (gymnasium.make's, or one the user
            # wrapped) ends episodes before episode_seconds.
            self._horizon_checked = True
            steps = self._sim.control_steps_per_episode
            limit = _time_limit_around(self)
            if limit is not None and limit < steps:
                warn_short_limit(limit, steps, "TimeLimit (max_episode_steps)")
        seed_for_core = core_seed(self.np_random)
        init: Optional[Dict[str, float]] = None
        source = None
        if options:
            unknown = sorted(set(options) - {"scenario", "initial_state"})
            if unknown:
                raise ValueError(
                    f"unknown reset option(s) {unknown}; allowed: ['initial_state', 'scenario']"
                    f"{suggestion(unknown[0], ['initial_state', 'scenario'])}"
                )
            if options.get("scenario") is not None:
                source = resolve_scenario(options["scenario"])
            if options.get("initial_state") is not None:
                given = options["initial_state"]
                if not isinstance(given, dict):
                    raise ValueError('options["initial_state"] must be a dict with keys among x, y, theta, v, w')
                init = {}
                for k, v in given.items():
                    try:
                        init[k] = float(v)
                    except (TypeError, ValueError):
                        raise ValueError(f'options["initial_state"]["{k}"] = {v!r} must be a number') from None
        # Both cross as dicts (src/python/convert.rs): no JSON on the per-episode path.
        obs, info = self._sim.reset(seed_for_core, init, source)
        self._episode_scenario = None
        self._last_info = info
        if self.render_mode is not None:
            self._start_render_episode(info)
        if self.render_mode == "human":
            self.render()
        return obs, info

    def step(self, action: ActType) -> Tuple[ObsType, float, bool, bool, Dict[str, Any]]:
        a = np.asarray(action, dtype=np.float64)
        if a.shape != (self._action_dim,):
            raise ValueError(
                f"action has shape {a.shape}; expected ({self._action_dim},) for action_mode={self.action_mode!r}"
            )
        obs, reward, terminated, truncated, info = self._sim.step(a)
        self._last_info = info
        if self.render_mode is not None:
            self._trail.append(info["pose"][:2])
        if self.render_mode == "human":
            self.render()
        return obs, reward, terminated, truncated, info

    def render(self) -> Optional[npt.NDArray[np.uint8]]:  # type: ignore[override]
        if self.render_mode is None:
            gym.logger.warn("render() called without a render_mode; pass render_mode='rgb_array' or 'human'")
            return None
        from .render import EpisodeView, Renderer

        if self._renderer is None:
            self._renderer = Renderer()
        frame = self._renderer.draw(EpisodeView(self._last_info, self._ref_path, self.scenario, self._trail))
        if self.render_mode == "human":
            self._renderer.show(frame, self.control_period)
            return None
        return frame

    def close(self) -> None:
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None

    # --- extras ----------------------------------------------------------------------
    def metrics(self) -> Dict[str, Any]:
        """Per-episode metrics so far (docs/env.md, docs/model.md "Metrics"): RMSEs, post-fault RMSE, recovery time,
        effort, chattering, return, diverged."""
        return self._sim.metrics()

    @property
    def scenario(self) -> "Scenario":
        """The current episode's scenario (after the random draw), read from the core once
        per episode."""
        if self._episode_scenario is None:
            from .scenario import Scenario

            self._episode_scenario = Scenario.from_core_dict(self._sim.scenario())
        return self._episode_scenario

    @property
    def core(self) -> _core.Sim:
        """The underlying ``ddmr_env._core.Sim``."""
        return self._sim

    def _start_render_episode(self, info: Dict[str, Any]) -> None:
        from .render import reference_path

        self._trail = [info["pose"][:2]]
        self._ref_path = reference_path(self._sim.reference_at, self.episode_seconds)

    # --- pickling / deepcopy ---------------------------------------------------------
    def __getstate__(self) -> Dict[str, Any]:
        d = self.__dict__.copy()
        d["_renderer"] = None
        d["_sim"] = self._sim.get_state()
        return d

    def __setstate__(self, d: Dict[str, Any]) -> None:
        state = d.pop("_sim")
        self.__dict__.update(d)
        self._sim = _core.Sim.from_state(state)


def _with_config_fields(init: Any) -> inspect.Signature:
    """``init``'s signature with ``EnvConfig``'s fields spelt out as keyword-only
    parameters (their defaults the core's) in place of ``**overrides``: what ``help``,
    ``inspect`` and the kwarg checks of the vector envs read. Declared once, in
    ``EnvConfig``."""
    sig = inspect.signature(init)
    params = [p for p in sig.parameters.values() if p.kind is not inspect.Parameter.VAR_KEYWORD]
    for f in dataclasses.fields(EnvConfig):
        if f.init:
            params.append(
                inspect.Parameter(f.name, inspect.Parameter.KEYWORD_ONLY, default=f.default, annotation=f.type)
            )
    return sig.replace(parameters=params)


DDMRFaultEnv.__init__.__signature__ = _with_config_fields(DDMRFaultEnv.__init__)  # type: ignore[attr-defined]

#: Every kwarg of ``DDMRFaultEnv`` (scenario, render_mode, config, core_config and
#: ``EnvConfig``'s fields): what the vector envs pass through to it.
ENV_KWARGS = keyword_names(DDMRFaultEnv.__init__)
