"""Baselines for the medrob_gym environments: classical agents, RL agents, the leaderboard.

Every agent implements :class:`medrob_gym.baselines.agent.Agent` and is registered for one or more env ids
in :mod:`medrob_gym.baselines.registry`, under the names the leaderboard shows (``none``, ``mulin``,
``wflc``, ``ziegler-nichols``, ``ppo``, ``random``, ...).
"""
