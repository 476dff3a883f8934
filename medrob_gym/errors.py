"""Exceptions for user mistakes.

Every error a *user* can cause (a bad argument, a broken data file, a malformed config) is a
:class:`MedRobError`. Its message says what is wrong, where, and how to fix it. The ``medrob``
command line prints such errors as one line and exits with status 2, never with a traceback;
any other exception is a bug in medrob_gym and keeps its traceback.
"""

from __future__ import annotations


class MedRobError(Exception):
    """Base class of all errors caused by user input."""


class InvalidArgumentError(MedRobError, ValueError):
    """A function or constructor argument has the wrong shape, type or value.

    The message starts with the argument's name, e.g. ``"lengths: must be > 0, got [1.0, -2.0]"``.
    """


class DataError(MedRobError, ValueError):
    """A data file cannot be read. The message names the file, the line and the problem."""


class ConfigError(MedRobError, ValueError):
    """A configuration file (YAML) is malformed: unknown key, wrong type, bad value."""


class InvalidActionError(MedRobError, ValueError):
    """An agent returned an action its env refuses (NaN or ±inf, another shape, not numbers).

    The message names the agent, the env, the episode (dataset, seed) and the step, says what
    was wrong with the action and what to return instead. The leaderboard counts it as a
    failed cell of that agent (like an exception raised by the agent), not as a mistake in
    the command: the other cells still run.
    """


class DataWarning(UserWarning):
    """A data file was read, but something in it deserves a look; the message names the file.
    Filter this class to hear (or silence) all of them."""


class DataRepairWarning(DataWarning):
    """A data file had glitches that were repaired; the message names the file and the rows."""


class DataUnitWarning(DataWarning):
    """A data file's positions look like another unit than mm (a trace in metres moves a few
    hundredths of a "mm"); the message names the file and the likely unit. Nothing is
    changed: convert the file if the guess is right."""
