# PPO hyperparameters in rl-baselines3-zoo format (one block per env id, `default` otherwise).
# Used by `medrob train --algo ppo` and, unchanged, by
#   python -m rl_zoo3.train --algo ppo --env MedRob/Tracking-v0 --gym-packages medrob_gym \
#       --conf-file configs/ppo.yml
# Floats are written with a dot (1.0e-4): YAML reads 1e-4 as a string.
# policy_kwargs: a YAML mapping, or a zoo-style "dict(...)" string (parsed without eval; see
# docs/rl.md).

CartPole-v1:
  n_envs: 8
  n_timesteps: 100000
  policy: MlpPolicy
  n_steps: 32
  batch_size: 256
  gae_lambda: 0.8
  gamma: 0.98
  n_epochs: 20
  ent_coef: 0.0
  learning_rate: lin_1.0e-3
  clip_range: lin_0.2

Pendulum-v1:
  n_envs: 4
  n_timesteps: 100000
  policy: MlpPolicy
  n_steps: 1024
  gae_lambda: 0.95
  gamma: 0.9
  n_epochs: 10
  ent_coef: 0.0
  learning_rate: 1.0e-3
  clip_range: 0.2
  use_sde: true
  sde_sample_freq: 4

# Tracking: the action barely moves future observations (only the beam term), so a short
# horizon (gamma 0.9) makes it close to a contextual bandit; observations are already in
# scale_mm units, so no VecNormalize; a small initial action std (log_std_init -1.5) since
# the needed precision is ~0.01 action units (0.1 mm).
MedRob/Tracking-v0:
  n_envs: 4
  n_timesteps: 300000
  policy: MlpPolicy
  n_steps: 256
  batch_size: 256
  n_epochs: 10
  gamma: 0.9
  gae_lambda: 0.9
  learning_rate: lin_5.0e-4
  clip_range: 0.2
  ent_coef: 0.0
  policy_kwargs:
    net_arch: [64, 64]
    log_std_init: -1.5

# Tracking-v1 on the 12 ExtMarker train recordings (as configs/td3.yml's block), through the
# native vector env (64 envs; made SAME_STEP by medrob train), normalised (the measurement-age
# entry is ~3-5.6, the others O(0.1)). Chosen on the train split only: RMSE over the 12 train
# recordings (whole, once each) 0.4339 mm after 10M steps (8 min), 0.4379 / 0.4384 after 2M
# (seeds 0 / 1), against 0.4429 for the committed td3 (150k steps, 34 min) and 0.4859 for rls;
# a 128x128 network with log_std_init -3 scored 0.4433 after 2M (docs/rl.md).
MedRob/Tracking-v1:
  n_envs: 64
  n_timesteps: 10000000
  policy: MlpPolicy
  env_kwargs:
    dataset: extmarker
    split: train
  normalize: true
  n_steps: 64
  batch_size: 1024
  n_epochs: 10
  gamma: 0.9
  gae_lambda: 0.9
  learning_rate: lin_5.0e-4
  clip_range: 0.2
  ent_coef: 0.0
  policy_kwargs:
    net_arch: [64, 64]
    log_std_init: -1.5

# Correlation: as Tracking (the observation is O(1) by construction).
MedRob/Correlation-v0:
  n_envs: 4
  n_timesteps: 200000
  policy: MlpPolicy
  n_steps: 256
  batch_size: 256
  n_epochs: 10
  gamma: 0.9
  gae_lambda: 0.9
  learning_rate: lin_5.0e-4
  clip_range: 0.2
  ent_coef: 0.0
  policy_kwargs:
    net_arch: [64, 64]
    log_std_init: -1.5

# Teleop: setpoint actions relative to the newest master sample (units of action_scale_mm);
# observations are O(1) by construction, so no VecNormalize.
MedRob/Teleop-v0:
  n_envs: 4
  n_timesteps: 150000
  policy: MlpPolicy
  n_steps: 512
  batch_size: 256
  n_epochs: 10
  gamma: 0.95
  gae_lambda: 0.9
  learning_rate: lin_3.0e-4
  clip_range: 0.2
  ent_coef: 0.0
  policy_kwargs:
    net_arch: [64, 64]
    log_std_init: -1.5

# Teleop-v1: the reward also charges the tremor band (6-16 Hz) reaching the tip, so PPO learns
# to filter tremor; trained on the native vector env (split train, injected by medrob train).
# One observation holds 100 ms of master samples, about one tremor period: too short to tell
# tremor from intended motion, so the policy sees the newest 16 (frame_stack, 75 ms more), with
# VecNormalize (tremor moves the history entries by ~0.005 of their unit). Chosen on the train
# split only (docs/rl.md): return over 5 train evaluation episodes after 1M steps -321 (16
# frames), -357 (32), -534 (1 frame, normalised), against -471 for the previous block (1 frame,
# no normalisation, log_std_init -1.5) after 4M; then, on 20 train-split episodes, RMSE 0.1271
# mm after 8M steps (this block), 0.1275 after 3M, against 0.187 (10 of them) for the previous
# agent (a 128x128 network was no better at 8M: 0.1335 on 5 episodes).
MedRob/Teleop-v1:
  n_envs: 32
  n_timesteps: 8000000
  policy: MlpPolicy
  normalize: true
  frame_stack: 16
  n_steps: 256
  batch_size: 256
  n_epochs: 10
  gamma: 0.95
  gae_lambda: 0.9
  learning_rate: lin_3.0e-4
  clip_range: 0.2
  ent_coef: 0.0
  policy_kwargs:
    net_arch: [64, 64]
    log_std_init: -3.0

# PIDTuning: one step = one closed-loop trial (10 per episode); the identification features
# span decades, so observations are normalised (VecNormalize, as rl_zoo3 does it).
# Tuned with `medrob tune --algo ppo --env MedRob/PIDTuning-v0 --metric itae --trials 12
# --timesteps 50000` (train split only; its best trial 2, mean ITAE 0.00968 over 20 train-split
# episodes after 50k steps, against 0.0140-0.264 for the other trials; docs/rl.md); learning
# rate rounded, ent_coef 9e-8 written as 0. The block before the study: n_steps 64, batch 64,
# 10 epochs, gamma 0.99, gae_lambda 0.95, lr 3e-4, clip 0.2, net [64, 64].
MedRob/PIDTuning-v0:
  n_envs: 4
  n_timesteps: 400000
  policy: MlpPolicy
  env_kwargs:
    split: train
  normalize: true
  n_steps: 128
  batch_size: 128
  n_epochs: 20
  gamma: 0.98
  gae_lambda: 0.98
  learning_rate: 2.26e-4
  clip_range: 0.1
  ent_coef: 0.0
  policy_kwargs:
    net_arch: [128, 128]

default:
  n_envs: 4
  n_timesteps: 200000
  policy: MlpPolicy
  normalize: true
  n_steps: 512
  batch_size: 64
  gae_lambda: 0.95
  gamma: 0.99
  n_epochs: 10
  learning_rate: 3.0e-4
  clip_range: 0.2
  policy_kwargs:
    net_arch: [64, 64]
