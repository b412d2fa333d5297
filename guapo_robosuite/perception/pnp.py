"""Perspective-n-Point: the object pose in the camera frame from 2-D keypoints (paper §IV-A, step "PnP").

Choice of solver (explicit, never a silent fallback):
    DOPE calls ``cv2.solvePnP`` with a flag chosen by an OpenCV-version check that only knows versions 2 and 3,
    so under OpenCV 4 it silently runs EPnP, a non-iterative solver whose accuracy degrades quickly with pixel
    noise on small objects. Here the default is ``cv2.SOLVEPNP_ITERATIVE`` (Levenberg-Marquardt on the
    reprojection error, which is the maximum-likelihood pose under isotropic Gaussian pixel noise, matching the
    Gaussian keypoint model of ``keypoints.py``), **seeded** either by a caller-given guess or by
    ``cv2.SOLVEPNP_EPNP`` run on the same points. Without a seed, OpenCV's ITERATIVE initialises a non-planar
    point set with DLT, which needs >= 6 points; with the EPnP seed 4 suffice. ``cv2.SOLVEPNP_SQPNP`` (globally
    optimal for an object-space error, >= 3 points) and plain ``cv2.SOLVEPNP_EPNP`` are also accepted, but on the
    synthetic DOPE geometry (``detectors.calibrate``, 300 trials) they gave mean hole errors of 10.3 cm (SQPnP,
    biased in depth under pixel noise) and 5.1 cm (EPnP) against 3.2 cm for the EPnP-seeded ITERATIVE default.

Failures are returned, never raised: too few keypoints, cv2 returning False or throwing ``cv2.error``,
a non-finite result, a pose with its origin on/behind the camera plane (``z <= min_depth_m``) or implausibly far
(``z >= max_depth_m``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import cv2
import numpy as np
from numpy.typing import ArrayLike, NDArray

from guapo_robosuite.perception.camera import CameraIntrinsics

FloatArray = NDArray[np.float64]

SUPPORTED_FLAGS: dict[int, str] = {
    cv2.SOLVEPNP_ITERATIVE: "SOLVEPNP_ITERATIVE (EPnP-seeded Levenberg-Marquardt)",
    cv2.SOLVEPNP_EPNP: "SOLVEPNP_EPNP",
    cv2.SOLVEPNP_SQPNP: "SOLVEPNP_SQPNP",
}

MIN_POINTS: dict[int, int] = {cv2.SOLVEPNP_ITERATIVE: 4, cv2.SOLVEPNP_EPNP: 4, cv2.SOLVEPNP_SQPNP: 3}
"""Minimum number of finite correspondences per flag (ITERATIVE needs 4 because it is always seeded)."""


@dataclass(frozen=True)
class PnPResult:
    """Outcome of :func:`solve_pnp`.

    Attributes:
        T_cam_box: the box pose in the camera frame (OpenCV axes), (4, 4), or None on failure.
        reason: empty on success, otherwise why it failed.
        reprojection_rmse_px: RMS reprojection error of the used keypoints, pixels (NaN on failure).
        num_points: how many finite correspondences were used.
    """

    T_cam_box: FloatArray | None
    reason: str
    reprojection_rmse_px: float
    num_points: int

    @property
    def ok(self) -> bool:
        """True when a pose was found."""
        return self.T_cam_box is not None


def _fail(reason: str, num_points: int) -> PnPResult:
    return PnPResult(None, reason, float("nan"), num_points)


def _to_T(rvec: NDArray[np.float64], tvec: NDArray[np.float64]) -> FloatArray:
    R = np.asarray(cv2.Rodrigues(rvec)[0], dtype=np.float64)
    T = np.eye(4)
    T[:3, :3] = R
    T[:3, 3] = np.asarray(tvec, dtype=np.float64).reshape(3)
    return T


def solve_pnp(
    points_box: ArrayLike,
    pixels: ArrayLike,
    intrinsics: CameraIntrinsics,
    flag: int = cv2.SOLVEPNP_ITERATIVE,
    T_cam_box_guess: ArrayLike | None = None,
    min_depth_m: float = 0.0,
    max_depth_m: float = math.inf,
) -> PnPResult:
    """Pose of the box in the camera frame from 3-D/2-D correspondences; never raises on bad data.

    Rows where either the 3-D point or the pixel is non-finite are dropped (missing keypoints are NaN).

    Args:
        points_box: keypoints in the box frame, metres, shape (k, 3).
        pixels: their image pixels ``(x, y)``, shape (k, 2), NaN for missing.
        intrinsics: camera intrinsics (no distortion).
        flag: one of :data:`SUPPORTED_FLAGS`; see the module docstring for why ITERATIVE is the default.
        T_cam_box_guess: optional (4, 4) initial pose for ITERATIVE (replaces the EPnP seed).
        min_depth_m: the recovered box origin must have camera z > this, metres.
        max_depth_m: and z < this, metres (degenerate point sets, e.g. all keypoints on one pixel, give
            solutions pushed to huge depths).

    Returns:
        A :class:`PnPResult`; ``T_cam_box`` maps box-frame points into the OpenCV camera frame.
    """
    if flag not in SUPPORTED_FLAGS:
        return _fail(f"unsupported PnP flag {flag}; use one of {sorted(SUPPORTED_FLAGS.values())}", 0)
    obj = np.asarray(points_box, dtype=np.float64)
    img = np.asarray(pixels, dtype=np.float64)
    if obj.ndim != 2 or obj.shape[1] != 3 or img.shape != (obj.shape[0], 2):
        return _fail(f"points_box must be (k, 3) and pixels (k, 2); got {obj.shape} and {img.shape}", 0)
    keep = np.all(np.isfinite(obj), axis=1) & np.all(np.isfinite(img), axis=1)
    obj = np.ascontiguousarray(obj[keep])
    img = np.ascontiguousarray(img[keep])
    n = int(keep.sum())
    need = MIN_POINTS[flag]
    if n < need:
        return _fail(f"too few keypoints for PnP: {n} < {need}", n)
    K = intrinsics.K
    dist = np.zeros(5)
    try:
        if flag == cv2.SOLVEPNP_ITERATIVE:
            if T_cam_box_guess is not None:
                guess = np.asarray(T_cam_box_guess, dtype=np.float64)
                if guess.shape != (4, 4) or not np.all(np.isfinite(guess)):
                    return _fail("T_cam_box_guess must be a finite (4, 4) transform", n)
                rvec0 = np.asarray(cv2.Rodrigues(np.ascontiguousarray(guess[:3, :3]))[0], dtype=np.float64)
                tvec0 = np.asarray(guess[:3, 3].reshape(3, 1), dtype=np.float64)
            else:
                ok0, rvec0_cv, tvec0_cv = cv2.solvePnP(obj, img, K, dist, flags=cv2.SOLVEPNP_EPNP)
                rvec0 = np.asarray(rvec0_cv, dtype=np.float64)
                tvec0 = np.asarray(tvec0_cv, dtype=np.float64)
                if not ok0 or not (np.all(np.isfinite(rvec0)) and np.all(np.isfinite(tvec0))):
                    return _fail("EPnP seed for SOLVEPNP_ITERATIVE failed", n)
            ok, rvec, tvec = cv2.solvePnP(
                obj,
                img,
                K,
                dist,
                rvec=rvec0.copy(),
                tvec=tvec0.copy(),
                useExtrinsicGuess=True,
                flags=cv2.SOLVEPNP_ITERATIVE,
            )
        else:
            ok, rvec, tvec = cv2.solvePnP(obj, img, K, dist, flags=flag)
    except cv2.error as exc:  # degenerate configurations make OpenCV assert
        return _fail(f"cv2.solvePnP raised: {str(exc).strip().splitlines()[-1] if str(exc).strip() else exc!r}", n)
    if not ok:
        return _fail("cv2.solvePnP returned False", n)
    if not (np.all(np.isfinite(rvec)) and np.all(np.isfinite(tvec))):
        return _fail("cv2.solvePnP returned a non-finite pose", n)
    T = _to_T(np.asarray(rvec, dtype=np.float64), np.asarray(tvec, dtype=np.float64))
    if not T[2, 3] > min_depth_m:
        return _fail(f"PnP pose lies behind the camera (z = {T[2, 3]:.3f} m <= {min_depth_m} m)", n)
    if not T[2, 3] < max_depth_m:
        return _fail(f"PnP pose is implausibly far (z = {T[2, 3]:.3g} m >= max_depth_m={max_depth_m} m)", n)
    proj = intrinsics.project(obj @ T[:3, :3].T + T[:3, 3])  # (n, 2)
    err = proj - img
    if not np.all(np.isfinite(err)):
        return _fail("PnP pose puts a keypoint behind the camera", n)
    rmse = float(np.sqrt(np.mean(np.sum(err**2, axis=1))))
    return PnPResult(T, "", rmse, n)
