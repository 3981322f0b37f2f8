"""stable-baselines3 PPO runs on the env (no learning claim)."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from conftest import make


@pytest.mark.parametrize("action_mode", ["gains", "torques"])
def test_ppo_2000_steps(action_mode):
    from stable_baselines3 import PPO

    torch.set_num_threads(1)
    env = make(action_mode=action_mode)
    model = PPO("MlpPolicy", env, n_steps=256, batch_size=64, seed=0, device="cpu", verbose=0)
    model.learn(2000)
    assert model.num_timesteps >= 2000
    obs, _ = env.reset(seed=0)
    action, _ = model.predict(obs, deterministic=True)
    assert env.action_space.contains(np.asarray(action, dtype=np.float32))
    env.step(action)
