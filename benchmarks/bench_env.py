"""Throughput benchmark of ddmr_env, from the bare Rust loop up to SB3 PPO.

Prints ONE Markdown table (and writes it to ``--out``, default
``benchmarks/results.md``), every number measured in this run, with the machine,
the load average and the exact command at the top, and the project's performance
targets (PASS/MISS) next to the measured values:

  1. Rust loop (``_core.Sim(...).run_episode``): ns per 1 ms RK4 physics step,
     ASMC with fixed gains K0 and with the NN tuner (paper scenario), plus the same
     kernel on the ``random`` scenario (what the vector env steps), min and median.
  2. the pure-Python loop (benchmarks/pure_python_loop.py, ASMC fixed): steps/s,
     ns/step and the Rust speed-up over it.
  3. one ``gymnasium.make("DDMRFault-v0", scenario="paper", gain_source="fixed")``:
     control steps/s, simulated s per wall s, and the Python overhead of a step =
     (full wrapped ``env.step``) − (``env.unwrapped.core.step`` alone), measured in
     interleaved pairs.
  4. ``DDMRFaultVectorEnv`` (full_info=False, scenario="random") at N = 1, 16, 256,
     4096 on 1 and 2 threads: env-steps/s, 2-vs-1 thread scaling, per-thread rate
     relative to the bare kernel (1 / (50 × ns per physics step), the random-scenario
     kernel timed alongside); full_info=True at N = 256.
  5. ``gymnasium.make_vec(..., vectorization_mode="sync")`` at N = 16.
  6. SB3 PPO frames/s with DDMRVecEnv(8), DummyVecEnv of 8 gym.make envs and a
     zero-cost env with the same spaces, same hyperparameters for all.
  7. issue 11: ns per physics step per robot of the native batch
     (``DDMRFaultVectorEnv(N, num_threads=1|2, full_info=False, scenario="paper",
     gain_source="fixed")``) and of a JAX vmap + lax.scan of the same loop
     (benchmarks/jax_loop.py, float64, both variants: exogenous signals once per instant for all
     robots, and per robot) at N = 1, 64, 1024, 4096, with the CPU's vector flags and the kernel
     clone that ran,
     JAX on one core (``taskset -c 0``, one XLA device, one intra-op thread) and on two
     (``taskset -c 0,1``), each in its own subprocess, compile excluded, blocks interleaved
     with the native ones; the issue's targets as PASS/MISS. Skipped (rows say so) without
     JAX; ``--no-jax`` skips it too, ``--only-jax`` runs only this section.

Usage (from the repository root):
    .venv/bin/python benchmarks/bench_env.py            # full run, ~2-6 min on 2 cores
    .venv/bin/python benchmarks/bench_env.py --quick    # smoke test, < 60 s
    .venv/bin/python benchmarks/bench_env.py --out /tmp/results.md

Timing: time.perf_counter, warm-ups before every measurement, medians of repeats
(minimum shown where it is informative). Quantities that are compared (Rust vs
Python, env.step vs core.step vs kernel, T=1 vs T=2 vs the bare kernel, the PPO rows)
are measured in interleaved rounds and their ratios/differences taken per round, so
that load from other processes hits both sides alike; targets are judged on the
medians of those. The header records the load: os.getloadavg(), the CPU other
processes used during the run (/proc/stat), and how many cores two busy threads could
actually obtain (if ~1, no 2-thread row can scale, whatever the code does).
"""

from __future__ import annotations

import json
import os
import platform
import shlex
import statistics
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Annotated, Optional, Sequence

import numpy as np
import tyro

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))

import gymnasium as gym  # noqa: E402

import ddmr_env  # noqa: E402  (registers DDMRFault-v0)
from ddmr_env import _core  # noqa: E402

import pure_python_loop  # noqa: E402

EPISODE_SECONDS = 20.0
PHYSICS_DT = 1e-3
CONTROL_PERIOD = 0.05
PHYS_PER_CONTROL = int(round(CONTROL_PERIOD / PHYSICS_DT))  # 50
CONTROL_PER_EPISODE = ddmr_env.episode_steps(episode_seconds=EPISODE_SECONDS, control_period=CONTROL_PERIOD)  # 400

# PPO hyperparameters, identical for every PPO row.
PPO_KW = dict(n_steps=256, batch_size=256, n_epochs=10, learning_rate=3e-4, gamma=0.99)
PPO_ENVS = 8

# The project's targets.
T_NS_PER_STEP = 150.0
T_SPEEDUP = 300.0
T_OVERHEAD_US = 2.0
T_SCALING = 1.7
T_KERNEL_FRAC = 0.90
T_PPO_FRAC = 0.90
# issue 11 (the batch kernel against JAX): at N >= 1024 on one thread
T_BATCH_NS = 50.0  # ns per physics step per robot, at most
T_VS_JAX = 2.0  # JAX one core / native one thread, at least
T_BATCH_SCALING = 1.9  # two threads / one, at least
JAX_SIZES = (1, 64, 1024, 4096)
JAX_SIZES_QUICK = (1024,)  # each size is one more XLA compile per worker and variant (5-15 s)
#: benchmarks/jax_loop.py's two formulations: the exogenous signals once per RK4 node for
#: all robots (every robot the paper's reference and disturbance, as the native rows), or
#: per robot (every robot its own reference and disturbance parameters).
JAX_VARIANTS = ("per-instant", "per-robot")

#: ``--no-jax`` and ``--only-jax``: plain switches (no ``--no-no-jax``), at most one of them.
_JAX_SECTION = tyro.conf.create_mutex_group(required=False)


@dataclass
class Args:
    quick: bool = False
    """shrink every measurement (smoke test, < 60 s)"""
    out: str = str(HERE / "results.md")
    """Markdown file to write"""
    torch_threads: int = 1
    """torch.set_num_threads for the PPO rows"""
    no_jax: Annotated[bool, tyro.conf.FlagCreatePairsOff, _JAX_SECTION] = False
    """skip section 7 (native batch vs JAX)"""
    only_jax: Annotated[bool, tyro.conf.FlagCreatePairsOff, _JAX_SECTION] = False
    """run only section 7 (native batch vs JAX)"""


def parse_args(argv: Optional[Sequence[str]] = None) -> Args:
    """``Args`` from the command line (tyro: every field is a ``--flag``, its docstring the help)."""
    return tyro.cli(Args, args=argv, description=__doc__.split("\n\n")[0])


