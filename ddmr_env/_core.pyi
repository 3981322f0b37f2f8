"""Type stubs for the compiled module ``ddmr_env._core`` (src/python/). Keep in step
with the ``#[pymethods]`` there."""

from typing import Any, Callable, Mapping, Optional, Union, final

import numpy as np
import numpy.typing as npt
from typing_extensions import Self

__all__ = [
    "Sim",
    "Batch",
    "preset_json",
    "sample_scenario_json",
    "normalize_scenario_json",
    "scenario_with_overrides",
    "preset",
    "sample_scenario",
    "normalize_scenario",
    "override_scenario",
    "default_config_json",
    "default_config",
    "normalize_config_json",
    "normalize_config",
    "did_you_mean",
    "control_steps",
    "plan_episode",
    "PLANNERS",
    "PLANNER_DEFAULTS",
    "__version__",
    "SCORE",
    "INFO_SCHEMA",
    "INFO_NAMES",
    "INFO_WIDTH",
    "FAULT_KINDS",
    "info_dict",
    "info_dicts",
    "PRESETS",
    "GAIN_SOURCES",
    "SAMPLERS",
    "METRICS",
    "INNER_CONTROLLERS",
    "AUTORESET_MODES",
    "MAX_ENVS",
    "MAGNITUDE_LIMIT",
    "OBS_CLIP",
    "BATCH_KERNEL_TARGET",
]

__version__: str
#: The episode score's definition: version and scales (position [m], chattering
#: [N m/s], effort_rate [N² m²], divergence); score = rmse_position/position +
#: chattering/chattering + (effort/duration)/effort_rate + divergence·diverged.
SCORE: dict[str, Any]
#: The info's layout, declared once (src/info.rs): one (key, width, type) per field in
#: dict order, key dotted when nested ("fault.k_R"), type "float" | "bool" |
#: "optional_float" (NaN: None) | "fault_kind" (an index into FAULT_KINDS, NaN: None).
INFO_SCHEMA: list[tuple[str, int, str]]
#: Column names of an info row ("pose[0]", "fault.k_R", ...).
INFO_NAMES: list[str]
#: Columns of an info row.
INFO_WIDTH: int
#: The fault kinds a "fault_kind" column indexes.
FAULT_KINDS: list[str]
#: The core's gain sources ("agent", "fixed", "nn_tuner").
GAIN_SOURCES: list[str]
#: Fixed scenarios by name, and samplers (a fresh draw every reset).
PRESETS: list[str]
SAMPLERS: list[str]
#: The keys of ``Sim.metrics()`` in order (src/metrics.rs, ``EpisodeMetrics::entries``).
METRICS: list[str]
#: The velocity loops a config's ``inner_controller`` names ("asmc", "smc", "pid").
INNER_CONTROLLERS: list[str]
#: The vector env's autoreset modes ("next_step", "same_step").
AUTORESET_MODES: list[str]
#: The planners of `plan_episode` ("oracle": privileged bound, "mppi": fair baseline).
PLANNERS: list[str]
#: The planner settings' defaults (PlannerConfig) as JSON.
PLANNER_DEFAULTS: str
#: The most envs one Batch holds.
MAX_ENVS: int
#: The largest magnitude any config or scenario number may have.
MAGNITUDE_LIMIT: float
#: Observations are clipped into [-OBS_CLIP, OBS_CLIP] (ddmr::sim::OBS_CLIP).
OBS_CLIP: float
#: The vector env kernel's clone the run-time dispatch picks on this CPU
#: ("x86_64+avx2+fma", "x86_64+avx" or "baseline"; the numbers are the same whichever).
BATCH_KERNEL_TARGET: str

#: What the core takes as a scenario: a preset or sampler name (or a scenario as JSON
#: text, as before), or a complete scenario as a dict (src/python/convert.rs).
_ScenarioArg = Union[str, Mapping[str, Any]]

def info_dict(row: npt.NDArray[np.float64]) -> dict[str, Any]:
    """The info dict of one row (what `Sim.info` returns), for rows a vector env wrote."""

def info_dicts(rows: npt.NDArray[np.float64]) -> list[dict[str, Any]]:
    """One info dict per row of an (N, INFO_WIDTH) array."""

def preset_json(name: str) -> str:
    """JSON of a preset scenario (`paper`, `nominal`, `paper_torque_loe`)."""

def sample_scenario_json(kind: str, seed: int) -> str:
    """JSON of one draw of a sampler (`random`, `ood`, `broad`, `torque`) for `seed` (what
    `reset(seed)` uses)."""

def normalize_scenario_json(json: str) -> str:
    """Parses, validates and re-serialises a scenario JSON (canonical form)."""

def scenario_with_overrides(base: str, overrides: str) -> str:
    """`base` (scenario JSON) with the fields of `overrides` (a JSON object) replaced."""

def preset(name: str) -> dict[str, Any]:
    """A preset scenario (`paper`, `nominal`, `paper_torque_loe`) as a dict."""

