"""Content hashes of the artefacts the package writes, checked when they are loaded.

:func:`content_sha256` is the SHA-256 of a canonical encoding of a nested value: mappings (keys sorted), lists,
tuples, strings, bytes, bools, integers, floats (their IEEE-754 bits), None, NumPy arrays and scalars and torch
tensors (dtype, shape and C-order bytes; arrays and tensors are recognised by their methods, so this module
imports neither NumPy nor torch).
Two values with the same hash are equal, element for element and bit for bit; a file holds the hash of its own
contents under :data:`HASH_KEY` (:func:`with_hash`), and :func:`check_hash` compares it on load.

A file written before its kind carried a hash is loaded with a :class:`MissingHashWarning` naming it (once per
file and process): it is checked for its layout as before, not for its content.
"""

from __future__ import annotations

import hashlib
import json
import math
import numbers
import os
import struct
import warnings
from collections.abc import Mapping
from typing import Any

from guapo_robosuite.errors import DataFileError

#: The field (a mapping's key, an HDF5 attribute) that holds the SHA-256 of the rest of the contents.
HASH_KEY = "content_sha256"


class MissingHashWarning(UserWarning):
    """A file of the package carries no content hash (written before hashes were added): loaded unchecked."""


_WARNED: set[str] = set()


def _update(h: Any, value: Any) -> None:  # noqa: C901 (one branch per kind)
    if value is None:
        h.update(b"n")
    elif isinstance(value, bool) or type(value).__name__ == "bool_":  # (NumPy's bool is no bool)
        h.update(b"T" if value else b"F")
    elif isinstance(value, numbers.Integral):
        text = str(int(value)).encode()
        h.update(b"i" + struct.pack("<I", len(text)) + text)
    elif isinstance(value, numbers.Real):
        f = float(value)
        h.update(b"f" + (struct.pack("<d", f) if not math.isnan(f) else b"nan\0\0\0\0\0"))
    elif isinstance(value, str):
        data = value.encode("utf-8", "surrogatepass")
        h.update(b"s" + struct.pack("<Q", len(data)) + data)
    elif isinstance(value, (bytes, bytearray, memoryview)):
        data = bytes(value)
        h.update(b"b" + struct.pack("<Q", len(data)) + data)
    elif hasattr(value, "detach") and hasattr(value, "shape") and hasattr(value, "dtype"):  # a torch tensor
        t = value.detach().cpu().contiguous()
        _array(h, b"x", str(t.dtype), tuple(t.shape), t.numpy().tobytes())
    elif hasattr(value, "tobytes") and hasattr(value, "shape") and hasattr(value, "dtype"):  # a NumPy array
        _array(h, b"a", str(value.dtype), tuple(value.shape), value.tobytes())  # (C order, whatever the layout)
    elif isinstance(value, Mapping):
        items = sorted(value.items(), key=lambda kv: (type(kv[0]).__name__, repr(kv[0])))
        h.update(b"d" + struct.pack("<Q", len(items)))
        for key, item in items:
            _update(h, key)
            _update(h, item)
    elif isinstance(value, (list, tuple)):
        h.update((b"l" if isinstance(value, list) else b"t") + struct.pack("<Q", len(value)))
        for item in value:
            _update(h, item)
    else:
        raise TypeError(f"no content hash for a {type(value).__name__}")


def _array(h: Any, tag: bytes, dtype: str, shape: tuple[int, ...], data: bytes) -> None:
    head = f"{dtype}|{','.join(map(str, shape))}".encode()
    h.update(tag + struct.pack("<I", len(head)) + head)
    h.update(data)


def content_sha256(value: Any) -> str:
    """The SHA-256 (hex) of ``value``'s canonical encoding (module docstring); a mapping's :data:`HASH_KEY` is left
    out, so a file's hash covers everything else in it."""
    h = hashlib.sha256()
    if isinstance(value, Mapping) and HASH_KEY in value:
        value = {k: v for k, v in value.items() if k != HASH_KEY}
    _update(h, value)
    return h.hexdigest()


def with_hash(contents: Mapping[str, Any]) -> dict[str, Any]:
    """``contents`` with :data:`HASH_KEY` set to their :func:`content_sha256`."""
    out = {k: v for k, v in contents.items() if k != HASH_KEY}
    out[HASH_KEY] = content_sha256(out)
    return out


def check_hash(contents: Mapping[str, Any], path: str | os.PathLike[str], what: str = "file",
               required: bool = False) -> None:
    """Refuse ``contents`` whose :data:`HASH_KEY` differs from their hash (:class:`DataFileError` naming the file);
    contents without one load with a :class:`MissingHashWarning`, unless ``required`` (the file has other fields
    only files with a hash have: the missing hash is damage)."""
    recorded = contents.get(HASH_KEY)
    if recorded is None:
        if required:
            raise DataFileError(f"{str(path)!r}: corrupt {what}: its content hash ({HASH_KEY!r}) is missing")
        warn_missing_hash(path, what)
        return
    try:
        actual = content_sha256(contents)
    except TypeError as exc:
        raise DataFileError(f"{str(path)!r}: corrupt {what} (holds a value no {what} holds: {exc})") from None
    if recorded != actual:
        raise DataFileError(f"{str(path)!r}: corrupt {what}: its contents differ from the SHA-256 recorded when it was "
                            f"written (the file was damaged or changed)")


def warn_missing_hash(path: str | os.PathLike[str], what: str = "file") -> None:
    """Warn (once per file and process) that ``path`` carries no content hash and is loaded unchecked."""
    key = os.path.abspath(os.fspath(path))
    if key not in _WARNED:
        _WARNED.add(key)
        warnings.warn(f"{str(path)!r}: this {what} carries no content hash (written before hashes were added); "
                      f"it is loaded without a check for damage", MissingHashWarning, stacklevel=3)


def json_with_hash(obj: Mapping[str, Any]) -> dict[str, Any]:
    """A JSON object with :data:`HASH_KEY`: the hash of its JSON round trip (what a reader will see)."""
    return with_hash(json.loads(json.dumps({k: v for k, v in obj.items() if k != HASH_KEY})))


__all__ = ["HASH_KEY", "MissingHashWarning", "check_hash", "content_sha256", "json_with_hash", "warn_missing_hash",
           "with_hash"]