# ----------------------------------------------------------------------------------
# helpers
# ----------------------------------------------------------------------------------
def log(msg: str) -> None:
    print(msg, file=sys.stderr, flush=True)


def sig(x: float) -> str:
    """A rate or duration with ~3 significant digits, thousands separated."""
    if x != x:
        return "n/a"
    if abs(x) >= 100:
        return f"{x:,.0f}"
    if abs(x) >= 10:
        return f"{x:.1f}"
    return f"{x:.2f}"


def status(ok: bool) -> str:
    return "**PASS**" if ok else "**MISS**"


def cpu_model() -> str:
    try:
        with open("/proc/cpuinfo") as f:
            for line in f:
                if line.lower().startswith("model name"):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or "unknown"


def interleaved_rates(fns: dict, items_per_call: int, repeats: int, target_s: float, warmup_s: float) -> dict:
    """Rates (items/s) of several step functions measured in interleaved blocks, so that
    load drift hits them alike: warm each up for ``warmup_s`` (which also calibrates a
    block of about ``target_s``), then ``repeats`` rounds of one timed block per function
    (order alternating between rounds). Returns per function the list of block rates."""
    n_calls = {}
    for name, fn in fns.items():
        t0 = time.perf_counter()
        calls = 0
        while True:
            fn()
            calls += 1
            el = time.perf_counter() - t0
            if el >= warmup_s:
                break
        n_calls[name] = max(1, int(round(target_s / (el / calls))))
    rates = {name: [] for name in fns}
    names = list(fns)
    for rep in range(repeats):
        for name in names if rep % 2 == 0 else names[::-1]:
            fn, k = fns[name], n_calls[name]
            items = 0
            t = time.perf_counter()
            for _ in range(k):
                got = fn()
                items += got if isinstance(got, (int, float)) else items_per_call
            rates[name].append(items / (time.perf_counter() - t))
    return rates


def kernel_episode_fn(scenario: str, gain_source: str):
    """A step function for ``interleaved_rates``: one bare-kernel episode
    (``Sim.run_episode``) per call, returning the control steps it simulated."""
    cfg = json.dumps(
        {
            "gain_source": gain_source,
            "episode_seconds": EPISODE_SECONDS,
            "physics_dt": PHYSICS_DT,
            "control_period": CONTROL_PERIOD,
        }
    )
    sim = _core.Sim(cfg, scenario)
    state = {"seed": 10_000}

    def fn():
        state["seed"] += 1
        sim.reset(state["seed"])
        m = sim.run_episode([0.0, 0.0, 0.0])
        return float(m.get("duration", EPISODE_SECONDS)) / CONTROL_PERIOD

    return fn


def med(xs) -> float:
    return statistics.median(xs)


def med_ratio(a, b) -> float:
    """Median over rounds of a[i] / b[i] (paired, interleaved blocks)."""
    return statistics.median([x / y for x, y in zip(a, b)])


# ----------------------------------------------------------------------------------
# 1. Rust loop
# ----------------------------------------------------------------------------------
def _kernel_sim(gain_source: str, scenario: str):
    cfg = json.dumps(
        {
            "gain_source": gain_source,
            "episode_seconds": EPISODE_SECONDS,
            "physics_dt": PHYSICS_DT,
            "control_period": CONTROL_PERIOD,
        }
    )
    return _core.Sim(cfg, scenario)


def _kernel_ns(sim, seed: int):
    """ns per physics step of one ``run_episode`` (reset not timed) and whether it diverged."""
    sim.reset(seed)
    t = time.perf_counter()
    m = sim.run_episode([0.0, 0.0, 0.0])
    dt = time.perf_counter() - t
    # Divergence ends an episode early: count the steps actually taken.
    steps = float(m.get("duration", EPISODE_SECONDS)) / PHYSICS_DT
    return dt * 1e9 / max(steps, 1.0), bool(m.get("diverged"))


def bench_rust_kernels(variants: dict, episodes: int, warmup: int) -> dict:
    """``variants[name] = (gain_source, scenario)``; one episode of each per round,
    rotating the order, so that load drift hits all alike."""
    sims = {k: _kernel_sim(*v) for k, v in variants.items()}
    ns: dict = {k: [] for k in sims}
    div = {k: 0 for k in sims}
    names = list(sims)
    for ep in range(warmup + episodes):
        r = ep % len(names)
        for k in names[r:] + names[:r]:
            x, d = _kernel_ns(sims[k], ep)
            if ep >= warmup:
                ns[k].append(x)
                div[k] += d
    return {
        k: {"min": min(v), "median": med(v), "episodes": episodes, "diverged": div[k], "ns": v} for k, v in ns.items()
    }


# ----------------------------------------------------------------------------------
# 2. pure Python loop
# ----------------------------------------------------------------------------------
def bench_pure_python(seconds: float, repeats: int, rust_episodes: int, numpy_state: bool = False) -> dict:
    """Pure-Python episodes of ``seconds``, each followed (or preceded, alternately) by
    ``rust_episodes`` bare-kernel episodes (ASMC fixed, paper): speed-up per round.
    ``numpy_state``: the variant whose RK4 state is a NumPy array (the "straightforward
    NumPy" implementation), otherwise scalar ``math`` on lists."""
    sim = _kernel_sim("fixed", "paper")
    pure_python_loop.run_episode("asmc", min(seconds, 1.0), PHYSICS_DT)  # warm-up
    _kernel_ns(sim, 0)
    py_ns, rs_ns, sps = [], [], []

    def rust():
        return med([_kernel_ns(sim, k)[0] for k in range(rust_episodes)])

    for rep in range(repeats):
        if rep % 2:
            rs_ns.append(rust())
        r = pure_python_loop.run_episode("asmc", seconds, PHYSICS_DT, gain_source="fixed", numpy_state=numpy_state)
        py_ns.append(r["wall_seconds"] * 1e9 / r["physics_steps"])
        sps.append(r["physics_steps"] / r["wall_seconds"])
        if rep % 2 == 0:
            rs_ns.append(rust())
    return {
        "min": min(py_ns),
        "median": med(py_ns),
        "sps": med(sps),
        "repeats": repeats,
        "seconds": seconds,
        "rust_ns": med(rs_ns),
        "speedup": med([p / r for p, r in zip(py_ns, rs_ns)]),
        "speedup_min": min(py_ns) / min(rs_ns),
    }


