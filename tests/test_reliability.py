"""Faults a user's machine adds (issue 24; README "Reliability"): a fork after the
vector env's threads started, Ctrl-C inside a long core call, and a second thread on a
busy env. Each would hang or lose its message without its fix, so every test here runs
the risky part in a child process (or a thread) with a deadline, and fails instead of
hanging.
"""

from __future__ import annotations

import multiprocessing as mp
import os
import signal
import subprocess
import sys
import textwrap
import threading
import time
import warnings

import numpy as np
import pytest

from ddmr_env import DDMRFaultEnv, DDMRFaultVectorEnv

#: How long a child may take for work that takes well under a second when it works.
DEADLINE_S = 60.0


# --- fork ------------------------------------------------------------------------------


def _actions(n: int, seed: int = 0) -> np.ndarray:
    return np.random.default_rng(seed).uniform(-1, 1, (n, 3)).astype(np.float32)


def _fork(child) -> bytes:
    """Runs ``child()`` (returning bytes) in a forked copy of this process; its bytes,
    or a failure if it does not finish within DEADLINE_S (then it is killed)."""
    r, w = os.pipe()
    with warnings.catch_warnings():
        # Python 3.12 warns that forking a process with threads may deadlock the child:
        # that is the fault under test.
        warnings.simplefilter("ignore", DeprecationWarning)
        pid = os.fork()
    if pid == 0:  # the child: never return into pytest
        code = 1
        try:
            os.close(r)
            os.write(w, child())
            code = 0
        finally:
            os._exit(code)
    os.close(w)
    deadline = time.monotonic() + DEADLINE_S
    while True:
        done, status = os.waitpid(pid, os.WNOHANG)
        if done:
            break
        if time.monotonic() > deadline:
            os.kill(pid, signal.SIGKILL)
            os.waitpid(pid, 0)
            os.close(r)
            pytest.fail(f"the forked child did not finish within {DEADLINE_S:.0f} s (hung)")
        time.sleep(0.01)
    out = b""
    while chunk := os.read(r, 1 << 16):
        out += chunk
    os.close(r)
    assert os.waitstatus_to_exitcode(status) == 0, "the forked child failed"
    return out


@pytest.mark.parametrize("num_threads", [2, 0])
def test_vector_env_stepped_before_a_fork_steps_in_the_child(num_threads):
    env = DDMRFaultVectorEnv(64, num_threads=num_threads, episode_seconds=2.0)
    env.reset(seed=3)
    env.step(_actions(64, 0))

    def step_bytes() -> bytes:
        obs, reward, *_ = env.step(_actions(64, 1))
        return obs.tobytes() + reward.tobytes()

    child = _fork(step_bytes)
    assert child == step_bytes(), "the child's step differs from the parent's"
    env.close()


def test_vector_env_built_in_a_child_of_a_threaded_parent_steps():
    # The parent has used the all-cores pool; the child builds its own env.
    parent = DDMRFaultVectorEnv(64, num_threads=0, episode_seconds=2.0)
    parent.reset(seed=0)
    parent.step(_actions(64))

    def fresh() -> bytes:
        env = DDMRFaultVectorEnv(64, num_threads=0, episode_seconds=2.0)
        env.reset(seed=5)
        return env.step(_actions(64, 2))[0].tobytes()

    assert _fork(fresh) == fresh()


def test_sb3_vec_env_with_threads_steps_after_a_fork():
    from ddmr_env.sb3 import DDMRVecEnv

    venv = DDMRVecEnv(16, num_threads=2, episode_seconds=2.0)
    venv.seed(1)
    venv.reset()
    venv.step(_actions(16))

    def step_bytes() -> bytes:
        return venv.step(_actions(16, 1))[0].tobytes()

    assert _fork(step_bytes) == step_bytes()


# Module level, so that the pool's children inherit it by the fork.
_PARENT_ENV: dict = {}


def _step_inherited(seed: int) -> bytes:
    env = _PARENT_ENV["env"]
    env.reset(seed=seed)
    return env.step(_actions(64, seed))[0].tobytes()


def test_multiprocessing_fork_pool_over_a_vector_env_built_in_the_parent():
    env = DDMRFaultVectorEnv(64, num_threads=2, episode_seconds=2.0)
    env.reset(seed=0)
    env.step(_actions(64))
    _PARENT_ENV["env"] = env
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", DeprecationWarning)
            pool = mp.get_context("fork").Pool(2)
        try:
            got = pool.map_async(_step_inherited, [11, 12]).get(timeout=DEADLINE_S)
        except mp.TimeoutError:
            pytest.fail(f"the pool's workers did not step the inherited env within {DEADLINE_S:.0f} s (hung)")
        finally:
            pool.terminate()
            pool.join()
        assert got == [_step_inherited(11), _step_inherited(12)]
    finally:
        _PARENT_ENV.clear()


