"""Regions of the task space: S_g, S_u and the estimate Ŝ_u (paper §II, §III-A).

All regions are boxes: a centre in the world frame, half-extents along the box's own axes, and
a yaw about world z. ``contains`` works on a single point ``(3,)`` or a batch ``(n, 3)``.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike, NDArray

from guapo_robosuite.errors import ConfigError
from guapo_robosuite.geometry.frames import yaw_matrix
from guapo_robosuite.geometry.validation import finite_vector

FloatArray = NDArray[np.float64]


@dataclass(frozen=True, eq=False)
class BoxRegion:
    """An oriented box ``{p : |R(yaw)^T (p - centre)| <= half_extents}`` in the world frame.

    Attributes:
        center_world: centre of the box in the world frame, metres, shape (3,).
        half_extents_m: half-size along the region's own x, y, z axes, metres, shape (3,).
        yaw_rad: rotation of the region about world z, radians.
        name: a label for plots and messages (``"S_u"``, ``"S_u_hat"``, ``"S_g"``).
    """

    center_world: FloatArray
    half_extents_m: FloatArray
    yaw_rad: float = 0.0
    name: str = field(default="region", compare=False)

    def __post_init__(self) -> None:
        center = finite_vector("center_world", self.center_world)
        half = finite_vector("half_extents_m", self.half_extents_m)
        if np.any(half <= 0.0):
            raise ConfigError(f"half_extents_m must be > 0 along every axis, got {half.tolist()}")
        yaw_ok = not isinstance(self.yaw_rad, (bool, str, bytes)) and np.ndim(self.yaw_rad) == 0
        try:
            yaw_ok = yaw_ok and bool(np.isfinite(float(self.yaw_rad)))
        except (TypeError, ValueError, OverflowError):
            yaw_ok = False
        if not yaw_ok:
            raise ConfigError(f"yaw_rad must be a finite number, got {self.yaw_rad!r}")
        object.__setattr__(self, "center_world", center)
        object.__setattr__(self, "half_extents_m", half)
        object.__setattr__(self, "yaw_rad", float(self.yaw_rad))

    def __eq__(self, other: object) -> bool:
        """Same centre, half-extents and yaw (the name is a label, not compared)."""
        if not isinstance(other, BoxRegion):
            return NotImplemented
        return (
            bool(np.array_equal(self.center_world, other.center_world))
            and bool(np.array_equal(self.half_extents_m, other.half_extents_m))
            and self.yaw_rad == other.yaw_rad
        )

    __hash__ = None  # type: ignore[assignment]

    def to_local(self, points_world: ArrayLike) -> FloatArray:
        """Points in the region frame: R^T (p - c); shape (3,) or (n, 3) as given."""
        p = np.asarray(points_world, dtype=np.float64)
        rot = yaw_matrix(self.yaw_rad)
        return (p - self.center_world) @ rot

    def contains(self, points_world: ArrayLike) -> bool | NDArray[np.bool_]:
        """Whether each point lies inside the closed box. A (3,) point gives a bool, (n, 3) a (n,) mask."""
        p = np.asarray(points_world, dtype=np.float64)
        if p.shape[-1:] != (3,):
            raise ConfigError(f"points_world must have a last axis of size 3, got shape {p.shape}")
        inside = np.all(np.abs(self.to_local(p)) <= self.half_extents_m, axis=-1)
        return bool(inside) if p.ndim == 1 else inside

    def contains_region(self, other: BoxRegion) -> bool:
        """Whether every corner of ``other`` lies inside this region (a box is convex, so this suffices)."""
        return bool(np.all(self.contains(other.corners_world())))

    def widened(self, margin_m: ArrayLike, name: str | None = None) -> BoxRegion:
        """The same box with each half-extent grown by ``margin_m`` (scalar or (3,), metres)."""
        margin = np.broadcast_to(np.asarray(margin_m, dtype=np.float64), (3,))
        return BoxRegion(self.center_world, self.half_extents_m + margin, self.yaw_rad, name or self.name)

    def moved_to(self, center_world: ArrayLike, name: str | None = None) -> BoxRegion:
        """The same box, re-centred at ``center_world``."""
        return BoxRegion(np.asarray(center_world, dtype=np.float64), self.half_extents_m, self.yaw_rad, name or self.name)

    @property
    def volume_m3(self) -> float:
        """Volume of the box, cubic metres: 8 * prod(half_extents)."""
        return float(8.0 * np.prod(self.half_extents_m))

    def corners_world(self) -> FloatArray:
        """The 8 corners in the world frame, shape (8, 3)."""
        signs = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)], dtype=np.float64)
        local = signs * self.half_extents_m  # (8, 3)
        return local @ yaw_matrix(self.yaw_rad).T + self.center_world

    def to_dict(self) -> dict[str, object]:
        """A JSON-ready description."""
        return {
            "name": self.name,
            "center_world": self.center_world.tolist(),
            "half_extents_m": self.half_extents_m.tolist(),
            "yaw_rad": self.yaw_rad,
        }
