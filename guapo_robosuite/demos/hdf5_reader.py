"""The demonstration file format: robomimic's HDF5 layout, written crash-safely, read with checks.

This module is the one owner of the layout. Everything that writes or reads demo files goes through
:class:`DemoWriter` and :class:`DemoFile`.

Layout (robomimic, ``docs/datasets/overview.md``; N = num_samples of a demo, H = W = 64)::

    /data                           group
        attrs["total"]              int: Σ num_samples over the demos
        attrs["env_args"]           JSON: {"env_name": "PegInHole", "type": 1, "env_version": ...,
                                           "env_kwargs": {"robots": <the arm, e.g. "Panda">, <every PegInHoleConfig field>, ...}}
        attrs["guapo_format"]       "guapo-demos" (this module's tag; absent in foreign robomimic files)
        attrs["guapo_format_version"]  int, FORMAT_VERSION
        attrs["collection"]         JSON: how the demos were collected (seed, policy config); optional
        /demo_<k>                   group, k = 0, 1, ... (readers sort on int(name[5:]))
            attrs["num_samples"]    int N ≥ 1, written LAST: a demo without it is incomplete
            attrs["model_file"]     str: the MJCF XML, ``env.sim.model.get_xml()`` at the episode start
            attrs[...]              optional per-demo extras (episode_seed, success, box pose, plan, ...)
            actions                 (N, A) float64 in [-1, 1], the action taken at step t
            rewards                 (N,)   float64, the reward of step t
            dones                   (N,)   int64 0/1, the env's done flag after step t
            states                  (N, D) float64, ``sim.get_state().flatten()`` BEFORE action t
            /obs/<key>              (N, ...) the observation before action t
            /next_obs/<key>         (N, ...) the observation after action t
    /mask
        train                       (n_train,) dtype "S": names of the training demos
        valid                       (n_valid,) dtype "S": names of the held-out demos

Observation keys written by the collector (:data:`OBS_KEYS`): the wrist image
``robot0_eye_in_hand_image`` (N, 64, 64, 3) uint8 HWC (OpenCV orientation: top row first), and
float64 ``robot0_joint_pos`` (N, 7), ``robot0_joint_vel`` (N, 7), ``robot0_eef_pos`` (N, 3),
``peg_tip_pos`` (N, 3).

Split: demo k is held out (``mask/valid``) iff k % 10 == 1, so every file with two or more demos
has both splits and a resumed file gets the same split as an uninterrupted one.

Storage: every dataset is chunked and gzip-compressed (level 4; float arrays byte-shuffled); image
chunks hold 32 frames.

Crash safety: a demo is buffered in memory while its episode runs and written only when it ends.
The writer opens the file, writes the demo group, sets ``num_samples`` last, rewrites ``total`` and
the masks, and closes the file (which flushes it) — the file is closed between demos, so a kill at
any time outside that short write (tens of ms, against seconds of simulation per demo) leaves a
complete, valid file. SIGINT/SIGTERM arriving during a write are deferred until the write is done.
A demo left half-written by a SIGKILL inside the write window has no ``num_samples``: the reader
reports it, and ``DemoWriter(resume=True)`` deletes it and rewrites ``total`` and the masks.

Playback (robomimic's ``reset_to``): :func:`restore_state` rebuilds the sim from ``model_file``,
restores the box pose (a fixed body, hence not in the flattened state) and loads ``states[t]``.
robomimic's own ``EnvRobosuite.reset_to`` works too: the model XML holds the box pose (to the XML's
6 digits) and PegInHole keeps it on a reset from XML; the demo attributes give it at full precision.
"""

from __future__ import annotations

import contextlib
import json
import os
import re
import signal
import threading
from collections.abc import Iterator, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from types import FrameType
from typing import Any

import h5py
import numpy as np
from numpy.typing import NDArray

