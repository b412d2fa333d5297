"""The demonstration file format: robomimic's HDF5 layout, its names and constants, and a demo in memory.

This module states the layout once; :mod:`~guapo_robosuite.demos.hdf5_writer` (:class:`DemoWriter`, crash-safe) and
:mod:`~guapo_robosuite.demos.hdf5_reader` (:class:`DemoFile`, checked by :mod:`~guapo_robosuite.demos.hdf5_inspect`)
are the only code that writes or reads demo files.

Layout (robomimic, ``docs/datasets/overview.md``; N = num_samples of a demo, H = W = 64)::

    /data                           group
        attrs["total"]              int: Σ num_samples over the demos
        attrs["env_args"]           JSON: {"env_name": "PegInHole", "type": 1, "env_version": ...,
                                           "env_kwargs": {"robots": <the arm, e.g. "Panda">, <every PegInHoleConfig field>, ...}}
        attrs["guapo_format"]       "guapo-demos" (this module's tag; absent in foreign robomimic files)
        attrs["guapo_format_version"]  int, FORMAT_VERSION
        attrs["collection"]         JSON: how the demos were collected (seed, policy config); optional
        attrs["content_sha256"]     the hash of env_args, collection and the header (version 2, .hdf5_hashes)
        /demo_<k>                   group, k = 0, 1, ... (readers sort on int(name[5:]))
            attrs["num_samples"]    int N ≥ 1, written LAST: a demo without it is incomplete
            attrs["content_sha256"] the hash of its other attributes and its datasets' hashes (version 2; each
                                    dataset carries attrs["content_sha256"] of its array)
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
The writer opens the file through an undo journal (:mod:`guapo_robosuite.io.journal`: the old bytes of every
block it overwrites are saved and fsynced first), writes the demo group, sets ``num_samples`` last, rewrites
``total`` and the masks, closes the file, fsyncs it and deletes the journal. A write that fails (a full disk, a
read-only or lost file system) is rolled back at once; one killed inside that short write (tens of ms, against
seconds of simulation per demo) is rolled back by the next reader or writer. Either way the file is exactly as it
was after its last finished demo. SIGINT/SIGTERM arriving during a write are deferred until the write is done.
One process writes a file at a time (:class:`~guapo_robosuite.io.lock.OutputLock` on ``.<name>.lock``). A file
written before the journal may hold a demo without ``num_samples``: the reader reports it, and
``DemoWriter(resume=True)`` deletes it and rewrites ``total`` and the masks.

Playback (robomimic's ``reset_to``): :func:`restore_state` rebuilds the sim from ``model_file``,
restores the box pose (a fixed body, hence not in the flattened state) and loads ``states[t]``.
robomimic's own ``EnvRobosuite.reset_to`` works too: the model XML holds the box pose (to the XML's
6 digits) and PegInHole keeps it on a reset from XML; the demo attributes give it at full precision.
"""

from __future__ import annotations

import contextlib
import json
import re
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import h5py
import numpy as np
from numpy.typing import NDArray

from guapo_robosuite.demos.hdf5_probe import probe_file
from guapo_robosuite.errors import ConfigError, DataFileError
from guapo_robosuite.io.header import FileFormat
from guapo_robosuite.io.journal import recover
from guapo_robosuite.keys import EEF_POS_KEY, JOINT_POS_KEY, JOINT_VEL_KEY, PEG_TIP_KEY, WRIST_IMAGE_KEY

FORMAT_NAME = "guapo-demos"
#: 2: every dataset, demo and the data group carry content hashes (:mod:`.hdf5_hashes`); 1 (read with a warning):
#: without them.
FORMAT_VERSION = 2
#: The file's header (:mod:`guapo_robosuite.io.header`), kept as attributes of the ``data`` group under
#: :data:`HEADER_ATTRS`; robomimic files written elsewhere have neither attribute and are read as they are.
DEMOS = FileFormat(FORMAT_NAME, FORMAT_VERSION, oldest_readable=1)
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

DEMO_NAME_RE = re.compile(r"^demo_(0|[1-9][0-9]*)$")
"""The name of a demo group, ``demo_<k>`` (k without leading zeros)."""


def demo_name(index: int) -> str:
    """``demo_<index>``."""
    return f"demo_{index}"


def demo_index(name: str) -> int:
    """The k of ``demo_<k>``; ValueError for other names."""
    m = DEMO_NAME_RE.match(name)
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




@contextlib.contextmanager
def open_h5(path: Path, mode: str) -> Iterator[h5py.File]:
    """``path`` opened with h5py in ``mode``, or :class:`DataFileError` naming the file and why it cannot be.

    A change that a killed writer left half done (its undo journal, :mod:`guapo_robosuite.io.journal`) is rolled
    back first, so a reader sees the file as it was after its last finished demo; then the file's metadata is
    walked in a child process (:func:`~guapo_robosuite.demos.hdf5_probe.probe_file`), so that a file that would
    crash or hang libhdf5 is refused instead."""
    if not path.exists():
        raise DataFileError(f"{str(path)!r}: no such file")
    if path.is_dir():
        raise DataFileError(f"{str(path)!r} is a directory, not an HDF5 file")
    try:
        recover(path, "demo file")  # a killed writer's half-written demo is rolled back first
    except OSError as exc:
        raise DataFileError(f"{str(path)!r}: a killed write left an undo journal that cannot be applied: {exc}") from exc
    try:
        probe_file(path)  # damaged metadata that crashes or hangs libhdf5 is found in a child process first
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



__all__ = [
    "DEMOS", "DEMO_DATASETS", "FORMAT_NAME", "FORMAT_VERSION", "HEADER_ATTRS", "IMAGE_KEY", "JOINT_VEL_KEY", "OBS_KEYS",
    "REQUIRED_OBS_KEYS", "ROBOSUITE_ENV_TYPE", "Demo", "demo_index", "demo_name", "is_valid_index", "json_roundtrip",
    "open_h5", "to_json",
]
