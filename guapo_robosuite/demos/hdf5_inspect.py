"""The layout check of a demo file (:func:`inspect_file`), one check per group of robomimic's layout.

The checks run in the layout's order: the ``data`` group's attributes (header, ``env_args``, ``collection``), the
demo groups' names, each demo (``num_samples``, ``model_file``, the step datasets, ``obs/`` and ``next_obs/``),
``data.attrs["total"]`` and the ``mask`` group. The first problem raises :class:`DataFileError` naming the file
and the entry (the layout: :mod:`.hdf5_layout`). Only shapes, dtypes and attributes are read, no bulk data.
"""

from __future__ import annotations

import json
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import h5py
import numpy as np

from guapo_robosuite.demos.hdf5_hashes import check_data_hash, check_demo_hash
from guapo_robosuite.demos.hdf5_layout import DEMO_NAME_RE, DEMOS, HEADER_ATTRS, IMAGE_KEY, demo_index
from guapo_robosuite.errors import DataFileError
from guapo_robosuite.io.content_hash import warn_missing_hash
from guapo_robosuite.io.header import check_header

Err = Callable[[str], DataFileError]
"""Makes the error of one problem (``what`` → :class:`DataFileError` naming the file)."""

#: The step datasets of a demo and their number of dimensions (each has ``num_samples`` rows).
STEP_DATASET_DIMS: tuple[tuple[str, int], ...] = (("actions", 2), ("rewards", 1), ("dones", 1), ("states", 2))


@dataclass(frozen=True)
class FileInfo:
    """What :meth:`DemoFile.inspect` found in a valid file."""

    path: Path
    demo_names: tuple[str, ...]  # complete demos, sorted by index
    num_samples: dict[str, int]
    total: int
    env_args: dict[str, Any]
    collection: dict[str, Any]
    train: tuple[str, ...]
    valid: tuple[str, ...]
    obs_keys: tuple[str, ...]
    incomplete: tuple[str, ...] = ()
    format_version: int | None = None


def inspect_file(p: Path, f: h5py.File, err: Err, allow_incomplete: bool,
                 required_obs_keys: tuple[str, ...]) -> FileInfo:
    """The summary of the open file ``f`` (at ``p``) once every group has passed its check.

    ``allow_incomplete``: a demo without ``num_samples`` is listed as incomplete instead of refused.
    """
    if "data" not in f or not isinstance(f["data"], h5py.Group):
        raise err("no 'data' group: not a robomimic-style demo file")
    data = f["data"]
    version = check_header(data.attrs, DEMOS, p, keys=HEADER_ATTRS) if any(k in data.attrs for k in HEADER_ATTRS) else None
    env_args = _env_args(data, err)
    collection = _collection(data, err)
    hashed = (version or 1) >= 2  # a version-2 file carries every hash (.hdf5_hashes)
    check_data_hash(data, err, required=hashed)
    names, incomplete = _demo_names(data, err, allow_incomplete)
    num_samples: dict[str, int] = {}
    obs_keys: tuple[str, ...] | None = None
    unhashed = 0
    for name in names:
        num_samples[name], obs_keys = _check_demo(data[name], f"data/{name}", err, required_obs_keys, obs_keys)
        unhashed += not check_demo_hash(data[name], f"data/{name}", err, required=hashed)
    if unhashed and version is not None:
        warn_missing_hash(p, "demo file")
    total = _check_total(data, num_samples, incomplete, err)
    train, valid = _check_masks(f, names, num_samples, incomplete, err)
    return FileInfo(
        path=p, demo_names=tuple(names), num_samples=num_samples, total=total, env_args=env_args,
        collection=collection, train=train, valid=valid, obs_keys=obs_keys or (), incomplete=tuple(incomplete),
        format_version=version,
    )


def _env_args(data: h5py.Group, err: Err) -> dict[str, Any]:
    """``data.attrs["env_args"]``: a JSON object with ``env_name``, ``type`` and an ``env_kwargs`` object."""
    if "env_args" not in data.attrs:
        raise err("data.attrs['env_args'] is missing")
    try:
        env_args = json.loads(data.attrs["env_args"])
    except (TypeError, ValueError) as exc:
        raise err(f"data.attrs['env_args'] is not valid JSON: {exc}") from exc
    if not isinstance(env_args, dict):
        raise err("data.attrs['env_args'] must be a JSON object")
    for key in ("env_name", "type", "env_kwargs"):
        if key not in env_args:
            raise err(f"data.attrs['env_args'] lacks {key!r}")
    if not isinstance(env_args["env_kwargs"], dict):
        raise err("data.attrs['env_args']['env_kwargs'] must be a JSON object")
    return env_args


def _collection(data: h5py.Group, err: Err) -> dict[str, Any]:
    """``data.attrs["collection"]`` (optional JSON; ``{}`` when absent)."""
    if "collection" not in data.attrs:
        return {}
    try:
        collection: dict[str, Any] = json.loads(data.attrs["collection"])
    except (TypeError, ValueError) as exc:
        raise err(f"data.attrs['collection'] is not valid JSON: {exc}") from exc
    return collection


def _demo_names(data: h5py.Group, err: Err, allow_incomplete: bool) -> tuple[list[str], list[str]]:
    """(complete demos, incomplete demos), each sorted by index; every entry of ``data`` must be a demo group."""
    names, incomplete = [], []
    for key in data:
        if not DEMO_NAME_RE.match(key):
            raise err(f"data/{key}: unexpected entry (demo groups are named demo_<int>)")
        if not isinstance(data[key], h5py.Group):
            raise err(f"data/{key} is not a group")
        if "num_samples" not in data[key].attrs:
            if allow_incomplete:
                incomplete.append(key)
                continue
            raise err(
                f"data/{key} is incomplete (no num_samples: its write was interrupted); "
                "resume the collection (--resume) to drop it"
            )
        names.append(key)
    names.sort(key=demo_index)
    incomplete.sort(key=demo_index)
    return names, incomplete


