"""Optional dependencies: an import that fails says which install line brings it.

Gymnasium's way (``gymnasium.error.DependencyNotInstalled``): a module or script that
needs an extra wraps its imports of it::

    try:
        from stable_baselines3.common.vec_env import VecEnv
    except ImportError as e:
        raise missing("stable-baselines3", "sb3", "ddmr_env.sb3") from e

The error is both Gymnasium's ``DependencyNotInstalled`` and an ``ImportError``, so
``except ImportError`` (and ``pytest.importorskip``) still catch it.
"""

from __future__ import annotations

from gymnasium.error import DependencyNotInstalled as _GymDependencyNotInstalled

#: The extras of pyproject.toml that a user installs for each kind of work.
EXTRAS = ("demo", "sb3", "zoo", "cleanrl", "sweep", "rllib", "docs", "bench")


class DependencyNotInstalled(_GymDependencyNotInstalled, ImportError):
    """An optional dependency is missing; the message has the ``pip install`` line to run."""


def install_line(extra: str) -> str:
    """The line that installs ``extra``: ``pip install "ddmr-env[extra]"``."""
    if extra not in EXTRAS:
        raise ValueError(f"unknown extra {extra!r}; the extras are {list(EXTRAS)}")
    return f'pip install "ddmr-env[{extra}]"'


def missing(package: str, extra: str, what: str) -> DependencyNotInstalled:
    """The error to raise (``from`` the ImportError) when ``what`` cannot import ``package``."""
    hint = ""
    if "torch" in package or package in ("stable-baselines3", "rl_zoo3"):
        hint = " (for the CPU-only torch, first: pip install torch --index-url https://download.pytorch.org/whl/cpu)"
    return DependencyNotInstalled(f"{what} needs {package}, which is not installed: run `{install_line(extra)}`{hint}")