from guapo_robosuite.errors import ConfigError, DataFileError, OutputExistsError
from guapo_robosuite.io.atomic import create_temp_file
from guapo_robosuite.io.header import FileFormat, check_header
from guapo_robosuite.keys import EEF_POS_KEY, JOINT_POS_KEY, JOINT_VEL_KEY, PEG_TIP_KEY, WRIST_IMAGE_KEY

FORMAT_NAME = "guapo-demos"
FORMAT_VERSION = 1
#: The file's header (:mod:`guapo_robosuite.io.header`), kept as attributes of the ``data`` group under
#: :data:`HEADER_ATTRS`; robomimic files written elsewhere have neither attribute and are read as they are.
DEMOS = FileFormat(FORMAT_NAME, FORMAT_VERSION)
HEADER_ATTRS = ("guapo_format", "guapo_format_version")
#: robomimic's env type of robosuite environments (``EnvType.ROBOSUITE_TYPE``).
ROBOSUITE_ENV_TYPE = 1

#: The wrist image's observation key under the name the demo readers use.
IMAGE_KEY = WRIST_IMAGE_KEY
#: The observation keys the collector stores, in file order.
OBS_KEYS: tuple[str, ...] = (IMAGE_KEY, JOINT_POS_KEY, JOINT_VEL_KEY, EEF_POS_KEY, PEG_TIP_KEY)
#: Keys a demo must hold under obs/ and next_obs/ for this package's readers (VAE training).
REQUIRED_OBS_KEYS: tuple[str, ...] = (IMAGE_KEY, JOINT_POS_KEY, JOINT_VEL_KEY, EEF_POS_KEY)
DEMO_DATASETS: tuple[str, ...] = ("actions", "rewards", "dones", "states")
#: Demo k goes to mask/valid iff k % VALID_EVERY == VALID_REMAINDER.
VALID_EVERY = 10
VALID_REMAINDER = 1
GZIP_LEVEL = 4
IMAGE_CHUNK_FRAMES = 32
VECTOR_CHUNK_ROWS = 1024

_DEMO_RE = re.compile(r"^demo_(0|[1-9][0-9]*)$")


def demo_name(index: int) -> str:
    """``demo_<index>``."""
    return f"demo_{index}"


def demo_index(name: str) -> int:
    """The k of ``demo_<k>``; ValueError for other names."""
    m = _DEMO_RE.match(name)
    if m is None:
        raise ValueError(f"not a demo name: {name!r}")
    return int(m.group(1))


def is_valid_index(index: int) -> bool:
    """Whether demo ``index`` belongs to the held-out split (mask/valid)."""
    return index % VALID_EVERY == VALID_REMAINDER


def _json_default(obj: Any) -> Any:
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    if isinstance(obj, np.generic):
        return obj.item()
    if isinstance(obj, (tuple, set)):
        return list(obj)
    raise TypeError(f"{type(obj).__name__} is not JSON-serialisable")


def to_json(obj: Any) -> str:
    """JSON text of ``obj`` (NumPy arrays and scalars, tuples become lists)."""
    return json.dumps(obj, default=_json_default, sort_keys=True)


def json_roundtrip(obj: Any) -> Any:
    """``obj`` as it reads back from JSON (tuples → lists, NumPy → Python)."""
    return json.loads(to_json(obj))


