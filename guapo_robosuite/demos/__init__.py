"""Off-line demonstration data for the β-VAE (paper §IV-C, §IV-D).

* :mod:`guapo_robosuite.demos.hdf5_format` owns the file format (robomimic's HDF5 layout): the
  crash-safe :class:`DemoWriter` and the checking reader :class:`DemoFile`.
* :mod:`guapo_robosuite.demos.collection` holds the scripted collection policy and :func:`collect`.

"""

from __future__ import annotations

from guapo_robosuite.demos.hdf5_format import (
    FORMAT_VERSION,
    IMAGE_KEY,
    JOINT_VEL_KEY,
    OBS_KEYS,
    Demo,
    DemoFile,
    DemoWriter,
    FileInfo,
    restore_state,
)

__all__ = [
    "FORMAT_VERSION",
    "IMAGE_KEY",
    "JOINT_VEL_KEY",
    "OBS_KEYS",
    "Demo",
    "DemoFile",
    "DemoWriter",
    "FileInfo",
    "restore_state",
]
