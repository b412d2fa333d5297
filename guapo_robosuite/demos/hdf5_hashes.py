"""The content hashes of a demo file (format version 2), written by the writer and checked by every read.

* each dataset carries ``attrs["content_sha256"]``: the :func:`~guapo_robosuite.io.content_hash.content_sha256` of
  its array (dtype, shape, bytes), checked when the dataset is read;
* each demo group carries ``attrs["content_sha256"]``: the hash of its other attributes (``num_samples``,
  ``model_file``, the episode's extras) and of its datasets' paths and hashes, checked when the file is opened
  (metadata only, no bulk data);
* the ``data`` group carries ``attrs["content_sha256"]`` over ``env_args``, ``collection`` and the header.

So a changed byte of a demo's data, attributes or layout, or of the file's description, is refused with a
:class:`~guapo_robosuite.errors.DataFileError` naming the entry; ``total`` and the masks are derived from the demos
and checked against them. A version-1 file (written before the hashes) is read with a warning and checked for its
layout only; a demo appended to it by a resume carries its hashes, which are checked.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from typing import Any

import h5py
import numpy as np
from numpy.typing import NDArray

from guapo_robosuite.errors import DataFileError
from guapo_robosuite.io.content_hash import HASH_KEY, content_sha256

Err = Callable[[str], DataFileError]

#: The attributes of the ``data`` group that its hash covers (``total`` is derived from the demos).
DATA_HASHED_ATTRS = ("env_args", "collection", "guapo_format", "guapo_format_version")


def array_hash(arr: NDArray[Any]) -> str:
    """The hash a dataset holding ``arr`` carries."""
    return content_sha256(np.ascontiguousarray(arr))


def dataset_paths(g: h5py.Group) -> list[str]:
    """The paths (relative to ``g``) of every dataset under the demo group ``g``, sorted."""
    paths: list[str] = []
    g.visititems(lambda name, obj: paths.append(name) if isinstance(obj, h5py.Dataset) else None)
    return sorted(paths)


def demo_digest(attrs: Mapping[str, Any], dataset_hashes: Mapping[str, Any]) -> str:
    """The hash of a demo group: its attributes but the hash itself, and its datasets' paths and hashes."""
    return content_sha256({"attrs": {k: v for k, v in attrs.items() if k != HASH_KEY},
                           "datasets": dict(dataset_hashes)})


def data_digest(attrs: Mapping[str, Any]) -> str:
    """The hash of the ``data`` group's description (:data:`DATA_HASHED_ATTRS`)."""
    return content_sha256({k: attrs[k] for k in DATA_HASHED_ATTRS if k in attrs})


def seal_demo(g: h5py.Group, num_samples: int) -> None:
    """Write the demo's hash, then ``num_samples`` (last: it marks the demo complete); its datasets carry theirs."""
    hashes = {p: g[p].attrs[HASH_KEY] for p in dataset_paths(g)}
    attrs = {**dict(g.attrs.items()), "num_samples": np.int64(num_samples)}
    g.attrs[HASH_KEY] = demo_digest(attrs, hashes)
    g.attrs["num_samples"] = np.int64(num_samples)


def check_data_hash(data: h5py.Group, err: Err, required: bool) -> bool:
    """Whether the ``data`` group carries its hash (refused when it differs, or is missing and ``required``)."""
    recorded = data.attrs.get(HASH_KEY)
    if recorded is None:
        if required:
            raise err(f"data.attrs[{HASH_KEY!r}] is missing (a version-2 file carries it: the file is damaged)")
        return False
    if recorded != data_digest(dict(data.attrs.items())):
        raise err("data.attrs (env_args, collection, format) differ from their recorded SHA-256: corrupt file")
    return True


def check_demo_hash(g: h5py.Group, where: str, err: Err, required: bool) -> bool:
    """Whether the demo group ``g`` (at ``where``) carries its hash, checked against its attributes and its
    datasets' hashes (which every dataset of a hashed demo must carry)."""
    recorded = g.attrs.get(HASH_KEY)
    if recorded is None:
        if required:
            raise err(f"{where}.attrs[{HASH_KEY!r}] is missing (a version-2 file carries it: the file is damaged)")
        return False
    hashes = {}
    for path in dataset_paths(g):
        value = g[path].attrs.get(HASH_KEY)
        if not isinstance(value, str):
            raise err(f"{where}/{path} has no content hash: corrupt file")
        hashes[path] = value
    if recorded != demo_digest(dict(g.attrs.items()), hashes):
        raise err(f"{where}: its attributes or layout differ from the recorded SHA-256: corrupt file")
    return True


def check_array(arr: NDArray[Any], recorded: Any, where: str, err: Err) -> None:
    """Refuse a dataset's array whose hash differs from the ``recorded`` one."""
    if array_hash(arr) != recorded:
        raise err(f"{where}: its data differ from the recorded SHA-256: corrupt file")


__all__ = ["DATA_HASHED_ATTRS", "array_hash", "check_array", "check_data_hash", "check_demo_hash", "data_digest",
           "dataset_paths", "demo_digest", "seal_demo"]
