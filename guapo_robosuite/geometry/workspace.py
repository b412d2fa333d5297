"""The task's workspace, declared once: the box, where it may be placed, the table, S_u and the workspace camera.

:data:`WORKSPACE` holds the defaults that the env (``PegInHoleConfig``), perception's calibration scene
(``perception.detectors.CalibrationScene``, which may not import the env) and the study's generalisation ranges
(``experiments.study.preset``) all read, so that no copy of them can drift. The task tiers change the hole, not
these (``environments.tasks``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from guapo_robosuite.config import Config, setting


@dataclass(frozen=True)
class WorkspaceGeometry(Config):
    """The box, its placement ranges, the table, S_u and the workspace camera (world z up, metres)."""

    table_top_z_m: float = setting(0.8, low=0.0, low_open=True)
    """Height of the table top in the world frame; the box rests on it, metres."""
    box_size_xy_m: float = setting(0.14, low=0.0, low_open=True)
    """Side of the (square) box, metres."""
    box_height_m: float = setting(0.08, low=0.0, low_open=True)
    """Height of the box, metres."""
    box_x_range_m: tuple[float, float] = (-0.05, 0.10)
    """Range of the box centre's x on the table (table-centred world frame), metres."""
    box_y_range_m: tuple[float, float] = (-0.20, -0.10)
    """Range of the box centre's y, metres."""
    box_yaw_range_rad: tuple[float, float] = (-math.pi / 8, math.pi / 8)
    """Range of the box yaw about world z, radians."""
    S_u_half_extents_m: tuple[float, float, float] = setting((0.015, 0.015, 0.04), low=0.0, low_open=True)
    """Half extents of the user's axis-aligned S_u centred on the hole opening (§II), metres."""
    camera_width_px: int = setting(320, low=1, high=4096)
    """Width of the workspace camera image, pixels."""
    camera_height_px: int = setting(240, low=1, high=4096)
    """Height of the workspace camera image, pixels."""
    camera_fovy_deg: float = setting(45.0, low=0.0, low_open=True, high=180.0, high_open=True)
    """Vertical field of view of the workspace camera, degrees."""
    camera_pos_world: tuple[float, float, float] = (1.0, 0.0, 1.75)
    """Position of the workspace camera, world frame, metres."""
    camera_target_world: tuple[float, float, float] = (0.0, -0.1, 0.8)
    """Point the workspace camera looks at, world frame, metres."""


#: The package's workspace: every default above, in one object.
WORKSPACE = WorkspaceGeometry()

__all__ = ["WORKSPACE", "WorkspaceGeometry"]