# ----------------------------------------------------------------------------------
# 3. single env
# ----------------------------------------------------------------------------------
def bench_single_env(pairs: int, warmup: int) -> dict:
    """Per control step: the full wrapped ``env.step``, ``core.step`` alone, and the bare
    kernel (``run_episode`` / 400), in interleaved 400-step episodes (rotating order)."""
    env = gym.make("DDMRFault-v0", scenario="paper", gain_source="fixed")
    core = env.unwrapped.core
    a32 = np.zeros(env.action_space.shape, np.float32)  # what a policy hands over
    a64 = np.zeros(env.action_space.shape, np.float64)
    n = CONTROL_PER_EPISODE
    ksim = _core.Sim(json.dumps({"gain_source": "fixed"}), "paper")

    def full_episode(seed):
        env.reset(seed=seed)
        step = env.step
        t = time.perf_counter()
        for _ in range(n):
            step(a32)
        return (time.perf_counter() - t) / n * 1e6

    def core_episode(seed):
        core.reset(seed)
        step = core.step
        t = time.perf_counter()
        for _ in range(n):
            step(a64)
        return (time.perf_counter() - t) / n * 1e6

    def kernel_episode(seed):
        ksim.reset(seed)
        t = time.perf_counter()
        ksim.run_episode([0.0, 0.0, 0.0])
        return (time.perf_counter() - t) / n * 1e6

    fns = (full_episode, core_episode, kernel_episode)
    for k in range(warmup):
        for f in fns:
            f(k)
    res: dict = {f: [] for f in fns}
    for k in range(pairs):
        order = fns[k % 3 :] + fns[: k % 3]
        for f in order:
            res[f].append(f(k))
    env.close()
    full_us, core_us, kern_us = res[full_episode], res[core_episode], res[kernel_episode]
    return {
        "full_us": med(full_us),
        "full_us_min": min(full_us),
        "core_us": med(core_us),
        "core_us_min": min(core_us),
        "kern_us": med(kern_us),
        "kern_us_min": min(kern_us),
        "overhead_us": med([f - c for f, c in zip(full_us, core_us)]),
        "overhead_us_minpair": min(full_us) - min(core_us),
        "binding_us": med([c - k for c, k in zip(core_us, kern_us)]),
        "binding_us_minpair": min(core_us) - min(kern_us),
        "total_us": med([f - k for f, k in zip(full_us, kern_us)]),
        "pairs": pairs,
    }


# ----------------------------------------------------------------------------------
# 4./5. vector envs
# ----------------------------------------------------------------------------------
def bench_vector(n: int, variants: dict, repeats: int, target_s: float, warmup_s: float) -> dict:
    """``DDMRFaultVectorEnv(n, scenario="random", **kw)`` for each ``variants[name] = kw``,
    measured interleaved. Returns name -> list of env-steps/s."""
    fns, envs = {}, []
    for name, kw in variants.items():
        venv = ddmr_env.DDMRFaultVectorEnv(n, scenario="random", **kw)
        venv.reset(seed=0)
        actions = np.zeros((n, venv.single_action_space.shape[0]), np.float32)
        fns[name] = (lambda step, act: lambda: step(act))(venv.step, actions)
        envs.append(venv)
    fns["kernel"] = kernel_episode_fn("random", "agent")  # the bare kernel, same blocks
    r = interleaved_rates(fns, n, repeats, target_s, warmup_s)
    for venv in envs:
        venv.close()
    return r


def bench_sync_vs_native(n: int, repeats: int, target_s: float, warmup_s: float) -> dict:
    """gym.make_vec(sync) vs DDMRFaultVectorEnv (T = 1, 2) at the same N, interleaved."""
    sync = gym.make_vec("DDMRFault-v0", num_envs=n, vectorization_mode="sync", scenario="random")
    nat1 = ddmr_env.DDMRFaultVectorEnv(n, num_threads=1, full_info=False, scenario="random")
    nat2 = ddmr_env.DDMRFaultVectorEnv(n, num_threads=2, full_info=False, scenario="random")
    fns = {}
    for name, venv in (("sync", sync), ("t1", nat1), ("t2", nat2)):
        venv.reset(seed=0)
        actions = np.zeros((n, venv.single_action_space.shape[0]), np.float32)
        fns[name] = (lambda step, act: lambda: step(act))(venv.step, actions)
    r = interleaved_rates(fns, n, repeats, target_s, warmup_s)
    for venv in (sync, nat1, nat2):
        venv.close()
    return r


# ----------------------------------------------------------------------------------
# 6. SB3 PPO
# ----------------------------------------------------------------------------------
class ZeroCostEnv(gym.Env):
    """Same spaces as DDMRFault-v0 (gains mode), no work: zeros, reward 0, 400-step
    episodes (truncated) like the real env."""

    metadata = {"render_modes": []}

    def __init__(self, obs_space, act_space):
        self.observation_space = obs_space
        self.action_space = act_space
        self.render_mode = None
        self._obs = np.zeros(obs_space.shape, np.float32)
        self._t = 0

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        self._t = 0
        return self._obs.copy(), {}

    def step(self, action):
        self._t += 1
        return self._obs.copy(), 0.0, False, self._t >= CONTROL_PER_EPISODE, {}


def bench_ppo(total_timesteps: int, repeats: int, torch_threads: int) -> dict:
    import torch
    from stable_baselines3 import PPO
    from stable_baselines3.common.vec_env import DummyVecEnv

    from ddmr_env.sb3 import DDMRVecEnv

    torch.set_num_threads(torch_threads)
    probe = gym.make("DDMRFault-v0")
    obs_space, act_space = probe.observation_space, probe.action_space
    probe.close()

    makers = {
        "ddmr": lambda: DDMRVecEnv(PPO_ENVS),
        "ddmr_t0": lambda: DDMRVecEnv(PPO_ENVS, num_threads=0),
        "dummy": lambda: DummyVecEnv([lambda: gym.make("DDMRFault-v0") for _ in range(PPO_ENVS)]),
        "zero": lambda: DummyVecEnv([lambda: ZeroCostEnv(obs_space, act_space) for _ in range(PPO_ENVS)]),
    }
    venvs = {k: mk() for k, mk in makers.items()}

    def run(venv, steps):
        model = PPO("MlpPolicy", venv, device="cpu", seed=0, verbose=0, **PPO_KW)
        t = time.perf_counter()
        model.learn(steps)
        dt = time.perf_counter() - t
        return model.num_timesteps / dt

    # Warm-up: torch kernels, allocator, each env once.
    for v in venvs.values():
        run(v, PPO_KW["n_steps"] * PPO_ENVS)
    fps: dict = {k: [] for k in venvs}
    for rep in range(repeats):
        order = list(venvs) if rep % 2 == 0 else list(reversed(list(venvs)))
        for k in order:
            fps[k].append(run(venvs[k], total_timesteps))
            log(f"  PPO {k}: {fps[k][-1]:,.0f} frames/s")
    for v in venvs.values():
        v.close()
    out: dict = {k: statistics.median(v) for k, v in fps.items()}
    out["fps"] = fps
    out["ratios"] = {k: [a / z for a, z in zip(fps[k], fps["zero"])] for k in fps}
    out["ratio_median"] = {k: med(v) for k, v in out["ratios"].items()}
    return out


