"""Vector environments (docs/env.md "Vector environments"): ``DDMRFaultVectorEnv`` (a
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
REWARD_TERMS = ("position", "heading", "torque", "smoothness", "torque_rate", "divergence")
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
                assert_vec_info_row(info["final_info"], i, row["final"][1], f"step {t} env {i} final_info")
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
            ENV_ID,
            num_envs=4,
            vectorization_mode="vector_entry_point",
            action_mode="torques",
            episode_seconds=1.0,
            autoreset_mode="same_step",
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
    assert (
        type(gym.make_vec("ddmr_env:DDMRFault-v0", num_envs=2, vectorization_mode="vector_entry_point"))
        is DDMRFaultVectorEnv
    )


def test_make_vec_forwards_max_episode_steps():
    vec = gym.make_vec(ENV_ID, num_envs=2, vectorization_mode="vector_entry_point", max_episode_steps=6)
    vec.reset(seed=0)
    trs = [vec.step(np.zeros((2, 3), np.float32))[3].copy() for _ in range(6)]
    assert not np.any(trs[:5]) and trs[5].all()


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
    sync = gym.make_vec(
        ENV_ID, num_envs=4, vectorization_mode="sync", vector_kwargs={"autoreset_mode": GYM_MODES[mode]}, **kw
    )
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


# --- stable-baselines3: DDMRVecEnv ---------------------------------------------------

SB3_CASES = {
    # name: (vec/single kwargs, max_episode_steps)
    "episode_end": (dict(action_mode="gains", episode_seconds=1.0), None),
    "max_episode_steps": (dict(action_mode="gains", episode_seconds=2.0), 7),
    "diverge": (dict(action_mode="torques", episode_seconds=2.0), None),
}


@pytest.mark.parametrize("full_info", [False, True])
@pytest.mark.parametrize("case", list(SB3_CASES))
def test_sb3_vec_env_replays_single_envs(case, full_info):
    from ddmr_env.sb3 import DDMRVecEnv

    kw, mes = SB3_CASES[case]
    n = 4
    venv = DDMRVecEnv(n, max_episode_steps=mes or 400, full_info=full_info, **kw)
    singles = [make_single(mes, **kw) for _ in range(n)]
    assert venv.seed(11) == [11 + i for i in range(n)]
    obs = venv.reset()
    assert obs.dtype == np.float32 and obs.shape == (n, venv.observation_space.shape[0])
    for i, e in enumerate(singles):
        assert_arr(obs[i], e.reset(seed=11 + i)[0], f"reset env {i}")
    rng = np.random.default_rng(3)
    ends = {"time": 0, "diverged": 0}
    for t in range(130):
        acts = actions_for("diverge" if case == "diverge" else "", rng, n, venv.action_space.shape[0], t)
        obs, rew, dones, infos = venv.step(acts)
        assert rew.dtype == np.float32 and rew.shape == (n,)
        assert dones.dtype == np.bool_ and dones.shape == (n,)
        assert isinstance(infos, list) and len(infos) == n
        for i, e in enumerate(singles):
            w = f"step {t} env {i}"
            so, sr, ste, stru, si = e.step(acts[i])
            assert bits(rew[i], np.float32) == bits(sr, np.float32), f"{w} reward"
            assert bool(dones[i]) is (ste or stru), f"{w} done"
            if ste or stru:
                assert_arr(infos[i]["terminal_observation"], so, f"{w} terminal_observation")
                assert infos[i]["TimeLimit.truncated"] is (stru and not ste), f"{w} TimeLimit.truncated"
                ends["diverged" if ste else "time"] += 1
                if ste:
                    assert si["diverged"] is True
                if full_info:
                    assert_info_dict(infos[i], si, f"{w} final info")
                so, si = e.reset()
            else:
                assert "terminal_observation" not in infos[i] and "TimeLimit.truncated" not in infos[i]
                if full_info:
                    assert_info_dict(infos[i], si, f"{w} info")
                else:
                    assert infos[i] == {}, f"{w}: full_info=False gives empty infos"
            assert_arr(obs[i], so, f"{w} obs")
    if case == "diverge":
        assert ends["diverged"] >= 6 and ends["time"] >= 2, ends
    else:
        assert ends["diverged"] == 0 and ends["time"] >= 3 * n, ends


def test_sb3_seed_replays_and_reset_continues():
    from ddmr_env.sb3 import DDMRVecEnv

    n, kw = 3, dict(episode_seconds=1.0)
    venv = DDMRVecEnv(n, **kw)
    singles = [make_single(**kw) for _ in range(n)]
    venv.seed(5)
    first = venv.reset()
    for _ in range(7):
        venv.step(np.zeros((n, 3), np.float32))
    assert venv.seed(5) == [5, 6, 7]
    assert_arr(venv.reset(), first, "seed(5); reset() replays")  # the seed is used once ...
    second = venv.reset()  # ... the next reset continues each env's generator
    for i, e in enumerate(singles):
        e.reset(seed=5 + i)
        assert_arr(second[i], e.reset()[0], f"env {i}: reset() after the seeded one")


def test_sb3_get_attr_env_method_and_seed():
    from ddmr_env.sb3 import DDMRVecEnv

    n, kw = 4, dict(episode_seconds=1.0)
    venv = DDMRVecEnv(n, **kw)
    single = make_single(**kw)
    assert venv.get_attr("render_mode") == [None] * n
    assert venv.get_attr("render_mode", indices=[1, 3]) == [None, None]
    assert venv.get_attr("observation_names") == [single.unwrapped.observation_names] * n
    assert venv.get_attr("episode_seconds", indices=0) == [1.0]
    with pytest.raises(AttributeError, match="no_such_attr"):
        venv.get_attr("no_such_attr")
    with pytest.raises(AttributeError):
        venv.set_attr("episode_seconds", 3.0)
    assert venv.env_is_wrapped(gym.Wrapper) == [False] * n
    assert venv.seed(None) is not None and len(venv.seed(None)) == n
    assert venv.seed(40) == [40, 41, 42, 43]
    venv.reset()
    singles = [make_single(**kw) for _ in range(n)]
    for i, e in enumerate(singles):
        e.reset(seed=40 + i)
    rng = np.random.default_rng(0)
    for _ in range(13):
        acts = rng.uniform(-1, 1, (n, 3)).astype(np.float32)
        venv.step(acts)
        for i, e in enumerate(singles):
            e.step(acts[i])
    metrics = venv.env_method("metrics")
    assert len(metrics) == n
    for i, e in enumerate(singles):
        assert_same(metrics[i], e.unwrapped.metrics(), f"env {i} metrics")
    assert_same(venv.env_method("metrics", indices=[2]), [singles[2].unwrapped.metrics()], "metrics of env 2")
    assert venv.env_method("scenario_json", indices=1) == [singles[1].unwrapped.core.scenario_json()]
    with pytest.raises(AttributeError, match="no_such_method"):
        venv.env_method("no_such_method")


def test_sb3_vec_monitor_and_vec_normalize_wrap_it():
    from stable_baselines3.common.vec_env import VecMonitor, VecNormalize

    from ddmr_env.sb3 import DDMRVecEnv

    n, kw = 3, dict(episode_seconds=1.0)
    raw = DDMRVecEnv(n, **kw)
    mon = VecMonitor(DDMRVecEnv(n, **kw))
    norm = VecNormalize(VecMonitor(DDMRVecEnv(n, **kw)), clip_obs=10.0)
    for v in (raw, mon, norm):
        v.seed(8)
    raw_obs = raw.reset()
    assert_arr(mon.reset(), raw_obs, "VecMonitor reset")
    nobs = norm.reset()
    assert nobs.shape == raw_obs.shape
    assert_arr(norm.get_original_obs(), raw_obs, "VecNormalize original obs")
    rng = np.random.default_rng(2)
    returns = np.zeros(n, np.float32)
    episodes = []
    for t in range(45):
        acts = rng.uniform(-1, 1, (n, 3)).astype(np.float32)
        ro, rr, rd, ri = raw.step(acts)
        mo, mr, md, mi = mon.step(acts)
        no, nr, nd, ni = norm.step(acts)
        assert_arr(mo, ro, f"step {t} VecMonitor obs")
        assert_arr(mr, rr, f"step {t} VecMonitor reward")
        assert_arr(md, rd, f"step {t} VecMonitor dones")
        assert_arr(nd, rd, f"step {t} VecNormalize dones")
        assert_arr(norm.get_original_obs(), ro, f"step {t} VecNormalize original obs")
        assert_arr(norm.get_original_reward(), rr, f"step {t} VecNormalize original reward")
        assert np.all(np.isfinite(no)) and np.all(np.abs(no) <= 10.0) and np.all(np.isfinite(nr))
        returns += rr
        for i in np.flatnonzero(rd):
            ep = mi[i]["episode"]
            episodes.append(ep)
            assert ep["l"] == 20, "episode_seconds=1.0 is 20 steps"
            assert ep["r"] == pytest.approx(float(returns[i]), rel=1e-5, abs=1e-5)
            returns[i] = 0
            assert "terminal_observation" in ni[i]
            assert np.all(np.isfinite(ni[i]["terminal_observation"]))
            assert "episode" in ni[i]
    assert len(episodes) == 2 * n
    assert norm.obs_rms.count > 45


def test_sb3_ppo_smoke_on_the_native_vec_env():
    import torch
    from stable_baselines3 import PPO

    from ddmr_env.sb3 import DDMRVecEnv

    torch.set_num_threads(1)
    venv = DDMRVecEnv(4)
    model = PPO("MlpPolicy", venv, n_steps=64, batch_size=64, seed=0, device="cpu", verbose=0)
    model.learn(512)
    assert model.num_timesteps >= 512
    obs = venv.reset()
    action, _ = model.predict(obs, deterministic=True)
    assert action.shape == (4, 3)
    venv.step(action)


def test_sb3_vec_env_construction_emits_no_warning():
    """SB3's VecEnv.__init__ asks get_attr("render_mode"); it must answer, not warn."""
    from ddmr_env.sb3 import DDMRVecEnv

    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        venv = DDMRVecEnv(2, episode_seconds=1.0)
    assert [str(w.message) for w in caught] == []
    assert venv.render_mode is None