def _check_demo(g: h5py.Group, where: str, err: Err, required_obs_keys: tuple[str, ...],
                obs_keys: tuple[str, ...] | None) -> tuple[int, tuple[str, ...]]:
    """(num_samples N, the demo's observation keys) of the demo group ``g`` at ``where`` (``data/demo_<k>``).

    Its step datasets have N rows; ``obs/`` and ``next_obs/`` hold the same keys as the first demo's
    (``obs_keys``, None for the first demo), each N rows.
    """
    n_attr = g.attrs["num_samples"]
    if not np.issubdtype(np.asarray(n_attr).dtype, np.integer) or int(n_attr) < 1:
        raise err(f"{where}.attrs['num_samples'] must be a positive integer, got {n_attr!r}")
    n = int(n_attr)
    if "model_file" not in g.attrs or not isinstance(g.attrs["model_file"], str) or not g.attrs["model_file"]:
        raise err(f"{where}.attrs['model_file'] (the MJCF XML) is missing or empty")
    for key, ndim in STEP_DATASET_DIMS:
        if key not in g or not isinstance(g[key], h5py.Dataset):
            raise err(f"{where}/{key} is missing")
        shape = g[key].shape
        if len(shape) != ndim or shape[0] != n:
            raise err(f"{where}/{key} has shape {shape}, expected {ndim} dims with {n} rows (num_samples)")
    for group in ("obs", "next_obs"):
        keys = _check_obs_group(g, group, f"{where}/{group}", n, err, required_obs_keys)
        if obs_keys is None:
            obs_keys = keys
        elif keys != obs_keys:
            raise err(f"{where}/{group} keys {list(keys)} differ from the first demo's {list(obs_keys)}")
    assert obs_keys is not None
    return n, obs_keys


def _check_obs_group(g: h5py.Group, group: str, where: str, n: int, err: Err,
                     required_obs_keys: tuple[str, ...]) -> tuple[str, ...]:
    """The sorted keys of ``g[group]`` (``obs`` or ``next_obs``): datasets of ``n`` rows holding every required key;
    the wrist image uint8 (N, H, W, 3)."""
    if group not in g or not isinstance(g[group], h5py.Group):
        raise err(f"{where} group is missing")
    keys = tuple(sorted(g[group]))
    missing = [k for k in required_obs_keys if k not in keys]
    if missing:
        raise err(f"{where} lacks {missing}")
    for key in keys:
        ds = g[group][key]
        if not isinstance(ds, h5py.Dataset) or ds.shape[:1] != (n,):
            raise err(f"{where}/{key} must be a dataset with {n} rows, got {getattr(ds, 'shape', ds)}")
    if IMAGE_KEY in keys:
        ds = g[group][IMAGE_KEY]
        if ds.dtype != np.uint8 or len(ds.shape) != 4 or ds.shape[3] != 3:
            raise err(f"{where}/{IMAGE_KEY} must be uint8 (N, H, W, 3), got {ds.dtype} {ds.shape}")
    return keys


def _check_total(data: h5py.Group, num_samples: dict[str, int], incomplete: list[str], err: Err) -> int:
    """Σ num_samples of the complete demos, which ``data.attrs["total"]`` must state (unless a demo is incomplete)."""
    total = int(sum(num_samples.values()))
    if "total" not in data.attrs:
        raise err("data.attrs['total'] is missing")
    if int(data.attrs["total"]) != total and not incomplete:
        raise err(f"data.attrs['total'] = {int(data.attrs['total'])} but the demos hold {total} samples")
    return total


def _check_masks(f: h5py.File, names: list[str], num_samples: dict[str, int], incomplete: list[str],
                 err: Err) -> tuple[tuple[str, ...], tuple[str, ...]]:
    """(train, valid): ``mask/train`` and ``mask/valid``, 1-D byte strings naming existing demos, which every
    complete demo is in exactly one of (an incomplete demo named there is dropped from the split)."""
    splits: dict[str, tuple[str, ...]] = {}
    if "mask" not in f or not isinstance(f["mask"], h5py.Group):
        raise err("no 'mask' group (mask/train and mask/valid)")
    for split in ("train", "valid"):
        if split not in f["mask"]:
            raise err(f"mask/{split} is missing")
        ds = f["mask"][split]
        if not isinstance(ds, h5py.Dataset) or ds.dtype.kind != "S" or len(ds.shape) != 1:
            raise err(f"mask/{split} must be a 1-D array of byte strings (dtype 'S')")
        members = tuple(x.decode() for x in ds[()])
        unknown = [m for m in members if m not in num_samples and m not in incomplete]
        if unknown:
            raise err(f"mask/{split} names demos that do not exist: {unknown}")
        splits[split] = tuple(m for m in members if m in num_samples)
    overlap = set(splits["train"]) & set(splits["valid"])
    if overlap:
        raise err(f"demos {sorted(overlap)} are in both mask/train and mask/valid")
    unassigned = set(names) - set(splits["train"]) - set(splits["valid"])
    if unassigned:
        raise err(f"demos {sorted(unassigned, key=demo_index)} are in neither mask/train nor mask/valid")
    return splits["train"], splits["valid"]


__all__ = ["FileInfo", "inspect_file"]
