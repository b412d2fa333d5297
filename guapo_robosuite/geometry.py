"""Small geometry and validation helpers shared by the environments, controllers and perception.

This module imports only NumPy, so that the pure-NumPy parts of the package (controllers, perception
maths) stay importable without robosuite.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike, NDArray

from guapo_robosuite.errors import ConfigError, GuapoError

FloatArray = NDArray[np.float64]


def yaw_matrix(yaw_rad: float) -> FloatArray:
    """Rotation about world z by ``yaw_rad``: R_world_frame, shape (3, 3)."""
    c, s = math.cos(yaw_rad), math.sin(yaw_rad)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def finite_vector(name: str, value: ArrayLike, error: type[GuapoError] = ConfigError, size: int = 3) -> FloatArray:
    """``value`` as a finite float64 array of shape (size,); otherwise ``error`` naming ``name`` and the value."""
    try:
        arr = np.array(value, dtype=np.float64)
    except (TypeError, ValueError, OverflowError) as exc:
        raise error(f"{name} must be a numeric array of shape ({size},), got {value!r}") from exc
    if arr.shape != (size,):
        raise error(f"{name} must have shape ({size},), got shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise error(f"{name} must be finite, got {arr.tolist()}")
    return arr
