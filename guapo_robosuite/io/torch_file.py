"""Torch files of the package: written with their content hash (:func:`torch_bytes`), read with
``torch.load(weights_only=True)`` and refused in one line when they are not the package's (:func:`read_torch_file`).

torch is imported inside the functions: this layer is imported by modules that do not need it.
"""

from __future__ import annotations

import io
import os
import pickle
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from guapo_robosuite.errors import DataFileError
from guapo_robosuite.io.content_hash import with_hash


def torch_bytes(contents: Mapping[str, Any]) -> bytes:
    """``torch.save`` of ``contents`` (tensors and plain data) with their content hash
    (:func:`~guapo_robosuite.io.content_hash.with_hash`)."""
    import torch

    buf = io.BytesIO()
    torch.save(with_hash(contents), buf)
    return buf.getvalue()


def read_torch_file(path: str | os.PathLike[str], what: str, hint: str = "") -> Any:
    """``torch.load(path, map_location="cpu", weights_only=True)``, or :class:`DataFileError` ``'<path>': ...`` in one
    line: a file with Python objects other than tensors and plain data is "not a <what> of this package" (it is never
    unpickled), any other failure is a corrupt or truncated file. ``hint`` ends each message (what to do)."""
    import torch

    p = Path(path)
    if not p.is_file():
        raise DataFileError(f"{str(p)!r}: no such {what}{hint}" if not p.exists() else f"{str(p)!r} is not a file{hint}")
    try:
        return torch.load(p, map_location="cpu", weights_only=True)
    except pickle.UnpicklingError as exc:
        if "GLOBAL" in str(exc):  # torch refused a Python object (its text suggests loading it unsafely)
            raise DataFileError(f"{str(p)!r} is not a {what} of this package: it holds Python objects, not only "
                                f"tensors and plain data, and is refused unread{hint}") from None
        raise DataFileError(f"{str(p)!r}: not a loadable {what} (corrupt: {type(exc).__name__}){hint}") from None
    except Exception as exc:  # torch raises many types for damaged files (RuntimeError, EOFError, OSError, ...)
        first = (str(exc).strip().splitlines() or [""])[0][:200]
        raise DataFileError(f"{str(p)!r}: not a loadable {what} (empty, truncated or corrupt: "
                            f"{type(exc).__name__}: {first}){hint}") from None


__all__ = ["read_torch_file", "torch_bytes"]
