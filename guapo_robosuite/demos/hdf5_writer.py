"""Writing demo files crash-safely (:class:`DemoWriter`): one complete demo at a time, through an undo journal
(:mod:`guapo_robosuite.io.journal`), so that a write that fails (a full disk, a read-only or lost file system) or is
killed leaves the file exactly as it was before that demo; signals are deferred during a write, and one writer at a
time holds the file's lock (:mod:`guapo_robosuite.io.lock`). The layout and its crash-safety rules:
:mod:`.hdf5_layout`.
"""

from __future__ import annotations

import contextlib
import os
import shutil
import signal
import threading
from collections.abc import Iterator, Mapping
from pathlib import Path
from types import FrameType
from typing import Any

import h5py
import numpy as np
from numpy.typing import NDArray

from guapo_robosuite.demos.hdf5_hashes import array_hash, data_digest, seal_demo
from guapo_robosuite.demos.hdf5_layout import (
    DEMO_DATASETS,
    DEMO_NAME_RE,
    DEMOS,
    GZIP_LEVEL,
    HEADER_ATTRS,
    IMAGE_CHUNK_FRAMES,
    ROBOSUITE_ENV_TYPE,
    VECTOR_CHUNK_ROWS,
    Demo,
    demo_index,
    demo_name,
    is_valid_index,
    json_roundtrip,
    to_json,
)
from guapo_robosuite.demos.hdf5_reader import DemoFile
from guapo_robosuite.errors import ConfigError, GuapoError, OutputExistsError, OutputLockedError, OutputWriteError
from guapo_robosuite.io.atomic import create_temp_file, write_error
from guapo_robosuite.io.content_hash import HASH_KEY
from guapo_robosuite.io.journal import UndoJournal, roll_back
from guapo_robosuite.io.lock import OutputLock

#: The preflight of an append refuses it before writing when the free space is below the demo's uncompressed
#: size divided by this (what gzip leaves of the images at the least); the journal covers a wrong guess.
PREFLIGHT_COMPRESSION = 4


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
    ds = group.create_dataset(
        name,
        data=arr,
        chunks=chunks,
        compression="gzip",
        compression_opts=GZIP_LEVEL,
        shuffle=arr.dtype.itemsize > 1,
    )
    ds.attrs[HASH_KEY] = array_hash(arr)


