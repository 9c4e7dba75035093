# SAC (Stable-Baselines3) on the fulcrum tasks, in the RL Baselines3 Zoo's format, sized for a
# CPU: four envs feed one replay buffer, and 8 gradient steps follow every 8 steps of each env
# (one gradient step per 4 env steps; SAC's default, one per env step, ran at 45 env steps/s on 2
# cores). Exploration is gSDE's (state-dependent and held over 8 steps: smooth, as a hand is),
# after the Zoo's PyBullet settings.
#
#   python -m rl_zoo3.train --algo sac --env fulcrum/HapticWall-v2 --gym-packages fulcrum \
#       --conf-file crates/fulcrum-py/hyperparams/sac.yml
#
# How they were found: docs/python.md, "Tuned hyperparameters".
fulcrum/HapticWall-v2: &haptic
  n_envs: 4
  n_timesteps: !!float 1e5
  policy: 'MlpPolicy'
  normalize: true
  learning_starts: 10000
  buffer_size: 100000
  batch_size: 256
  train_freq: 8
  gradient_steps: 8
  gamma: 0.98
  tau: 0.02
  learning_rate: !!float 7.3e-4
  ent_coef: 'auto'
  use_sde: true
  sde_sample_freq: 8
  policy_kwargs: "dict(log_std_init=-3, net_arch=[64, 64])"

fulcrum/HapticWallHand-v2:
  <<: *haptic

fulcrum/FulcrumCircle-v2:
  <<: *haptic
