"""Vector environments (ENV.md "Vector environments"): ``DDMRFaultVectorEnv`` (a
Gymnasium ``VectorEnv``) and ``ddmr_env.sb3.DDMRVecEnv`` (a stable-baselines3
``VecEnv``) against N single ``gymnasium.make("DDMRFault-v0")`` envs with the same
seeds, Gymnasium's own ``SyncVectorEnv``, SB3's wrappers, pickling, bad input and
serial vs parallel stepping.

Seeding contract (SyncVectorEnv's): ``reset(seed=s)`` seeds env i with ``s + i``; each
autoreset is a single env's ``reset()`` without a seed.
"""

from __future__ import annotations

import copy
import pickle
import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_space_limit, data_equivalence
from gymnasium.vector import AutoresetMode, SyncVectorEnv
from gymnasium.vector.utils import batch_space, iterate

import ddmr_env
from ddmr_env import DDMRFaultVectorEnv

ENV_ID = "DDMRFault-v0"
ARRAY_KEYS = ("pose", "ref_pose", "errors", "velocity", "gains", "torques")
REWARD_TERMS = ("position", "heading", "torque", "smoothness", "divergence")
INFO_KEYS = ("t",) + ARRAY_KEYS + ("fault", "params", "reward_terms", "diverged")
MODES = ("next_step", "same_step")
GYM_MODES = {"next_step": AutoresetMode.NEXT_STEP, "same_step": AutoresetMode.SAME_STEP}


# --- helpers ------------------------------------------------------------------------


def bits(x, dtype=np.float64) -> bytes:
    return np.asarray(x, dtype=dtype).tobytes()


def assert_f64(a, b, what):
    assert bits(a) == bits(b), f"{what}: {float(a)!r} != {float(b)!r}"


def assert_arr(a, b, what):
    a, b = np.asarray(a), np.asarray(b)
    assert a.dtype == b.dtype, f"{what}: dtype {a.dtype} != {b.dtype}"
    assert a.shape == b.shape, f"{what}: shape {a.shape} != {b.shape}"
    assert a.tobytes() == b.tobytes(), f"{what}: differ\n{a}\n{b}"


def assert_same(a, b, what="root"):
    """Recursive bitwise equality of nested dicts / lists / (object) arrays / scalars."""
    if isinstance(a, dict):
        assert isinstance(b, dict), f"{what}: {type(a)} vs {type(b)}"
        assert a.keys() == b.keys(), f"{what}: keys {sorted(a)} != {sorted(b)}"
        for k in a:
            assert_same(a[k], b[k], f"{what}[{k!r}]")
    elif isinstance(a, np.ndarray) and a.dtype == object:
        assert isinstance(b, np.ndarray) and b.dtype == object and a.shape == b.shape, what
        for k, (x, y) in enumerate(zip(a, b)):
            assert_same(x, y, f"{what}[{k}]")
    elif isinstance(a, np.ndarray):
        assert_arr(a, b, what)
    elif isinstance(a, (list, tuple)):
        assert isinstance(b, (list, tuple)) and len(a) == len(b), f"{what}: {a!r} vs {b!r}"
        for k, (x, y) in enumerate(zip(a, b)):
            assert_same(x, y, f"{what}[{k}]")
    elif isinstance(a, (float, np.floating)) and not isinstance(a, bool):
        assert isinstance(b, (float, np.floating)), f"{what}: {a!r} vs {b!r}"
        assert_f64(a, b, what)
    else:
        assert a == b and type(a) is type(b), f"{what}: {a!r} != {b!r}"


def assert_vec_info_row(vinfo, i, sinfo, what, kind=True):
    """Row i of a batched (Gymnasium-style) info equals a single env's info."""
    assert_f64(vinfo["t"][i], sinfo["t"], f"{what} t")
    for k in ARRAY_KEYS:
        assert_arr(vinfo[k][i], np.asarray(sinfo[k], np.float64), f"{what} {k}")
    assert bool(vinfo["fault"]["active"][i]) is sinfo["fault"]["active"], f"{what} fault.active"
    if kind:
        assert vinfo["fault"]["kind"][i] == sinfo["fault"]["kind"], f"{what} fault.kind"
    for k in ("m0", "I0"):
        assert_f64(vinfo["params"][k][i], sinfo["params"][k], f"{what} params.{k}")
    for k in REWARD_TERMS:
        assert_f64(vinfo["reward_terms"][k][i], sinfo["reward_terms"][k], f"{what} reward_terms.{k}")
    assert bool(vinfo["diverged"][i]) is sinfo["diverged"], f"{what} diverged"


