"""Hyperparameters of the RL agents, one rl-baselines3-zoo file per algorithm (``<algo>.yml``).

The folder stays at the repository's top level, where rl-zoo3 users expect it
(``python -m rl_zoo3.train ... --conf-file configs/ppo.yml``); the wheel ships the same files as
the package data ``medrob_gym.configs`` (read with :mod:`importlib.resources`).
"""
