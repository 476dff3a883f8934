"""Subcommands of the ``medrob`` command line (see :mod:`medrob_gym.cli`)."""
