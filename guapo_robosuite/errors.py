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


class OutputWriteError(GuapoError, OSError):
    """An output could not be written (disk full, read-only file system, no permission, a path under a file); the
    message names the path, the cause and what was kept."""


def describe_os_error(exc: OSError) -> str:
    """``exc`` in one line: ``'<path>': <cause>`` (both paths of a rename), or its text where it names no file.

    A folder that cannot be made or entered because the path, or a folder on it, is a file (``FileExistsError`` of
    ``mkdir``, ``NotADirectoryError``) is named as that file: ``'<file>' is a file, not a folder``.
    """
    import errno
    import os

    cause = exc.strerror or str(exc) or type(exc).__name__
    if exc.errno in (errno.EEXIST, errno.ENOTDIR) and isinstance(exc.filename, (str, os.PathLike)):
        path = os.fspath(exc.filename)
        while path and not os.path.lexists(path):
            path = os.path.dirname(path)
        if path and not os.path.isdir(path):
            return f"{path!r} is a file, not a folder ({cause})"
    paths = [repr(str(p)) for p in (exc.filename, exc.filename2) if p is not None]
    return f"{' -> '.join(paths)}: {cause}" if paths else cause


class OutputLockedError(GuapoError, RuntimeError):
    """Another live process is writing the same output (its lock is held); the message names its pid."""