def test_async_vector_env_over_envs_built_in_a_threaded_parent():
    import gymnasium as gym

    # A threaded batch has run in this process before the AsyncVectorEnv forks it.
    batch = DDMRFaultVectorEnv(64, num_threads=2, episode_seconds=2.0)
    batch.reset(seed=0)
    batch.step(_actions(64))
    envs = [DDMRFaultEnv(scenario="random", episode_seconds=2.0) for _ in range(2)]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DeprecationWarning)
        async_env = gym.vector.AsyncVectorEnv([lambda e=e: e for e in envs], context="fork")
    sync_env = gym.vector.SyncVectorEnv([lambda: DDMRFaultEnv(scenario="random", episode_seconds=2.0)] * 2)
    try:
        acts = _actions(2, 4)
        try:
            async_env.reset_async(seed=4)
            a_obs, _ = async_env.reset_wait(timeout=DEADLINE_S)
            async_env.step_async(acts)
            a = async_env.step_wait(timeout=DEADLINE_S)
        except mp.TimeoutError:
            pytest.fail(f"the AsyncVectorEnv's workers did not answer within {DEADLINE_S:.0f} s (hung)")
        s_obs, _ = sync_env.reset(seed=4)
        assert a_obs.tobytes() == s_obs.tobytes()
        s = sync_env.step(acts)
        assert a[0].tobytes() == s[0].tobytes() and a[1].tobytes() == s[1].tobytes()
    finally:
        async_env.close(terminate=True)
        sync_env.close()
        batch.close()


# --- Ctrl-C in a long core call ---------------------------------------------------------

#: Child scripts: each prints "go" right before its long call, and on KeyboardInterrupt
#: the time it caught it (time.monotonic, the same clock in every process), then checks
#: that the env recovers and prints "recovered".
_LONG_CALLS = {
    "run_episode": """
        from ddmr_env import _core
        cfg = '{"gain_source": "fixed", "episode_seconds": 100000.0}'
        sim = _core.Sim(cfg, "paper")
        sim.reset(0)
        def long_call():
            sim.run_episode([0.0, 0.0, 0.0])
        def recover():
            fresh = _core.Sim(cfg, "paper")
            a, b = sim.reset(1)[0], fresh.reset(1)[0]
            assert a.tobytes() == b.tobytes()
            for _ in range(5):
                assert sim.step(np.zeros(3))[0].tobytes() == fresh.step(np.zeros(3))[0].tobytes()
    """,
    "evaluate": """
        import ddmr_env
        def long_call():
            ddmr_env.evaluate("fixed", suite="paper", progress=False, episode_seconds=100000.0)
        def recover():
            r = ddmr_env.evaluate("fixed", suite="paper", progress=False, episode_seconds=2.0)
            assert r["episodes"][0]["steps"] == 40
    """,
    "batch_step": """
        from ddmr_env import DDMRFaultVectorEnv
        # 10000 physics steps per control step: one step of 4096 envs is 4.1e7 physics
        # steps (several seconds even on two fast cores), in 630 rounds.
        kw = dict(num_threads=THREADS, control_period=10.0, episode_seconds=20.0, scenario="paper")
        env = DDMRFaultVectorEnv(4096, **kw)
        env.reset(seed=0)
        acts = np.zeros((4096, 3), np.float32)
        def long_call():
            env.step(acts)
        def recover():
            try:
                env.step(acts)
                raise AssertionError("an interrupted batch stepped without a reset")
            except RuntimeError as e:
                assert "interrupted" in str(e) and "reset" in str(e), e
            fresh = DDMRFaultVectorEnv(8, **kw)
            a = env.reset(seed=2)[0][:8]
            assert a.tobytes() == fresh.reset(seed=2)[0].tobytes()
    """,
    "plan_episode": """
        import json
        from ddmr_env import _core
        from ddmr_env.env import build_config
        cfg = build_config(action_mode="gains", episode_seconds=1000.0, gain_source="agent")
        sc = _core.preset_json("paper")
        def long_call():
            _core.plan_episode(cfg, sc, 0, "oracle", "{}")
        def recover():
            short = build_config(action_mode="gains", episode_seconds=0.5, gain_source="agent")
            m = _core.plan_episode(short, sc, 0, "oracle", json.dumps({"samples": 4, "horizon": 4}))
            assert m["duration"] > 0
    """,
    "evaluate_planner_threads": """
        import ddmr_env
        def long_call():
            ddmr_env.evaluate("oracle", suite="test", progress=False, num_threads=2, limit=4,
                              episode_seconds=20.0, planner_samples=64, planner_iterations=4)
        def recover():
            r = ddmr_env.evaluate("oracle", suite="paper", progress=False, episode_seconds=0.5,
                                  planner_samples=4, planner_horizon=4)
            assert len(r["episodes"]) == 1
    """,
}

