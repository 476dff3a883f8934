"""The committed trained RL agents (``<algo>-<env>.zip`` with ``.json`` metadata sidecars).

Package data of ``medrob_gym.baselines.trained``, read with :mod:`importlib.resources`; see the
README beside them for the exact commands that trained each one.
"""
