"""Episode length (the TimeLimit warning, the vector envs' default limit), render_fps,
and rendering of both vector envs (frames equal to the single env's)."""

import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.wrappers import TimeLimit

import ddmr_env  # noqa: F401
from ddmr_env import DDMRFaultEnv, DDMRFaultVectorEnv

ENV_ID = "DDMRFault-v0"


def _limit_warnings(fn):
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        fn()
    return [str(w.message) for w in caught if "control steps" in str(w.message)]


# --- the single env's TimeLimit warning ---------------------------------------------
@pytest.mark.parametrize(
    "make_kwargs, warns",
    [
        (dict(episode_seconds=40.0), True),  # the registered 400 < 800
        (dict(episode_seconds=40.0, max_episode_steps=800), False),
        (dict(episode_seconds=40.0, max_episode_steps=1000), False),
        (dict(episode_seconds=40.0, max_episode_steps=-1), False),  # no TimeLimit at all
        (dict(), False),  # 20 s / 0.05 s = the registered 400
        (dict(max_episode_steps=100), True),
        (dict(episode_seconds=10.0, control_period=0.01), True),  # 1000 steps > 400
    ],
)
def test_make_warns_when_its_time_limit_cuts_the_episode(make_kwargs, warns):
    env = gym.make(ENV_ID, scenario="paper", **make_kwargs)
    msgs = _limit_warnings(lambda: env.reset(seed=0))
    assert bool(msgs) is warns, msgs
    if warns:
        steps = env.unwrapped.core.control_steps_per_episode
        assert f"max_episode_steps={steps}" in msgs[0]
    # once per env, not every episode
    assert _limit_warnings(lambda: env.reset(seed=1)) == []


def test_the_warning_tells_the_truth_episodes_end_at_the_limit():
    env = gym.make(ENV_ID, scenario="paper", gain_source="fixed", episode_seconds=40.0)
    env.reset(seed=0)
    a = np.zeros(3, np.float32)
    for k in range(1, 401):
        _, _, term, trunc, info = env.step(a)
        assert not term
        assert trunc is (k == 400)
    assert info["t"] == pytest.approx(20.0)


def test_a_time_limit_wrapped_by_hand_is_seen_too():
    env = TimeLimit(DDMRFaultEnv(scenario="paper"), max_episode_steps=50)
    assert _limit_warnings(lambda: env.reset(seed=0))
    bare = DDMRFaultEnv(scenario="paper")  # no TimeLimit: the env truncates itself
    assert _limit_warnings(lambda: bare.reset(seed=0)) == []


# --- render_fps ------------------------------------------------------------------------
@pytest.mark.parametrize("period", [0.05, 0.02, 0.1])
def test_render_fps_is_one_over_the_control_period(period):
    from ddmr_env.sb3 import DDMRVecEnv

    env = gym.make(ENV_ID, control_period=period, episode_seconds=2.0)
    assert env.metadata["render_fps"] == pytest.approx(1.0 / period)
    assert env.unwrapped.metadata["render_fps"] == pytest.approx(1.0 / period)
    vec = DDMRFaultVectorEnv(2, control_period=period, episode_seconds=2.0)
    assert vec.metadata["render_fps"] == pytest.approx(1.0 / period)
    sb3 = DDMRVecEnv(2, control_period=period, episode_seconds=2.0)
    assert sb3.metadata["render_fps"] == pytest.approx(1.0 / period)
    # per instance: the class default and other instances are untouched
    assert DDMRFaultEnv.metadata["render_fps"] == 20
    assert gym.make(ENV_ID).metadata["render_fps"] == pytest.approx(20.0)


# --- the vector envs' limit ------------------------------------------------------------
def _steps_until_done(vec, n_max):
    if isinstance(vec, DDMRFaultVectorEnv):
        vec.reset(seed=0)
    else:
        vec.reset()
    a = np.zeros((vec.num_envs, 3), np.float32)
    for k in range(1, n_max + 1):
        out = vec.step(a)
        dones = (out[2] | out[3]) if len(out) == 5 else out[2]
        if dones[0]:
            return k
    return None


def test_vector_envs_default_limit_follows_the_episode():
    from ddmr_env.sb3 import DDMRVecEnv

    kw = dict(scenario="paper", gain_source="fixed", episode_seconds=25.0, full_info=False)
    assert _limit_warnings(lambda: DDMRFaultVectorEnv(1, **kw)) == []
    assert _steps_until_done(DDMRFaultVectorEnv(1, **kw), 600) == 500
    assert _steps_until_done(DDMRVecEnv(1, **kw), 600) == 500
    assert DDMRVecEnv(1, **kw).get_attr("max_episode_steps") == [500]


def test_vector_envs_warn_on_a_shorter_explicit_limit_and_cut_there():
    from ddmr_env.sb3 import DDMRVecEnv

    kw = dict(scenario="paper", gain_source="fixed", episode_seconds=2.0, full_info=False)
    for cls in (DDMRFaultVectorEnv, DDMRVecEnv):
        holder = []
        msgs = _limit_warnings(lambda: holder.append(cls(1, max_episode_steps=30, **kw)))
        assert len(msgs) == 1 and "max_episode_steps=40" in msgs[0], (cls, msgs)
        assert _steps_until_done(holder[0], 100) == 30
        assert _limit_warnings(lambda: cls(1, max_episode_steps=40, **kw)) == []
        assert _limit_warnings(lambda: cls(1, max_episode_steps=60, **kw)) == []


