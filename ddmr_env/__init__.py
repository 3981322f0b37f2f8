"""ddmr_env: Gymnasium environments for fault-tolerant trajectory tracking of a
differential-drive mobile robot, on the Rust core ``ddmr``.

``import ddmr_env`` registers ``DDMRFault-v0``; ``gymnasium.make("ddmr_env:DDMRFault-v0")``
works without the import.
"""

from gymnasium.envs.registration import register, registry

from . import _core
from .config import EnvConfig
from .env import DDMRFaultEnv, episode_steps
from .evaluation import evaluate
from .scenario import Scenario
from .suites import SuiteEnv, load_suite
from .vector import DDMRFaultVectorEnv

__version__ = _core.__version__

__all__ = [
    "DDMRFaultEnv",
    "DDMRFaultVectorEnv",
    "EnvConfig",
    "Scenario",
    "SuiteEnv",
    "episode_steps",
    "evaluate",
    "load_suite",
    "__version__",
]

#: Control steps of a default episode, episode_seconds / control_period = 20 / 0.05 = 400
#: (the core's defaults): the registered TimeLimit.
DEFAULT_MAX_EPISODE_STEPS = episode_steps()

if "DDMRFault-v0" not in registry:
    register(
        id="DDMRFault-v0",
        entry_point="ddmr_env.env:DDMRFaultEnv",
        vector_entry_point="ddmr_env.vector:DDMRFaultVectorEnv",
        max_episode_steps=DEFAULT_MAX_EPISODE_STEPS,
    )
