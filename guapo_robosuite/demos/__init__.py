"""Off-line demonstration data for the β-VAE (paper §IV-C, §IV-D).

* the file format (robomimic's HDF5 layout): :mod:`~guapo_robosuite.demos.hdf5_layout` states it (names, constants,
  :class:`Demo`), :mod:`~guapo_robosuite.demos.hdf5_writer` writes it crash-safely (:class:`DemoWriter`),
  :mod:`~guapo_robosuite.demos.hdf5_reader` reads it (:class:`DemoFile`, :func:`restore_state`) after
  :mod:`~guapo_robosuite.demos.hdf5_inspect` has checked its layout.
* the scripted demos: :mod:`~guapo_robosuite.demos.scripted_policy` is the policy (:class:`CollectionConfig`, its
  settings; :class:`EpisodePlan`, one episode's draws; :class:`CollectionPolicy`), :mod:`guapo_robosuite.demos.collection`
  runs it and writes the file (:func:`collect`).

"""

from __future__ import annotations

from guapo_robosuite.demos.hdf5_layout import FORMAT_VERSION, IMAGE_KEY, JOINT_VEL_KEY, OBS_KEYS, Demo
from guapo_robosuite.demos.hdf5_reader import DemoFile, FileInfo, restore_state
from guapo_robosuite.demos.hdf5_writer import DemoWriter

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