def assert_info_dict(vi, si, what, kind=True):
    """A per-env info dict (SB3 style) equals a single env's info."""
    for k in INFO_KEYS:
        assert k in vi, f"{what}: key {k!r} missing"
    assert_f64(vi["t"], si["t"], f"{what} t")
    for k in ARRAY_KEYS:
        assert isinstance(vi[k], tuple), f"{what} {k}: {type(vi[k])}"
        assert_arr(np.asarray(vi[k]), np.asarray(si[k]), f"{what} {k}")
    assert vi["fault"]["active"] is si["fault"]["active"], f"{what} fault.active"
    if kind:
        assert vi["fault"]["kind"] == si["fault"]["kind"], f"{what} fault.kind"
    assert_same(vi["params"], si["params"], f"{what} params")
    assert_same(vi["reward_terms"], si["reward_terms"], f"{what} reward_terms")
    assert vi["diverged"] is si["diverged"], f"{what} diverged"


def make_single(max_episode_steps=None, **kw):
    if max_episode_steps is not None:
        kw["max_episode_steps"] = max_episode_steps
    return gym.make(ENV_ID, **kw)


class SingleEnvs:
    """N ``gym.make`` envs driven by hand with a vector env's autoreset semantics."""

    def __init__(self, n, mode, max_episode_steps=None, **kw):
        self.envs = [make_single(max_episode_steps, **kw) for _ in range(n)]
        self.mode = mode
        self.pending = [False] * n
        self.autoresets = [0] * n
        self.lengths: list = [[] for _ in range(n)]
        self._steps = [0] * n
        self.terminations = 0
        self.truncations = 0

    def reset(self, seed=None):
        out = []
        for i, e in enumerate(self.envs):
            out.append(e.reset(seed=None if seed is None else seed + i))
            self.pending[i] = False
            self._steps[i] = 0
        return out

    def step(self, actions):
        rows = []
        for i, e in enumerate(self.envs):
            if self.mode == "next_step" and self.pending[i]:
                obs, info = e.reset()
                self.pending[i] = False
                self.autoresets[i] += 1
                rows.append(dict(obs=obs, reward=0.0, terminated=False, truncated=False, info=info, final=None))
                continue
            obs, r, te, tr, info = e.step(actions[i])
            self._steps[i] += 1
            row = dict(obs=obs, reward=r, terminated=te, truncated=tr, info=info, final=None)
            if te or tr:
                self.terminations += bool(te)
                self.truncations += bool(tr)
                self.lengths[i].append(self._steps[i])
                self._steps[i] = 0
                if self.mode == "next_step":
                    self.pending[i] = True
                else:
                    robs, rinfo = e.reset()
                    self.autoresets[i] += 1
                    row.update(obs=robs, info=rinfo, final=(obs, info))
            rows.append(row)
        return rows


def check_vector_step(out, rows, mode, t):
    obs, rew, te, tr, info = out
    n = len(rows)
    assert obs.dtype == np.float32 and obs.shape[0] == n
    assert rew.dtype == np.float64 and rew.shape == (n,)
    assert te.dtype == np.bool_ and tr.dtype == np.bool_
    for i, row in enumerate(rows):
        w = f"step {t} env {i}"
        assert_arr(obs[i], row["obs"], f"{w} obs")
        assert_f64(rew[i], row["reward"], f"{w} reward")
        assert bool(te[i]) is row["terminated"], f"{w} terminated"
        assert bool(tr[i]) is row["truncated"], f"{w} truncated"
        assert_vec_info_row(info, i, row["info"], f"{w} info")
    done = np.array([row["final"] is not None for row in rows])
    if mode == "same_step" and done.any():
        assert_arr(info["_final_obs"], done, f"step {t} _final_obs")
        assert_arr(info["_final_info"], done, f"step {t} _final_info")
        assert info["final_obs"].dtype == object and info["final_obs"].shape == (n,)
        for i, row in enumerate(rows):
            if row["final"] is None:
                assert info["final_obs"][i] is None, f"step {t} env {i}: final_obs of a running env"
            else:
                assert_arr(info["final_obs"][i], row["final"][0], f"step {t} env {i} final_obs")
                # The fault kind of finished episodes has its own test below.
                assert_vec_info_row(info["final_info"], i, row["final"][1], f"step {t} env {i} final_info", kind=False)
    else:
        assert "final_obs" not in info and "final_info" not in info, f"step {t}: final_obs without an episode end"


