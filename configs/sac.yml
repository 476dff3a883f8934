# SAC hyperparameters in rl-baselines3-zoo format (see configs/ppo.yml for the conventions).

Pendulum-v1:
  n_timesteps: 20000
  policy: MlpPolicy
  learning_rate: 1.0e-3

default:
  n_timesteps: 50000
  policy: MlpPolicy
  normalize: "dict(norm_obs=True, norm_reward=False)"
  learning_rate: 1.0e-3
  buffer_size: 100000
  learning_starts: 1000
  batch_size: 256
  gamma: 0.99
  tau: 0.005
  train_freq: 1
  gradient_steps: 1
  policy_kwargs:
    net_arch: [64, 64]
