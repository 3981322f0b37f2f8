"""An independent pure-Python implementation of docs/model.md (benchmarks/pure_python_loop.py)
and the Rust core agree on the paper scenario: two readings of the spec, one answer."""

import json
import os
import sys

import pytest

from ddmr_env import _core

sys.path.insert(0, os.path.join(os.path.dirname(__file__), "..", "benchmarks"))
import pure_python_loop  # noqa: E402


@pytest.mark.parametrize("controller", ["asmc", "smc", "pid"])
@pytest.mark.parametrize("gain_source", ["fixed", "nn_tuner"])
def test_rmse_agrees_with_the_rust_core(controller, gain_source):
    py = pure_python_loop.run_episode(controller, 20.0, 1e-3, gain_source=gain_source, seed=0)
    sim = _core.Sim(json.dumps({"inner_controller": controller, "gain_source": gain_source}), "paper")
    sim.reset(0)
    rs = sim.run_episode([0.0, 0.0, 0.0])
    for key in ("rmse_x", "rmse_y"):
        assert py[key] == pytest.approx(rs[key], rel=1e-12, abs=0), key