@pytest.mark.parametrize("kind", ["gym", "sb3"])
def test_vector_infos_carry_the_single_envs_fault_fields(kind):
    """docs/env.md "Info": fault (kind, k_R, k_L, active, wheels) -- the vector infos too (k_R, k_L,
    onset as drawn for each env's episode)."""
    n = 3
    v = _vec(kind, n=n, full_info=True)
    singles = [make_single(episode_seconds=1.0) for _ in range(n)]
    if kind == "gym":
        _, info = v.reset(seed=0)
        fault_of = lambda i: {k: info["fault"][k][i] for k in info["fault"] if not k.startswith("_")}  # noqa: E731
    else:
        v.seed(0)
        v.reset()
        _, _, _, infos = v.step(np.zeros((n, 3), np.float32))
        fault_of = lambda i: infos[i]["fault"]  # noqa: E731
    for i, e in enumerate(singles):
        sf = e.reset(seed=i)[1]["fault"]
        if kind == "sb3":
            sf = e.step(np.zeros(3, np.float32))[4]["fault"]
        vf = fault_of(i)
        assert set(vf) == set(sf), f"env {i}: fault keys {sorted(vf)} != single env's {sorted(sf)}"
        for k in sf:
            # `wheels` is a pair: a tuple in the dicts, a row of an (N, 2) array in the batch
            same = tuple(vf[k]) == sf[k] if isinstance(sf[k], tuple) else vf[k] == sf[k]
            assert same, f"env {i}: fault[{k!r}] {vf[k]!r} != {sf[k]!r}"


