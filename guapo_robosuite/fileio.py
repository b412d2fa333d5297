"""Crash-safe file writing: write to a temporary file in the same folder, then rename over the target.

A rename within one file system is atomic, so a reader (or a rerun after a crash) sees either the old
file or the complete new one, never a half-written file.
"""

from __future__ import annotations

import json
import os
import tempfile
from pathlib import Path
from typing import Any

from guapo_robosuite.errors import OutputExistsError


def atomic_write_bytes(path: str | os.PathLike[str], data: bytes) -> Path:
    """Write ``data`` to ``path`` atomically; returns the path."""
    target = Path(path)
    target.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{target.name}.", suffix=".tmp", dir=target.parent)
    try:
        with os.fdopen(fd, "wb") as handle:
            handle.write(data)
            handle.flush()
            os.fsync(handle.fileno())
        os.replace(tmp, target)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return target


def atomic_write_json(path: str | os.PathLike[str], obj: Any) -> Path:
    """Write ``obj`` as indented JSON to ``path`` atomically."""
    return atomic_write_bytes(path, (json.dumps(obj, indent=2, sort_keys=False) + "\n").encode())


def check_output_path(path: str | os.PathLike[str], force: bool) -> Path:
    """Refuse an existing output file unless ``force``; returns the path."""
    target = Path(path)
    if target.exists() and not force:
        raise OutputExistsError(f"output {str(target)!r} exists; pass --force to overwrite it")
    return target
