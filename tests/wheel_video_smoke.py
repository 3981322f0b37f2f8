"""Gymnasium's vector video recording (``gymnasium.wrappers.vector.RecordVideo``,
gymnasium >= 1.3) over the native vector env of an installed wheel: ``make wheel-test``
runs it after tests/wheel_smoke.py, with moviepy added to the fresh venv. (The test
extra's venv keeps gymnasium 1.2.2, which RLlib pins and which has no vector
RecordVideo.)"""

import os
import sys
import tempfile

import gymnasium as gym
import numpy as np

import ddmr_env  # noqa: F401

try:
    from gymnasium.wrappers.vector import RecordVideo
except ImportError:
    sys.exit(f"gymnasium {gym.__version__} has no gymnasium.wrappers.vector.RecordVideo (needs >= 1.3)")

n = 4
envs = gym.make_vec(
    "DDMRFault-v0",
    num_envs=n,
    vectorization_mode="vector_entry_point",
    render_mode="rgb_array",
    episode_seconds=1.0,
    control_period=0.05,
)
assert isinstance(envs.unwrapped, ddmr_env.DDMRFaultVectorEnv)
with tempfile.TemporaryDirectory() as tmp:
    d = os.path.join(tmp, "videos")
    rec = RecordVideo(envs, video_folder=d, episode_trigger=lambda e: e == 0, name_prefix="ddmr")
    assert rec.frames_per_sec == 20, rec.frames_per_sec  # 1 / control_period
    rec.reset(seed=0)
    frames = rec.render()
    assert isinstance(frames, tuple) and len(frames) == n and frames[0].shape == (512, 512, 3)
    for _ in range(25):  # 20-step episodes: the first one ends and its video is written
        rec.step(np.zeros((n, 3), np.float32))
    rec.close()
    videos = [f for f in os.listdir(d) if f.endswith(".mp4")]
    assert videos, f"no video written in {os.listdir(d)}"
    size = os.path.getsize(os.path.join(d, videos[0]))
    assert size > 1000, size
print(f"vector RecordVideo OK (gymnasium {gym.__version__}): {videos[0]}, {size} bytes, {n} envs tiled")
