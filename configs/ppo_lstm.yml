# RecurrentPPO (sb3-contrib: an LSTM between the features and the policy / value heads)
# hyperparameters in rl-baselines3-zoo format; rl_zoo3 calls the algorithm ppo_lstm too:
#   python -m rl_zoo3.train --algo ppo_lstm --env MedRob/Teleop-v1 --gym-packages medrob_gym \
#       --conf-file configs/ppo_lstm.yml
# The conventions are configs/ppo.yml's. The policies are MlpLstmPolicy, CnnLstmPolicy and
# MultiInputLstmPolicy; policy_kwargs take lstm_hidden_size, n_lstm_layers, shared_lstm,
# enable_critic_lstm besides PPO's. batch_size counts transitions (cut into sequences).

# Teleop-v1: one observation holds 100 ms of master samples, about one tremor period; the PPO
# block stacks 16 of them (configs/ppo.yml). Here the LSTM carries the history instead. Chosen
# on the train split only (docs/rl.md): RMSE over 20 train-split episodes 0.1128 mm after 3M
# steps, against 0.1269 for the committed 16-frame ppo (8M steps) and 0.0966 for wflc+kalman;
# at 1M steps 0.1433 against 0.1323 for the ppo block.
MedRob/Teleop-v1:
  n_envs: 32
  n_timesteps: 3000000
  policy: MlpLstmPolicy
  normalize: true
  n_steps: 256
  batch_size: 1024
  n_epochs: 5
  gamma: 0.95
  gae_lambda: 0.9
  learning_rate: lin_3.0e-4
  clip_range: 0.2
  ent_coef: 0.0
  policy_kwargs:
    net_arch: [64, 64]
    lstm_hidden_size: 64
    log_std_init: -3.0

default:
  n_envs: 4
  n_timesteps: 200000
  policy: MlpLstmPolicy
  normalize: true
  n_steps: 128
  batch_size: 128
  n_epochs: 10
  gamma: 0.99
  gae_lambda: 0.95
  learning_rate: 3.0e-4
  clip_range: 0.2
  ent_coef: 0.0
  policy_kwargs:
    net_arch: [64, 64]
    lstm_hidden_size: 64
