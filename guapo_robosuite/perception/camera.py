"""Pinhole camera model and the global camera's view (paper §IV-A: DOPE sees the scene through one RGB camera).

Pixel convention (used everywhere in ``guapo_robosuite.perception``):
    A pixel coordinate is ``(u, v) = (x, y) = (column, row)`` in OpenCV's convention: integer values sit at
    pixel *centres*, the centre of the top-left pixel is ``(0, 0)``, ``u`` grows to the right and ``v`` grows
    downwards. This is the convention ``cv2.solvePnP`` expects.

MuJoCo's convention:
    MuJoCo renders through OpenGL, whose continuous window coordinates put pixel ``i``'s centre at ``i + 0.5``
    and the optical axis at the window centre ``width / 2``. In the integer-centred convention above the
    principal point is therefore ``cx = width / 2 - 0.5 = (width - 1) / 2`` and ``cy = (height - 1) / 2``.
    MuJoCo's ``fovy`` is the *vertical* field of view, with square pixels, so
    ``fy = (height / 2) / tan(fovy / 2)`` and ``fx = fy``.
    The image must be given top row first (robosuite: set ``robosuite.macros.IMAGE_CONVENTION = "opencv"``,
    otherwise images come out upside down).

Camera frames:
    ``T_world_cam`` maps camera-frame points to the world frame and uses OpenCV's camera axes: x right, y down,
    z forward (the optical axis). A MuJoCo camera looks along its own -z with +y up, so its rotation is turned
    into OpenCV's by ``R_world_cv = R_world_mj @ diag(1, -1, -1)``; see :func:`mujoco_cam_to_opencv`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from guapo_robosuite.errors import ConfigError

FloatArray = NDArray[np.float64]

# MuJoCo camera axes (x right, y up, looking along -z) -> OpenCV camera axes (x right, y down, looking along +z).
_R_MJ_CV: FloatArray = np.diag([1.0, -1.0, -1.0])


def _check_transform(name: str, value: ArrayLike) -> FloatArray:
    """A (4, 4) rigid transform with a finite, orthonormal, right-handed rotation; raises ConfigError otherwise."""
    T = np.asarray(value, dtype=np.float64)
    if T.shape != (4, 4):
        raise ConfigError(f"{name} must have shape (4, 4), got shape {T.shape}")
    if not np.all(np.isfinite(T)):
        raise ConfigError(f"{name} must be finite")
    if not np.allclose(T[3], [0.0, 0.0, 0.0, 1.0], atol=1e-9):
        raise ConfigError(f"{name} must have a last row of [0, 0, 0, 1], got {T[3].tolist()}")
    R = T[:3, :3]
    if not np.allclose(R.T @ R, np.eye(3), atol=1e-6) or np.linalg.det(R) <= 0.0:
        raise ConfigError(f"{name} must have an orthonormal right-handed rotation block")
    return T


@dataclass(frozen=True)
class CameraIntrinsics:
    """Pinhole intrinsics in pixels (no distortion: MuJoCo renders an ideal pinhole).

    Attributes:
        fx, fy: focal lengths, pixels.
        cx, cy: principal point, pixels, in the integer-centred convention of this module's docstring.
        width, height: image size, pixels.
    """

    fx: float
    fy: float
    cx: float
    cy: float
    width: int
    height: int

    def __post_init__(self) -> None:
        for name in ("fx", "fy"):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0.0):
                raise ConfigError(f"{name} must be a finite number > 0, got {value!r}")
            object.__setattr__(self, name, float(value))
        for name in ("cx", "cy"):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and math.isfinite(value)):
                raise ConfigError(f"{name} must be a finite number, got {value!r}")
            object.__setattr__(self, name, float(value))
        for name in ("width", "height"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value <= 0:
                raise ConfigError(f"{name} must be an integer > 0, got {value!r}")
            object.__setattr__(self, name, int(value))

    @classmethod
    def from_fovy(cls, fovy_deg: float, width: int, height: int) -> CameraIntrinsics:
        """Intrinsics of a MuJoCo camera: ``fy = (height/2) / tan(fovy/2)``, ``fx = fy``, centre ``((W-1)/2, (H-1)/2)``.

        Args:
            fovy_deg: MuJoCo's vertical field of view, degrees, in (0, 180).
            width, height: image size, pixels.
        """
        if not (isinstance(fovy_deg, (int, float)) and 0.0 < fovy_deg < 180.0):
            raise ConfigError(f"fovy_deg must be in (0, 180) degrees, got {fovy_deg!r}")
        if isinstance(height, bool) or not isinstance(height, (int, np.integer)) or height <= 0:
            raise ConfigError(f"height must be an integer > 0, got {height!r}")
        fy = (height / 2.0) / math.tan(math.radians(fovy_deg) / 2.0)
        return cls(fx=fy, fy=fy, cx=(width - 1) / 2.0, cy=(height - 1) / 2.0, width=width, height=height)

    @property
    def K(self) -> FloatArray:
        """The camera matrix ``[[fx, 0, cx], [0, fy, cy], [0, 0, 1]]``, shape (3, 3)."""
        return np.array([[self.fx, 0.0, self.cx], [0.0, self.fy, self.cy], [0.0, 0.0, 1.0]], dtype=np.float64)

    def project(self, points_cam: ArrayLike) -> FloatArray:
        """Pixels ``(u, v) = (fx x/z + cx, fy y/z + cy)`` of camera-frame points (OpenCV axes), shape (n, 2).

        Points with ``z <= 0`` (on or behind the camera plane) project to NaN.
        """
        p = np.asarray(points_cam, dtype=np.float64).reshape(-1, 3)  # (n, 3)
        z = p[:, 2]
        with np.errstate(divide="ignore", invalid="ignore"):
            u = self.fx * p[:, 0] / z + self.cx
            v = self.fy * p[:, 1] / z + self.cy
        uv = np.stack([u, v], axis=1)  # (n, 2)
        uv[~(z > 0.0)] = np.nan
        return uv

    def pixels_in_view(self, pixels: ArrayLike, margin_px: float = 0.0) -> NDArray[np.bool_]:
        """Whether each pixel ``(n, 2)`` lies inside the image, at least ``margin_px`` from its edge; NaN -> False."""
        uv = np.asarray(pixels, dtype=np.float64).reshape(-1, 2)
        lo = -0.5 + margin_px
        with np.errstate(invalid="ignore"):
            inside = (
                (uv[:, 0] >= lo)
                & (uv[:, 0] <= self.width - 0.5 - margin_px)
                & (uv[:, 1] >= lo)
                & (uv[:, 1] <= self.height - 0.5 - margin_px)
            )
        return np.asarray(inside & np.all(np.isfinite(uv), axis=1))

    def points_in_view(self, points_cam: ArrayLike, margin_px: float = 0.0) -> NDArray[np.bool_]:
        """Whether each camera-frame point ``(n, 3)`` is in front of the camera and projects inside the image."""
        return self.pixels_in_view(self.project(points_cam), margin_px)


@dataclass(frozen=True)
class GlobalCameraView:
    """One frame of the global (third-person) RGB camera, with its calibration.

    Attributes:
        image: RGB image, uint8, shape (height, width, 3), top row first.
        intrinsics: the camera's pinhole intrinsics.
        T_world_cam: camera pose in the world frame, OpenCV camera axes (x right, y down, z forward), (4, 4).
    """

    image: NDArray[np.uint8]
    intrinsics: CameraIntrinsics
    T_world_cam: FloatArray

    def __post_init__(self) -> None:
        image = np.asarray(self.image)
        if image.dtype != np.uint8:
            raise ConfigError(f"image must have dtype uint8, got {image.dtype}")
        expected = (self.intrinsics.height, self.intrinsics.width, 3)
        if image.shape != expected:
            raise ConfigError(f"image must have shape {expected} (from intrinsics), got {image.shape}")
        object.__setattr__(self, "image", image)
        object.__setattr__(self, "T_world_cam", _check_transform("T_world_cam", self.T_world_cam))

    @property
    def T_cam_world(self) -> FloatArray:
        """Inverse of ``T_world_cam``, (4, 4)."""
        return invert_transform(self.T_world_cam)


def invert_transform(T: ArrayLike) -> FloatArray:
    """Inverse of a rigid transform: ``[R^T, -R^T t]``, (4, 4)."""
    T_arr = np.asarray(T, dtype=np.float64)
    R = T_arr[:3, :3]
    t = T_arr[:3, 3]
    out = np.eye(4)
    out[:3, :3] = R.T
    out[:3, 3] = -R.T @ t
    return out


def transform_points(T: ArrayLike, points: ArrayLike) -> FloatArray:
    """``R p + t`` for each point, shape (n, 3)."""
    T_arr = np.asarray(T, dtype=np.float64)
    p = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    return np.asarray(p @ T_arr[:3, :3].T + T_arr[:3, 3])


def mujoco_cam_to_opencv(cam_xpos: ArrayLike, cam_xmat: ArrayLike) -> FloatArray:
    """``T_world_cam`` in OpenCV axes from MuJoCo's ``data.cam_xpos`` (3,) and ``data.cam_xmat`` (9,) or (3, 3).

    MuJoCo's camera frame has x right, y up and looks along -z; OpenCV's has x right, y down and looks along +z,
    so ``R_world_cv = R_world_mj @ diag(1, -1, -1)`` and the origin is unchanged.
    """
    pos = np.asarray(cam_xpos, dtype=np.float64).reshape(-1)
    if pos.shape != (3,):
        raise ConfigError(f"cam_xpos must have 3 elements, got shape {np.shape(cam_xpos)}")
    R_mj = np.asarray(cam_xmat, dtype=np.float64)
    if R_mj.size != 9:
        raise ConfigError(f"cam_xmat must have 9 elements, got shape {np.shape(cam_xmat)}")
    T = np.eye(4)
    T[:3, :3] = R_mj.reshape(3, 3) @ _R_MJ_CV
    T[:3, 3] = pos
    return _check_transform("T_world_cam", T)


def look_at_T_world_cam(
    eye_world: ArrayLike, target_world: ArrayLike, up_world: ArrayLike = (0.0, 0.0, 1.0)
) -> FloatArray:
    """``T_world_cam`` (OpenCV axes) of a camera at ``eye_world`` looking at ``target_world``, (4, 4).

    z_cam = (target - eye)/|target - eye|; x_cam = z_cam × up (right); y_cam = z_cam × x_cam (down).
    """
    eye = np.asarray(eye_world, dtype=np.float64)
    target = np.asarray(target_world, dtype=np.float64)
    up = np.asarray(up_world, dtype=np.float64)
    z = target - eye
    if np.linalg.norm(z) < 1e-9:
        raise ConfigError("target_world must differ from eye_world")
    z = z / np.linalg.norm(z)
    x = np.cross(z, up)
    if np.linalg.norm(x) < 1e-9:
        raise ConfigError("up_world must not be parallel to the viewing direction")
    x = x / np.linalg.norm(x)
    y = np.cross(z, x)
    T = np.eye(4)
    T[:3, :3] = np.stack([x, y, z], axis=1)
    T[:3, 3] = eye
    return T