# ----------------------------------------------------------------------------------
# 7. native batch vs JAX (issue 11)
# ----------------------------------------------------------------------------------
# One JAX worker per core budget. "1 core": pinned to CPU 0, one XLA host device, no
# multi-threaded Eigen, one intra-op thread. "2 cores": pinned to CPUs 0-1, XLA's defaults
# (one device, its own intra-op thread pool). Each worker reports the CPU seconds it used
# per wall second of a timed block: the check that the pinning limits it.
JAX_BUDGETS = {
    1: (
        "0",
        "--xla_force_host_platform_device_count=1 --xla_cpu_multi_thread_eigen=false intra_op_parallelism_threads=1",
    ),
    2: ("0,1", "--xla_force_host_platform_device_count=1"),
}


def jax_available() -> bool:
    import importlib.util

    return importlib.util.find_spec("jax") is not None


class JaxWorker:
    """benchmarks/jax_loop.py --worker in a subprocess pinned with taskset: compiles one
    rollout per N at start (not timed), then times blocks on request."""

    def __init__(self, cores: int, sizes):
        import subprocess

        cpus, flags = JAX_BUDGETS[cores]
        env = dict(os.environ, XLA_FLAGS=flags, PYTHONUNBUFFERED="1")
        env.pop("JAX_PLATFORMS", None)
        cmd = [sys.executable, str(HERE / "jax_loop.py"), "--worker", "--sizes", *map(str, sizes)]
        self.cores, self.cpus = cores, cpus
        self.cmd = ["taskset", "-c", cpus, *cmd]
        self.proc = subprocess.Popen(self.cmd, stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True, env=env)
        self.ready: dict = {}
        self.calls: dict = {}

    def wait_ready(self) -> None:
        self.ready = self._read()

    def _read(self) -> dict:
        line = self.proc.stdout.readline()
        if not line:
            raise RuntimeError(f"JAX worker {self.cmd} exited (rc {self.proc.wait()})")
        return json.loads(line)

    def ask(self, variant: str, n: int, calls: int) -> dict:
        self.proc.stdin.write(f"{variant} {n} {calls}\n")
        self.proc.stdin.flush()
        return self._read()

    def calibrate(self, variant: str, n: int, target_s: float) -> None:
        self.ask(variant, n, 1)  # warm (caches, allocator) after the compile
        s_per_call = self.ask(variant, n, 0)["s_per_call"]
        self.calls[(variant, n)] = max(1, int(round(target_s / s_per_call)))

    def block(self, variant: str, n: int) -> dict:
        return self.ask(variant, n, self.calls[(variant, n)])

    def close(self) -> None:
        try:
            self.proc.stdin.write("quit\n")
            self.proc.stdin.close()
        except OSError:
            pass
        self.proc.wait(timeout=30)


def native_block_fn(n: int, threads: int):
    """A step function (one vector step = 50 physics steps of n robots) of the native batch
    on the paper scenario with fixed gains K0: the loop jax_loop.py implements."""
    venv = ddmr_env.DDMRFaultVectorEnv(n, num_threads=threads, full_info=False, scenario="paper", gain_source="fixed")
    venv.reset(seed=0)
    actions = np.zeros((n, venv.single_action_space.shape[0]), np.float32)
    step = venv.step
    return venv, lambda: step(actions)


def bench_jax_vs_native(sizes, repeats: int, target_s: float, warmup_s: float) -> dict:
    """Per N: ns per physics step per robot of the native batch (1, 2 threads) and of the
    JAX loop (1, 2 cores), in interleaved rounds (order alternating)."""
    workers = {}
    if jax_available():
        log("   starting the JAX workers (compiling; not timed) ...")
        for c in (1, 2):
            workers[c] = JaxWorker(c, sizes)  # both compile at once
        for w in workers.values():
            w.wait_ready()
        log(
            "   JAX "
            + ", ".join(
                f"{c} core(s): affinity {w.ready['affinity']}, compile "
                + "/".join(f"{float(v):.1f}" for v in w.ready["compile_s"].values())
                + " s"
                for c, w in workers.items()
            )
        )
    out: dict = {"sizes": list(sizes), "jax": bool(workers), "per_n": {}}
    if workers:
        out["jax_ready"] = {c: w.ready for c, w in workers.items()}
    try:
        for n in sizes:
            venvs, fns = [], {}
            for t in (1, 2):
                venv, fn = native_block_fn(n, t)
                venvs.append(venv)
                fns[f"native{t}"] = fn
            # calibrate the native blocks like interleaved_rates does
            calls = {}
            for name, fn in fns.items():
                t0, k = time.perf_counter(), 0
                while True:
                    fn()
                    k += 1
                    el = time.perf_counter() - t0
                    if el >= warmup_s:
                        break
                calls[name] = max(1, int(round(target_s / (el / k))))
            for w in workers.values():
                for v in JAX_VARIANTS:
                    w.calibrate(v, n, target_s)
            ns = {k: [] for k in fns}
            ns.update({f"jax{c} {v}": [] for c in workers for v in JAX_VARIANTS})
            cpu = {f"jax{c} {v}": [] for c in workers for v in JAX_VARIANTS}
            names = list(ns)
            for rep in range(repeats):
                for name in names if rep % 2 == 0 else names[::-1]:
                    if name.startswith("native"):
                        fn, k = fns[name], calls[name]
                        t0 = time.perf_counter()
                        for _ in range(k):
                            fn()
                        ns[name].append((time.perf_counter() - t0) * 1e9 / (k * n * PHYS_PER_CONTROL))
                    else:
                        c, v = name[3:].split(" ")
                        r = workers[int(c)].block(v, n)
                        ns[name].append(r["ns"])
                        cpu[name].append(r["cpu_per_wall"])
            for venv in venvs:
                venv.close()
            out["per_n"][n] = {"ns": ns, "cpu": cpu}
            log(
                f"   N={n:5d}: "
                + ", ".join(f"{k} {med(v):,.1f}" for k, v in ns.items())
                + " ns/robot-step"
                + ("; JAX CPU/wall " + ", ".join(f"{k} {med(v):.2f}" for k, v in cpu.items()) if cpu else "")
            )
    finally:
        for w in workers.values():
            w.close()
    return out


