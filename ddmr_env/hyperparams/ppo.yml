# rl-zoo3 hyperparameters for PPO on DDMRFault-v0 (docs/env.md "rl-zoo3"): those of the
# shipped agent's training (Makefile TRAIN_ARGS, training/train.py), which the zoo passes
# to stable-baselines3 unchanged. The shipped agent also used env kwargs (the `broad`
# scenario, a 4-frame diagnostic history, the tuned gains as K0): give them with
# --env-kwargs, e.g. --env-kwargs scenario:"'broad'" obs_history:4
DDMRFault-v0:
  n_envs: 16
  n_timesteps: !!float 1e6
  policy: 'MlpPolicy'
  normalize: true
  n_steps: 256
  batch_size: 512
  n_epochs: 10
  gamma: 0.98
  learning_rate: !!float 3e-4
  ent_coef: 0.0
  clip_range: 0.2
  target_kl: 0.02
  policy_kwargs: "dict(net_arch=[64, 64], log_std_init=-1.0)"
