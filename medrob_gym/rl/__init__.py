"""Reinforcement-learning baselines: stable-baselines3 agents for the medrob_gym environments.

- :mod:`medrob_gym.rl.config`: ``configs/<algo>.yml`` in rl-baselines3-zoo's format, checked.
- :mod:`medrob_gym.rl.train`: ``medrob train`` (progress bar, TensorBoard, periodic evaluation,
  atomic checkpoints, ``--resume``); a saved agent carries its config, seed, versions and score.
- :mod:`medrob_gym.rl.evaluate`: ``medrob evaluate``, re-scoring agent files.

The agents layer loads the files (:mod:`medrob_gym.baselines.sb3`; trusted paths only: a
``.zip`` is a pickle) and registers the committed ``baselines/trained/*.zip`` as leaderboard
agents (:mod:`medrob_gym.baselines.rl`).

Importing this package imports neither torch nor stable-baselines3.
"""