def _write_masks(f: h5py.File) -> None:
    names = sorted((k for k in f["data"] if DEMO_NAME_RE.match(k)), key=demo_index)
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
    total = sum(int(data[k].attrs["num_samples"]) for k in data if DEMO_NAME_RE.match(k))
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
        self._num_demos = 0
        if self.path.exists() and not resume:
            raise OutputExistsError(
                f"output {str(self.path)!r} exists; pass --resume to append to it, or choose another path"
            )
        self._lock = OutputLock(self.path, "demo file").acquire()  # held until close()
        try:
            if self.path.exists():
                roll_back(self.path)  # a killed writer's half-written demo (its undo journal)
                self._open_for_resume()
            else:
                self._create(collection or {})
            info = DemoFile.inspect(self.path)
        except BaseException:
            self._lock.release()
            raise
        self._next_index = 0 if not info.demo_names else demo_index(info.demo_names[-1]) + 1
        self._num_demos = len(info.demo_names)
        self._total = info.total
        self.collection: dict[str, Any] = info.collection

    def close(self) -> None:
        """Release the file's lock (another writer may open it then); idempotent."""
        self._lock.release()

    def __enter__(self) -> DemoWriter:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    # -- setup ---------------------------------------------------------------------------------
    def _create(self, collection: Mapping[str, Any]) -> None:
        tmp = None
        try:
            self.path.parent.mkdir(parents=True, exist_ok=True)
            fd, tmp = create_temp_file(self.path)  # mode 0o666 less the umask, as any new file (not mkstemp's 0o600)
            os.close(fd)
            with h5py.File(tmp, "w") as f:
                data = f.create_group("data")
                data.attrs["total"] = 0
                data.attrs["env_args"] = to_json(self.env_args)
                for key, value in DEMOS.header(HEADER_ATTRS).items():
                    data.attrs[key] = value
                data.attrs["collection"] = to_json(dict(collection))
                data.attrs[HASH_KEY] = data_digest(dict(data.attrs.items()))
                _write_masks(f)
            os.replace(tmp, self.path)
        except BaseException as exc:
            if tmp is not None:
                tmp.unlink(missing_ok=True)
            if isinstance(exc, OSError):
                raise write_error(self.path, exc, "nothing was written") from exc
            raise

    def _open_for_resume(self) -> None:
        info = DemoFile.inspect(self.path, allow_incomplete=True)
        if comparable_env_args(info.env_args) != comparable_env_args(self.env_args):
            raise ConfigError(
                f"cannot resume {str(self.path)!r}: its env_args differ from this run's "
                f"({_dict_diff(info.env_args, self.env_args)}); collect into a new file instead"
            )
        if info.incomplete:  # (a file written before the journal: a demo without num_samples)
            self._num_demos = len(info.demo_names)
            with _deferred_signals(), self._journalled() as f:
                for name in info.incomplete:
                    del f["data"][name]
                _write_total(f)
                _write_masks(f)
            self.dropped_incomplete = list(info.incomplete)

    @contextlib.contextmanager
    def _journalled(self) -> Iterator[h5py.File]:
        """The file open for an in-place change through an undo journal: committed when the block ends; rolled back
        when it fails, an OS error raised as :class:`OutputWriteError` naming the file, the cause and what it keeps."""
        try:
            journal = UndoJournal(self.path)
        except OSError as exc:
            raise write_error(self.path, exc, self._kept()) from exc
        try:
            f = h5py.File(journal, "r+")
            try:
                yield f
            finally:
                f.close()
            journal.commit()
        except BaseException as exc:
            journal.rollback()
            cause = journal.failure or (exc if isinstance(exc, OSError) else None)
            if cause is not None:
                raise write_error(self.path, cause, self._kept()) from exc
            raise

    def _kept(self) -> str:
        return (f"the file is as it was, with its {self._num_demos} finished demos "
                f"(free space, then rerun with --resume to continue)")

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

        Returns the demo's name. Signals are deferred until the file is closed. A failed write (an
        :class:`OutputWriteError`) leaves the file as it was before this demo.
        """
        demo.check()
        if not self._lock.held:
            raise OutputLockedError(f"this DemoWriter of {str(self.path)!r} was closed; open a new one to append")
        name = demo_name(self._next_index)
        self._preflight(demo)
        with _deferred_signals(), self._journalled() as f:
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
            seal_demo(g, demo.num_samples)  # its hash, then num_samples last: marks the demo complete
            total = _write_total(f)
            _write_masks(f)
        self._total = total
        self._next_index += 1
        self._num_demos += 1
        return name


    def _preflight(self, demo: Demo) -> None:
        """Refuse the append before writing when the free space is surely too small (:data:`PREFLIGHT_COMPRESSION`)."""
        arrays = [getattr(demo, k) for k in DEMO_DATASETS] + [*demo.obs.values(), *demo.next_obs.values()]
        need = sum(np.asarray(a).nbytes for a in arrays) // PREFLIGHT_COMPRESSION
        try:
            free = shutil.disk_usage(self.path.parent).free
        except OSError:
            return
        if free < need:
            raise OutputWriteError(
                f"cannot write {str(self.path)!r}: {free / 2**20:.1f} MiB free, the next demo needs about "
                f"{need / 2**20:.1f} MiB; {self._kept()}")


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


def comparable_env_args(env_args: Mapping[str, Any]) -> dict[str, Any]:
    """``env_args`` as a resume compares them: the PegInHole config fields of ``env_kwargs`` put on top of the file's
    ``task`` tier (a field added since the file was written takes that tier's value, which is the behaviour the file
    was collected with; a file naming no tier, or ``custom``, is
    :data:`~guapo_robosuite.environments.tasks.UNRECORDED_TASK`'s), and without the derived ``task`` name."""
    from guapo_robosuite.environments.config import PegInHoleConfig
    from guapo_robosuite.environments.tasks import TASKS, UNRECORDED_TASK

    out = {k: v for k, v in env_args.items() if k != "task"}
    kwargs = dict(out.get("env_kwargs") or {})
    fields = {k: kwargs.pop(k) for k in list(kwargs) if k in PegInHoleConfig.__dataclass_fields__}
    tier = TASKS.get(str(env_args.get("task")), TASKS[UNRECORDED_TASK])
    try:
        out["env_kwargs"] = {**kwargs, **PegInHoleConfig.from_dict({**tier.config().to_dict(), **fields}).to_dict()}
    except GuapoError:  # a file whose fields no longer load: compared as written, so the difference is named
        pass
    return out


def _check_env_args(path: Path, env_args: Mapping[str, Any]) -> None:
    if not isinstance(env_args.get("env_name"), str):
        raise ConfigError("env_args['env_name'] must be a string")
    if env_args.get("type") != ROBOSUITE_ENV_TYPE:
        raise ConfigError(f"env_args['type'] must be {ROBOSUITE_ENV_TYPE} (robosuite)")
    if not isinstance(env_args.get("env_kwargs"), Mapping):
        raise ConfigError("env_args['env_kwargs'] must be a mapping")


__all__ = ["DemoWriter"]
