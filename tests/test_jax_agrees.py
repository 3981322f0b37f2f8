"""The JAX implementation of the closed loop (benchmarks/jax_loop.py, the speed comparison's
other side) and the Rust core agree, both variants: a batch of the paper robot and others
(own initial pose, fault k, onset; for the per-robot variant also its own reference and
disturbance) against one Sim per robot. Skipped without JAX (an optional benchmark
dependency, the `bench` extra)."""

import os
import sys

import pytest

pytest.importorskip("jax")

sys.path.insert(0, os.path.join(os.path.dirname(__file__), "..", "benchmarks"))
import jax_loop  # noqa: E402


@pytest.mark.parametrize("variant", jax_loop.EXO_VARIANTS)
def test_jax_loop_agrees_with_the_rust_core_over_a_short_episode(variant):
    # 8 s: past the paper's fault onset (6 s), so the faulty kinematics are compared too.
    a = jax_loop.agreement(jax_loop.BEST[variant], n_robots=4, seconds=8.0, seed=1)
    assert a["rmse_rel"] < 1e-11, a["per_robot"]
    assert a["state_abs"] < 1e-9, a["per_robot"]
