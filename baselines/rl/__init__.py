"""Reinforcement-learning baselines: stable-baselines3 agents for the medrob_gym environments.

- :mod:`baselines.rl.config`: ``configs/<algo>.yml`` in rl-baselines3-zoo's format, checked.
- :mod:`baselines.rl.train`: ``medrob train`` (progress bar, TensorBoard, periodic evaluation,
  atomic checkpoints, ``--resume``); a saved agent carries its config, seed, versions and score.
- :mod:`baselines.rl.evaluate`: ``medrob evaluate``; loading agent files (trusted paths only:
  a ``.zip`` is a pickle).
- :mod:`baselines.rl.agents`: the committed ``agents/*.zip`` as leaderboard agents.

Importing this package imports neither torch nor stable-baselines3.
"""