def actions_for(case, rng, n, a, t):
    acts = rng.uniform(-1.25, 1.25, (n, a)).astype(np.float32)  # some out of the box: clipped
    if case == "diverge":
        acts[::2] = 1.0  # even envs: full torque on both wheels -> leaves the path -> terminated
    return acts


CASES = {
    # name: (num_envs, vector/single kwargs, max_episode_steps)
    "gains": (5, dict(action_mode="gains", episode_seconds=1.0), None),
    "torques": (3, dict(action_mode="torques", episode_seconds=1.0), None),  # N < 4: serial path
    "nn_tuner": (5, dict(gain_source="nn_tuner", episode_seconds=1.0), None),
    "pid_fixed": (4, dict(inner_controller="pid", gain_source="fixed", episode_seconds=1.0), None),
    "diverge": (4, dict(action_mode="torques", episode_seconds=2.0), None),
    "timelimit": (5, dict(episode_seconds=2.0), 7),
}


# --- N vector envs == N single envs -------------------------------------------------


@pytest.mark.parametrize("mode", MODES)
@pytest.mark.parametrize("case", list(CASES))
def test_vector_env_replays_single_envs(case, mode):
    n, kw, mes = CASES[case]
    kw = dict(kw, scenario="random")
    vec = DDMRFaultVectorEnv(n, autoreset_mode=mode, max_episode_steps=mes or 400, **kw)
    ref = SingleEnvs(n, mode, mes, **kw)
    seed = 100 + len(case)
    obs, info = vec.reset(seed=seed)
    singles = ref.reset(seed)
    for i, (so, si) in enumerate(singles):
        assert_arr(obs[i], so, f"reset env {i} obs")
        assert_vec_info_row(info, i, si, f"reset env {i} info")
    assert len({si["params"]["m0"] for _, si in singles}) == n, "every env draws its own scenario"
    rng = np.random.default_rng(seed)
    t = 0
    while min(ref.autoresets) < 3 or t < 30:
        acts = actions_for(case, rng, n, vec.single_action_space.shape[0], t)
        out = vec.step(acts)
        check_vector_step(out, ref.step(acts), mode, t)
        t += 1
        assert t < 500, "episodes do not end"
    if case == "diverge":
        assert ref.terminations >= 3 * (n // 2) and ref.truncations >= 3
    if case == "timelimit":
        assert all(ls and set(ls) == {7} for ls in ref.lengths), ref.lengths
        assert ref.terminations == 0
    vec.close()


@pytest.mark.parametrize("mode", MODES)
def test_reset_with_a_list_of_seeds_seeds_each_env(mode):
    seeds = [10, 3, 77]
    vec = DDMRFaultVectorEnv(3, autoreset_mode=mode, episode_seconds=1.0)
    obs, info = vec.reset(seed=seeds)
    for i, s in enumerate(seeds):
        so, si = make_single(episode_seconds=1.0).reset(seed=s)
        assert_arr(obs[i], so, f"env {i}")
        assert_vec_info_row(info, i, si, f"env {i}")


@pytest.mark.parametrize("mode", MODES)
def test_reset_without_seed_continues_each_envs_rng(mode):
    """vec.reset(seed=s); vec.reset() <=> single env i: reset(seed=s+i); reset()."""
    n, kw = 3, dict(episode_seconds=1.0)
    vec = DDMRFaultVectorEnv(n, autoreset_mode=mode, **kw)
    ref = SingleEnvs(n, mode, **kw)
    vec.reset(seed=5)
    ref.reset(5)
    obs, info = vec.reset()
    for i, (so, si) in enumerate(ref.reset(None)):
        assert_arr(obs[i], so, f"second reset env {i} obs")
        assert_vec_info_row(info, i, si, f"second reset env {i} info")


def test_same_step_final_info_keeps_fault_kind():
    """info["final_info"] is the last info of the finished episode, fault kind included."""
    n, kw = 4, dict(episode_seconds=1.0)
    vec = DDMRFaultVectorEnv(n, autoreset_mode="same_step", **kw)
    ref = SingleEnvs(n, "same_step", **kw)
    vec.reset(seed=21)
    ref.reset(21)
    rng = np.random.default_rng(0)
    kinds_seen = set()
    for t in range(45):
        acts = rng.uniform(-1, 1, (n, 3)).astype(np.float32)
        _, _, _, _, info = vec.step(acts)
        for i, row in enumerate(ref.step(acts)):
            if row["final"] is not None:
                kinds_seen.add(row["final"][1]["fault"]["kind"])
                assert info["final_info"]["fault"]["kind"][i] == row["final"][1]["fault"]["kind"], (
                    f"step {t} env {i}: final_info fault kind"
                )
    assert kinds_seen - {None}, "no faulty episode ended: the test says nothing"


def test_same_step_final_info_masks_mark_only_finished_envs():
    """As SyncVectorEnv: inside info["final_info"], every "_key" mask is True exactly for
    the envs that finished this step (not for the running ones, whose rows are stale)."""
    vec = DDMRFaultVectorEnv(3, autoreset_mode="same_step", action_mode="torques", episode_seconds=2.0)
    vec.reset(seed=0)
    acts = np.zeros((3, 2), np.float32)
    acts[0] = 1.0  # env 0 diverges long before the others' 40-step horizon
    checked = 0
    for _ in range(40):
        _, _, te, tr, info = vec.step(acts)
        done = te | tr
        if not done.any():
            continue
        assert_arr(info["_final_info"], done, "_final_info")
        masks = {k: v for k, v in info["final_info"].items() if k.startswith("_")}
        assert masks, "final_info has no masks"
        for k, v in masks.items():
            assert_arr(np.asarray(v), done, f"final_info[{k!r}]")
        checked += 1
        if not done.all():
            break
    assert checked and not done.all(), "no step where only some envs finished"


# --- metadata and gymnasium.make_vec -------------------------------------------------


@pytest.mark.parametrize(
    "given, expected",
    [
        (None, AutoresetMode.NEXT_STEP),
        ("next_step", AutoresetMode.NEXT_STEP),
        ("same_step", AutoresetMode.SAME_STEP),
        (AutoresetMode.NEXT_STEP, AutoresetMode.NEXT_STEP),
        (AutoresetMode.SAME_STEP, AutoresetMode.SAME_STEP),
    ],
)
def test_metadata_declares_the_autoreset_mode(given, expected):
    kw = {} if given is None else {"autoreset_mode": given}
    vec = DDMRFaultVectorEnv(2, **kw)
    assert vec.metadata["autoreset_mode"] is expected
    assert isinstance(vec.metadata["autoreset_mode"], AutoresetMode)


def test_make_vec_vector_entry_point_builds_the_native_env_and_forwards_kwargs():
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        vec = gym.make_vec(
            ENV_ID, num_envs=4, vectorization_mode="vector_entry_point",
            action_mode="torques", episode_seconds=1.0, autoreset_mode="same_step",
        )
    assert not [w for w in caught if "AutoresetMode" in str(w.message)], [str(w.message) for w in caught]
    assert type(vec) is DDMRFaultVectorEnv
    assert vec.num_envs == 4
    assert vec.single_action_space.shape == (2,)  # action_mode forwarded
    assert vec.metadata["autoreset_mode"] is AutoresetMode.SAME_STEP
    assert vec.spec is not None and vec.spec.id == ENV_ID
    assert vec.spec.kwargs["episode_seconds"] == 1.0
    vec.reset(seed=0)
    for t in range(1, 21):
        _, _, te, tr, info = vec.step(np.zeros((4, 2), np.float32))
        assert tr.all() == (t == 20), f"step {t}: episode_seconds=1.0 is 20 control steps"
    assert "final_obs" in info
    # The default vectorization mode uses the vector entry point too.
    assert type(gym.make_vec(ENV_ID, num_envs=2)) is DDMRFaultVectorEnv
    # The "ddmr_env:" module prefix works as for gymnasium.make.
    assert type(gym.make_vec("ddmr_env:DDMRFault-v0", num_envs=2, vectorization_mode="vector_entry_point")) is DDMRFaultVectorEnv


def test_make_vec_forwards_max_episode_steps():
    vec = gym.make_vec(ENV_ID, num_envs=2, vectorization_mode="vector_entry_point", max_episode_steps=6)
    vec.reset(seed=0)
    trs = [vec.step(np.zeros((2, 3), np.float32))[3].copy() for _ in range(6)]
    assert not np.any(trs[:5]) and trs[5].all()


def _sync_info_rows(info, key, n):
    return np.array([np.asarray(x, np.float64) for x in info[key]]) if info[key].dtype == object else info[key]


def assert_sync_info_equal(sinfo, ninfo, rows, what):
    """Gymnasium SyncVectorEnv's batched info (object arrays of tuples) vs the native one."""
    for i in rows:
        assert_f64(ninfo["t"][i], sinfo["t"][i], f"{what} env {i} t")
        for k in ARRAY_KEYS:
            assert_arr(ninfo[k][i], np.asarray(sinfo[k][i], np.float64), f"{what} env {i} {k}")
        assert bool(ninfo["fault"]["active"][i]) == bool(sinfo["fault"]["active"][i]), f"{what} env {i} fault.active"
        for k in ("m0", "I0"):
            assert_f64(ninfo["params"][k][i], sinfo["params"][k][i], f"{what} env {i} {k}")
        for k in REWARD_TERMS:
            assert_f64(ninfo["reward_terms"][k][i], sinfo["reward_terms"][k][i], f"{what} env {i} {k}")
        assert bool(ninfo["diverged"][i]) == bool(sinfo["diverged"][i]), f"{what} env {i} diverged"


@pytest.mark.parametrize("mode", MODES)
def test_make_vec_sync_gives_the_native_numbers(mode):
    kw = dict(episode_seconds=1.0, scenario="random", action_mode="gains")
    sync = gym.make_vec(ENV_ID, num_envs=4, vectorization_mode="sync", vector_kwargs={"autoreset_mode": GYM_MODES[mode]}, **kw)
    native = gym.make_vec(ENV_ID, num_envs=4, vectorization_mode="vector_entry_point", autoreset_mode=mode, **kw)
    assert isinstance(sync, SyncVectorEnv)
    assert sync.metadata["autoreset_mode"] is native.metadata["autoreset_mode"]
    assert sync.single_observation_space == native.single_observation_space
    assert sync.single_action_space == native.single_action_space
    so, si = sync.reset(seed=42)
    no, ni = native.reset(seed=42)
    assert_arr(no, so, "reset obs")
    assert_sync_info_equal(si, ni, range(4), "reset")
    rng = np.random.default_rng(1)
    ends = 0
    for t in range(70):
        acts = rng.uniform(-1.1, 1.1, (4, 3)).astype(np.float32)
        s = sync.step(acts)
        nv = native.step(acts)
        for name, a, b in zip(("obs", "reward", "terminated", "truncated"), nv[:4], s[:4]):
            assert_arr(a, b, f"step {t} {name}")
        assert data_equivalence(nv[0], s[0], exact=True)
        assert_sync_info_equal(s[4], nv[4], range(4), f"step {t}")
        if mode == "same_step" and "final_obs" in s[4]:
            ends += 1
            assert_arr(nv[4]["_final_obs"], s[4]["_final_obs"], f"step {t} _final_obs")
            done = np.flatnonzero(s[4]["_final_obs"])
            for i in done:
                assert_arr(nv[4]["final_obs"][i], s[4]["final_obs"][i], f"step {t} final_obs[{i}]")
            assert_sync_info_equal(s[4]["final_info"], nv[4]["final_info"], done, f"step {t} final_info")
        elif mode == "same_step":
            assert "final_obs" not in nv[4]
        if mode == "next_step" and (s[2] | s[3]).any():
            ends += 1
    assert ends >= 3
