"""rl-zoo3 hyperparameter files for ``DDMRFault-v0``, shipped with the package.

``path("ppo")`` is the file to pass as ``--conf-file`` (also ``"sac"``, ``"td3"``);
``python -m ddmr_env.zoo`` passes it for you (docs/env.md "rl-zoo3")."""

from __future__ import annotations

import os

#: Algorithms with a hyperparameter file here.
ALGOS = ("ppo", "sac", "td3")


def path(algo: str) -> str:
    """The rl-zoo3 hyperparameter file of ``algo`` (one of ``ALGOS``)."""
    if algo not in ALGOS:
        raise ValueError(f"no hyperparameter file for algo={algo!r}; available: {list(ALGOS)}")
    return os.path.join(os.path.dirname(os.path.abspath(__file__)), f"{algo}.yml")
