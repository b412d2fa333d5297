"""The one versioned header of every artefact the package writes: ``{"format": <name>, "format_version": <int>}``.

A checkpoint, a resume file, a run's ``meta.json`` or a demo file starts with (or holds) these two fields; a
reader checks both before it looks at anything else, so a file of another kind or a newer layout is refused with
one message that names the file, the format and versions this code reads, and what it found. The names and
versions are those the package has always written (``guapo-beta-vae`` 1, ``guapo-sac-checkpoint`` 1,
``guapo-demos`` 1, ...), so every file written before this module existed still loads.

Written one way (:meth:`FileFormat.header`) and checked one way (:func:`check_header`). HDF5 files keep the fields
as attributes under other keys (``guapo_format``, ``guapo_format_version`` of the ``data`` group, beside
robomimic's own); both take the keys to use.
"""

from __future__ import annotations

import numbers
import os
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

from guapo_robosuite.errors import ConfigError, DataFileError

FORMAT_KEY = "format"
VERSION_KEY = "format_version"


@dataclass(frozen=True)
class FileFormat:
    """One artefact kind: its format ``name``, the ``version`` this code writes and the oldest one it reads."""

    name: str
    """The value of the ``format`` field (e.g. ``"guapo-beta-vae"``)."""
    version: int = 1
    """The ``format_version`` this code writes (and the newest it reads)."""
    oldest_readable: int = 1
    """The oldest ``format_version`` this code still reads."""

    def __post_init__(self) -> None:
        if not self.name or not 1 <= self.oldest_readable <= self.version:
            raise ConfigError(f"FileFormat({self.name!r}): need a name and 1 <= oldest_readable <= version")

    def header(self, keys: tuple[str, str] = (FORMAT_KEY, VERSION_KEY)) -> dict[str, Any]:
        """``{"format": name, "format_version": version}``: the first two fields of a file written now.

        ``keys`` rename the two fields (HDF5 attributes: ``("guapo_format", "guapo_format_version")``).
        """
        format_key, version_key = keys
        return {format_key: self.name, version_key: self.version}


def check_header(
    obj: object,
    expected: FileFormat,
    path: str | os.PathLike[str],
    *,
    what: str = "",
    hint: str = "",
    keys: tuple[str, str] = (FORMAT_KEY, VERSION_KEY),
) -> int:
    """The ``format_version`` of ``obj`` (a file's loaded top-level mapping), after checking its header.

    Raises :class:`DataFileError` ``"<what> '<path>': ..."`` when ``obj`` is no mapping, its format is not
    ``expected.name``, or its version is not an integer in ``expected.oldest_readable..expected.version``; the
    message names the expected format and versions and the ones found, and ends with ``hint`` (e.g. what to do
    about it). ``keys`` are the names of the two fields (HDF5 attributes: ``guapo_format``/``guapo_format_version``).
    """
    expected_format = expected.name
    supported_versions = range(expected.oldest_readable, expected.version + 1)
    where = f"{what} {str(path)!r}" if what else repr(str(path))
    format_key, version_key = keys
    found = obj.get(format_key) if isinstance(obj, Mapping) else None
    if found != expected_format:
        shown = f"{format_key} {found!r}" if isinstance(obj, Mapping) else f"a {type(obj).__name__}, no header"
        raise DataFileError(f"{where}: not a {expected_format} file (found {shown}){hint}")
    assert isinstance(obj, Mapping)
    version = obj.get(version_key)
    readable = _version_range(supported_versions)
    if isinstance(version, bool) or not isinstance(version, numbers.Integral) or int(version) not in supported_versions:
        raise DataFileError(
            f"{where}: unsupported {version_key} {version!r} of {expected_format} (this code reads {readable}){hint}"
        )
    return int(version)


def _version_range(versions: range) -> str:
    return f"{versions.start}" if len(versions) == 1 else f"{versions.start}..{versions[-1]}"
