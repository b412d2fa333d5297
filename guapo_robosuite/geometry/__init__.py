"""Geometry every layer shares: frames, the task's regions and the validators of numbers and vectors.

* :mod:`~guapo_robosuite.geometry.frames`: rotations of the task's frames about world z (``yaw_matrix``).
* :mod:`~guapo_robosuite.geometry.regions`: :class:`BoxRegion`, the oriented boxes the paper's regions are (§II:
  the goal set S_g, the user's uncertain region S_u; §III-A: perception's estimate Ŝ_u and the wide prior region).
* :mod:`~guapo_robosuite.geometry.workspace`: :data:`WORKSPACE`, the box, its placement ranges, the table, S_u and
  the workspace camera, declared once (a :class:`~guapo_robosuite.config.Config`).
* :mod:`~guapo_robosuite.geometry.validation`: finite numbers, vectors and integers, or an error naming the value.

It imports NumPy, :mod:`guapo_robosuite.errors` and :mod:`guapo_robosuite.config`.
"""

from guapo_robosuite.geometry.frames import yaw_matrix
from guapo_robosuite.geometry.regions import BoxRegion
from guapo_robosuite.geometry.validation import (
    check_int,
    check_real,
    describe,
    finite_scalar,
    finite_vector,
    is_finite_real,
    is_finite_reals,
)

__all__ = [
    "BoxRegion",
    "check_int",
    "check_real",
    "describe",
    "finite_scalar",
    "finite_vector",
    "is_finite_real",
    "is_finite_reals",
    "yaw_matrix",
]
