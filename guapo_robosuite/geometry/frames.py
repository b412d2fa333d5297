"""Rotations between the world frame and the task's frames (the box, the regions): R_world_frame matrices.

Every frame of the task is the world frame rotated about world z (the table is level): its rotation is
``R_world_frame = yaw_matrix(yaw)``, and a point ``p_frame`` in it is ``p_world = R_world_frame p_frame + t``.
This module imports only NumPy.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]


def yaw_matrix(yaw_rad: float) -> FloatArray:
    """Rotation about world z by ``yaw_rad``: R_world_frame, shape (3, 3)."""
    c, s = math.cos(yaw_rad), math.sin(yaw_rad)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


__all__ = ["yaw_matrix"]
