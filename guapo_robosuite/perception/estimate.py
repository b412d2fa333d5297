"""Pose samples, the hole-opening estimate and the uncertain region Ŝ_u (paper §III-A eq. 1, §IV-A).

Section numbers follow the paper's text: I Introduction, II Definitions, III Method (III-A "From coarse perception to
the RL workspace", eq. 1), IV Implementation details (IV-A "Perception Module"), V Experiments (V-B Results).

Method (paper §IV-A; steps 1-3, belief maps -> peaks -> one 2-D Gaussian per keypoint, are in ``detectors.py`` and
``keypoints.py``):

4. From the 2-D Gaussian ``N(m_k, C_k)`` fitted around each detected keypoint ``k``, draw ``n`` keypoint sets,
   one independent sample per keypoint.
5. Run PnP on each set: ``n`` poses ``T_world_box_i = T_world_cam @ T_cam_box_i``, treated as equally likely
   (``p(S_u^i) = 1/n``). Samples whose PnP fails are dropped.
6. Hole openings ``h_i = R_world_box_i @ hole_offset_box + t_world_box_i``; fit a 3-D Gaussian with diagonal
   covariance: ``mu_hole = (1/n) sum_i h_i``, ``sigma_j = std_i(h_ij)`` per axis.
7. ``Ŝ_u`` = the template ``S_u`` (a box of half extents ``a``) centred at ``mu_hole`` and widened by one
   ``sigma`` along each of its axes: "displacing S_u along the axis by one standard deviation". Because a box
   is convex, the union of ``S_u`` translated by ``±sigma_j`` along each axis ``j`` has the same axis-aligned
   bounding box, and that box is what is returned.

Eq. 1 (§III-A): with ``n`` region hypotheses ``S_u^i`` of weights ``p(S_u^i)``,

    p(s ∈ S_u) = sum_i 1[s ∈ S_u^i] p(S_u^i),

and the region to hand to the RL policy is ``{s : p(s ∈ S_u) > eps}``; :func:`membership_probability` computes
eq. 1 for the equally weighted samples ``S_u^i = S_u`` centred at ``h_i``.

Why Ŝ_u over-approximates ``{s : p(s ∈ S_u) > eps}``: under the fitted diagonal Gaussian
``h ~ N(mu, diag(sigma²))`` the axes factorise,
``p(s ∈ S_u) = prod_j [Phi((d_j + a_j) / sigma_j) - Phi((d_j - a_j) / sigma_j)]`` with ``d_j = s_j - mu_j``.
Each factor is <= 1 and decreases in ``|d_j|``; at ``|d_j| = a_j + sigma_j`` it equals
``Phi(-1) - Phi(-1 - 2 a_j / sigma_j) < Phi(-1) ≈ 0.159``. So any ``s`` outside Ŝ_u (some ``|d_j| > a_j +
sigma_j``) has ``p(s ∈ S_u) < 0.159``, i.e. ``Ŝ_u ⊇ {s : p(s ∈ S_u) > eps}`` for every ``eps >= Phi(-1)``.
Ŝ_u contains the true ``S_u`` exactly when ``|mu_j - h_true_j| <= sigma_j`` on every axis, which is what the
simulated detector's calibration checks (coverage).

Frames: ``sigma_hole_m`` is reported per *world* axis. The widening uses the std along the template's own axes
(identical to the world axes when ``S_u_template.yaw_rad == 0``, the case of the peg-insertion task).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import cv2
import numpy as np
from numpy.typing import ArrayLike, NDArray

from guapo_robosuite.config import Config, setting
from guapo_robosuite.errors import ConfigError
from guapo_robosuite.geometry.regions import BoxRegion
from guapo_robosuite.perception.camera import CameraIntrinsics
from guapo_robosuite.perception.cuboid import NUM_KEYPOINTS, Cuboid
from guapo_robosuite.perception.keypoints import sample_keypoint_sets
from guapo_robosuite.perception.pnp import SUPPORTED_FLAGS, solve_pnp

FloatArray = NDArray[np.float64]


def _shaped(name: str, value: ArrayLike, shape: tuple[int, ...], allow_nan: bool = False) -> FloatArray:
    arr = np.asarray(value, dtype=np.float64)
    if arr.shape != shape:
        raise ConfigError(f"{name} must have shape {shape}, got shape {arr.shape}")
    if not allow_nan and not np.all(np.isfinite(arr)):
        raise ConfigError(f"{name} must be finite")
    return arr


@dataclass(frozen=True)
class EstimatorConfig(Config):
    """Settings of :func:`estimate_from_gaussians` (steps 4-7) and of the peak finding and Gaussian fits before it
    (steps 1-3, :class:`~guapo_robosuite.perception.detectors.KeypointPoseEstimator`)."""

    peak_smoothing_sigma_px: float = setting(1.0, low=0.0)
    """Std of the Gaussian smoothing before peak finding, belief-map pixels (DOPE uses 3 on 1/8 maps)."""
    peak_threshold: float = setting(0.1, low=0.0)
    """Minimum smoothed belief for a peak, belief units (DOPE's ``thresh_map`` is 0.01, ``thresh_points`` 0.1)."""
    fit_window_px: int = setting(5, low=1, high=64)
    """Half-size of the Gaussian-fit window, belief-map pixels (5 -> an 11x11 window, as DOPE's refinement)."""
    min_variance_px2: float = setting(1.0 / 12.0, low=0.0, low_open=True)
    """Floor on each principal variance of a fitted Gaussian, belief-map pixels²."""
    n_samples: int = setting(100, low=2, high=100_000)
    """Keypoint sets drawn per image (the paper uses 100)."""
    min_valid_samples: int = setting(50, low=2, high="n_samples")
    """Fewer successful PnP samples than this -> failure result."""
    min_keypoints: int = setting(5, low=4, high=NUM_KEYPOINTS)
    """Fewer detected keypoints than this -> failure result (PnP itself needs >= 4)."""
    pnp_flag: int = setting(cv2.SOLVEPNP_ITERATIVE, choices=sorted(SUPPORTED_FLAGS))
    """OpenCV PnP flag; ITERATIVE (EPnP/nominal-seeded LM), EPNP or SQPNP, see ``pnp.py``."""
    seed_samples_with_nominal: bool = True
    """Seed each sample's ITERATIVE PnP with the pose solved on the keypoint means (keeps samples on the same local
    solution, avoids per-sample EPnP flips); otherwise each sample is seeded by its own EPnP."""
    min_depth_m: float = setting(0.05, low=0.0)
    """A pose sample whose box origin has camera z <= this (metres) is rejected as degenerate/behind the camera."""
    max_depth_m: float = setting(10.0, low="min_depth_m", low_open=True)
    """A pose sample whose box origin has camera z >= this (metres) is rejected as degenerate."""
    outlier_threshold_px: float | None = setting(10.0, low=0.0, low_open=True)
    """Keypoints whose reprojection residual under the nominal pose exceeds this (image pixels) are dropped as
    false positives; None disables the check."""
    covariance_scale: float = setting(1.0, low=0.0, low_open=True)
    """Factor on every fitted keypoint covariance before sampling, dimensionless. 1.0 is the paper's method
    (the spread of the belief blob around its peak). A blob can be much wider than the keypoint's actual error
    (the learned detector's 4 px blobs against 0.6 px errors), which makes Ŝ_u needlessly large; a smaller
    factor, chosen on training renders so that Ŝ_u still covers S_u (the ε of eq. 1), tightens it."""


@dataclass(frozen=True)
class PoseEstimate:
    """The perception result for one image (paper §IV-A).

    Attributes:
        pose_samples_world: the successful pose samples ``T_world_box_i``, (n, 4, 4); n = 0 on failure.
        hole_samples_world: hole openings ``h_i`` of those samples, world frame, metres, (n, 3).
        mu_hole_world: ``mu_hole = mean_i h_i``, world frame, metres, (3,); the prior's centre on failure.
        sigma_hole_m: per-world-axis std of the ``h_i`` (diagonal 3-D Gaussian), metres, (3,); on failure the
            prior region's half extents (not a std: a stand-in of the right scale).
        S_u_hat: the uncertain region Ŝ_u (world frame); the wide prior region on failure.
        keypoints_px: fitted keypoint means, image pixels ``(x, y)``, (9, 2), NaN for missing keypoints (a detected
            keypoint later dropped as an outlier by the reprojection check is still listed).
        keypoint_cov_px: fitted keypoint covariances, pixels², (9, 2, 2), NaN for missing keypoints.
        failed: True when no usable estimate was produced.
        reason: empty on success, otherwise why it failed.
    """

    pose_samples_world: FloatArray
    hole_samples_world: FloatArray
    mu_hole_world: FloatArray
    sigma_hole_m: FloatArray
    S_u_hat: BoxRegion
    keypoints_px: FloatArray
    keypoint_cov_px: FloatArray
    failed: bool
    reason: str

    def __post_init__(self) -> None:
        poses = np.asarray(self.pose_samples_world, dtype=np.float64)
        n = poses.shape[0] if poses.ndim == 3 else -1
        object.__setattr__(self, "pose_samples_world", _shaped("pose_samples_world", poses, (max(n, 0), 4, 4)))
        object.__setattr__(self, "hole_samples_world", _shaped("hole_samples_world", self.hole_samples_world, (n, 3)))
        object.__setattr__(self, "mu_hole_world", _shaped("mu_hole_world", self.mu_hole_world, (3,)))
        object.__setattr__(self, "sigma_hole_m", _shaped("sigma_hole_m", self.sigma_hole_m, (3,)))
        object.__setattr__(
            self, "keypoints_px", _shaped("keypoints_px", self.keypoints_px, (NUM_KEYPOINTS, 2), allow_nan=True)
        )
        object.__setattr__(
            self,
            "keypoint_cov_px",
            _shaped("keypoint_cov_px", self.keypoint_cov_px, (NUM_KEYPOINTS, 2, 2), allow_nan=True),
        )
        if not isinstance(self.S_u_hat, BoxRegion):
            raise ConfigError(f"S_u_hat must be a BoxRegion, got {type(self.S_u_hat).__name__}")
        if self.failed and not self.reason:
            raise ConfigError("reason must be given when failed is True")

    @property
    def num_samples(self) -> int:
        """Number of successful pose samples."""
        return int(self.pose_samples_world.shape[0])

    @classmethod
    def failure(
        cls,
        reason: str,
        prior_region: BoxRegion,
        keypoints_px: ArrayLike | None = None,
        keypoint_cov_px: ArrayLike | None = None,
    ) -> PoseEstimate:
        """A failed estimate: no samples, ``S_u_hat`` = ``prior_region`` (the caller's wide prior, e.g. the whole
        box-placement area grown by S_u), ``mu`` = its centre, ``sigma`` = its half extents."""
        if not isinstance(prior_region, BoxRegion):
            raise ConfigError(f"prior_region must be a BoxRegion, got {type(prior_region).__name__}")
        kp = np.full((NUM_KEYPOINTS, 2), np.nan) if keypoints_px is None else keypoints_px
        kc = np.full((NUM_KEYPOINTS, 2, 2), np.nan) if keypoint_cov_px is None else keypoint_cov_px
        return cls(
            pose_samples_world=np.zeros((0, 4, 4)),
            hole_samples_world=np.zeros((0, 3)),
            mu_hole_world=prior_region.center_world.copy(),
            sigma_hole_m=prior_region.half_extents_m.copy(),
            S_u_hat=BoxRegion(prior_region.center_world, prior_region.half_extents_m, prior_region.yaw_rad, "S_u_hat"),
            keypoints_px=np.asarray(kp, dtype=np.float64),
            keypoint_cov_px=np.asarray(kc, dtype=np.float64),
            failed=True,
            reason=reason or "unspecified failure",
        )


def membership_probability(
    points_world: ArrayLike, hole_samples_world: ArrayLike, S_u_template: BoxRegion
) -> FloatArray:
    """Eq. 1 with equal weights: ``p(s ∈ S_u) = (1/n) sum_i 1[s ∈ S_u^i]``, ``S_u^i`` = template centred at ``h_i``.

    Args:
        points_world: query states, world frame, (m, 3).
        hole_samples_world: ``h_i``, (n, 3), n >= 1.
        S_u_template: gives the half extents and yaw of S_u (its centre is ignored).

    Returns:
        Probabilities, (m,).
    """
    p = np.asarray(points_world, dtype=np.float64).reshape(-1, 3)  # (m, 3)
    h = np.asarray(hole_samples_world, dtype=np.float64).reshape(-1, 3)  # (n, 3)
    if h.shape[0] == 0:
        raise ConfigError("hole_samples_world must hold at least one sample")
    c, s = np.cos(S_u_template.yaw_rad), np.sin(S_u_template.yaw_rad)
    R = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    d = (p[:, None, :] - h[None, :, :]) @ R  # (m, n, 3) in the region frame
    inside = np.all(np.abs(d) <= S_u_template.half_extents_m, axis=-1)  # (m, n)
    return np.asarray(inside.mean(axis=1))


def _residuals_px(
    T_cam_box: FloatArray,
    points_box: FloatArray,
    means: FloatArray,
    usable: NDArray[np.bool_],
    intrinsics: CameraIntrinsics,
) -> FloatArray:
    """Reprojection residual |proj(T p_k) - m_k| per keypoint, image pixels, (9,), NaN where not usable."""
    proj = intrinsics.project(points_box @ T_cam_box[:3, :3].T + T_cam_box[:3, 3])  # (9, 2)
    res = np.linalg.norm(proj - means, axis=1)
    res[~usable] = np.nan
    res[usable & ~np.isfinite(res)] = np.inf
    return np.asarray(res)


def _usable_keypoints(means: FloatArray, covs: FloatArray, mask: NDArray[np.bool_]) -> NDArray[np.bool_]:
    """The detected keypoints with a finite mean and a finite, positive-definite (symmetrised) covariance, (9,)."""
    usable = mask & np.all(np.isfinite(means), axis=1) & np.all(np.isfinite(covs), axis=(1, 2))
    for k in np.flatnonzero(usable):
        if np.linalg.eigvalsh(0.5 * (covs[k] + covs[k].T))[0] <= 0.0:
            usable[k] = False
    return usable


def _nominal_pose(
    points_box: FloatArray, means: FloatArray, usable: NDArray[np.bool_], intrinsics: CameraIntrinsics,
    cfg: EstimatorConfig,
) -> tuple[FloatArray | None, str]:
    """PnP on the keypoint means, dropping the keypoint of largest reprojection residual and solving again while
    that residual exceeds ``cfg.outlier_threshold_px``; ``(T_cam_box, "")``, or ``(None, why)``. Drops from
    ``usable`` in place."""
    def solve() -> Any:
        return solve_pnp(points_box[usable], means[usable], intrinsics, cfg.pnp_flag,
                         min_depth_m=cfg.min_depth_m, max_depth_m=cfg.max_depth_m)

    nominal = solve()
    if not nominal.ok:
        return None, f"PnP on the keypoint means failed: {nominal.reason}"
    while cfg.outlier_threshold_px is not None and nominal.T_cam_box is not None:
        residual_px = _residuals_px(nominal.T_cam_box, points_box, means, usable, intrinsics)  # (9,)
        worst = int(np.nanargmax(residual_px))
        if not residual_px[worst] > cfg.outlier_threshold_px:
            break
        if int(usable.sum()) <= cfg.min_keypoints:
            return None, (f"inconsistent keypoints: reprojection residual {residual_px[worst]:.1f} px > "
                          f"outlier_threshold_px={cfg.outlier_threshold_px} with only {int(usable.sum())} keypoints left")
        usable[worst] = False
        nominal = solve()
        if not nominal.ok:
            return None, f"PnP on the keypoint means failed after dropping outliers: {nominal.reason}"
    return nominal.T_cam_box, ""


def _pose_samples(
    points_box: FloatArray, means: FloatArray, covs: FloatArray, usable: NDArray[np.bool_],
    intrinsics: CameraIntrinsics, T_world_cam: FloatArray, guess: FloatArray | None, rng: np.random.Generator,
    cfg: EstimatorConfig,
) -> tuple[list[FloatArray], dict[str, int]]:
    """Steps 4-5: ``cfg.n_samples`` keypoint sets from the Gaussians, PnP on each; the finite world poses
    ``T_world_box_i`` and the count of each failure reason."""
    sym_covs = 0.5 * (covs + np.swapaxes(covs, 1, 2))
    samples_px = sample_keypoint_sets(
        np.nan_to_num(means), np.where(usable[:, None, None], sym_covs, np.eye(2)), usable, cfg.n_samples, rng
    )  # (n, 9, 2)
    poses: list[FloatArray] = []
    reasons: dict[str, int] = {}
    for i in range(cfg.n_samples):
        res = solve_pnp(points_box[usable], samples_px[i, usable], intrinsics, cfg.pnp_flag, guess,
                        cfg.min_depth_m, cfg.max_depth_m)
        T_world_box = None if res.T_cam_box is None else T_world_cam @ res.T_cam_box
        if T_world_box is None or not np.all(np.isfinite(T_world_box)):
            reason = res.reason if res.T_cam_box is None else "non-finite world pose"
            reasons[reason] = reasons.get(reason, 0) + 1
            continue
        poses.append(T_world_box)
    return poses, reasons


def estimate_from_gaussians(
    means_px: ArrayLike,
    covs_px: ArrayLike,
    valid: ArrayLike,
    cuboid: Cuboid,
    intrinsics: CameraIntrinsics,
    T_world_cam: ArrayLike,
    S_u_template: BoxRegion,
    *,
    prior_region: BoxRegion,
    rng: np.random.Generator,
    config: EstimatorConfig,
) -> PoseEstimate:
    """Steps 4-7 of the module docstring: keypoint Gaussians -> pose samples -> hole estimate -> Ŝ_u.

    Keypoints with a non-finite mean or a covariance that is not positive definite are not used. After PnP on the
    means, the keypoint with the largest reprojection residual (image pixels) is dropped and PnP re-run while that
    residual exceeds ``config.outlier_threshold_px`` (false peaks that won their map, e.g. where the true keypoint
    was missed); if it still does with ``config.min_keypoints`` left, the result is a failure. With
    ``config.seed_samples_with_nominal`` (and ITERATIVE PnP) each sample's refinement starts from that pose.

    Args:
        means_px: keypoint means, image pixels ``(x, y)``, (9, 2) (NaN allowed where not valid).
        covs_px: keypoint covariances, pixels², (9, 2, 2).
        valid: detected keypoints, (9,) bool.
        cuboid: the object model (keypoints and hole offset in the box frame).
        intrinsics: camera intrinsics.
        T_world_cam: camera pose, OpenCV axes, (4, 4).
        S_u_template: S_u's shape (half extents, yaw); its centre is replaced by ``mu_hole``.
        prior_region: the wide region returned on failure.
        rng: seeded generator for the keypoint samples.
        config: the sample count, the failure thresholds, the PnP solver and the depth window
            (:class:`EstimatorConfig`; its peak and fit fields are not used here).

    Returns:
        A :class:`PoseEstimate`; failures are results (``failed=True``), never exceptions, for bad data.
    """
    if not isinstance(config, EstimatorConfig):
        raise ConfigError(f"config must be an EstimatorConfig, got {type(config).__name__}")
    means = np.asarray(means_px, dtype=np.float64)
    covs = np.asarray(covs_px, dtype=np.float64)
    mask = np.asarray(valid, dtype=bool)
    if means.shape != (NUM_KEYPOINTS, 2) or covs.shape != (NUM_KEYPOINTS, 2, 2) or mask.shape != (NUM_KEYPOINTS,):
        raise ConfigError(
            f"means_px (9, 2), covs_px (9, 2, 2) and valid (9,) expected, got {means.shape}, {covs.shape}, {mask.shape}"
        )
    T_wc = _shaped("T_world_cam", T_world_cam, (4, 4))
    kp_out = np.where(mask[:, None], means, np.nan)  # (9, 2)
    cov_out = np.where(mask[:, None, None], covs, np.nan)  # (9, 2, 2)

    def fail(reason: str) -> PoseEstimate:
        return PoseEstimate.failure(reason, prior_region, kp_out, cov_out)

    usable = _usable_keypoints(means, covs, mask)
    n_kp = int(usable.sum())
    if n_kp < config.min_keypoints:
        return fail(f"too few keypoints detected: {n_kp} < min_keypoints={config.min_keypoints}")
    points_box = cuboid.keypoints_box()  # (9, 3)
    T_cam_box, why = _nominal_pose(points_box, means, usable, intrinsics, config)
    if T_cam_box is None:
        return fail(why)
    guess = T_cam_box if (config.seed_samples_with_nominal and config.pnp_flag == cv2.SOLVEPNP_ITERATIVE) else None
    poses, reasons = _pose_samples(points_box, means, covs, usable, intrinsics, T_wc, guess, rng, config)
    if len(poses) < config.min_valid_samples:
        top = max(reasons, key=lambda r: reasons[r]) if reasons else "none"
        return fail(
            f"too few PnP samples succeeded: {len(poses)} < min_valid_samples={config.min_valid_samples} "
            f"(most common failure: {top})"
        )
    pose_samples = np.stack(poses)  # (n, 4, 4)
    hole_samples = cuboid.hole_world(pose_samples)  # (n, 3)
    mu = hole_samples.mean(axis=0)  # (3,)
    sigma_world = hole_samples.std(axis=0, ddof=1)  # (3,)
    centred = S_u_template.moved_to(mu, name="S_u_hat")
    sigma_region = centred.to_local(hole_samples).std(axis=0, ddof=1)  # (3,) along the template's axes
    S_u_hat = centred.widened(sigma_region)
    return PoseEstimate(
        pose_samples_world=pose_samples,
        hole_samples_world=hole_samples,
        mu_hole_world=mu,
        sigma_hole_m=sigma_world,
        S_u_hat=S_u_hat,
        keypoints_px=kp_out,
        keypoint_cov_px=cov_out,
        failed=False,
        reason="",
    )