def sample_scenario(kind: str, seed: int) -> dict[str, Any]:
    """One draw of a sampler for `seed`, as a dict (what `reset(seed)` uses)."""

def normalize_scenario(scenario: Mapping[str, Any]) -> dict[str, Any]:
    """A complete scenario dict validated and with every default filled in (canonical form)."""

def override_scenario(base: _ScenarioArg, overrides: Mapping[str, Any]) -> dict[str, Any]:
    """`base` (a preset name or a complete scenario dict) with the fields of the dict
    `overrides` replaced, as a dict (nested dicts merge; a `kind` change replaces)."""

def default_config_json() -> str:
    """JSON of the default simulation configuration (every kwarg the core understands)."""

def default_config() -> dict[str, Any]:
    """The default simulation configuration as a dict (every kwarg the core understands)."""

def normalize_config_json(config: Union[str, Mapping[str, Any]]) -> str:
    """Validates a configuration (a dict of SimConfig fields or its JSON) and returns it in
    canonical form, as JSON."""

def normalize_config(config: Union[str, Mapping[str, Any]]) -> dict[str, Any]:
    """Validates a configuration (a dict of SimConfig fields, the ones left out at their
    defaults, or its JSON) and returns the whole of it as a dict (what `Sim.config()`
    of a Sim built from it returns): the check `ddmr_env.EnvConfig` makes at construction."""

def did_you_mean(word: str, candidates: list[str]) -> Optional[str]:
    """The candidate `word` was probably meant to be (a near miss: the same up to case, a
    small edit distance, or one containing the other), or None. The one matcher behind
    every "did you mean" of the package's errors."""

def control_steps(config: Union[str, Mapping[str, Any]]) -> int:
    """Control steps of a whole episode under a configuration (a dict of SimConfig fields or
    its JSON; episode_seconds / control_period, as a Sim counts them), without a Sim."""

def plan_episode(
    config: Union[str, Mapping[str, Any]],
    scenario: _ScenarioArg,
    seed: int,
    planner: str,
    planner_config: Union[None, str, Mapping[str, Any]] = None,
    cancel: Optional[Callable[[], object]] = None,
) -> dict[str, Any]:
    """Runs one episode (`config` a dict of SimConfig fields or its JSON, `scenario` a name
    or a scenario dict, `seed`) under the planner `planner` ("oracle" or "mppi") with
    settings `planner_config` (a dict of PlannerConfig fields or its JSON).
    Returns the episode's metrics dict plus `actions` (the applied actions, flattened,
    steps × action_dim), `baseline_steps` (control steps whose applied action was the
    baseline's) and, for the oracle in gains mode with hindsight, `hindsight_score` and
    `hindsight_action` (the best constant gain of the hindsight grid: its whole-episode
    score, which the episode's never exceeds, and its action; `None` otherwise).
    Ctrl-C stops it before a control step (KeyboardInterrupt). So does `cancel`, a
    callable polled as often, by returning true (InterruptedError): how a thread other
    than the main one, where Python runs no signal handler, is stopped."""

@final
class Sim:
    """One closed loop (plant, faults, controllers) of the ddmr core.

    Sim(config=None, scenario="paper"): `config` is a dict of SimConfig fields
    (action_mode, inner_controller, gain_source, physics_dt, control_period, ...; those
    left out at their defaults, `ddmr_env.EnvConfig.core`) or their JSON text;
    `scenario` is a preset or sampler name ("paper", "random", ...; default "paper") or a
    complete scenario dict.
    """

    def __new__(
        cls, config: Union[None, str, Mapping[str, Any]] = None, scenario: Optional[_ScenarioArg] = None
    ) -> Self: ...
    def set_scenario(self, scenario: _ScenarioArg) -> None:
        """Replaces the scenario source used by the next `reset`."""
    def reset(
        self,
        seed: int,
        initial_state: Optional[Mapping[str, float]] = None,
        scenario: Optional[_ScenarioArg] = None,
    ) -> tuple[npt.NDArray[np.float32], dict[str, Any]]:
        """Starts an episode; returns (observation, info). `initial_state`: a dict of some of
        x, y, theta, v, w; `scenario` (a name or a complete scenario dict) replaces the
        source for this episode only. Neither goes through JSON text."""
    def step(
        self, action: npt.NDArray[np.float64]
    ) -> tuple[npt.NDArray[np.float32], float, bool, bool, dict[str, Any]]:
        """One control step: (observation, reward, terminated, truncated, info)."""
    def run_episode(self, action: list[float]) -> dict[str, Any]:
        """Runs to the end of the episode under a constant action; returns the metrics.
        Ctrl-C stops it after a whole control step (KeyboardInterrupt); `reset` starts
        the next episode as usual."""
    def info(self) -> dict[str, Any]:
        """The info dict of docs/env.md for the current state (the schema `INFO_SCHEMA`)."""
    def info_row(self) -> npt.NDArray[np.float64]:
        """The info as one row of `INFO_WIDTH` floats (the layout of the vector envs' rows)."""
    def metrics(self) -> dict[str, Any]:
        """Per-episode metrics so far (docs/env.md)."""
    def scenario_json(self) -> str:
        """The episode's scenario as JSON (after any random draw)."""
    def scenario(self) -> dict[str, Any]:
        """The episode's scenario as a dict (after any random draw)."""
    def config(self) -> dict[str, Any]:
        """The configuration as a dict (every field, defaults filled in)."""
    def state(self) -> list[float]:
        """The continuous state (x, y, θ, v, w, ∫e_v, ∫e_w, γ̂, α̂, x_f1, x_f2)."""
    def reference_at(self, t: float) -> tuple[float, float, float]:
        """The reference (x_r, y_r, θ_r) at time t [s]."""
    def kinetic_energy(self) -> float: ...
    @property
    def time(self) -> float: ...
    @property
    def observation_names(self) -> list[str]: ...
    @property
    def observation_dim(self) -> int: ...
    @property
    def action_dim(self) -> int: ...
    @property
    def control_steps_per_episode(self) -> int: ...
    @property
    def config_json(self) -> str: ...
    def get_state(self) -> str:
        """Everything, as JSON: restoring it continues the same trajectory bitwise."""
    def set_state(self, state: str) -> None:
        """Replaces this simulation by one saved with `get_state`."""
    @staticmethod
    def from_state(state: str) -> "Sim":
        """A simulation restored from `get_state` (what unpickling calls)."""
    def __reduce__(self) -> tuple[Any, ...]: ...
    def __getstate__(self) -> str: ...
    def __setstate__(self, state: str) -> None: ...

