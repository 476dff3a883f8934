# A2C hyperparameters in rl-baselines3-zoo format (see configs/ppo.yml for the conventions).

CartPole-v1:
  n_envs: 8
  n_timesteps: 500000
  policy: MlpPolicy
  ent_coef: 0.0

Pendulum-v1:
  n_envs: 8
  n_timesteps: 1000000
  policy: MlpPolicy
  normalize: true
  ent_coef: 0.0
  max_grad_norm: 0.5
  n_steps: 8
  gae_lambda: 0.9
  vf_coef: 0.4
  gamma: 0.9
  use_rms_prop: true
  normalize_advantage: false
  learning_rate: lin_7.0e-4
  use_sde: true
  policy_kwargs: "dict(log_std_init=-2, ortho_init=False)"

default:
  n_envs: 4
  n_timesteps: 200000
  policy: MlpPolicy
  normalize: true
  n_steps: 8
  gamma: 0.99
  learning_rate: 7.0e-4
  policy_kwargs:
    net_arch: [64, 64]
