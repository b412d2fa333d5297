"""What a run records about where its results came from: file hashes, library versions and the git commit.

A resumed run compares the SHA-256 of its inputs (the demo dataset of the β-VAE, the β-VAE copy of a SAC run)
with the recorded ones, so a changed input is refused instead of silently mixed in; the versions and the commit
go into checkpoints and the study's manifest for the reader of the results.
"""

from __future__ import annotations

import hashlib
import importlib.metadata
import os
import subprocess
from collections.abc import Sequence
from pathlib import Path

from guapo_robosuite.errors import DataFileError

#: Bytes read per block by :func:`file_sha256`.
HASH_BLOCK_BYTES = 1 << 22


def file_sha256(path: str | os.PathLike[str], block_bytes: int = HASH_BLOCK_BYTES) -> str:
    """SHA-256 hex digest of a file's bytes, read in blocks; :class:`DataFileError` names a file that cannot be read."""
    h = hashlib.sha256()
    p = Path(path)
    try:
        with p.open("rb") as handle:
            while chunk := handle.read(block_bytes):
                h.update(chunk)
    except OSError as exc:
        raise DataFileError(f"{str(p)!r} cannot be read: {exc}") from exc
    return h.hexdigest()


def versions(distributions: Sequence[str]) -> dict[str, str | None]:
    """``{distribution: installed version}`` from the package metadata, in the given order; None if not installed."""
    out: dict[str, str | None] = {}
    for dist in distributions:
        try:
            out[dist] = importlib.metadata.version(dist)
        except importlib.metadata.PackageNotFoundError:
            out[dist] = None
    return out


def git_commit(folder: str | os.PathLike[str] | None = None) -> str | None:
    """``git rev-parse HEAD`` of the checkout holding ``folder`` (default: this package's); None outside a checkout.

    None too when git is missing or does not answer within 10 s: the commit is information, never a requirement.
    """
    cwd = Path(folder) if folder is not None else Path(__file__).resolve().parent
    try:
        res = subprocess.run(["git", "rev-parse", "HEAD"], cwd=cwd, capture_output=True, text=True, timeout=10,
                             check=False)
    except (OSError, subprocess.SubprocessError):
        return None
    return (res.stdout.strip() or None) if res.returncode == 0 else None