# --- checker-style checks (gymnasium has no VectorEnv checker) -----------------------


@pytest.mark.parametrize("mode", MODES)
@pytest.mark.parametrize("action_mode", ["gains", "torques"])
def test_vector_spaces_dtypes_and_shapes(mode, action_mode):
    n = 5
    vec = DDMRFaultVectorEnv(n, autoreset_mode=mode, action_mode=action_mode, episode_seconds=1.0)
    single = make_single(action_mode=action_mode, episode_seconds=1.0)
    assert vec.single_observation_space == single.observation_space
    assert vec.single_action_space == single.action_space
    assert vec.observation_space == batch_space(vec.single_observation_space, n)
    assert vec.action_space == batch_space(vec.single_action_space, n)
    assert vec.observation_space.dtype == np.float32 and vec.action_space.dtype == np.float32
    assert vec.observation_names == single.unwrapped.observation_names
    assert len(vec.observation_names) == vec.single_observation_space.shape[0]
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        check_space_limit(vec.single_action_space, "action")
        check_space_limit(vec.single_observation_space, "observation")
    assert not caught, [str(w.message) for w in caught]
    obs, info = vec.reset(seed=0)
    assert isinstance(obs, np.ndarray) and obs.dtype == np.float32 and obs.shape == (n, len(vec.observation_names))
    assert obs in vec.observation_space
    assert isinstance(info, dict)
    vec.action_space.seed(0)
    for t in range(45):
        acts = vec.action_space.sample()
        if action_mode == "torques" and t >= 10:
            acts[0] = 1.0  # env 0 diverges: observations stay finite and in the box
        obs, rew, te, tr, info = vec.step(acts)
        assert obs.dtype == np.float32 and obs in vec.observation_space
        assert np.all(np.isfinite(obs))
        assert isinstance(rew, np.ndarray) and rew.dtype == np.float64 and rew.shape == (n,)
        assert np.all(np.isfinite(rew))
        for arr in (te, tr):
            assert isinstance(arr, np.ndarray) and arr.dtype == np.bool_ and arr.shape == (n,)
        assert not np.any(te & tr)
        for row in iterate(vec.observation_space, obs):
            assert row in vec.single_observation_space
        for k in INFO_KEYS:
            assert k in info and info[f"_{k}"].dtype == np.bool_ and info[f"_{k}"].shape == (n,), k
        for k in ("t",) + ARRAY_KEYS:
            assert info[k].dtype == np.float64 and info[k].shape[0] == n, k
        assert info["diverged"].dtype == np.bool_ and info["fault"]["active"].dtype == np.bool_
        assert info["fault"]["kind"].dtype == object and info["fault"]["kind"].shape == (n,)
        # reward_terms sum to the reward exactly (docs/env.md), env by env
        total = sum(info["reward_terms"][k] for k in REWARD_TERMS)
        if mode == "same_step" and "final_info" in info:
            total = np.where(
                info["_final_info"], sum(info["final_info"]["reward_terms"][k] for k in REWARD_TERMS), total
            )
        np.testing.assert_allclose(rew, total, rtol=1e-12, atol=1e-12)