def jax_setup_line(jv: dict) -> str:
    """The table header's description of section 7."""
    text = (
        "- Section 7: **native** = `DDMRFaultVectorEnv(N, num_threads=T, full_info=False, "
        'scenario="paper", gain_source="fixed")`, `step(zeros)` (50 physics steps per robot per call, '
        "observation, reward and autoreset included; every robot the paper scenario; kernel clone "
        f"`{kernel_target()}` on a CPU with {cpu_simd_flags()}); **JAX** = "
        "benchmarks/jax_loop.py (the same loop: ASMC, fixed K0, RK4 1 ms, float64, kinematic LOE + "
        "disturbance, no noise; every robot its own initial pose and fault k_R, k_L, onset), "
        "`jit(lax.scan)` over blocks of physics steps on (N,) arrays, its sin/cos/exp as vectorisable "
        "polynomials, state chained between calls, compile excluded, two variants: **per-instant** (the "
        "paper's reference and disturbance for every robot, evaluated once per RK4 node for all) and "
        "**per-robot** (every robot its own reference and disturbance parameters, evaluated per robot); "
        "ns per physics step per robot = wall / (steps × N); blocks of all variants interleaved per round, "
        "medians of the rounds. The single-env kernel of the same run is row 1a."
    )
    if not jv["jax"]:
        return text + " JAX not installed (`pip install -e .[bench]`): JAX rows not measured."
    parts = []
    for c, r in jv["jax_ready"].items():
        cpus, flags = JAX_BUDGETS[c]
        parts.append(
            f"{c} core{'s' if c > 1 else ''}: `taskset -c {cpus}`, XLA_FLAGS=`{flags}` (affinity seen by the "
            f"worker {r['affinity']}, {r['devices']} device(s); compile "
            + "/".join(f"{float(v):.1f}" for v in r["compile_s"].values())
            + f" s for {' / '.join(JAX_VARIANTS)} × N = {'/'.join(map(str, jv['sizes']))}, not timed)"
        )
    ready = next(iter(jv["jax_ready"].values()))
    text += f" jax {ready['jax']}; " + "; ".join(parts)
    if "sin_ns" in ready:
        text += (
            f". XLA:CPU's float64 `jnp.sin` alone costs {ready['sin_ns']:.1f} ns per element (1 core worker, "
            f"N = 1024, scan of 1000 steps), `jnp.tanh` {ready['tanh_ns']:.1f} ns, jax_loop.py's polynomial "
            f"sin and cos together {ready.get('sincos_ns', float('nan')):.1f} ns"
        )
    return text + "."


def kernel_target() -> str:
    """The batch kernel's clone the run-time dispatch picks here."""
    return getattr(ddmr_env._core, "BATCH_KERNEL_TARGET", "unknown")


def cpu_simd_flags() -> str:
    """The CPU's vector extensions that matter to the kernel and to XLA (/proc/cpuinfo)."""
    try:
        with open("/proc/cpuinfo") as f:
            flags = next((ln.split(":", 1)[1].split() for ln in f if ln.startswith("flags")), [])
    except OSError:
        return "unknown flags"
    wanted = ("sse2", "avx", "avx2", "fma", "avx512f", "avx512dq", "avx512vl")
    have = [w for w in wanted if w in flags]
    return " ".join(have) + ("" if "avx512f" in flags else " (no AVX-512)")


def jax_faster(r: dict, cores: int) -> list:
    """Per round, the faster of the two JAX variants on `cores` cores."""
    a, b = (r["ns"][f"jax{cores} {v}"] for v in JAX_VARIANTS)
    return [min(x, y) for x, y in zip(a, b)]


def jax_rows(row, jv: dict, quick: bool) -> None:
    """Section 7's rows and the issue's targets."""
    per = jv["per_n"]

    def m(n, k):
        v = per[n]["ns"].get(k)
        return med(v) if v else float("nan")

    for n in jv["sizes"]:
        r = per[n]
        res = f"native T=1 **{m(n, 'native1'):,.1f}**, T=2 {m(n, 'native2'):,.1f}"
        if jv["jax"]:
            for v in JAX_VARIANTS:
                res += (
                    f"; JAX {v} 1 core **{m(n, f'jax1 {v}'):,.1f}**, 2 cores {m(n, f'jax2 {v}'):,.1f} "
                    f"(CPU s per wall s {med(r['cpu'][f'jax1 {v}']):.2f}, {med(r['cpu'][f'jax2 {v}']):.2f})"
                )
            res += (
                f" ns per physics step per robot; faster JAX / native (1 core / 1 thread) "
                f"{med_ratio(jax_faster(r, 1), r['ns']['native1']):.2f}×"
            )
        else:
            res += " ns per physics step per robot; JAX not measured"
        row(f"7 N={n}", "native batch (T threads) vs JAX loop (cores), ns per physics step per robot", res)
    big = [n for n in jv["sizes"] if n >= 1024]
    if not big:
        return
    worst_ns = max(m(n, "native1") for n in big)
    row(
        "7 ns",
        f"… native, 1 thread, N ≥ 1024 (worst of N = {', '.join(map(str, big))})",
        f"**{worst_ns:,.1f} ns** per physics step per robot",
        f"≤ {T_BATCH_NS:g} ns",
        status(worst_ns <= T_BATCH_NS),
    )
    if jv["jax"]:
        vs = min(med_ratio(jax_faster(per[n], 1), per[n]["ns"]["native1"]) for n in big)
        row(
            "7 jax",
            "… faster JAX variant on one core / native one thread, N ≥ 1024 (worst N; per-round ratios)",
            f"**{vs:.2f}×** (native faster if > 1)",
            f"≥ {T_VS_JAX:g}×",
            status(vs >= T_VS_JAX),
        )
    sc = min(med_ratio(per[n]["ns"]["native1"], per[n]["ns"]["native2"]) for n in big)
    row(
        "7 sc",
        "… native two threads / one thread, N ≥ 1024 (worst N)",
        f"**{sc:.2f}×**",
        f"≥ {T_BATCH_SCALING:g}×",
        status(sc >= T_BATCH_SCALING),
    )


