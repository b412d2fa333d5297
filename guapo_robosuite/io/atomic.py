"""Crash-safe file writing: write to a temporary file in the same folder, then rename over the target.

A rename within one file system is atomic, so a reader (or a rerun after a crash) sees either the old
file or the complete new one, never a half-written file.

The temporary file is ``.<name>.<random>.tmp`` beside the target. It is created with mode ``0o666`` less the
process umask (what ``open(path, "w")`` gives, e.g. ``0o644`` under umask 022), not the ``0o600`` of
:func:`tempfile.mkstemp`, so the renamed file has the usual permissions. A kill between its creation and the
rename leaves it behind; :func:`remove_stale_temp_files` deletes such leftovers when a run resumes.
"""

from __future__ import annotations

import errno
import fnmatch
import json
import os
import secrets
from pathlib import Path
from typing import Any

from guapo_robosuite.errors import OutputExistsError, OutputWriteError, describe_os_error

#: Characters of the random part of a temporary name (those of :func:`tempfile.mkstemp`).
_RANDOM_CHARS = "abcdefghijklmnopqrstuvwxyz0123456789_"
_TEMP_SUFFIX = ".tmp"


def create_temp_file(target: str | os.PathLike[str]) -> tuple[int, Path]:
    """Create ``.<name>.<random>.tmp`` beside ``target`` (exclusively, mode ``0o666`` less the umask).

    Returns ``(fd, path)``: the open write-only descriptor and the temporary path; the caller writes, closes
    and renames it (or unlinks it on failure). The target's folder must exist.
    """
    path = Path(target)
    flags = os.O_WRONLY | os.O_CREAT | os.O_EXCL | getattr(os, "O_CLOEXEC", 0) | getattr(os, "O_BINARY", 0)
    for _ in range(10_000):  # as tempfile.mkstemp: retry on a name clash
        rand = "".join(secrets.choice(_RANDOM_CHARS) for _ in range(8))
        tmp = path.with_name(f".{path.name}.{rand}{_TEMP_SUFFIX}")
        try:
            fd = os.open(tmp, flags, 0o666)  # the kernel applies the umask, as for any new file
        except FileExistsError:
            continue
        return fd, tmp
    raise FileExistsError(errno.EEXIST, f"no unused temporary name beside {str(path)!r}")


def atomic_write_bytes(path: str | os.PathLike[str], data: bytes) -> Path:
    """Write ``data`` to ``path`` atomically; returns the path. A new file gets mode ``0o666`` less the umask.

    An OS error (disk full, read-only, no permission, a folder on the path that is a file) removes the temporary
    file and raises :class:`OutputWriteError` naming the path, the cause and what was kept: ``path`` is untouched,
    its previous version (if any) stays whole.
    """
    target = Path(path)
    tmp: Path | None = None
    try:
        target.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = create_temp_file(target)
        with os.fdopen(fd, "wb") as handle:
            handle.write(data)
            handle.flush()
            os.fsync(handle.fileno())
        os.replace(tmp, target)
    except OSError as exc:
        if tmp is not None:
            tmp.unlink(missing_ok=True)
        raise write_error(target, exc) from exc
    except BaseException:
        if tmp is not None:
            tmp.unlink(missing_ok=True)
        raise
    return target


def write_error(target: Path, exc: OSError, kept: str | None = None) -> OutputWriteError:
    """The :class:`OutputWriteError` of a failed write of ``target``: the path, the cause and ``kept`` (default: the
    previous version of ``target``, if any, is kept whole)."""
    if kept is None:
        kept = "its previous version is kept" if target.exists() else "nothing was written"
    return OutputWriteError(f"cannot write {str(target)!r}: {describe_os_error(exc)}; {kept}")


def atomic_write_json(path: str | os.PathLike[str], obj: Any) -> Path:
    """Write ``obj`` as indented JSON to ``path`` atomically."""
    return atomic_write_bytes(path, (json.dumps(obj, indent=2, sort_keys=False) + "\n").encode())


def remove_stale_temp_files(folder: str | os.PathLike[str], name_glob: str = "*") -> list[Path]:
    """Delete the ``.<name>.<random>.tmp`` files that a kill during :func:`atomic_write_bytes` left in ``folder``.

    Only the files for target names matching ``name_glob`` (a :mod:`fnmatch` pattern; pass
    ``glob.escape(name)`` for one exact name) are removed; sub-folders are not searched, and folders, links and
    other names are left alone. A missing folder is fine. Only call it while no other process writes
    ``folder`` (a temporary file of a write in progress looks the same). Returns the removed paths, sorted.
    """
    root = Path(folder)
    if not root.is_dir():
        return []
    pattern = f".{name_glob}.*{_TEMP_SUFFIX}"
    removed: list[Path] = []
    for entry in root.iterdir():
        if fnmatch.fnmatchcase(entry.name, pattern) and entry.is_file() and not entry.is_symlink():
            entry.unlink(missing_ok=True)
            removed.append(entry)
    return sorted(removed)


def check_output_path(path: str | os.PathLike[str], force: bool) -> Path:
    """Refuse an existing output file unless ``force``; returns the path."""
    target = Path(path)
    if target.exists() and not force:
        raise OutputExistsError(f"output {str(target)!r} exists; pass --force to overwrite it")
    return target