# ------------------------------------------------------------------------------------------------
# in-memory demo
# ------------------------------------------------------------------------------------------------
@dataclass
class Demo:
    """One episode in memory, laid out as the file stores it (N steps).

    ``obs[key][t]`` is the observation before ``actions[t]``, ``next_obs[key][t]`` the one after it,
    ``states[t]`` the flattened sim state before ``actions[t]``.
    """

    obs: dict[str, NDArray[Any]]  # key → (N, ...)
    next_obs: dict[str, NDArray[Any]]  # key → (N, ...)
    actions: NDArray[np.float64]  # (N, A)
    rewards: NDArray[np.float64]  # (N,)
    dones: NDArray[np.int64]  # (N,)
    states: NDArray[np.float64]  # (N, D)
    model_file: str
    attrs: dict[str, Any] = field(default_factory=dict)
    """Extra JSON-able demo attributes (scalars, strings, numeric lists)."""

    @property
    def num_samples(self) -> int:
        return int(self.actions.shape[0])

    def check(self) -> None:
        """Raise :class:`ConfigError` if the arrays do not fit the layout (used before writing)."""
        n = self.num_samples
        if n < 1:
            raise ConfigError("a demo must hold at least one step")
        if self.actions.ndim != 2:
            raise ConfigError(f"actions must be (N, A), got shape {self.actions.shape}")
        for name, arr, ndim in (("rewards", self.rewards, 1), ("dones", self.dones, 1), ("states", self.states, 2)):
            if arr.ndim != ndim or arr.shape[0] != n:
                raise ConfigError(f"{name} must have {ndim} dims and {n} rows, got shape {arr.shape}")
        if set(self.obs) != set(self.next_obs):
            raise ConfigError(f"obs keys {sorted(self.obs)} differ from next_obs keys {sorted(self.next_obs)}")
        for group, data in (("obs", self.obs), ("next_obs", self.next_obs)):
            for key, arr in data.items():
                if arr.shape[0] != n:
                    raise ConfigError(f"{group}/{key} has {arr.shape[0]} rows, expected {n}")
            if IMAGE_KEY in data and (data[IMAGE_KEY].dtype != np.uint8 or data[IMAGE_KEY].ndim != 4):
                raise ConfigError(f"{group}/{IMAGE_KEY} must be uint8 (N, H, W, 3), got {data[IMAGE_KEY].dtype}")
        if not isinstance(self.model_file, str) or not self.model_file:
            raise ConfigError("model_file must be the non-empty MJCF XML string")