for _threads in (1, 2):
    _LONG_CALLS[f"batch_step_threads_{_threads}"] = _LONG_CALLS["batch_step"].replace("THREADS", str(_threads))
del _LONG_CALLS["batch_step"]

# The child installs Python's own Ctrl-C handler first: a process started in the
# background by a non-interactive shell (`make test &`, a CI runner) inherits SIGINT
# ignored, and Python then keeps it ignored, which is not the interactive session the
# test is about.
_CHILD = """
import signal, sys, time
signal.signal(signal.SIGINT, signal.default_int_handler)
import numpy as np
{setup}
print("go", time.monotonic(), flush=True)
try:
    long_call()
    print("finished", time.monotonic(), flush=True)
except KeyboardInterrupt:
    print("interrupted", time.monotonic(), flush=True)
recover()
print("recovered", flush=True)
"""


@pytest.mark.parametrize("call", list(_LONG_CALLS))
def test_ctrl_c_interrupts_a_long_core_call_within_half_a_second(call):
    script = _CHILD.format(setup=textwrap.dedent(_LONG_CALLS[call]))
    child = subprocess.Popen([sys.executable, "-c", script], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        line = child.stdout.readline().split()
        assert line and line[0] == "go", f"the child did not start: {line} {child.stderr.read()}"
        time.sleep(1.5)  # well inside the long call, which runs for minutes uninterrupted
        assert child.poll() is None, f"the long call ended by itself: {child.communicate()}"
        sent = time.monotonic()
        child.send_signal(signal.SIGINT)
        # The 0.5 s bound is checked below; a child that ignores the signal is killed here.
        try:
            out, err = child.communicate(timeout=20.0)
        except subprocess.TimeoutExpired:
            child.kill()
            child.communicate()
            pytest.fail(f"{call}: Ctrl-C was not honoured within 20 s")
    finally:
        if child.poll() is None:
            child.kill()
            child.communicate()
    lines = [ln.split() for ln in out.splitlines()]
    assert lines and lines[0][0] == "interrupted", f"{call}: {out!r} {err[-2000:]}"
    delay = float(lines[0][1]) - sent
    assert delay < 0.5, f"{call}: KeyboardInterrupt {delay:.2f} s after SIGINT"
    assert ["recovered"] in lines, f"{call}: the env did not recover: {out!r} {err[-2000:]}"
    assert child.returncode == 0, err[-2000:]


# --- a second thread on a busy env ------------------------------------------------------


def test_a_second_thread_on_a_busy_vector_env_is_told_to_use_its_own():
    # One step of 1024 envs at 10000 physics steps per control step takes seconds, with
    # the GIL released: long enough for a second thread to call in meanwhile.
    env = DDMRFaultVectorEnv(1024, num_threads=1, control_period=10.0, episode_seconds=20.0, scenario="paper")
    env.reset(seed=0)
    acts = np.zeros((1024, 3), np.float32)
    busy = threading.Event()
    errors: list = []

    def long_step() -> None:
        busy.set()
        try:
            env.step(acts)
        except Exception as e:  # pragma: no cover - reported below
            errors.append(e)

    t = threading.Thread(target=long_step)
    t.start()
    busy.wait()
    time.sleep(0.3)
    assert t.is_alive(), "the first thread's step ended too soon to test"
    for call in (lambda: env.step(acts), lambda: env.reset(seed=1), lambda: env.metrics(0)):
        with pytest.raises(RuntimeError) as exc:
            call()
        msg = str(exc.value)
        for part in ("another thread", "not shared between threads", "its own env", "num_threads"):
            assert part in msg, f"{part!r} not in {msg!r}"
    assert t.is_alive(), "the first thread's step ended before the second thread's calls"
    t.join(DEADLINE_S)
    assert not t.is_alive() and not errors, errors
    env.close()


def test_a_single_env_in_one_thread_each_is_fine():
    # What the message recommends: one env per thread.
    envs = [DDMRFaultVectorEnv(8, num_threads=1, episode_seconds=1.0) for _ in range(2)]
    outs: list = [None, None]

    def run(i: int) -> None:
        envs[i].reset(seed=0)
        outs[i] = [envs[i].step(_actions(8, k))[0].tobytes() for k in range(10)]

    ts = [threading.Thread(target=run, args=(i,)) for i in range(2)]
    for t in ts:
        t.start()
    for t in ts:
        t.join(DEADLINE_S)
    assert outs[0] == outs[1] and outs[0] is not None
