"""The package's exceptions.

Every error a user can cause is one of these, and its message names the argument, file or
value that was wrong. ``GuapoError`` subclasses ``ValueError`` where the cause is a bad value,
so callers that already catch ``ValueError`` keep working.
"""

from __future__ import annotations


class GuapoError(Exception):
    """Base class of every error raised on purpose by ``guapo_robosuite``."""


class ConfigError(GuapoError, ValueError):
    """A configuration field or constructor argument has a bad type or value."""


class ActionError(GuapoError, ValueError):
    """An action has the wrong shape, or holds NaN or inf."""


class EnvStateError(GuapoError, RuntimeError):
    """The environment was used in a state that does not allow the call (e.g. step before reset)."""


class DataFileError(GuapoError, ValueError):
    """A file (dataset, checkpoint, weights) is missing, corrupt, or has the wrong layout."""


class OutputExistsError(GuapoError, FileExistsError):
    """An output path exists and neither ``--resume`` nor ``--force`` was given."""