# ------------------------------------------------------------------------------------------------
# writing
# ------------------------------------------------------------------------------------------------
@contextlib.contextmanager
def _deferred_signals() -> Iterator[None]:
    """Hold SIGINT/SIGTERM until the block ends, then act on them (main thread only)."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    pending: list[int] = []

    def hold(signum: int, frame: FrameType | None) -> None:
        pending.append(signum)

    old: dict[int, Any] = {int(s): signal.signal(s, hold) for s in (signal.SIGINT, signal.SIGTERM)}
    try:
        yield
    finally:
        for signum, handler in old.items():
            signal.signal(signum, handler)
        if pending:
            handler = old[pending[0]]
            if callable(handler):
                handler(pending[0], None)
            elif handler == signal.SIG_DFL:
                if pending[0] == signal.SIGINT:
                    raise KeyboardInterrupt
                signal.raise_signal(pending[0])


def _create_dataset(group: h5py.Group, name: str, arr: NDArray[Any]) -> None:
    arr = np.ascontiguousarray(arr)
    if arr.ndim >= 3:
        chunks: tuple[int, ...] = (min(arr.shape[0], IMAGE_CHUNK_FRAMES), *arr.shape[1:])
    else:
        chunks = (min(arr.shape[0], VECTOR_CHUNK_ROWS), *arr.shape[1:])
    group.create_dataset(
        name,
        data=arr,
        chunks=chunks,
        compression="gzip",
        compression_opts=GZIP_LEVEL,
        shuffle=arr.dtype.itemsize > 1,
    )


def _write_masks(f: h5py.File) -> None:
    names = sorted((k for k in f["data"] if _DEMO_RE.match(k)), key=demo_index)
    valid = [n for n in names if is_valid_index(demo_index(n))]
    train = [n for n in names if not is_valid_index(demo_index(n))]
    mask = f.require_group("mask")
    width = max([len(n) for n in names] + [1])
    for split, members in (("train", train), ("valid", valid)):
        if split in mask:
            del mask[split]
        mask.create_dataset(split, data=np.array(members, dtype=f"S{width}"), dtype=f"S{width}")


def _write_total(f: h5py.File) -> int:
    data = f["data"]
    total = sum(int(data[k].attrs["num_samples"]) for k in data if _DEMO_RE.match(k))
    data.attrs["total"] = total
    return total


class DemoWriter:
    """Appends demos to a robomimic-layout file, one complete demo at a time (see module docstring).

    Args:
        path: the ``.hdf5`` file.
        env_args: ``{"env_name", "type", "env_version", "env_kwargs"}``, stored as ``data.attrs["env_args"]``.
        resume: append to an existing file; its ``env_args`` must equal ``env_args``. A missing file
            is created. Without ``resume`` an existing file raises :class:`OutputExistsError`.
        collection: JSON-able description of the collection, stored as ``data.attrs["collection"]``
            for a new file (on resume, the stored one is kept; read it with :attr:`collection`).
    """

    def __init__(
        self,
        path: str | os.PathLike[str],
        env_args: Mapping[str, Any],
        resume: bool = False,
        collection: Mapping[str, Any] | None = None,
    ) -> None:
        self.path = Path(path)
        self.env_args = json_roundtrip(dict(env_args))
        _check_env_args(self.path, self.env_args)
        self.dropped_incomplete: list[str] = []
        if self.path.exists():
            if not resume:
                raise OutputExistsError(
                    f"output {str(self.path)!r} exists; pass --resume to append to it, or choose another path"
                )
            self._open_for_resume()
        else:
            self._create(collection or {})
        info = DemoFile.inspect(self.path)
        self._next_index = 0 if not info.demo_names else demo_index(info.demo_names[-1]) + 1
        self._num_demos = len(info.demo_names)
        self._total = info.total
        self.collection: dict[str, Any] = info.collection

    # -- setup ---------------------------------------------------------------------------------
    def _create(self, collection: Mapping[str, Any]) -> None:
        self.path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = create_temp_file(self.path)  # mode 0o666 less the umask, as any new file (not mkstemp's 0o600)
        os.close(fd)
        try:
            with h5py.File(tmp, "w") as f:
                data = f.create_group("data")
                data.attrs["total"] = 0
                data.attrs["env_args"] = to_json(self.env_args)
                for key, value in DEMOS.header(HEADER_ATTRS).items():
                    data.attrs[key] = value
                data.attrs["collection"] = to_json(dict(collection))
                _write_masks(f)
            os.replace(tmp, self.path)
        except BaseException:
            tmp.unlink(missing_ok=True)
            raise

    def _open_for_resume(self) -> None:
        info = DemoFile.inspect(self.path, allow_incomplete=True)
        if info.env_args != self.env_args:
            raise ConfigError(
                f"cannot resume {str(self.path)!r}: its env_args differ from this run's "
                f"({_dict_diff(info.env_args, self.env_args)}); collect into a new file instead"
            )
        if info.incomplete:
            with _deferred_signals(), _open_h5(self.path, "a") as f:
                for name in info.incomplete:
                    del f["data"][name]
                _write_total(f)
                _write_masks(f)
            self.dropped_incomplete = list(info.incomplete)

    # -- state ---------------------------------------------------------------------------------
    @property
    def num_demos(self) -> int:
        """Complete demos in the file."""
        return self._num_demos

    @property
    def next_index(self) -> int:
        """k of the next ``demo_<k>``."""
        return self._next_index

    @property
    def total(self) -> int:
        """Σ num_samples."""
        return self._total

    # -- writing -------------------------------------------------------------------------------
    def append(self, demo: Demo) -> str:
        """Write ``demo`` as the next ``demo_<k>``, update ``total`` and the masks, close the file.

        Returns the demo's name. Signals are deferred until the file is closed.
        """
        demo.check()
        name = demo_name(self._next_index)
        with _deferred_signals():
            with _open_h5(self.path, "a") as f:
                g = f["data"].create_group(name)
                for key in DEMO_DATASETS:
                    _create_dataset(g, key, getattr(demo, key))
                for group_name, values in (("obs", demo.obs), ("next_obs", demo.next_obs)):
                    sub = g.create_group(group_name)
                    for key, arr in values.items():
                        _create_dataset(sub, key, arr)
                g.attrs["model_file"] = demo.model_file
                for key, value in demo.attrs.items():
                    g.attrs[key] = _attr_value(key, value)
                g.attrs["num_samples"] = demo.num_samples  # last: marks the demo complete
                self._total = _write_total(f)
                _write_masks(f)
                f.flush()
        self._next_index += 1
        self._num_demos += 1
        return name


def _attr_value(key: str, value: Any) -> Any:
    if isinstance(value, (bool, np.bool_)):
        return bool(value)
    if isinstance(value, (int, float, str, np.integer, np.floating)):
        return value
    if isinstance(value, (list, tuple, np.ndarray)):
        arr = np.asarray(value)
        if arr.dtype.kind in "biuf":
            return arr
    if isinstance(value, Mapping):
        return to_json(value)
    raise ConfigError(f"demo attribute {key!r} must be a number, string, numeric array or mapping, got {value!r}")


def _dict_diff(a: Mapping[str, Any], b: Mapping[str, Any], prefix: str = "") -> str:
    diffs = []
    for key in sorted(set(a) | set(b)):
        va, vb = a.get(key, "<missing>"), b.get(key, "<missing>")
        if isinstance(va, Mapping) and isinstance(vb, Mapping):
            sub = _dict_diff(va, vb, f"{prefix}{key}.")
            if sub:
                diffs.append(sub)
        elif va != vb:
            diffs.append(f"{prefix}{key}: file {va!r} vs run {vb!r}")
    return "; ".join(diffs)


def _check_env_args(path: Path, env_args: Mapping[str, Any]) -> None:
    if not isinstance(env_args.get("env_name"), str):
        raise ConfigError("env_args['env_name'] must be a string")
    if env_args.get("type") != ROBOSUITE_ENV_TYPE:
        raise ConfigError(f"env_args['type'] must be {ROBOSUITE_ENV_TYPE} (robosuite)")
    if not isinstance(env_args.get("env_kwargs"), Mapping):
        raise ConfigError("env_args['env_kwargs'] must be a mapping")


# ------------------------------------------------------------------------------------------------
# reading
# ------------------------------------------------------------------------------------------------
@contextlib.contextmanager
def _open_h5(path: Path, mode: str) -> Iterator[h5py.File]:
    if not path.exists():
        raise DataFileError(f"{str(path)!r}: no such file")
    if path.is_dir():
        raise DataFileError(f"{str(path)!r} is a directory, not an HDF5 file")
    try:
        f = h5py.File(path, mode)
    except OSError as exc:
        raise DataFileError(
            f"{str(path)!r} is not a readable HDF5 file (empty, truncated, corrupt, or locked by another "
            f"process): {exc}"
        ) from exc
    try:
        yield f
    finally:
        f.close()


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


class DemoFile:
    """Read access to a demo file whose layout was checked on opening.

    Use as a context manager (``with DemoFile(path) as df: ...``); every problem raises
    :class:`DataFileError` naming the file and what is wrong. Opening checks groups, attributes,
    shapes and dtypes (cheap, no bulk data is read); reading a demo also decompresses its data and
    reports corrupt chunks.
    """

    def __init__(self, path: str | os.PathLike[str], required_obs_keys: tuple[str, ...] = REQUIRED_OBS_KEYS) -> None:
        self.path = Path(path)
        self.info = DemoFile.inspect(self.path, required_obs_keys=required_obs_keys)
        self._ctx = _open_h5(self.path, "r")
        self._f: h5py.File | None = self._ctx.__enter__()

    def close(self) -> None:
        if self._f is not None:
            self._f = None
            self._ctx.__exit__(None, None, None)

    def __enter__(self) -> DemoFile:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    @property
    def demo_names(self) -> tuple[str, ...]:
        return self.info.demo_names

    def _err(self, what: str) -> DataFileError:
        return DataFileError(f"{str(self.path)!r}: {what}")

    def read(self, demo: str, key: str, rows: slice | None = None) -> NDArray[Any]:
        """One dataset of a demo (``"actions"``, ``"obs/robot0_joint_vel"``, ...), optionally a row slice."""
        if self._f is None:
            raise self._err("file is closed")
        if demo not in self.info.num_samples:
            raise self._err(f"no complete demo {demo!r}; demos are {list(self.info.demo_names)}")
        path = f"data/{demo}/{key}"
        if path not in self._f:
            raise self._err(f"{path} is missing")
        try:
            ds = self._f[path]
            return np.asarray(ds[rows] if rows is not None else ds[()])
        except (OSError, ValueError, KeyError) as exc:
            raise self._err(f"{path} cannot be read (corrupt data): {exc}") from exc

    def load_demo(self, demo: str) -> Demo:
        """A whole demo in memory."""
        assert self._f is not None
        g = self._f[f"data/{demo}"]
        obs_keys = self.info.obs_keys
        attrs = {k: v for k, v in g.attrs.items() if k not in ("num_samples", "model_file")}
        return Demo(
            obs={k: self.read(demo, f"obs/{k}") for k in obs_keys},
            next_obs={k: self.read(demo, f"next_obs/{k}") for k in obs_keys},
            actions=self.read(demo, "actions"),
            rewards=self.read(demo, "rewards"),
            dones=self.read(demo, "dones"),
            states=self.read(demo, "states"),
            model_file=str(g.attrs["model_file"]),
            attrs=attrs,
        )

    def demo_attrs(self, demo: str) -> dict[str, Any]:
        """The attributes of ``data/<demo>``."""
        assert self._f is not None
        return dict(self._f[f"data/{demo}"].attrs.items())

    def verify_data(self) -> None:
        """Decompress every dataset of every demo (finds corrupt chunks that opening cannot see)."""
        assert self._f is not None
        for demo in self.info.demo_names:
            for key in (*DEMO_DATASETS, *(f"obs/{k}" for k in self.info.obs_keys), *(f"next_obs/{k}" for k in self.info.obs_keys)):
                self.read(demo, key)

    # -- layout check --------------------------------------------------------------------------
    @staticmethod
    def inspect(
        path: str | os.PathLike[str],
        allow_incomplete: bool = False,
        required_obs_keys: tuple[str, ...] = REQUIRED_OBS_KEYS,
    ) -> FileInfo:
        """Check the layout of ``path`` (see module docstring) and summarise it.

        Raises :class:`DataFileError` naming the file and the first problem found. With
        ``allow_incomplete`` a demo lacking ``num_samples`` (an interrupted write) is listed in
        ``FileInfo.incomplete`` instead of raising, and masks are not checked against it.
        """
        p = Path(path)

        def err(what: str) -> DataFileError:
            return DataFileError(f"{str(p)!r}: {what}")

        with _open_h5(p, "r") as f:
            try:
                return _inspect(p, f, err, allow_incomplete, required_obs_keys)
            except DataFileError:
                raise
            except (OSError, KeyError, ValueError, TypeError, RuntimeError) as exc:
                raise err(f"corrupt file structure ({type(exc).__name__}: {exc})") from exc


def _inspect(
    p: Path,
    f: h5py.File,
    err: Any,
    allow_incomplete: bool,
    required_obs_keys: tuple[str, ...],
) -> FileInfo:
    if "data" not in f or not isinstance(f["data"], h5py.Group):
        raise err("no 'data' group: not a robomimic-style demo file")
    data = f["data"]
    version = check_header(data.attrs, DEMOS, p, keys=HEADER_ATTRS) if any(k in data.attrs for k in HEADER_ATTRS) else None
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
    collection: dict[str, Any] = {}
    if "collection" in data.attrs:
        try:
            collection = json.loads(data.attrs["collection"])
        except (TypeError, ValueError) as exc:
            raise err(f"data.attrs['collection'] is not valid JSON: {exc}") from exc

    names, incomplete = [], []
    for key in data:
        if not _DEMO_RE.match(key):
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

    num_samples: dict[str, int] = {}
    obs_keys: tuple[str, ...] | None = None
    for name in names:
        g = data[name]
        n_attr = g.attrs["num_samples"]
        if not np.issubdtype(np.asarray(n_attr).dtype, np.integer) or int(n_attr) < 1:
            raise err(f"data/{name}.attrs['num_samples'] must be a positive integer, got {n_attr!r}")
        n = int(n_attr)
        if "model_file" not in g.attrs or not isinstance(g.attrs["model_file"], str) or not g.attrs["model_file"]:
            raise err(f"data/{name}.attrs['model_file'] (the MJCF XML) is missing or empty")
        for key, ndim in (("actions", 2), ("rewards", 1), ("dones", 1), ("states", 2)):
            if key not in g or not isinstance(g[key], h5py.Dataset):
                raise err(f"data/{name}/{key} is missing")
            shape = g[key].shape
            if len(shape) != ndim or shape[0] != n:
                raise err(f"data/{name}/{key} has shape {shape}, expected {ndim} dims with {n} rows (num_samples)")
        for group in ("obs", "next_obs"):
            if group not in g or not isinstance(g[group], h5py.Group):
                raise err(f"data/{name}/{group} group is missing")
            keys = tuple(sorted(g[group]))
            missing = [k for k in required_obs_keys if k not in keys]
            if missing:
                raise err(f"data/{name}/{group} lacks {missing}")
            for key in keys:
                ds = g[group][key]
                if not isinstance(ds, h5py.Dataset) or ds.shape[:1] != (n,):
                    raise err(f"data/{name}/{group}/{key} must be a dataset with {n} rows, got {getattr(ds, 'shape', ds)}")
            if IMAGE_KEY in keys:
                ds = g[group][IMAGE_KEY]
                if ds.dtype != np.uint8 or len(ds.shape) != 4 or ds.shape[3] != 3:
                    raise err(f"data/{name}/{group}/{IMAGE_KEY} must be uint8 (N, H, W, 3), got {ds.dtype} {ds.shape}")
            if obs_keys is None:
                obs_keys = keys
            elif keys != obs_keys:
                raise err(f"data/{name}/{group} keys {list(keys)} differ from the first demo's {list(obs_keys)}")
        num_samples[name] = n

    total = int(sum(num_samples.values()))
    if "total" not in data.attrs:
        raise err("data.attrs['total'] is missing")
    if int(data.attrs["total"]) != total and not incomplete:
        raise err(f"data.attrs['total'] = {int(data.attrs['total'])} but the demos hold {total} samples")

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

    return FileInfo(
        path=p,
        demo_names=tuple(names),
        num_samples=num_samples,
        total=total,
        env_args=env_args,
        collection=collection,
        train=splits["train"],
        valid=splits["valid"],
        obs_keys=obs_keys or (),
        incomplete=tuple(incomplete),
        format_version=version,
    )


# ------------------------------------------------------------------------------------------------
# playback
# ------------------------------------------------------------------------------------------------
def restore_state(env: Any, state: NDArray[np.float64], model_file: str | None = None, demo_attrs: Mapping[str, Any] | None = None) -> dict[str, Any]:
    """robomimic-style ``reset_to``: optionally rebuild the sim from ``model_file``, then load ``state``.

    ``env`` is a PegInHole env. The box is a fixed body, so its pose is not in the flattened state:
    a reset from ``model_file`` puts it where the XML has it (6 digits), and
    ``demo_attrs["box_pos_world"]`` / ``["box_yaw_rad"]``, when given, set it at full precision.
    Returns the observation at ``state`` (forced sensor update).
    """
    if model_file is not None:
        env.reset_from_xml_string(model_file)
    if demo_attrs is not None and "box_pos_world" in demo_attrs:
        env.set_box_pose(np.asarray(demo_attrs["box_pos_world"], dtype=np.float64), float(demo_attrs["box_yaw_rad"]))
    env.sim.set_state_from_flattened(np.asarray(state, dtype=np.float64))
    env.sim.forward()
    obs: dict[str, Any] = env._get_observations(force_update=True)
    return obs
