"""The learned detector's input window and training targets (paper §IV-A), in the pixel convention of
:mod:`guapo_robosuite.perception.learned`.

The window ``roi_px = (x0, y0, w, h)`` (full-image pixels) holds every keypoint the widened placement ranges can
produce (:func:`placement_roi_px`). A keypoint at image pixel ``(x, y)`` sits at window-map coordinates

    u = (x - x0 - (S - 1) / 2) / S,        v = (y - y0 - (S - 1) / 2) / S

(``S`` image pixels per belief cell), and its target map is ``B(r, c) = exp(-((c - u)² + (r - v)²) / (2 sigma²))``
with ``sigma`` in belief cells; an occluded or out-of-frame keypoint gets an all-zero map (:func:`keypoint_targets`).
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from guapo_robosuite.environments.config import PegInHoleConfig
from guapo_robosuite.errors import ConfigError
from guapo_robosuite.perception.camera import CameraIntrinsics, invert_transform, look_at_T_world_cam, transform_points
from guapo_robosuite.perception.cuboid import Cuboid

FloatArray = NDArray[np.float64]


def placement_roi_px(
    task_config: PegInHoleConfig,
    box_xy_widen_m: float,
    box_yaw_widen_rad: float,
    margin_px: int,
    align_px: int,
) -> tuple[int, int, int, int]:
    """The fixed input window ``(x0, y0, w, h)`` (full-image pixels) that holds every reachable keypoint.

    The box corners and centroid are projected through the nominal workspace camera for a grid of box poses
    spanning the widened placement ranges; their bounding box is grown by ``margin_px`` and snapped outwards to
    multiples of ``align_px`` (``x0, y0, w, h`` all multiples), then clipped to the image.
    """
    c = task_config
    W, H = c.global_camera_width_px, c.global_camera_height_px
    intr = CameraIntrinsics.from_fovy(c.global_camera_fovy_deg, W, H)
    T_cam_world = invert_transform(look_at_T_world_cam(c.global_camera_pos_world, c.global_camera_target_world))
    cuboid = Cuboid(np.array([c.box_size_xy_m, c.box_size_xy_m, c.box_height_m]), np.zeros(3))
    z = TABLE_TOP_Z_M + c.box_height_m / 2
    pts = []
    for x in np.linspace(c.box_x_range_m[0] - box_xy_widen_m, c.box_x_range_m[1] + box_xy_widen_m, 5):
        for y in np.linspace(c.box_y_range_m[0] - box_xy_widen_m, c.box_y_range_m[1] + box_xy_widen_m, 5):
            for yaw in np.linspace(c.box_yaw_range_rad[0] - box_yaw_widen_rad,
                                   c.box_yaw_range_rad[1] + box_yaw_widen_rad, 9):
                T = np.eye(4)
                T[:3, :3] = [[math.cos(yaw), -math.sin(yaw), 0.0], [math.sin(yaw), math.cos(yaw), 0.0], [0, 0, 1]]
                T[:3, 3] = [x, y, z]
                pts.append(intr.project(transform_points(T_cam_world @ T, cuboid.keypoints_box())))
    p = np.concatenate(pts)  # (n, 2)
    if not np.all(np.isfinite(p)):
        raise ConfigError("the placement area is not in front of the workspace camera")
    lo = np.floor((p.min(axis=0) - margin_px) / align_px) * align_px
    hi = np.ceil((p.max(axis=0) + margin_px + 1) / align_px) * align_px
    lo = np.maximum(lo, 0)
    hi = np.minimum(hi, [W // align_px * align_px, H // align_px * align_px])
    x0, y0 = int(lo[0]), int(lo[1])
    w, h = int(hi[0] - lo[0]), int(hi[1] - lo[1])
    if w < align_px or h < align_px:
        raise ConfigError("the placement area does not project into the workspace image")
    return x0, y0, w, h


#: The PegInHole table top height, metres (``TABLE_OFFSET_M[2]`` of the env).
TABLE_TOP_Z_M = 0.8


def keypoint_targets(
    keypoints_px: FloatArray,
    visible: NDArray[np.bool_],
    roi_px: tuple[int, int, int, int],
    stride_px: int,
    sigma_cells: float,
) -> NDArray[np.float32]:
    """Target belief maps for the window, (N, 9, h / S, w / S) float32 (formula in the module docstring).

    Args:
        keypoints_px: (N, 9, 2) keypoints, full-image pixels.
        visible: (N, 9) bool; invisible keypoints get zero maps.
        roi_px: the input window ``(x0, y0, w, h)``, full-image pixels, multiples of ``stride_px``.
        stride_px: image pixels per belief cell ``S``.
        sigma_cells: blob std, belief cells.
    """
    x0, y0, w, h = roi_px
    S = stride_px
    hh, ww = h // S, w // S
    off = (S - 1) / 2.0
    u = (keypoints_px[..., 0] - x0 - off) / S  # (N, 9) window-map column
    v = (keypoints_px[..., 1] - y0 - off) / S  # (N, 9) window-map row
    cols = np.arange(ww, dtype=np.float64)
    rows = np.arange(hh, dtype=np.float64)
    inv = 1.0 / (2.0 * sigma_cells**2)
    gx = np.exp(-((cols[None, None, :] - np.nan_to_num(u)[..., None]) ** 2) * inv)  # (N, 9, ww)
    gy = np.exp(-((rows[None, None, :] - np.nan_to_num(v)[..., None]) ** 2) * inv)  # (N, 9, hh)
    maps = gy[..., :, None] * gx[..., None, :]  # (N, 9, hh, ww)
    maps *= np.asarray(visible, dtype=np.float64)[..., None, None]
    maps[maps < 1e-6] = 0.0  # no float32 denormals (they make CPU arithmetic ~10x slower)
    return maps.astype(np.float32)


__all__ = ["TABLE_TOP_Z_M", "keypoint_targets", "placement_roi_px"]