def test_vector_reset_seed_determinism():
    """gymnasium's check_reset_seed_determinism, batched."""
    vec = DDMRFaultVectorEnv(4, episode_seconds=1.0)
    o1, i1 = vec.reset(seed=123)
    vec.step(np.zeros((4, 3), np.float32))
    o2, i2 = vec.reset(seed=123)
    assert data_equivalence(o1, o2, exact=True) and data_equivalence(i1, i2, exact=True)
    o3, _ = vec.reset(seed=124)
    assert not data_equivalence(o1, o3)
    assert data_equivalence(o1[1:], o3[:-1], exact=True), "env i with seed 124 + i is env i+1 with 123 + (i+1)"
    assert len({r.tobytes() for r in o1}) == 4, "envs with different seeds start differently"


@pytest.mark.parametrize("mode", MODES)
def test_vector_step_determinism(mode):
    """gymnasium's check_step_determinism, batched and over autoresets."""
    a = DDMRFaultVectorEnv(4, autoreset_mode=mode, episode_seconds=1.0)
    b = DDMRFaultVectorEnv(4, autoreset_mode=mode, episode_seconds=1.0)
    assert data_equivalence(a.reset(seed=9), b.reset(seed=9), exact=True)
    rng = np.random.default_rng(9)
    for _ in range(50):
        acts = rng.uniform(-1, 1, (4, 3)).astype(np.float32)
        assert_same(a.step(acts), b.step(acts))


@pytest.mark.parametrize("mode", MODES)
def test_vector_returned_data_not_reused(mode):
    """gymnasium's check_returned_data_not_reused: later steps never overwrite what an
    earlier call returned."""
    vec = DDMRFaultVectorEnv(3, autoreset_mode=mode, max_episode_steps=3, episode_seconds=1.0)
    obs0, info0 = vec.reset(seed=1)
    kept = [(obs0, copy.deepcopy(obs0), info0, copy.deepcopy(info0))]
    acts = np.full((3, 3), 0.3, np.float32)
    for _ in range(8):
        out = vec.step(acts)
        kept.append((out[0], copy.deepcopy(out[0]), out[4], copy.deepcopy(out[4])))
        for arr in out[1:4]:
            kept.append((arr, arr.copy(), {}, {}))
    for k, (x, xc, inf, infc) in enumerate(kept):
        assert_arr(x, xc, f"returned array {k} was overwritten")
        assert_same(inf, infc, f"returned info {k}")
    assert not np.shares_memory(kept[0][0], kept[1][0])


