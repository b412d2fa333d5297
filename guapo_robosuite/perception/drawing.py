"""A picture like the paper's Fig. 2a: keypoint Gaussians, sampled cuboids, hole samples and Ŝ_u.

Drawn with OpenCV on the workspace camera image (RGB in, RGB out):

* orange ellipses: the 1σ and 2σ contours of each keypoint's 2-D Gaussian (from its covariance);
* green wire boxes: the cuboids of the sampled poses (at most ``max_cuboids``);
* green dots: the hole-opening samples h_i;
* blue wire box: Ŝ_u; white wire box (optional): the true S_u.
"""

from __future__ import annotations

import cv2
import numpy as np
from numpy.typing import NDArray

from guapo_robosuite.geometry.regions import BoxRegion
from guapo_robosuite.perception.camera import GlobalCameraView, invert_transform, transform_points
from guapo_robosuite.perception.cuboid import Cuboid
from guapo_robosuite.perception.estimate import PoseEstimate

# edges of a box whose corners are ordered by the bits (x, y, z) of their index, as Cuboid and BoxRegion do
_EDGES = [(i, j) for i in range(8) for j in range(i + 1, 8) if bin(i ^ j).count("1") == 1]
ORANGE, GREEN, BLUE, WHITE, RED = (255, 140, 0), (40, 220, 40), (40, 120, 255), (255, 255, 255), (230, 30, 30)


def project_world(view: GlobalCameraView, points_world: NDArray[np.float64], scale: float) -> NDArray[np.float64]:
    """Pixel positions (n, 2) of world points in ``view``, times ``scale``; NaN behind the camera."""
    points_cam = transform_points(invert_transform(view.T_world_cam), points_world)  # (n, 3)
    return view.intrinsics.project(points_cam) * scale  # (n, 2)


def draw_box(img: NDArray[np.uint8], corners_px: NDArray[np.float64], color: tuple[int, int, int], width: int) -> None:
    """Draw the 12 edges of a box from its 8 projected corners (ordered by the bits of their index)."""
    if not np.all(np.isfinite(corners_px)):
        return
    for i, j in _EDGES:
        p, q = corners_px[i], corners_px[j]
        cv2.line(img, (int(round(p[0])), int(round(p[1]))), (int(round(q[0])), int(round(q[1]))), color, width, cv2.LINE_AA)


def draw_estimate(
    view: GlobalCameraView,
    estimate: PoseEstimate,
    cuboid: Cuboid,
    S_u_true: BoxRegion | None = None,
    scale: int = 2,
    max_cuboids: int = 20,
) -> NDArray[np.uint8]:
    """The annotated image, uint8 (scale·H, scale·W, 3) RGB."""
    resized = cv2.resize(view.image, None, fx=scale, fy=scale, interpolation=cv2.INTER_LINEAR)
    img: NDArray[np.uint8] = np.ascontiguousarray(resized, dtype=np.uint8)
    corners_box = cuboid.keypoints_box()[:8]  # (8, 3)
    for T_world_box in estimate.pose_samples_world[:max_cuboids]:
        draw_box(img, project_world(view, transform_points(T_world_box, corners_box), scale), GREEN, 1)
    for mean, cov in zip(estimate.keypoints_px, estimate.keypoint_cov_px):
        if not (np.all(np.isfinite(mean)) and np.all(np.isfinite(cov))):
            continue
        evals, evecs = np.linalg.eigh(cov)
        angle = float(np.degrees(np.arctan2(evecs[1, 1], evecs[0, 1])))
        center = (int(round(mean[0] * scale)), int(round(mean[1] * scale)))
        for k in (1.0, 2.0):
            axes = (max(1, int(round(k * np.sqrt(evals[1]) * scale))), max(1, int(round(k * np.sqrt(evals[0]) * scale))))
            cv2.ellipse(img, center, axes, angle, 0, 360, ORANGE, 1, cv2.LINE_AA)
    if len(estimate.hole_samples_world):
        for p in project_world(view, estimate.hole_samples_world, scale):
            if np.all(np.isfinite(p)):
                cv2.circle(img, (int(round(p[0])), int(round(p[1]))), 2, GREEN, -1, cv2.LINE_AA)
    if S_u_true is not None:
        draw_box(img, project_world(view, S_u_true.corners_world(), scale), WHITE, 1)
    draw_box(img, project_world(view, estimate.S_u_hat.corners_world(), scale), BLUE, 2)
    label = f"FAILED: {estimate.reason}" if estimate.failed else "green: pose & hole samples, blue: S_u_hat"
    cv2.putText(img, label, (8, 20), cv2.FONT_HERSHEY_SIMPLEX, 0.5, RED if estimate.failed else WHITE, 1, cv2.LINE_AA)
    return img


def write_png(path: str, image_rgb: NDArray[np.uint8]) -> None:
    """Write an RGB image as PNG atomically."""
    from guapo_robosuite.io.atomic import atomic_write_bytes

    ok, buf = cv2.imencode(".png", cv2.cvtColor(image_rgb, cv2.COLOR_RGB2BGR))
    if not ok:
        raise ValueError(f"could not encode {path} as PNG")
    atomic_write_bytes(path, buf.tobytes())