@final
class Batch:
    """N independent closed loops with autoreset (see `ddmr_env.DDMRFaultVectorEnv`).

    Batch(config, scenario, num_envs, autoreset_mode="next_step",
          max_episode_steps=None, num_threads=0): `config` as for `Sim`

    One thread at a time: a call while another thread's call on the same batch runs
    raises RuntimeError. Its worker threads are started again in a forked child.
    """

    def __new__(
        cls,
        config: Union[str, Mapping[str, Any]],
        scenario: _ScenarioArg,
        num_envs: int,
        autoreset_mode: str = "next_step",
        max_episode_steps: Optional[int] = None,
        num_threads: int = 0,
    ) -> Self: ...
    def reset_all(
        self,
        seeds: npt.NDArray[np.uint64],
        obs: npt.NDArray[np.float32],
        info: Optional[npt.NDArray[np.float64]] = None,
    ) -> None:
        """Resets every env: `seeds[i]` seeds env i. Writes obs (N, D) and, if given,
        info (N, INFO_WIDTH) (the layout of `INFO_SCHEMA`). Ctrl-C stops it part-way;
        the batch then steps only after a whole `reset_all`."""
    def reset_one(
        self,
        i: int,
        seed: int,
        obs_row: npt.NDArray[np.float32],
        info_row: Optional[npt.NDArray[np.float64]] = None,
    ) -> None:
        """Resets env `i` with `seed` into the rows `obs_row` (D,) and `info_row`."""
    def step(
        self,
        actions: npt.NDArray[np.float64],
        next_seeds: npt.NDArray[np.uint64],
        obs: npt.NDArray[np.float32],
        reward: npt.NDArray[np.float64],
        terminated: npt.NDArray[np.bool_],
        truncated: npt.NDArray[np.bool_],
        reset: npt.NDArray[np.bool_],
        final_obs: npt.NDArray[np.float32],
        info: Optional[npt.NDArray[np.float64]] = None,
        final_info: Optional[npt.NDArray[np.float64]] = None,
    ) -> None:
        """One control step of every env, in place. The GIL is released for N >= 4. A step
        over many envs runs in rounds and Ctrl-C stops it between two (KeyboardInterrupt);
        the batch then steps only after `reset_all`."""
    def metrics(self, i: int) -> dict[str, Any]:
        """Metrics of env `i`'s current episode."""
    def scenario_json(self, i: int) -> str:
        """Env `i`'s current scenario as JSON."""
    def config(self) -> dict[str, Any]:
        """The configuration every env shares, as a dict (every field, defaults filled in)."""
    def scenario(self, i: int) -> dict[str, Any]:
        """Env `i`'s current scenario as a dict."""
    def reference_at(self, i: int, t: float) -> tuple[float, float, float]:
        """The reference (x_r, y_r, θ_r) of env `i`'s episode at time t [s]."""
    @property
    def num_envs(self) -> int: ...
    @property
    def observation_dim(self) -> int: ...
    @property
    def action_dim(self) -> int: ...
    @property
    def max_episode_steps(self) -> int: ...
    @property
    def observation_names(self) -> list[str]: ...
    @property
    def autoreset_mode(self) -> str: ...
    def get_state(self) -> str: ...
    def set_state(self, state: str) -> None: ...
    @staticmethod
    def from_state(state: str) -> "Batch":
        """A batch restored from `get_state` (what unpickling calls)."""
    def __reduce__(self) -> tuple[Any, ...]: ...
