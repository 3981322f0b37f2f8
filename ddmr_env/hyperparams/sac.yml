# rl-zoo3 hyperparameters for SAC on DDMRFault-v0 (docs/env.md "rl-zoo3"): those of the
# leaderboard's off-policy runs (Makefile OFF_ARGS, training/train.py; 150 k steps).
DDMRFault-v0:
  n_envs: 4
  n_timesteps: !!float 1.5e5
  policy: 'MlpPolicy'
  normalize: true
  learning_rate: !!float 3e-4
  gamma: 0.98
  batch_size: 256
  buffer_size: 300000
  learning_starts: 5000
  policy_kwargs: "dict(net_arch=[256, 256], log_std_init=-1.0)"
