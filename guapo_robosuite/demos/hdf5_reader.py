"""Reading demo files (:class:`DemoFile`): the layout checked on opening (:mod:`.hdf5_inspect`), then demos and
datasets with their corrupt chunks reported; and robomimic-style playback of a state (:func:`restore_state`).
"""

from __future__ import annotations

import os
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import h5py
import numpy as np
from numpy.typing import NDArray

from guapo_robosuite.compat import fresh_observations
from guapo_robosuite.demos.hdf5_hashes import check_array
from guapo_robosuite.demos.hdf5_inspect import FileInfo, inspect_file
from guapo_robosuite.demos.hdf5_layout import DEMO_DATASETS, REQUIRED_OBS_KEYS, Demo, open_h5
from guapo_robosuite.errors import DataFileError
from guapo_robosuite.io.content_hash import HASH_KEY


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
        self._ctx = open_h5(self.path, "r")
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
            recorded = ds.attrs.get(HASH_KEY)
            if recorded is None:
                return np.asarray(ds[rows] if rows is not None else ds[()])
            arr = np.asarray(ds[()])  # a hashed dataset is checked whole
        except (OSError, ValueError, KeyError, RuntimeError, TypeError) as exc:
            raise self._err(f"{path} cannot be read (corrupt data): {type(exc).__name__}: {exc}") from exc
        check_array(arr, recorded, path, self._err)
        return arr[rows] if rows is not None else arr

    def load_demo(self, demo: str) -> Demo:
        """A whole demo in memory."""
        attrs = self.demo_attrs(demo)
        model_file = attrs.pop("model_file")
        attrs = {k: v for k, v in attrs.items() if k not in ("num_samples", HASH_KEY)}
        obs_keys = self.info.obs_keys
        return Demo(
            obs={k: self.read(demo, f"obs/{k}") for k in obs_keys},
            next_obs={k: self.read(demo, f"next_obs/{k}") for k in obs_keys},
            actions=self.read(demo, "actions"),
            rewards=self.read(demo, "rewards"),
            dones=self.read(demo, "dones"),
            states=self.read(demo, "states"),
            model_file=str(model_file),
            attrs=attrs,
        )

    def demo_attrs(self, demo: str) -> dict[str, Any]:
        """The attributes of ``data/<demo>`` (checked against the demo's hash when the file was opened)."""
        if self._f is None:
            raise self._err("file is closed")
        if demo not in self.info.num_samples:
            raise self._err(f"no complete demo {demo!r}; demos are {list(self.info.demo_names)}")
        try:
            return dict(self._f[f"data/{demo}"].attrs.items())
        except (OSError, ValueError, KeyError, RuntimeError, TypeError) as exc:
            raise self._err(f"data/{demo} attributes cannot be read: {type(exc).__name__}: {exc}") from exc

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

        with open_h5(p, "r") as f:
            try:
                return inspect_file(p, f, err, allow_incomplete, required_obs_keys)
            except DataFileError:
                raise
            except (OSError, KeyError, ValueError, TypeError, RuntimeError) as exc:
                raise err(f"corrupt file structure ({type(exc).__name__}: {exc})") from exc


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
    obs: dict[str, Any] = fresh_observations(env)
    return obs


__all__ = ["DemoFile", "FileInfo", "restore_state"]