# ----------------------------------------------------------------------------------
# main
# ----------------------------------------------------------------------------------
def cpu_jiffies():
    """(busy, total) CPU seconds of the whole machine from /proc/stat, or None."""
    try:
        with open("/proc/stat") as f:
            v = [int(x) for x in f.readline().split()[1:]]
    except (OSError, ValueError):
        return None
    hz = os.sysconf("SC_CLK_TCK")
    idle = v[3] + (v[4] if len(v) > 4 else 0)
    total = sum(v[:8])
    return (total - idle) / hz, total / hz


def cores_obtainable(threads: int = 2, seconds: float = 0.3) -> float:
    """CPU seconds per wall second that ``threads`` GIL-free busy threads (hashlib on a
    large buffer) obtain right now: ~2 on an idle 2-core machine, ~1 if other processes
    hold a core. Tells whether a 2-thread scaling row could scale at all."""
    import hashlib
    import threading

    buf = b"\0" * (4 << 20)
    stop = time.perf_counter() + seconds

    def burn():
        while time.perf_counter() < stop:
            hashlib.sha256(buf).digest()

    o0, w0 = os.times(), time.perf_counter()
    ts = [threading.Thread(target=burn) for _ in range(threads)]
    for t in ts:
        t.start()
    for t in ts:
        t.join()
    o1, w = os.times(), time.perf_counter() - w0
    return ((o1.user + o1.system) - (o0.user + o0.system)) / w


