"""The command lines moved from argparse to tyro (issue 9) take every spelling that the
Makefile, README.md, docs/, benchmarks/*.md and the scripts themselves use: switches stay
switches (``--check``, ``--quick``, ``--no-jax``), list flags take several values or none."""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent


def load(relpath: str):
    """A script as a module, registered in sys.modules (tyro reads its annotations there)."""
    name = "_ddmr_flags_" + relpath.replace("/", "_").removesuffix(".py")
    if name in sys.modules:
        return sys.modules[name]
    spec = importlib.util.spec_from_file_location(name, ROOT / relpath)
    mod = importlib.util.module_from_spec(spec)
    sys.modules[name] = mod
    try:
        spec.loader.exec_module(mod)
    except BaseException:
        del sys.modules[name]
        raise
    return mod


def test_export_policy_flags():
    ep = load("training/export_policy.py")
    a = ep.parse_args([])
    assert (a.model, a.out, a.check) == (ep.DEFAULT_MODEL, None, 2000)
    a = ep.parse_args(["--model", "training/models/ppo_gains/model.zip", "--out", "x.json", "--check", "0"])
    assert (a.model, a.out, a.check) == ("training/models/ppo_gains/model.zip", "x.json", 0)


def test_make_suites_flags():
    ms = load("training/make_suites.py")
    assert ms.parse_args([]).check is False
    assert ms.parse_args(["--check"]).check is True


def test_soak_flags():
    soak = load("benchmarks/soak.py")
    assert soak.parse_args([]) == soak.Args(physics_steps=10_000_000, num_envs=64, seed=0)
    a = soak.parse_args(["--physics-steps", "10000000", "--num-envs", "64", "--seed=3"])
    assert (a.physics_steps, a.num_envs, a.seed) == (10_000_000, 64, 3)


def test_bench_env_flags():
    be = load("benchmarks/bench_env.py")
    a = be.parse_args([])
    assert (a.quick, a.no_jax, a.only_jax, a.torch_threads) == (False, False, False, 1)
    assert a.out.endswith("results.md")
    a = be.parse_args(["--quick", "--out", "/tmp/results.md", "--torch-threads", "2", "--no-jax"])
    assert (a.quick, a.out, a.torch_threads, a.no_jax, a.only_jax) == (True, "/tmp/results.md", 2, True, False)
    a = be.parse_args(["--only-jax", "--out", "benchmarks/results_jax.md"])
    assert a.only_jax and not a.no_jax
    with pytest.raises(SystemExit) as e:
        be.parse_args(["--no-jax", "--only-jax"])  # they exclude each other, as before
    assert e.value.code == 2


def test_jax_loop_flags():
    pytest.importorskip("jax")
    jl = load("benchmarks/jax_loop.py")
    a = jl.parse_args(["--check"])
    assert a.check and not a.worker and (a.robots, a.seconds) == (8, 20.0)
    assert jl.parse_args(["--time", "1", "64", "1024"]).time == [1, 64, 1024]
    assert jl.parse_args(["--time"]).time == []  # no value: main times the default sizes
    # what bench_env.py's JaxWorker runs
    a = jl.parse_args(["--worker", "--sizes", "1", "1024"])
    assert a.worker and a.sizes == [1, 1024] and a.variant == list(jl.EXO_VARIANTS)
    assert jl.parse_args(["--variant", "per-robot"]).variant == ["per-robot"]
    with pytest.raises(SystemExit):
        jl.parse_args(["--variant", "per-lane"])


def test_scaling_flags():
    sc = load("benchmarks/scaling.py")
    a = sc.parse_args([])
    assert (a.quick, a.scenario, a.gain_source, a.target, a.blocks, a.child) == (
        False,
        "paper",
        "fixed",
        None,
        None,
        None,
    )
    # what run_point's subprocess runs
    a = sc.parse_args(["--child", "16", "2", "--scenario", "random", "--gain-source", "agent", "--target", "0.5"])
    assert a.child == (16, 2) and a.scenario == "random" and a.target == 0.5
    assert sc.parse_args(["--quick", "--blocks", "2"]).blocks == 2


def test_pure_python_loop_flags():
    pp = load("benchmarks/pure_python_loop.py")
    assert pp.parse_args([]) == pp.Args(all=False, numpy_state=False)
    assert pp.parse_args(["--all"]).all
    assert pp.parse_args(["--numpy-state"]).numpy_state
