"""rl-zoo3 with ``DDMRFault-v0`` registered and the shipped hyperparameters.

    python -m ddmr_env.zoo train --algo ppo --env DDMRFault-v0 [rl_zoo3.train args ...]
    python -m ddmr_env.zoo enjoy --algo ppo --env DDMRFault-v0 -f logs/ [...]
    python -m ddmr_env.zoo record_video --algo ppo --env DDMRFault-v0 -f logs/ -n 400 [...]

Imports ``ddmr_env`` (which registers the env), then runs ``rl_zoo3.<command>`` as its
``__main__`` with the remaining arguments. For ``train`` it adds ``--conf-file`` with
the packaged hyperparameters of ``--algo`` (``ddmr_env/hyperparams/{ppo,sac,td3}.yml``)
unless one is given. ``rl_zoo3.train`` and ``rl_zoo3.enjoy`` can register the env
themselves (``--gym-packages ddmr_env``); ``rl_zoo3.record_video`` cannot, which is
what this entry point is for. Needs the ``zoo`` extra (``pip install "ddmr-env[zoo]"``:
rl-zoo3, and moviepy to write videos); without it the command fails with that line.
docs/env.md "rl-zoo3" has the plain commands.
"""

from __future__ import annotations

import importlib
import runpy
import sys
from typing import List, Optional

from . import hyperparams
from ._optional import missing

COMMANDS = ("train", "enjoy", "record_video")


def _algo(argv: List[str]) -> str:
    for i, a in enumerate(argv):
        if a == "--algo" and i + 1 < len(argv):
            return argv[i + 1]
        if a.startswith("--algo="):
            return a.split("=", 1)[1]
    return "ppo"  # rl_zoo3's default


def zoo_argv(command: str, argv: List[str]) -> List[str]:
    """The arguments ``rl_zoo3.<command>`` gets (``--conf-file`` added for ``train``)."""
    if command not in COMMANDS:
        raise ValueError(f"unknown command {command!r}; choose one of {list(COMMANDS)}")
    argv = list(argv)
    if command == "train" and not any(a == "--conf-file" or a.startswith("--conf-file=") for a in argv):
        algo = _algo(argv)
        if algo in hyperparams.ALGOS:
            argv += ["--conf-file", hyperparams.path(algo)]
    return argv


def main(argv: Optional[List[str]] = None) -> None:
    argv = list(sys.argv[1:] if argv is None else argv)
    if not argv or argv[0] in ("-h", "--help"):
        print(__doc__)
        return
    command, rest = argv[0].replace("-", "_"), argv[1:]
    try:
        args = zoo_argv(command, rest)
    except ValueError as e:
        raise SystemExit(str(e)) from None
    needs = [("rl_zoo3", "python -m ddmr_env.zoo")]
    if command == "record_video":
        needs.append(("moviepy", "python -m ddmr_env.zoo record_video"))
    for package, what in needs:
        try:
            importlib.import_module(package)
        except ImportError as e:
            raise missing(package, "zoo", what) from e
    import ddmr_env  # noqa: F401  (registers DDMRFault-v0 in this process)

    sys.argv = [f"rl_zoo3.{command}"] + args
    runpy.run_module(f"rl_zoo3.{command}", run_name="__main__", alter_sys=True)


if __name__ == "__main__":
    main()