def main(argv: Optional[Sequence[str]] = None) -> int:
    args = parse_args(argv)
    q = args.quick

    t_start = time.perf_counter()
    load0 = os.getloadavg()
    probe0 = cores_obtainable()
    cpu0, own0 = cpu_jiffies(), os.times()
    ncpu = os.cpu_count() or 1
    try:
        naff = len(os.sched_getaffinity(0))
    except AttributeError:
        naff = ncpu

    # Sizes: quick vs full.
    K_EPIS = 12 if q else 150
    PY_SECONDS, PY_REPS, PY_RUST = (2.0, 3, 3) if q else (20.0, 5, 15)
    SE_EPIS = 12 if q else 90
    V_REPS, V_TARGET, V_WARM = (3, 0.1, 0.08) if q else (5, 0.5, 0.3)
    PPO_STEPS, PPO_REPS = (PPO_KW["n_steps"] * PPO_ENVS, 1) if q else (8 * PPO_KW["n_steps"] * PPO_ENVS, 3)
    J_REPS, J_TARGET = (3, 0.15) if q else (5, 0.5)

    if not args.only_jax:
        log("1. Rust kernel ...")
        kern = bench_rust_kernels(
            {"fixed": ("fixed", "paper"), "nn": ("nn_tuner", "paper"), "random": ("agent", "random")}, K_EPIS, 2
        )
        k_fixed, k_nn, k_rand = kern["fixed"], kern["nn"], kern["random"]
        log(f"   fixed {k_fixed['median']:.1f} ns, nn {k_nn['median']:.1f} ns, random {k_rand['median']:.1f} ns")

        log("2. pure Python loop ...")
        py = bench_pure_python(PY_SECONDS, PY_REPS, PY_RUST)
        log(f"   {py['median']:.0f} ns/step, Rust {py['rust_ns']:.0f} ns/step, speed-up {py['speedup']:.1f}x")
        pyn = bench_pure_python(PY_SECONDS, PY_REPS, PY_RUST, numpy_state=True)
        log(f"   NumPy state: {pyn['median']:.0f} ns/step, speed-up {pyn['speedup']:.1f}x")

        log("3. single env ...")
        se = bench_single_env(SE_EPIS, 2)
        log(
            f"   env.step {se['full_us']:.2f} us, core.step {se['core_us']:.2f} us, kernel {se['kern_us']:.2f} us, "
            f"overhead {se['overhead_us']:.2f} us"
        )

        log("4. DDMRFaultVectorEnv ...")
        vec = {}
        for n in (1, 16, 256, 4096):
            vec[n] = bench_vector(
                n,
                {"t1": dict(num_threads=1, full_info=False), "t2": dict(num_threads=2, full_info=False)},
                V_REPS,
                V_TARGET,
                V_WARM,
            )
            log(
                f"   N={n:5d}: T=1 {med(vec[n]['t1']):,.0f}, T=2 {med(vec[n]['t2']):,.0f}, "
                f"kernel {med(vec[n]['kernel']):,.0f} env-steps/s"
            )
        vec_fi = bench_vector(
            256,
            {f"{fi}{t}": dict(num_threads=t, full_info=fi == "fi") for t in (1, 2) for fi in ("no", "fi")},
            V_REPS,
            V_TARGET,
            V_WARM,
        )
        log("   N=256 full_info: " + ", ".join(f"{k} {med(v):,.0f}" for k, v in vec_fi.items()))

        log("5. SyncVectorEnv ...")
        sync16 = bench_sync_vs_native(16, V_REPS, V_TARGET, V_WARM)
        log(
            f"   N=16: sync {med(sync16['sync']):,.0f}, native T=1 {med(sync16['t1']):,.0f}, "
            f"T=2 {med(sync16['t2']):,.0f} env-steps/s"
        )

        log("6. SB3 PPO ...")
        ppo = bench_ppo(PPO_STEPS, PPO_REPS, args.torch_threads)

    jv = None
    if not args.no_jax:
        log("7. native batch vs JAX (issue 11) ...")
        jv = bench_jax_vs_native(JAX_SIZES_QUICK if q else JAX_SIZES, J_REPS, J_TARGET, V_WARM)

    load1 = os.getloadavg()
    cpu1, own1 = cpu_jiffies(), os.times()
    probe1 = cores_obtainable()
    total_s = time.perf_counter() - t_start
    own_cpu = (own1.user + own1.system) - (own0.user + own0.system)
    others = ((cpu1[0] - cpu0[0]) - own_cpu) / total_s if cpu0 and cpu1 else float("nan")

    # --- derived numbers -----------------------------------------------------------
    def rate(n, t):
        return med(vec[n][f"t{t}"])

    def eff(n, t):
        """Per-thread rate / bare kernel rate, paired per round (the kernel blocks run
        interleaved with the vector env's, on one thread)."""
        return med_ratio([x / t for x in vec[n][f"t{t}"]], vec[n]["kernel"])

    def scal(n):
        return med_ratio(vec[n]["t2"], vec[n]["t1"])

    import stable_baselines3
    import torch

    versions = (
        f"Python {platform.python_version()}, numpy {np.__version__}, torch {torch.__version__}, "
        f"stable-baselines3 {stable_baselines3.__version__}, gymnasium {gym.__version__}, "
        f"ddmr_env {ddmr_env.__version__}"
    )
    cmd = shlex.join(getattr(sys, "orig_argv", [sys.executable] + sys.argv))
    mode = "quick: `--quick` smoke test, few repeats, short runs" if q else "full"
    # The load average counts this benchmark itself: judge by the other processes and the probe.
    busy = others > 0.25 or min(probe0, probe1) < 1.8

    lines = []
    lines.append(f"## ddmr_env throughput ({mode})")
    lines.append("")
    lines.append(
        f"- Command: `{cmd}` (cwd `{os.getcwd()}`), {time.strftime('%Y-%m-%d %H:%M:%S %Z')}, whole run {total_s:.0f} s"
    )
    lines.append(
        f"- Machine: {cpu_model()}, {ncpu} logical cores ({naff} usable), {platform.system()} "
        f"{platform.release()} {platform.machine()}"
    )
    lines.append(f"- Software: {versions}")
    lines.append(
        f"- Load: os.getloadavg() (1/5/15 min) start {load0[0]:.2f}/{load0[1]:.2f}/{load0[2]:.2f}, "
        f"end {load1[0]:.2f}/{load1[1]:.2f}/{load1[2]:.2f}; other processes used {others:.2f} of the "
        f"{ncpu} cores on average during the run (/proc/stat minus this process); 2 busy GIL-free "
        f"threads obtained {probe0:.2f} (start) / {probe1:.2f} (end) cores"
        + (" — **machine busy: numbers noisy, 2-thread rows least reliable**" if busy else "")
    )
    lines.append(
        f"- Setup: episode {EPISODE_SECONDS:g} s, RK4 dt = {PHYSICS_DT * 1e3:g} ms, control period "
        f"{CONTROL_PERIOD * 1e3:g} ms (= {PHYS_PER_CONTROL} physics steps per env-step / control step); "
        "time.perf_counter; warm-ups first; medians of repeats, compared quantities measured in "
        "interleaved rounds and their ratios/differences taken per round (median); targets judged on "
        "those medians; minima shown for reference."
    )
    if not args.only_jax:
        lines.append(
            f'- PPO: torch.set_num_threads({args.torch_threads}), `PPO("MlpPolicy", venv, device="cpu", '
            "seed=0, "
            + ", ".join(f"{k}={v}" for k, v in PPO_KW.items())
            + f")` for every row, {PPO_ENVS} envs, timed `learn({PPO_STEPS})` × {PPO_REPS} (fresh model each, "
            "rows interleaved, after one untimed warm-up rollout each); frames/s = model.num_timesteps / wall."
        )
        lines.append(
            "- Bare kernel rate per thread = 1 / (50 × ns per physics step): `Sim.run_episode` on the `random` "
            "scenario, timed in blocks interleaved with each vector env's blocks (one thread)."
        )
    if jv is not None:
        lines.append(jax_setup_line(jv))
    lines.append("")
    lines.append("| # | Measurement | Result | Target | Status |")
    lines.append("|---|---|---|---|---|")

    def row(num, what, result, target="", st=""):
        lines.append(f"| {num} | {what} | {result} | {target} | {st} |")

    if not args.only_jax:
        row(
            "1a",
            f'Rust loop, ASMC, fixed gains K0, 1 ms RK4, paper scenario (`Sim(cfg, "paper")` + reset + '
            f"`run_episode([0,0,0])`, {K_EPIS} × 20 s episodes)",
            f"**{k_fixed['median']:.1f} ns/step** median (min {k_fixed['min']:.1f}); "
            f"{sig(1e9 / k_fixed['median'])} physics steps/s",
            f"≤ {T_NS_PER_STEP:g} ns/step",
            status(k_fixed["median"] <= T_NS_PER_STEP),
        )
        row(
            "1b",
            "… same, gain_source=nn_tuner",
            f"**{k_nn['median']:.1f} ns/step** median (min {k_nn['min']:.1f}); "
            f"{med_ratio(k_nn['ns'], k_fixed['ns']):.2f}× row 1a",
        )
        row(
            "1c",
            "… ASMC, agent gains a = 0, `random` scenario (different draw each episode; the vector env's kernel)",
            f"{k_rand['median']:.1f} ns/step median (min {k_rand['min']:.1f}); "
            f"{med_ratio(k_rand['ns'], k_fixed['ns']):.2f}× row 1a"
            + (f"; {k_rand['diverged']} of {k_rand['episodes']} episodes diverged early" if k_rand["diverged"] else ""),
        )
        row(
            "2",
            f"Pure-Python loop (pure_python_loop.py, ASMC fixed, {py['seconds']:g} s episodes × {py['repeats']}, "
            f"each paired with {PY_RUST} Rust episodes)",
            f"{sig(py['sps'])} physics steps/s, {sig(py['median'])} ns/step (min {sig(py['min'])}); Rust alongside "
            f"{py['rust_ns']:.0f} ns/step; Rust/Python speed-up **{py['speedup']:.0f}×** (min/min {py['speedup_min']:.0f}×)",
            f"≥ {T_SPEEDUP:g}×",
            status(py["speedup"] >= T_SPEEDUP),
        )
        row(
            "2b",
            f"… the same loop with its RK4 state in a NumPy array (a straightforward NumPy implementation; "
            f"{pyn['seconds']:g} s episodes × {pyn['repeats']})",
            f"{sig(pyn['sps'])} physics steps/s, {sig(pyn['median'])} ns/step (min {sig(pyn['min'])}); Rust alongside "
            f"{pyn['rust_ns']:.0f} ns/step; Rust/Python speed-up **{pyn['speedup']:.0f}×** (min/min {pyn['speedup_min']:.0f}×)",
            f"≥ {T_SPEEDUP:g}×",
            status(pyn["speedup"] >= T_SPEEDUP),
        )
        row(
            "3a",
            'Single env `gym.make("DDMRFault-v0", scenario="paper", gain_source="fixed")`, `env.step(float32 zeros)`',
            f"{sig(1e6 / se['full_us'])} control steps/s ({se['full_us']:.2f} µs/step, min {se['full_us_min']:.2f}); "
            f"{sig(CONTROL_PERIOD * 1e6 / se['full_us'])} simulated s per wall s",
        )
        row(
            "3b",
            "… `env.unwrapped.core.step(float64 array)` alone; bare kernel (`run_episode`/400) alongside",
            f"core.step {se['core_us']:.2f} µs (min {se['core_us_min']:.2f}); kernel {se['kern_us']:.2f} µs per "
            f"control step (min {se['kern_us_min']:.2f}); binding + obs/reward/info dict = "
            f"{se['binding_us']:.2f} µs (min−min {se['binding_us_minpair']:.2f})",
        )
        row(
            "3c",
            f"… Python overhead of one gym.make step = 3a − 3b (per interleaved 400-step episode, median of {se['pairs']})",
            f"**{se['overhead_us']:.2f} µs** (min−min {se['overhead_us_minpair']:.2f}); whole env.step − kernel = "
            f"{se['total_us']:.2f} µs",
            f"≤ {T_OVERHEAD_US:g} µs",
            status(se["overhead_us"] <= T_OVERHEAD_US),
        )
        for n in (1, 16, 256, 4096):
            res = (
                f"T=1: {sig(rate(n, 1))} env-steps/s ({eff(n, 1) * 100:.0f} % of kernel); "
                f"T=2: {sig(rate(n, 2))} ({eff(n, 2) * 100:.0f} % of kernel per thread); "
                f"2-vs-1 **{scal(n):.2f}×**; kernel alongside {sig(med(vec[n]['kernel']))}/s per thread"
            )
            row(f"4 N={n}", f'`DDMRFaultVectorEnv({n}, num_threads=T, full_info=False, scenario="random")`', res)
        row(
            "4 sc",
            "… N = 4096: 2-thread scaling",
            f"**{scal(4096):.2f}×**",
            f"≥ {T_SCALING:g}×",
            status(scal(4096) >= T_SCALING),
        )
        e1, e2 = eff(4096, 1), eff(4096, 2)
        row(
            "4 eff",
            "… N = 4096: per-thread rate / bare kernel rate (T=1 and T=2; both must pass)",
            f"**{e1 * 100:.0f} %** (T=1), **{e2 * 100:.0f} %** (T=2)",
            f"≥ {T_KERNEL_FRAC * 100:.0f} %",
            status(min(e1, e2) >= T_KERNEL_FRAC),
        )
        parts = []
        for t in (1, 2):
            fi, no = vec_fi[f"fi{t}"], vec_fi[f"no{t}"]
            cost_us = (1 / med(fi) - 1 / med(no)) * 1e6 * 256
            parts.append(
                f"T={t}: {sig(med(fi))} env-steps/s vs {sig(med(no))} without = "
                f"{med_ratio(fi, no):.2f}× ({cost_us:+.0f} µs per 256-env step)"
            )
        row(
            "4 info",
            "… N = 256 with full_info=True (batched info dict every step), interleaved with full_info=False",
            "; ".join(parts),
        )
        s16 = med(sync16["sync"])
        row(
            "5",
            '`gym.make_vec("DDMRFault-v0", num_envs=16, vectorization_mode="sync")` (scenario random)',
            f"{sig(s16)} env-steps/s; DDMRFaultVectorEnv(16) alongside: {sig(med(sync16['t1']))} (T=1, "
            f"{med_ratio(sync16['t1'], sync16['sync']):.2f}× sync), {sig(med(sync16['t2']))} (T=2, "
            f"{med_ratio(sync16['t2'], sync16['sync']):.2f}× sync)",
        )
        z = ppo["zero"]
        row(
            "6a",
            f"SB3 PPO, zero-cost env (same Box spaces, zeros, 400-step episodes), DummyVecEnv of {PPO_ENVS}",
            f"{sig(z)} frames/s",
        )
        row(
            "6b",
            f'SB3 PPO, DummyVecEnv of {PPO_ENVS} `gym.make("DDMRFault-v0")`',
            f"{sig(ppo['dummy'])} frames/s ({ppo['ratio_median']['dummy'] * 100:.0f} % of zero-cost)",
        )
        row(
            "6c",
            f"SB3 PPO, `DDMRVecEnv({PPO_ENVS}, num_threads=0)` (all cores: the pool's threads sleep "
            "during inference and pay a wake-up each step)",
            f"{sig(ppo['ddmr_t0'])} frames/s ({ppo['ratio_median']['ddmr_t0'] * 100:.0f} % of zero-cost)",
        )
        pr = ppo["ratio_median"]["ddmr"]
        per_rep = ", ".join(f"{x * 100:.0f}" for x in ppo["ratios"]["ddmr"])
        krate = med(vec[16]["kernel"] + vec[256]["kernel"])
        row(
            "6d",
            f"SB3 PPO, `DDMRVecEnv({PPO_ENVS})` (default num_threads=1: serial on the calling thread) / zero-cost",
            f"{sig(ppo['ddmr'])} frames/s = **{pr * 100:.0f} %** of zero-cost (per repeat: {per_rep} %); "
            f"{med_ratio(ppo['fps']['ddmr'], ppo['fps']['dummy']):.2f}× DummyVecEnv; ceiling if the env cost only "
            f"the bare kernel (row 4) on 1 / 2 threads: {100 / (1 + z / krate):.0f} / {100 / (1 + z / (2 * krate)):.0f} %",
            f"≥ {T_PPO_FRAC * 100:.0f} %",
            status(pr >= T_PPO_FRAC),
        )
    if jv is not None:
        jax_rows(row, jv, q)

    text = "\n".join(lines) + "\n"
    print(text)
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    from ddmr_env._atomic import write_text

    write_text(out, text)
    log(f"wrote {out} ({total_s:.0f} s)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
