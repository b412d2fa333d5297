"""The coarse object model DOPE needs: a cuboid and the point where the operation happens (paper §IV-A).

"The model of the object that DOPE needs to detect is not very detailed, consisting of the approximate shape
without texture": a cuboid of size ``size_m`` whose 9 keypoints (8 corners + centroid) the detector finds, plus
the hole opening, a point fixed in the box frame.

Box frame: origin at the cuboid's centroid, axes along the cuboid's edges; ``size_m`` are the full edge lengths
along box x, y, z.

Keypoint order (NOT DOPE's order; it matches ``BoxRegion.corners_world``):
    index ``i`` in 0..7 is the corner with signs ``(sx, sy, sz)`` where ``sx = +1 if i & 4 else -1``,
    ``sy = +1 if i & 2 else -1``, ``sz = +1 if i & 1 else -1``, at ``(sx, sy, sz) * size_m / 2``:
    0 (-,-,-), 1 (-,-,+), 2 (-,+,-), 3 (-,+,+), 4 (+,-,-), 5 (+,-,+), 6 (+,+,-), 7 (+,+,+);
    index 8 is the centroid ``(0, 0, 0)``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from guapo_robosuite.errors import ConfigError

FloatArray = NDArray[np.float64]

NUM_KEYPOINTS = 9
"""8 corners then the centroid."""

CENTROID_INDEX = 8


@dataclass(frozen=True)
class Cuboid:
    """A cuboid object model with a hole opening.

    Attributes:
        size_m: full edge lengths along box x, y, z, metres, shape (3,), all > 0.
        hole_offset_box_m: the hole opening in the box frame (origin at the centroid), metres, shape (3,);
            e.g. ``(0, 0, size_z / 2)`` for a hole at the centre of the top face.
    """

    size_m: FloatArray
    hole_offset_box_m: FloatArray

    def __post_init__(self) -> None:
        for name in ("size_m", "hole_offset_box_m"):
            arr = np.asarray(getattr(self, name), dtype=np.float64)
            if arr.shape != (3,):
                raise ConfigError(f"{name} must have shape (3,), got shape {arr.shape}")
            if not np.all(np.isfinite(arr)):
                raise ConfigError(f"{name} must be finite, got {arr.tolist()}")
            object.__setattr__(self, name, arr)
        if np.any(self.size_m <= 0.0):
            raise ConfigError(f"size_m must be > 0 along every axis, got {self.size_m.tolist()}")

    def keypoints_box(self) -> FloatArray:
        """The 9 keypoints in the box frame, metres, shape (9, 3): the 8 corners (order in the module docstring)
        then the centroid."""
        signs = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)], dtype=np.float64)
        corners = signs * (self.size_m / 2.0)  # (8, 3)
        return np.vstack([corners, np.zeros((1, 3))])  # (9, 3)

    def hole_world(self, T_world_box: NDArray[np.float64]) -> FloatArray:
        """Hole opening(s) in the world frame, ``h = R_world_box @ hole_offset + t_world_box``.

        Args:
            T_world_box: one pose (4, 4) or a batch (n, 4, 4).

        Returns:
            (3,) for one pose, (n, 3) for a batch.
        """
        T = np.asarray(T_world_box, dtype=np.float64)
        return np.asarray(T[..., :3, :3] @ self.hole_offset_box_m + T[..., :3, 3])