def test_make_vec_passes_the_registered_limit_and_so_warns_like_make():
    msgs = _limit_warnings(
        lambda: gym.make_vec(ENV_ID, 2, vectorization_mode="vector_entry_point", episode_seconds=40.0)
    )
    assert msgs and "max_episode_steps=800" in msgs[0]
    assert (
        _limit_warnings(
            lambda: gym.make_vec(
                ENV_ID, 2, vectorization_mode="vector_entry_point", episode_seconds=40.0, max_episode_steps=800
            )
        )
        == []
    )


def test_invalid_limit_and_render_mode_raise():
    from ddmr_env.sb3 import DDMRVecEnv

    for bad in (0, -3, 2.5, "400"):
        with pytest.raises(ValueError, match="max_episode_steps"):
            DDMRFaultVectorEnv(1, max_episode_steps=bad)
    for cls in (DDMRFaultVectorEnv, DDMRVecEnv):
        with pytest.raises(ValueError, match="render_mode='human' is not allowed"):
            cls(1, render_mode="human")


# --- vector rendering --------------------------------------------------------------------
RKW = dict(scenario="random", episode_seconds=1.0, render_mode="rgb_array")


def _actions(rng, n):
    return rng.uniform(-1, 1, (n, 3)).astype(np.float32)


def test_native_vector_render_equals_sync_vector_env_frames():
    """Gymnasium's SyncVectorEnv of single envs and the native batch give the same tuple
    of frames, step by step, across an autoreset (20-step episodes, 25 steps)."""
    n = 3
    native = DDMRFaultVectorEnv(n, full_info=False, **RKW)
    sync = gym.make_vec(ENV_ID, n, vectorization_mode="sync", **RKW)
    assert native.render_mode == sync.render_mode == "rgb_array"
    native.reset(seed=7)
    sync.reset(seed=7)
    rng = np.random.default_rng(0)
    for k in range(25):
        a = _actions(rng, n)
        native.step(a)
        sync.step(a)
        fa, fb = native.render(), sync.render()
        assert isinstance(fa, tuple) and len(fa) == n
        for i in range(n):
            assert fa[i].shape == (512, 512, 3) and fa[i].dtype == np.uint8
            np.testing.assert_array_equal(fa[i], fb[i], err_msg=f"step {k}, env {i}")
    # the frames differ between envs (each draws its own episode)
    assert not np.array_equal(fa[0], fa[1])


def test_sb3_get_images_equal_single_env_frames_and_render_tiles_them():
    from ddmr_env.sb3 import DDMRVecEnv

    n = 2
    venv = DDMRVecEnv(n, **RKW)
    assert venv.render_mode == "rgb_array"
    venv.seed(3)
    venv.reset()
    singles = [gym.make(ENV_ID, **RKW) for _ in range(n)]
    for i, s in enumerate(singles):
        s.reset(seed=3 + i)
    rng = np.random.default_rng(1)
    for k in range(23):  # SB3 resets inside the step that ends an episode (step 20)
        a = _actions(rng, n)
        venv.step(a)
        for i, s in enumerate(singles):
            _, _, term, trunc, _ = s.step(a[i])
            if term or trunc:
                s.reset()
        images = venv.get_images()
        for i, s in enumerate(singles):
            np.testing.assert_array_equal(images[i], s.render(), err_msg=f"step {k}, env {i}")
    tiled = venv.render()
    assert tiled.shape == (1024, 512, 3)  # SB3's tile_images: 2 frames in a 2 x 1 grid
    np.testing.assert_array_equal(tiled[:512], images[0])


def test_vec_video_recorder_writes_a_video(tmp_path):
    pytest.importorskip("moviepy")
    from stable_baselines3.common.vec_env import VecVideoRecorder

    from ddmr_env.sb3 import DDMRVecEnv

    venv = VecVideoRecorder(
        DDMRVecEnv(2, **RKW), str(tmp_path), record_video_trigger=lambda s: s == 0, video_length=10, name_prefix="ddmr"
    )
    assert venv.frames_per_sec == pytest.approx(20.0)
    venv.reset()
    for _ in range(12):
        venv.step(np.zeros((2, 3), np.float32))
    venv.close()
    videos = list(tmp_path.glob("ddmr-step-0-to-step-10.mp4"))
    assert videos and videos[0].stat().st_size > 1000


def test_render_without_render_mode_warns_and_returns_none():
    from ddmr_env.sb3 import DDMRVecEnv

    vec = DDMRFaultVectorEnv(2)
    vec.reset(seed=0)
    with pytest.warns(UserWarning, match="render_mode"):
        assert vec.render() is None
    sb3 = DDMRVecEnv(2)
    sb3.reset()
    with pytest.warns(UserWarning, match="render_mode"):
        assert sb3.get_images() == [None, None]