# --- pickling ------------------------------------------------------------------------

CLONERS = {"pickle": lambda v: pickle.loads(pickle.dumps(v)), "deepcopy": copy.deepcopy}


@pytest.mark.parametrize("how", list(CLONERS))
@pytest.mark.parametrize("mode", MODES)
def test_vector_env_clone_mid_episode_continues_bitwise(mode, how):
    vec = DDMRFaultVectorEnv(5, autoreset_mode=mode, scenario="random", gain_source="nn_tuner", episode_seconds=1.0)
    vec.reset(seed=4)
    rng = np.random.default_rng(4)
    for _ in range(20):  # the 20th step ends the first episodes: next_step has resets pending
        vec.step(rng.uniform(-1, 1, (5, 3)).astype(np.float32))
    twin = CLONERS[how](vec)
    assert type(twin) is DDMRFaultVectorEnv and twin.metadata == vec.metadata
    for t in range(50):
        acts = rng.uniform(-1, 1, (5, 3)).astype(np.float32)
        assert_same(twin.step(acts), vec.step(acts), f"step {t}")
    assert_same(twin.metrics(2), vec.metrics(2))
    assert_same(twin.reset(), vec.reset(), "unseeded reset after the clone")


@pytest.mark.parametrize("how", list(CLONERS))
def test_sb3_vec_env_clone_mid_episode_continues_bitwise(how):
    from ddmr_env.sb3 import DDMRVecEnv

    venv = DDMRVecEnv(4, full_info=True, action_mode="torques", episode_seconds=1.0)
    venv.seed(6)
    venv.reset()
    rng = np.random.default_rng(6)
    for _ in range(13):
        venv.step(rng.uniform(-1, 1, (4, 2)).astype(np.float32))
    twin = CLONERS[how](venv)
    for t in range(40):
        acts = rng.uniform(-1, 1, (4, 2)).astype(np.float32)
        assert_same(twin.step(acts), venv.step(acts), f"step {t}")
    venv.seed(77)
    twin = CLONERS[how](venv)  # a pending seed travels with the clone
    assert_arr(twin.reset(), venv.reset(), "seeded reset after the clone")


# --- bad input -----------------------------------------------------------------------


def _vec(kind, n=4, **kw):
    if kind == "gym":
        return DDMRFaultVectorEnv(n, episode_seconds=1.0, **kw)
    from ddmr_env.sb3 import DDMRVecEnv

    return DDMRVecEnv(n, episode_seconds=1.0, **kw)


@pytest.mark.parametrize("kind", ["gym", "sb3"])
@pytest.mark.parametrize("shape", [(4, 2), (4, 4), (3, 3), (5, 3), (3,), (12,), (4, 3, 1)])
def test_wrong_action_shape_raises(kind, shape):
    v = _vec(kind)
    v.reset(seed=0) if kind == "gym" else v.reset()
    with pytest.raises(ValueError, match=r"shape.*\(4, 3\)"):
        v.step(np.zeros(shape, np.float32))


@pytest.mark.parametrize("kind", ["gym", "sb3"])
@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
def test_non_finite_action_raises_and_leaves_the_envs_untouched(kind, bad):
    v, twin = _vec(kind), _vec(kind)
    if kind == "gym":
        v.reset(seed=2), twin.reset(seed=2)
    else:
        v.seed(2), twin.seed(2), v.reset(), twin.reset()
    acts = np.full((4, 3), 0.1, np.float32)
    for _ in range(3):
        v.step(acts), twin.step(acts)
    badacts = acts.copy()
    badacts[2, 1] = bad
    with pytest.raises(ValueError, match=r"not finite") as exc:
        v.step(badacts)
    assert "[2, 1]" in str(exc.value), f"the message names the entry: {exc.value}"
    for t in range(25):  # nothing advanced: v still equals its twin
        assert_same(v.step(acts), twin.step(acts), f"step {t} after the error")


@pytest.mark.parametrize("kind", ["gym", "sb3"])
@pytest.mark.parametrize("n", [0, -1])
def test_bad_num_envs_raises(kind, n):
    with pytest.raises(ValueError, match="num_envs"):
        _vec(kind, n=n)


