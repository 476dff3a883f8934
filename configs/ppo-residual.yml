# Residual PPO (medrob_gym.baselines.residual): the policy learns a correction on top of a
# classical agent; with a zero output it is that agent. Train it with
#   medrob train --algo ppo --env MedRob/Teleop-v1 --config ppo-residual.yml
# (a bare shipped file name needs no checkout), or unchanged with
#   python -m rl_zoo3.train --algo ppo --env MedRob/Teleop-v1 --gym-packages medrob_gym \
#       --conf-file configs/ppo-residual.yml
# The agent is named ppo-residual (its file trained/ppo-residual-Teleop-v1.zip).

# Teleop-v1: the correction of wflc+kalman (WFLC tremor canceller, then the constant-
# acceleration Kalman predictor across the lag), the Teleop-v1 block of ppo.yml otherwise
# (16 frames, VecNormalize, log_std_init -3, native vector env x32). scale 0.1 = 0.44 mm of
# setpoint at the defaults.
MedRob/Teleop-v1:
  n_envs: 32
  n_timesteps: 8000000
  policy: MlpPolicy
  normalize: true
  frame_stack: 16
  env_wrapper:
    - medrob_gym.baselines.residual.ResidualWrapper:
        base: wflc+kalman
        scale: 0.1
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
