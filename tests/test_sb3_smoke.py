"""stable-baselines3 PPO runs on the env (no learning claim). Only what the env does is
asserted: it trains without error and takes the policy's actions (float32, the model's
output shape) back, answering with observations in its space and finite rewards; what
SB3 guarantees (the step count of ``learn``, ``predict`` clipping into the action box)
is SB3's to test."""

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
    obs, _ = env.reset(seed=0)
    for _ in range(5):
        action, _ = model.predict(obs, deterministic=True)
        obs, reward, terminated, truncated, _ = env.step(action)
        assert env.observation_space.contains(obs)
        assert np.isfinite(reward) and not terminated and not truncated