def test_make_vec_with_zero_envs_raises():
    with pytest.raises(ValueError, match="num_envs"):
        gym.make_vec(ENV_ID, num_envs=0, vectorization_mode="vector_entry_point")


@pytest.mark.parametrize("mode", ["foo", "NEXT_STEP", "disabled", AutoresetMode.DISABLED, None])
def test_unknown_autoreset_mode_raises(mode):
    with pytest.raises(ValueError, match="autoreset_mode") as exc:
        DDMRFaultVectorEnv(2, autoreset_mode=mode)
    assert "next_step" in str(exc.value) and "same_step" in str(exc.value), "the message lists what is allowed"


def test_core_batch_rejects_bad_mode_and_size():
    cfg = ddmr_env.env.build_config()
    with pytest.raises(ValueError, match="autoreset_mode"):
        ddmr_env._core.Batch(cfg, "random", 2, "foo")
    with pytest.raises(ValueError, match="num_envs"):
        ddmr_env._core.Batch(cfg, "random", 0)


def test_vector_reset_options_and_unknown_render_mode_rejected():
    vec = DDMRFaultVectorEnv(2)
    with pytest.raises(ValueError, match="options"):
        vec.reset(seed=0, options={"scenario": "paper"})
    with pytest.raises(ValueError, match="render"):
        DDMRFaultVectorEnv(2, render_mode="human")  # rgb_array renders: test_episode_length_render.py
    with pytest.raises(ValueError, match="action_mode"):
        DDMRFaultVectorEnv(2, action_mode="speeds")


# --- serial vs parallel --------------------------------------------------------------


def _rollout(vec, seed, steps, a_dim):
    rng = np.random.default_rng(seed)
    out = [vec.reset(seed=seed)]
    for _ in range(steps):
        out.append(vec.step(rng.uniform(-1.2, 1.2, (vec.num_envs, a_dim)).astype(np.float32)))
    return out


@pytest.mark.parametrize("mode", MODES)
def test_num_threads_do_not_change_the_numbers(mode):
    kw = dict(autoreset_mode=mode, scenario="random", episode_seconds=1.0, action_mode="torques")
    runs = {th: _rollout(DDMRFaultVectorEnv(64, num_threads=th, **kw), 31, 45, 2) for th in (1, 2, 0)}
    assert_same(runs[1], runs[2], "num_threads 1 vs 2")
    assert_same(runs[1], runs[0], "num_threads 1 vs 0 (all cores)")
    # ... and the first envs of the parallel batch equal a serial batch of 3 (N < 4).
    small = _rollout(DDMRFaultVectorEnv(3, num_threads=1, **kw), 31, 0, 2)
    assert_arr(small[0][0], runs[2][0][0][:3], "reset obs")


def test_parallel_batch_prefix_equals_small_serial_batch():
    kw = dict(autoreset_mode="same_step", episode_seconds=1.0)
    big = DDMRFaultVectorEnv(64, num_threads=2, **kw)
    small = DDMRFaultVectorEnv(3, num_threads=1, **kw)
    assert_arr(big.reset(seed=8)[0][:3], small.reset(seed=8)[0], "reset")
    rng = np.random.default_rng(8)
    for t in range(45):
        acts = rng.uniform(-1, 1, (64, 3)).astype(np.float32)
        bo, br, bte, btr, bi = big.step(acts)
        so, sr, ste, stru, si = small.step(acts[:3])
        for name, x, y in (
            ("obs", bo[:3], so),
            ("reward", br[:3], sr),
            ("term", bte[:3], ste),
            ("trunc", btr[:3], stru),
        ):
            assert_arr(x, y, f"step {t} {name}")
        assert_arr(bi["pose"][:3], si["pose"], f"step {t} pose")


def test_sb3_num_threads_do_not_change_the_numbers():
    from ddmr_env.sb3 import DDMRVecEnv

    def run(th):
        v = DDMRVecEnv(64, num_threads=th, full_info=True, episode_seconds=1.0)
        v.seed(3)
        out = [v.reset()]
        rng = np.random.default_rng(3)
        for _ in range(25):
            out.append(v.step(rng.uniform(-1, 1, (64, 3)).astype(np.float32)))
        return out

    assert_same(run(1), run(2))
