# SAC hyperparameters in rl-baselines3-zoo format (see configs/ppo.yml for the conventions).

Pendulum-v1:
  n_timesteps: 20000
  policy: MlpPolicy
  learning_rate: 1.0e-3

# Correlation: the PIDTuning block's settings without observation normalisation (the
# observation is O(1) by construction, as for PPO). Chosen over the PPO agent on the train split
# only: on the 20 train-split evaluation episodes SAC scored RMSE 2.21 mm, configs/ppo.yml's
# block 2.54 (200k steps, the agent it replaces) and 2.55 (1M steps, 8 native envs) (docs/rl.md).
MedRob/Correlation-v0:
  n_envs: 1
  n_timesteps: 150000
  policy: MlpPolicy
  env_kwargs:
    split: train
  learning_rate: 1.0e-3
  buffer_size: 200000
  learning_starts: 5000
  batch_size: 256
  gamma: 0.9
  tau: 0.005
  train_freq: 1
  gradient_steps: 1
  policy_kwargs:
    net_arch: [128, 128]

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

# PIDTuning: one step = one closed-loop trial (10 per episode). SAC reuses every trial from its
# replay buffer, so it learns in 150 000 steps what PPO did not reach in 400 000. Chosen on the
# train split only: of two blocks trained side by side (this one, and gamma 0.95 / lr 3e-4 /
# 256x256), the one with the lower mean ITAE over the 20 train-split evaluation episodes
# (docs/rl.md).
MedRob/PIDTuning-v0:
  n_envs: 1
  n_timesteps: 150000
  policy: MlpPolicy
  env_kwargs:
    split: train
  normalize: "dict(norm_obs=True, norm_reward=False)"
  learning_rate: 1.0e-3
  buffer_size: 200000
  learning_starts: 5000
  batch_size: 256
  gamma: 0.9
  tau: 0.005
  train_freq: 1
  gradient_steps: 1
  policy_kwargs:
    net_arch: [128, 128]
