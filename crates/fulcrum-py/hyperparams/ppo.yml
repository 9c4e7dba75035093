# PPO (Stable-Baselines3) on the fulcrum tasks, in the RL Baselines3 Zoo's format:
#
#   python -m rl_zoo3.train --algo ppo --env fulcrum/HapticWall-v2 --gym-packages fulcrum \
#       --conf-file crates/fulcrum-py/hyperparams/ppo.yml
#
# and crates/fulcrum-py/examples/benchmark.py reads the same entries (its `ppo-tuned` rows).
# How they were found: docs/python.md, "Tuned hyperparameters".
fulcrum/HapticWall-v2: &haptic
  # SB3's defaults but rollouts of 4 x 512 (four times the updates of the defaults' 4 x 2048 in
  # the same steps), a longer horizon (gamma 0.995, lambda 0.98: the ending's bonus is 5 s away),
  # a learning rate decaying linearly to 0, and gSDE's exploration, held for 64 steps (1.3 s):
  # which way to slide decides an episode, and per-step noise, smoothed by the hand's 0.2 s
  # response, never tries another heading (the policies of plain Gaussian exploration slide at
  # one heading whatever the wall).
  n_envs: 4
  n_timesteps: !!float 3e5
  policy: 'MlpPolicy'
  n_steps: 512
  batch_size: 64
  gamma: 0.995
  gae_lambda: 0.98
  learning_rate: lin_3e-4
  use_sde: true
  sde_sample_freq: 64
  policy_kwargs: "dict(log_std_init=-1)"

fulcrum/HapticWallHand-v2:
  <<: *haptic

fulcrum/FulcrumCircle-v2:
  n_envs: 4
  n_timesteps: !!float 3e5
  policy: 'MlpPolicy'
  normalize: true
  n_steps: 512
  batch_size: 128
  gamma: 0.98
  gae_lambda: 0.95
  n_epochs: 10
  ent_coef: 0.0
  learning_rate: !!float 3e-4
  clip_range: 0.2
  policy_kwargs: "dict(log_std_init=-1, net_arch=[64, 64])"
