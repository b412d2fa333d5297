"""Keypoint detectors and the shared belief-map -> pose-estimate pipeline (paper §IV-A).

A detector only produces belief maps (9 per image: 8 corners + centroid, the order of ``cuboid.py``). Everything
after that is shared by :class:`KeypointPoseEstimator`, whether the maps come from a learned DOPE-style network or
from :class:`SimulatedDetector`:

    belief maps -> local peaks (strongest per map; weaker extra peaks are false positives and are ignored)
    -> 2-D Gaussian fit per peak (``keypoints.fit_gaussian``) -> image-pixel Gaussians (stride scaling)
    -> ``estimate.estimate_from_gaussians`` (sampling, PnP, hole samples, Ŝ_u).

:class:`SimulatedDetector` synthesises belief maps from the *true* projected keypoints and therefore needs the
true box pose. It is given through :meth:`SimulatedDetector.set_truth` (stateful, once per episode), so that
``belief_maps(view)`` keeps the same signature as a learned detector's; ``set_truth`` also draws the episode's
systematic bias direction. The simulated maps go through exactly the same peak/Gaussian/sampling/PnP code.

Calibration (how the simulated defaults were chosen): the fitted covariance measures the *blob width*
``blob_sigma_px``, while the actual keypoint error is ``bias + noise`` with ``noise ~ N(0, keypoint_noise_px²)``.
Both pass through the same PnP Jacobian, so the hole error is roughly ``keypoint_noise_px / blob_sigma_px`` times
the std ``sigma`` of the hole samples (plus the bias term, which moves the box mostly sideways, by about
``depth * bias / f``). Ŝ_u covers the true S_u iff ``|mu - h_true| <= sigma`` on all three axes, so for a coverage
>= 0.9 the blob must be about 2.5-3 times wider than the noise, and the bias must stay well below ``sigma`` per
axis. The noise level itself is set so that the mean hole error matches DOPE's "around 2.5 to 3.5 cm" (paper §V-B).
:func:`calibrate` measures both numbers on the synthetic geometry of :class:`CalibrationScene`.

Measured with the defaults (blob 4.0 px, noise 1.4 px, bias 0.5 px, stride 4, ``calibrate(1000, seed=0)``):
hole error mean 3.2 cm, median 2.7 cm, p90 6.5 cm; coverage 0.97; vol(Ŝ_u)/vol(S_u) 12.4; mean sigma
(7.4, 1.4, 7.1) cm along world (x, y, z): the error is mostly along the camera's optical axis (monocular depth of
a ~30 px object), which this camera sees along world x and z; 1 failure in 1000. Over ten 50-trial seeds the
coverage ranged 0.90-1.00 and the mean error 2.8-3.5 cm.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Protocol, runtime_checkable

import numpy as np
from numpy.typing import ArrayLike, NDArray

from guapo_robosuite.config import Config, setting
from guapo_robosuite.errors import ConfigError, EnvStateError
from guapo_robosuite.geometry.frames import yaw_matrix
from guapo_robosuite.geometry.regions import BoxRegion
from guapo_robosuite.geometry.validation import check_int, describe, is_finite_reals
from guapo_robosuite.geometry.workspace import WORKSPACE
from guapo_robosuite.perception.camera import (
    CameraIntrinsics,
    GlobalCameraView,
    look_at_T_world_cam,
    transform_points,
)
from guapo_robosuite.perception.cuboid import NUM_KEYPOINTS, Cuboid
from guapo_robosuite.perception.estimate import EstimatorConfig, PoseEstimate, estimate_from_gaussians
from guapo_robosuite.perception.keypoints import belief_to_image_gaussian, find_peaks, fit_gaussian

FloatArray = NDArray[np.float64]


@runtime_checkable
class Detector(Protocol):
    """Anything that turns a camera view into 9 keypoint belief maps."""

    def belief_maps(self, view: GlobalCameraView) -> tuple[NDArray[np.float32], int]:
        """Belief maps, shape (9, h, w) float32 (order of ``cuboid.py``), and the integer stride of the maps
        relative to the image (map cell ``(r, c)`` is centred on image pixel ``(c, r) * stride + (stride-1)/2``)."""
        ...


@dataclass(frozen=True)
class KeypointGaussians:
    """Per-keypoint 2-D Gaussians in image pixels.

    Attributes:
        means_px: (9, 2) ``(x, y)``, NaN where missing.
        covs_px: (9, 2, 2) pixels², NaN where missing.
        valid: (9,) bool.
        num_peaks: (9,) int, number of peaks found per map (>1 means false positives were discarded).
    """

    means_px: FloatArray
    covs_px: FloatArray
    valid: NDArray[np.bool_]
    num_peaks: NDArray[np.int64]


class KeypointPoseEstimator:
    """The shared pipeline: detector belief maps -> peaks -> Gaussians -> samples -> PnP -> hole -> Ŝ_u."""

    def __init__(self, detector: Detector, cuboid: Cuboid, config: EstimatorConfig | None = None) -> None:
        if not isinstance(detector, Detector):
            raise ConfigError(f"detector must implement belief_maps(view), got {type(detector).__name__}")
        if not isinstance(cuboid, Cuboid):
            raise ConfigError(f"cuboid must be a Cuboid, got {type(cuboid).__name__}")
        self.detector = detector
        self.cuboid = cuboid
        self.config = config if config is not None else EstimatorConfig()

    def keypoint_gaussians(self, beliefs: ArrayLike, stride: int) -> KeypointGaussians:
        """Strongest peak per map, its Gaussian fit on the raw map, scaled to image pixels.

        Args:
            beliefs: (9, h, w) belief maps.
            stride: image pixels per belief-map cell, >= 1.
        """
        maps = np.asarray(beliefs, dtype=np.float32)
        if maps.ndim != 3 or maps.shape[0] != NUM_KEYPOINTS:
            raise ConfigError(f"belief maps must have shape ({NUM_KEYPOINTS}, h, w), got {maps.shape}")
        cfg = self.config
        means = np.full((NUM_KEYPOINTS, 2), np.nan)
        covs = np.full((NUM_KEYPOINTS, 2, 2), np.nan)
        valid = np.zeros(NUM_KEYPOINTS, dtype=bool)
        num_peaks = np.zeros(NUM_KEYPOINTS, dtype=np.int64)
        for k in range(NUM_KEYPOINTS):
            peaks = find_peaks(maps[k], cfg.peak_smoothing_sigma_px, cfg.peak_threshold)
            num_peaks[k] = len(peaks)
            if not peaks:
                continue
            fit = fit_gaussian(maps[k], (peaks[0].row, peaks[0].col), cfg.fit_window_px, cfg.min_variance_px2)
            if fit is None:
                continue
            means[k], covs[k] = belief_to_image_gaussian(fit[0], fit[1], stride)
            covs[k] *= cfg.covariance_scale
            valid[k] = True
        return KeypointGaussians(means, covs, valid, num_peaks)

    def estimate(
        self, view: GlobalCameraView, S_u_template: BoxRegion, prior_region: BoxRegion, rng: np.random.Generator
    ) -> PoseEstimate:
        """Run the whole pipeline on one view; failures come back as ``PoseEstimate.failure(...)``.

        Args:
            view: the global camera frame.
            S_u_template: S_u's shape (half extents, yaw); re-centred at the estimated hole.
            prior_region: the wide region (whole box-placement area) returned on failure.
            rng: seeded generator for the keypoint samples.
        """
        try:
            beliefs, stride = self.detector.belief_maps(view)
        except EnvStateError:
            raise
        except (ValueError, FloatingPointError) as exc:
            return PoseEstimate.failure(f"detector failed: {exc}", prior_region)
        try:
            g = self.keypoint_gaussians(beliefs, stride)
        except ConfigError as exc:
            return PoseEstimate.failure(f"bad belief maps: {exc}", prior_region)
        if not np.any(g.valid):
            return PoseEstimate.failure("no keypoint detected (object out of view or not visible)", prior_region)
        return estimate_from_gaussians(
            g.means_px, g.covs_px, g.valid, self.cuboid, view.intrinsics, view.T_world_cam, S_u_template,
            prior_region=prior_region, rng=rng, config=self.config,
        )


@dataclass(frozen=True)
class SimulatedDetectorConfig(Config):
    """Noise model of :class:`SimulatedDetector`; defaults calibrated for :class:`CalibrationScene` (see module)."""

    stride: int = setting(4, low=1, high=64)
    """Image pixels per belief-map cell (a 320x240 image gives 80x60 maps)."""
    blob_sigma_px: float = setting(4.0, low=0.0, low_open=True)
    """Std of each rendered belief blob, image pixels; this is what the fitted covariance measures."""
    keypoint_noise_px: float = setting(1.4, low=0.0)
    """Std of the independent per-keypoint, per-image displacement of the blob centre, image pixels."""
    bias_px: float = setting(0.5, low=0.0)
    """Magnitude of the systematic displacement shared by all keypoints, image pixels; its direction is drawn
    uniformly once per episode (in :meth:`SimulatedDetector.set_truth`)."""
    peak_amplitude: float = setting(1.0, low=0.0, low_open=True)
    """Height of a true blob, belief units."""
    miss_prob: float = setting(0.03, low=0.0, high=1.0)
    """Probability that a visible keypoint is not rendered (missed detection), per keypoint and image."""
    false_peak_prob: float = setting(0.05, low=0.0, high=1.0)
    """Probability of one extra false blob at a uniformly random place in a map, per map and image."""
    false_peak_amplitude: float = setting(0.4, low=0.0, high="peak_amplitude", high_open=True)
    """Height of a false blob, belief units (weaker than ``peak_amplitude``, so the true peak wins)."""
    edge_margin_px: float = setting(0.0, low=0.0)
    """Keypoints projecting closer than this to the image border (image pixels) are not rendered."""


class SimulatedDetector:
    """A stand-in for DOPE's network: belief maps rendered around the true keypoint projections, with noise.

    Use: ``set_truth(T_world_box)`` at the start of each episode (draws the episode's bias direction), then
    ``belief_maps(view)`` per image (draws per-image keypoint noise, misses and false peaks).
    """

    def __init__(
        self,
        cuboid: Cuboid,
        config: SimulatedDetectorConfig | None = None,
        seed: int | np.random.Generator | None = None,
    ) -> None:
        if not isinstance(cuboid, Cuboid):
            raise ConfigError(f"cuboid must be a Cuboid, got {type(cuboid).__name__}")
        self.cuboid = cuboid
        self.config = config if config is not None else SimulatedDetectorConfig()
        self._rng = seed if isinstance(seed, np.random.Generator) else np.random.default_rng(seed)
        self._T_world_box: FloatArray | None = None
        self._bias_px: FloatArray = np.zeros(2)

    def reseed(self, seed: int | None) -> None:
        """Restart the detector's noise stream (bias directions, keypoint noise, misses, false peaks)."""
        self._rng = np.random.default_rng(seed)

    @property
    def bias_px(self) -> FloatArray:
        """The current episode's systematic keypoint displacement, image pixels, (2,)."""
        return self._bias_px.copy()

    def set_truth(self, T_world_box: ArrayLike, new_episode: bool = True) -> None:
        """Set the true box pose (4, 4); with ``new_episode`` also redraw the bias direction."""
        T = np.asarray(T_world_box, dtype=np.float64)
        if T.shape != (4, 4) or not np.all(np.isfinite(T)):
            raise ConfigError(f"T_world_box must be a finite (4, 4) transform, got shape {T.shape}")
        self._T_world_box = T.copy()
        if new_episode:
            angle = self._rng.uniform(0.0, 2.0 * np.pi)
            self._bias_px = self.config.bias_px * np.array([np.cos(angle), np.sin(angle)])

    def true_keypoints_px(self, view: GlobalCameraView) -> FloatArray:
        """True projections of the 9 keypoints, image pixels, (9, 2), NaN behind the camera."""
        if self._T_world_box is None:
            raise EnvStateError("SimulatedDetector.set_truth(T_world_box) must be called before belief_maps(view)")
        T_cam_box = view.T_cam_world @ self._T_world_box
        return view.intrinsics.project(transform_points(T_cam_box, self.cuboid.keypoints_box()))

    def belief_maps(self, view: GlobalCameraView) -> tuple[NDArray[np.float32], int]:
        """Render (9, h, w) belief maps, ``h = ceil(H / stride)``, ``w = ceil(W / stride)``, and the stride."""
        cfg = self.config
        true_px = self.true_keypoints_px(view)  # (9, 2)
        intr = view.intrinsics
        s = cfg.stride
        h, w = -(-intr.height // s), -(-intr.width // s)
        offset = (s - 1) / 2.0
        xs = np.arange(w, dtype=np.float64) * s + offset  # (w,) image x of cell centres
        ys = np.arange(h, dtype=np.float64) * s + offset  # (h,)
        visible = intr.pixels_in_view(true_px, cfg.edge_margin_px)  # (9,)
        noisy = true_px + self._bias_px + cfg.keypoint_noise_px * self._rng.standard_normal((NUM_KEYPOINTS, 2))
        rendered = visible & (self._rng.random(NUM_KEYPOINTS) >= cfg.miss_prob)
        false_here = self._rng.random(NUM_KEYPOINTS) < cfg.false_peak_prob
        false_pos = np.stack(
            [
                self._rng.uniform(-0.5, intr.width - 0.5, NUM_KEYPOINTS),
                self._rng.uniform(-0.5, intr.height - 0.5, NUM_KEYPOINTS),
            ],
            axis=1,
        )  # (9, 2)
        inv2s2 = 1.0 / (2.0 * cfg.blob_sigma_px**2)
        maps = np.zeros((NUM_KEYPOINTS, h, w), dtype=np.float64)
        for k in range(NUM_KEYPOINTS):
            if rendered[k]:
                maps[k] = np.maximum(maps[k], cfg.peak_amplitude * _blob(xs, ys, noisy[k], inv2s2))
            if false_here[k] and cfg.false_peak_amplitude > 0.0:
                maps[k] = np.maximum(maps[k], cfg.false_peak_amplitude * _blob(xs, ys, false_pos[k], inv2s2))
        return maps.astype(np.float32), s


def _blob(xs: FloatArray, ys: FloatArray, center: FloatArray, inv2s2: float) -> FloatArray:
    """Unit-height isotropic Gaussian at ``center`` (image pixels) sampled at the cell centres, (h, w)."""
    gx = np.exp(-((xs - center[0]) ** 2) * inv2s2)  # (w,)
    gy = np.exp(-((ys - center[1]) ** 2) * inv2s2)  # (h,)
    return np.asarray(np.outer(gy, gx))


@dataclass(frozen=True)
class CalibrationScene:
    """The synthetic geometry the environment uses, for :func:`calibrate` (world z up, metres); its defaults are the
    workspace's (:data:`~guapo_robosuite.geometry.workspace.WORKSPACE`), which the env reads too."""

    width: int = WORKSPACE.camera_width_px
    """Image width, pixels."""
    height: int = WORKSPACE.camera_height_px
    """Image height, pixels."""
    fovy_deg: float = WORKSPACE.camera_fovy_deg
    """MuJoCo vertical field of view, degrees."""
    camera_pos_world: tuple[float, float, float] = WORKSPACE.camera_pos_world
    """Camera position, world frame, metres."""
    camera_target_world: tuple[float, float, float] = WORKSPACE.camera_target_world
    """Point the camera looks at, world frame, metres."""
    box_size_m: tuple[float, float, float] = (WORKSPACE.box_size_xy_m, WORKSPACE.box_size_xy_m, WORKSPACE.box_height_m)
    """Cuboid edge lengths, metres."""
    hole_offset_box_m: tuple[float, float, float] = (0.0, 0.0, WORKSPACE.box_height_m / 2)
    """Hole opening in the box frame (centre of the top face), metres."""
    table_top_z_m: float = WORKSPACE.table_top_z_m
    """Table-top height; the box rests on it (centroid at table_top_z + size_z / 2), metres."""
    box_x_range_m: tuple[float, float] = WORKSPACE.box_x_range_m
    """Range of the box centroid's world x, metres."""
    box_y_range_m: tuple[float, float] = WORKSPACE.box_y_range_m
    """Range of the box centroid's world y, metres."""
    box_yaw_range_rad: tuple[float, float] = WORKSPACE.box_yaw_range_rad
    """Range of the box yaw about world z, radians."""
    S_u_half_extents_m: tuple[float, float, float] = WORKSPACE.S_u_half_extents_m
    """Half extents of the axis-aligned S_u centred at the hole opening, metres."""
    cuboid: Cuboid = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        for name in ("box_x_range_m", "box_y_range_m", "box_yaw_range_rad"):
            lo_hi = getattr(self, name)
            if not is_finite_reals(lo_hi, 2) or not lo_hi[0] <= lo_hi[1]:
                raise ConfigError(f"{name} must be a finite (low, high) pair with low <= high, got {describe(lo_hi)}")
        object.__setattr__(self, "cuboid", Cuboid(np.array(self.box_size_m), np.array(self.hole_offset_box_m)))

    def intrinsics(self) -> CameraIntrinsics:
        """The camera's intrinsics."""
        return CameraIntrinsics.from_fovy(self.fovy_deg, self.width, self.height)

    def T_world_cam(self) -> FloatArray:
        """Camera pose (OpenCV axes), (4, 4)."""
        return look_at_T_world_cam(self.camera_pos_world, self.camera_target_world)

    def view(self) -> GlobalCameraView:
        """A view with a blank image (the simulated detector does not look at pixels)."""
        return GlobalCameraView(np.zeros((self.height, self.width, 3), np.uint8), self.intrinsics(), self.T_world_cam())

    def S_u_template(self) -> BoxRegion:
        """S_u's shape (centre to be replaced)."""
        return BoxRegion(np.zeros(3), np.array(self.S_u_half_extents_m), 0.0, "S_u")

    def box_pose(self, x_m: float, y_m: float, yaw_rad: float) -> FloatArray:
        """T_world_box of a box resting on the table, (4, 4)."""
        T = np.eye(4)
        T[:3, :3] = yaw_matrix(yaw_rad)
        T[:3, 3] = [x_m, y_m, self.table_top_z_m + self.box_size_m[2] / 2.0]
        return T

    def sample_box_pose(self, rng: np.random.Generator) -> FloatArray:
        """A uniformly random placement, (4, 4)."""
        return self.box_pose(
            rng.uniform(*self.box_x_range_m), rng.uniform(*self.box_y_range_m), rng.uniform(*self.box_yaw_range_rad)
        )

    def prior_region(self) -> BoxRegion:
        """The whole box-placement area for the hole, grown by S_u: contains S_u for every placement."""
        hole_z = self.table_top_z_m + self.box_size_m[2] / 2.0 + self.hole_offset_box_m[2]
        # The hole's horizontal offset rotates with yaw; bound it by its norm.
        r = math.hypot(self.hole_offset_box_m[0], self.hole_offset_box_m[1])
        (x0, x1), (y0, y1) = self.box_x_range_m, self.box_y_range_m
        half = np.array([(x1 - x0) / 2 + r, (y1 - y0) / 2 + r, 0.0]) + np.array(self.S_u_half_extents_m)
        return BoxRegion(np.array([(x0 + x1) / 2, (y0 + y1) / 2, hole_z]), half, 0.0, "S_u_prior")


def calibrate(
    n_trials: int = 200,
    seed: int = 0,
    detector_config: SimulatedDetectorConfig | None = None,
    estimator_config: EstimatorConfig | None = None,
    scene: CalibrationScene | None = None,
) -> dict[str, object]:
    """Run ``n_trials`` random placements through :class:`SimulatedDetector` + :class:`KeypointPoseEstimator`.

    Returns:
        ``{"hole_error_cm": {"mean", "median", "p90"}`` (|mu_hole - h_true| over successful trials),
        ``"coverage"`` (fraction of all trials with ``S_u_hat.contains_region(S_u_true)``; a failure returns the
        prior, which covers), ``"volume_ratio"`` (mean vol(Ŝ_u) / vol(S_u) over successful trials),
        ``"sigma_cm"`` (mean per-axis sigma over successful trials), ``"failures"`` (count),
        ``"failure_reasons"`` (reason -> count), ``"n_trials"``}.
    """
    from guapo_robosuite.perception.metrics import calibration_summary, trial_record

    check_int("n_trials", n_trials, 1)
    sc = scene if scene is not None else CalibrationScene()
    rng = np.random.default_rng(seed)
    detector = SimulatedDetector(sc.cuboid, detector_config, np.random.default_rng(rng.integers(2**63)))
    estimator = KeypointPoseEstimator(detector, sc.cuboid, estimator_config)
    view = sc.view()
    template = sc.S_u_template()
    prior = sc.prior_region()
    records = []
    for _ in range(n_trials):
        T_world_box = sc.sample_box_pose(rng)
        detector.set_truth(T_world_box)
        est = estimator.estimate(view, template, prior, rng)
        hole_true = sc.cuboid.hole_world(T_world_box)
        records.append(trial_record(est, hole_true, template.moved_to(hole_true)))
    return calibration_summary(records)

__all__ = [
    "CalibrationScene",
    "Detector",
    "KeypointGaussians",
    "KeypointPoseEstimator",
    "SimulatedDetector",
    "SimulatedDetectorConfig",
    "calibrate",
]
