"""Tests of guapo_robosuite.perception: camera, Gaussian fits, sampling, PnP, Ŝ_u, simulated detector."""

from __future__ import annotations

import math

import cv2
import numpy as np
import pytest

from guapo_robosuite.errors import ConfigError, EnvStateError
from guapo_robosuite.geometry.regions import BoxRegion
from guapo_robosuite.perception import (
    CalibrationScene,
    CameraIntrinsics,
    Cuboid,
    EstimatorConfig,
    GlobalCameraView,
    KeypointPoseEstimator,
    PoseEstimate,
    SimulatedDetector,
    SimulatedDetectorConfig,
    belief_to_image_gaussian,
    calibrate,
    estimate_from_gaussians,
    find_peaks,
    fit_gaussian,
    invert_transform,
    look_at_T_world_cam,
    membership_probability,
    mujoco_cam_to_opencv,
    sample_keypoint_sets,
    solve_pnp,
    transform_points,
)

SCENE = CalibrationScene()


def _rotation_angle_deg(R_a: np.ndarray, R_b: np.ndarray) -> float:
    cos = (np.trace(R_a.T @ R_b) - 1.0) / 2.0
    return math.degrees(math.acos(float(np.clip(cos, -1.0, 1.0))))


def _exact_gaussians(T_world_box: np.ndarray, var_px2: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """True projections of the 9 keypoints with isotropic covariance ``var_px2``."""
    view = SCENE.view()
    T_cam_box = view.T_cam_world @ T_world_box
    means = view.intrinsics.project(transform_points(T_cam_box, SCENE.cuboid.keypoints_box()))  # (9, 2)
    covs = np.tile(np.eye(2) * var_px2, (9, 1, 1))
    return means, covs, np.ones(9, dtype=bool)


#: The estimator settings these cases were written for: the outlier rejection may go down to PnP's own minimum of
#: 4 keypoints (the failure cases keep 3 or a collinear 9), and no near-depth cut, so that only ``min_depth_m=5.0``
#: (behind the box) rejects the samples by depth.
TEST_ESTIMATOR = EstimatorConfig(min_keypoints=4, min_depth_m=0.0)


def _estimate(means: np.ndarray, covs: np.ndarray, valid: np.ndarray, seed: int = 0, **kw: object) -> PoseEstimate:
    view = SCENE.view()
    return estimate_from_gaussians(
        means,
        covs,
        valid,
        SCENE.cuboid,
        view.intrinsics,
        view.T_world_cam,
        SCENE.S_u_template(),
        prior_region=SCENE.prior_region(),
        rng=np.random.default_rng(seed),
        config=TEST_ESTIMATOR.replace(**kw),
    )


# --- camera ---------------------------------------------------------------------------------------------------


def test_from_fovy_follows_mujoco_convention() -> None:
    intr = CameraIntrinsics.from_fovy(45.0, 320, 240)
    assert intr.fy == pytest.approx(120.0 / math.tan(math.radians(22.5)))
    assert intr.fx == intr.fy
    assert (intr.cx, intr.cy) == (159.5, 119.5)
    assert intr.K.shape == (3, 3)
    uv = intr.project(np.array([[0.0, 0.0, 1.0], [0.0, 0.0, -1.0]]))
    np.testing.assert_allclose(uv[0], [159.5, 119.5])
    assert np.all(np.isnan(uv[1]))
    # The top edge of the vertical field of view projects onto the top edge of the top pixel row (v = -0.5).
    top = intr.project(np.array([[0.0, -math.tan(math.radians(22.5)), 1.0]]))
    assert top[0, 1] == pytest.approx(-0.5)
    assert intr.points_in_view(np.array([[0.0, 0.0, 1.0], [5.0, 0.0, 1.0], [0.0, 0.0, -1.0]])).tolist() == [
        True,
        False,
        False,
    ]
    with pytest.raises(ConfigError, match="fovy_deg"):
        CameraIntrinsics.from_fovy(0.0, 320, 240)
    with pytest.raises(ConfigError, match="width"):
        CameraIntrinsics(100.0, 100.0, 1.0, 1.0, 0, 10)


def test_mujoco_cam_to_opencv_flips_y_and_z() -> None:
    # A MuJoCo camera with identity orientation looks down world -z with its y (up) along world +y.
    T = mujoco_cam_to_opencv(np.array([0.0, 0.0, 2.0]), np.eye(3).reshape(9))
    np.testing.assert_allclose(T[:3, 2], [0.0, 0.0, -1.0])  # optical axis
    np.testing.assert_allclose(T[:3, 1], [0.0, -1.0, 0.0])  # image down = world -y
    p_cam = transform_points(invert_transform(T), np.array([[0.0, 0.0, 0.0]]))
    np.testing.assert_allclose(p_cam, [[0.0, 0.0, 2.0]])


def test_look_at_and_scene_view_see_the_box() -> None:
    view = SCENE.view()
    T_cam_world = view.T_cam_world
    target_cam = transform_points(T_cam_world, np.array([SCENE.camera_target_world]))
    assert target_cam[0, 0] == pytest.approx(0.0, abs=1e-12) and target_cam[0, 1] == pytest.approx(0.0, abs=1e-12)
    # Every placement corner of the box is in view.
    for x in SCENE.box_x_range_m:
        for y in SCENE.box_y_range_m:
            T_cam_box = T_cam_world @ SCENE.box_pose(x, y, 0.3)
            assert view.intrinsics.points_in_view(transform_points(T_cam_box, SCENE.cuboid.keypoints_box())).all()
    with pytest.raises(ConfigError, match="image"):
        GlobalCameraView(np.zeros((10, 10, 3), np.uint8), view.intrinsics, view.T_world_cam)
    with pytest.raises(ConfigError, match="T_world_cam"):
        GlobalCameraView(np.zeros((240, 320, 3), np.uint8), view.intrinsics, np.zeros((4, 4)))
    with pytest.raises(ConfigError, match="up_world"):
        look_at_T_world_cam((0, 0, 1), (0, 0, 0))


def test_calibration_scene_is_the_envs_default_geometry() -> None:
    """CalibrationScene (perception does not import the env) and PegInHoleConfig both read the workspace's defaults:
    camera, box, table, placement ranges and S_u agree."""
    from guapo_robosuite.environments.config import PegInHoleConfig
    from guapo_robosuite.environments.scene import TABLE_OFFSET_M

    env = PegInHoleConfig()
    assert (SCENE.width, SCENE.height, SCENE.fovy_deg) == (
        env.global_camera_width_px, env.global_camera_height_px, env.global_camera_fovy_deg)
    assert (SCENE.camera_pos_world, SCENE.camera_target_world) == (
        env.global_camera_pos_world, env.global_camera_target_world)
    assert SCENE.box_size_m == (env.box_size_xy_m, env.box_size_xy_m, env.box_height_m)
    assert SCENE.hole_offset_box_m == (0.0, 0.0, env.box_height_m / 2)  # the top face's centre, as env.box_cuboid()
    assert SCENE.table_top_z_m == TABLE_OFFSET_M[2]
    assert (SCENE.box_x_range_m, SCENE.box_y_range_m, SCENE.box_yaw_range_rad) == (
        env.box_x_range_m, env.box_y_range_m, env.box_yaw_range_rad)
    assert SCENE.S_u_half_extents_m == env.S_u_half_extents_m


def test_cuboid_keypoints_order() -> None:
    kp = SCENE.cuboid.keypoints_box()
    assert kp.shape == (9, 3)
    np.testing.assert_allclose(kp[0], [-0.07, -0.07, -0.04])
    np.testing.assert_allclose(kp[5], [0.07, -0.07, 0.04])
    np.testing.assert_allclose(kp[8], [0.0, 0.0, 0.0])
    np.testing.assert_allclose(SCENE.cuboid.hole_world(SCENE.box_pose(0.0, -0.1, 0.2)), [0.0, -0.1, 0.88])
    with pytest.raises(ConfigError, match="size_m"):
        Cuboid(np.array([0.1, 0.0, 0.1]), np.zeros(3))


# --- keypoints ------------------------------------------------------------------------------------------------


def _render_gaussian(shape: tuple[int, int], mean_xy: np.ndarray, cov: np.ndarray, amp: float = 1.0) -> np.ndarray:
    ys, xs = np.mgrid[0 : shape[0], 0 : shape[1]].astype(np.float64)
    d = np.stack([xs - mean_xy[0], ys - mean_xy[1]], axis=-1)  # (h, w, 2)
    m = np.einsum("hwi,ij,hwj->hw", d, np.linalg.inv(cov), d)
    return amp * np.exp(-0.5 * m)


def test_fit_gaussian_recovers_anisotropic_blob() -> None:
    mean_true = np.array([20.3, 14.6])  # (x, y)
    cov_true = np.array([[4.0, 1.5], [1.5, 2.0]])
    belief = _render_gaussian((30, 40), mean_true, cov_true)
    peaks = find_peaks(belief, smoothing_sigma_px=1.0, threshold=0.1)
    assert len(peaks) == 1 and (peaks[0].row, peaks[0].col) in {(14, 20), (15, 20), (14, 21), (15, 21)}
    fit = fit_gaussian(belief, (peaks[0].row, peaks[0].col), window=10)
    assert fit is not None
    mean, cov = fit
    np.testing.assert_allclose(mean, mean_true, atol=0.02)
    np.testing.assert_allclose(cov, cov_true, atol=0.05)  # a variance, not a std
    # Stride scaling: x_img = 4 x_map + 1.5, cov_img = 16 cov_map.
    mean_img, cov_img = belief_to_image_gaussian(mean, cov, 4)
    np.testing.assert_allclose(mean_img, mean * 4 + 1.5)
    np.testing.assert_allclose(cov_img, cov * 16)
    # Variance floor on a single-cell blob, and None on an empty window.
    spike = np.zeros((9, 9))
    spike[4, 4] = 1.0
    fit_spike = fit_gaussian(spike, (4, 4), window=2, min_variance_px2=0.25)
    assert fit_spike is not None
    np.testing.assert_allclose(fit_spike[1], np.eye(2) * 0.25)
    assert fit_gaussian(np.zeros((9, 9)), (4, 4)) is None


def test_find_peaks_orders_by_strength_and_thresholds() -> None:
    belief = _render_gaussian((40, 40), np.array([10.0, 10.0]), np.eye(2) * 2.0)
    belief = np.maximum(belief, _render_gaussian((40, 40), np.array([30.0, 25.0]), np.eye(2) * 2.0, amp=0.5))
    peaks = find_peaks(belief, 1.0, 0.1)
    assert [(p.row, p.col) for p in peaks] == [(10, 10), (25, 30)]
    assert peaks[0].value > peaks[1].value
    assert find_peaks(belief, 1.0, 0.9) == []


def test_sample_keypoint_sets_matches_covariance() -> None:
    means = np.array([[10.0, 20.0], [np.nan, np.nan]])
    covs = np.array([[[9.0, 3.0], [3.0, 4.0]], np.eye(2)])
    samples = sample_keypoint_sets(means, covs, np.array([True, False]), 20000, np.random.default_rng(1))
    assert samples.shape == (20000, 2, 2)
    assert np.all(np.isnan(samples[:, 1]))
    np.testing.assert_allclose(samples[:, 0].mean(axis=0), means[0], atol=0.1)
    np.testing.assert_allclose(np.cov(samples[:, 0].T), covs[0], atol=0.3)


# --- PnP ------------------------------------------------------------------------------------------------------


@pytest.mark.parametrize("flag", [cv2.SOLVEPNP_ITERATIVE, cv2.SOLVEPNP_EPNP, cv2.SOLVEPNP_SQPNP])
def test_pnp_recovers_exact_pose(flag: int) -> None:
    rng = np.random.default_rng(3)
    view = SCENE.view()
    for _ in range(10):
        T_world_box = SCENE.sample_box_pose(rng)
        T_cam_box = view.T_cam_world @ T_world_box
        pixels = view.intrinsics.project(transform_points(T_cam_box, SCENE.cuboid.keypoints_box()))
        res = solve_pnp(SCENE.cuboid.keypoints_box(), pixels, view.intrinsics, flag)
        assert res.ok and res.T_cam_box is not None, res.reason
        assert np.linalg.norm(res.T_cam_box[:3, 3] - T_cam_box[:3, 3]) < 1e-3
        assert _rotation_angle_deg(res.T_cam_box[:3, :3], T_cam_box[:3, :3]) < 0.5
        assert res.reprojection_rmse_px < 1e-3


def test_pnp_failures_are_results() -> None:
    intr = SCENE.intrinsics()
    pts = SCENE.cuboid.keypoints_box()
    px = np.full((9, 2), np.nan)
    px[:3] = [[100, 100], [110, 100], [100, 110]]
    res = solve_pnp(pts, px, intr)
    assert not res.ok and "too few keypoints" in res.reason
    assert "supported" in solve_pnp(pts, np.zeros((9, 2)), intr, flag=cv2.SOLVEPNP_P3P).reason
    assert not solve_pnp(pts, np.zeros((5, 2)), intr).ok  # shape mismatch
    # All keypoints on one pixel: degenerate, must not raise.
    for flag in (cv2.SOLVEPNP_ITERATIVE, cv2.SOLVEPNP_EPNP, cv2.SOLVEPNP_SQPNP):
        res = solve_pnp(pts, np.full((9, 2), 50.0), intr, flag)
        assert isinstance(res.reason, str)
    # A pose behind the camera is rejected: mirror the projections through the principal point and ask for z > 5 m.
    T_cam_box = SCENE.view().T_cam_world @ SCENE.box_pose(0.0, -0.15, 0.0)
    pixels = intr.project(transform_points(T_cam_box, pts))
    res = solve_pnp(pts, pixels, intr, min_depth_m=5.0)
    assert not res.ok and "behind the camera" in res.reason
    bad_guess = solve_pnp(pts, pixels, intr, T_cam_box_guess=np.full((4, 4), np.nan))
    assert not bad_guess.ok


# --- estimate -------------------------------------------------------------------------------------------------


def test_estimate_fields_shapes_and_S_u_hat() -> None:
    T_world_box = SCENE.box_pose(0.02, -0.15, 0.1)
    means, covs, valid = _exact_gaussians(T_world_box, 4.0)
    valid[2] = False
    means[2] = np.nan
    est = _estimate(means, covs, valid, n_samples=100)
    assert not est.failed and est.reason == ""
    n = est.num_samples
    assert 50 <= n <= 100
    assert est.pose_samples_world.shape == (n, 4, 4)
    assert est.hole_samples_world.shape == (n, 3)
    assert est.mu_hole_world.shape == (3,) and est.sigma_hole_m.shape == (3,)
    assert est.keypoints_px.shape == (9, 2) and np.all(np.isnan(est.keypoints_px[2]))
    assert est.keypoint_cov_px.shape == (9, 2, 2)
    np.testing.assert_allclose(est.mu_hole_world, est.hole_samples_world.mean(axis=0))
    np.testing.assert_allclose(est.sigma_hole_m, est.hole_samples_world.std(axis=0, ddof=1))
    np.testing.assert_allclose(est.S_u_hat.center_world, est.mu_hole_world)
    np.testing.assert_allclose(est.S_u_hat.half_extents_m, SCENE.S_u_template().half_extents_m + est.sigma_hole_m)
    hole_true = SCENE.cuboid.hole_world(T_world_box)
    assert np.linalg.norm(est.mu_hole_world - hole_true) < 0.03
    # Eq. 1 with an S_u wider than the samples' spread: high at the estimate, below Phi(-1) + slack just outside
    # the matching Ŝ_u along each axis.
    wide = BoxRegion(np.zeros(3), np.array([0.03, 0.03, 0.07]), 0.0, "S_u")
    p_mu = membership_probability(est.mu_hole_world[None], est.hole_samples_world, wide)
    assert p_mu[0] > 0.5
    outside = est.mu_hole_world + np.diag(wide.half_extents_m + est.sigma_hole_m + 1e-3)  # (3, 3): one point per axis
    assert np.all(membership_probability(outside, est.hole_samples_world, wide) < 0.25)


def test_hole_spread_grows_with_keypoint_variance() -> None:
    T_world_box = SCENE.box_pose(0.05, -0.12, -0.2)
    spreads = []
    for var in (0.5, 2.0, 8.0):
        est = _estimate(*_exact_gaussians(T_world_box, var), seed=7)
        assert not est.failed, est.reason
        spreads.append(float(np.linalg.norm(est.sigma_hole_m)))
    assert spreads[0] < spreads[1] < spreads[2]
    # sigma ~ std ~ sqrt(variance): quadrupling the variance should roughly double the spread.
    assert 1.5 < spreads[1] / spreads[0] < 2.7 and 1.5 < spreads[2] / spreads[1] < 2.7


def test_estimate_failures_are_results() -> None:
    T_world_box = SCENE.box_pose(0.0, -0.15, 0.0)
    prior = SCENE.prior_region()
    means, covs, valid = _exact_gaussians(T_world_box, 4.0)
    few = valid.copy()
    few[3:] = False
    for est in (
        _estimate(means, covs, few),  # too few keypoints
        _estimate(np.full((9, 2), np.nan), covs, valid),  # non-finite means
        _estimate(means, np.zeros((9, 2, 2)), valid),  # degenerate covariances
        _estimate(means, covs, valid, min_depth_m=5.0),  # behind the camera / degenerate
        _estimate(np.full((9, 2), 50.0), covs, valid),  # collinear: PnP fails or outliers
    ):
        assert est.failed and est.reason
        np.testing.assert_allclose(est.S_u_hat.half_extents_m, prior.half_extents_m)
        np.testing.assert_allclose(est.mu_hole_world, prior.center_world)
        assert est.pose_samples_world.shape == (0, 4, 4) and est.hole_samples_world.shape == (0, 3)
        assert est.keypoints_px.shape == (9, 2) and est.keypoint_cov_px.shape == (9, 2, 2)
    # An outlier keypoint (a false peak that won its map) is dropped rather than spoiling the estimate.
    with_outlier = means.copy()
    with_outlier[3] += [60.0, -40.0]
    est = _estimate(with_outlier, covs, valid)
    assert not est.failed
    assert np.linalg.norm(est.mu_hole_world - SCENE.cuboid.hole_world(T_world_box)) < 0.04
    with pytest.raises(ConfigError, match="min_valid_samples"):
        _estimate(means, covs, valid, n_samples=10, min_valid_samples=20)


# --- detectors ------------------------------------------------------------------------------------------------


def test_simulated_detector_pipeline_and_failures() -> None:
    det = SimulatedDetector(SCENE.cuboid, SimulatedDetectorConfig(), seed=0)
    estimator = KeypointPoseEstimator(det, SCENE.cuboid)
    view = SCENE.view()
    rng = np.random.default_rng(0)
    with pytest.raises(EnvStateError):
        det.belief_maps(view)
    det.set_truth(SCENE.box_pose(0.0, -0.15, 0.0))
    maps, stride = det.belief_maps(view)
    assert maps.shape == (9, 60, 80) and maps.dtype == np.float32 and stride == 4
    est = estimator.estimate(view, SCENE.S_u_template(), SCENE.prior_region(), rng)
    assert not est.failed
    # Box behind the camera, or far out of view: a failure result, with the prior as Ŝ_u.
    for T in (SCENE.box_pose(3.0, 0.0, 0.0), SCENE.box_pose(0.0, 5.0, 0.0)):
        det.set_truth(T)
        est = estimator.estimate(view, SCENE.S_u_template(), SCENE.prior_region(), rng)
        assert est.failed and ("no keypoint" in est.reason or "too few keypoints" in est.reason)
        assert est.S_u_hat.volume_m3 == pytest.approx(SCENE.prior_region().volume_m3)
    # Every keypoint missed -> failure; too few -> failure.
    det_miss = SimulatedDetector(SCENE.cuboid, SimulatedDetectorConfig(miss_prob=1.0, false_peak_prob=0.0), seed=0)
    det_miss.set_truth(SCENE.box_pose(0.0, -0.15, 0.0))
    est = KeypointPoseEstimator(det_miss, SCENE.cuboid).estimate(view, SCENE.S_u_template(), SCENE.prior_region(), rng)
    assert est.failed
    det_some = SimulatedDetector(SCENE.cuboid, SimulatedDetectorConfig(miss_prob=0.7, false_peak_prob=0.0), seed=5)
    est_some = KeypointPoseEstimator(det_some, SCENE.cuboid, EstimatorConfig(min_keypoints=9))
    det_some.set_truth(SCENE.box_pose(0.0, -0.15, 0.0))
    est = est_some.estimate(view, SCENE.S_u_template(), SCENE.prior_region(), rng)
    assert est.failed and "too few keypoints" in est.reason


def test_configs_validate_fields() -> None:
    with pytest.raises(ConfigError, match="blob_sigma_px"):
        SimulatedDetectorConfig(blob_sigma_px=0.0)
    with pytest.raises(ConfigError, match="miss_prob"):
        SimulatedDetectorConfig(miss_prob=1.5)
    with pytest.raises(ConfigError, match="false_peak_amplitude"):
        SimulatedDetectorConfig(false_peak_amplitude=2.0)
    with pytest.raises(ConfigError, match="stride"):
        SimulatedDetectorConfig(stride=0)
    with pytest.raises(ConfigError, match="min_keypoints"):
        EstimatorConfig(min_keypoints=3)
    with pytest.raises(ConfigError, match="pnp_flag"):
        EstimatorConfig(pnp_flag=cv2.SOLVEPNP_P3P)
    with pytest.raises(ConfigError, match="min_valid_samples"):
        EstimatorConfig(n_samples=10, min_valid_samples=11)
    with pytest.raises(ConfigError, match="prior_region"):
        PoseEstimate.failure("x", "not a region")  # type: ignore[arg-type]
    BoxRegion(np.zeros(3), np.ones(3))  # the regions module is importable alongside


def test_simulated_detector_calibration() -> None:
    stats = calibrate(n_trials=50, seed=0)
    err = stats["hole_error_cm"]
    assert isinstance(err, dict)
    print(
        f"\nsimulated DOPE, 50 trials: hole error mean {err['mean']:.2f} cm, median {err['median']:.2f} cm, "
        f"p90 {err['p90']:.2f} cm; coverage {stats['coverage']:.2f}; volume ratio {stats['volume_ratio']:.1f}; "
        f"sigma {stats['sigma_cm']} cm; failures {stats['failures']}"
    )
    assert stats["coverage"] >= 0.9  # type: ignore[operator]
    assert 1.5 <= err["mean"] <= 5.0
    assert stats["n_trials"] == 50


def test_a_summary_with_no_successful_trial_has_null_figures_and_is_strict_json() -> None:
    """Where every trial failed, the figures over successful trials are None, not NaN (which strict JSON readers such
    as jq or a browser refuse); coverage and failures are still counted."""
    import json

    from guapo_robosuite.perception.metrics import calibration_summary

    failed = {"failed": True, "reason": "too few keypoints detected: 3", "hole_error_cm": None, "covered": True,
              "volume_ratio": None, "sigma_cm": None}
    summary = calibration_summary([failed, failed])
    assert summary["hole_error_cm"] == {"mean": None, "median": None, "p90": None}
    assert summary["volume_ratio"] is None and summary["sigma_cm"] is None
    assert summary["coverage"] == 1.0 and summary["failures"] == 2 and summary["n_trials"] == 2
    assert summary["failure_reasons"] == {"too few keypoints detected": 2}
    json.dumps(summary, allow_nan=False)
    ok = dict(failed, failed=False, hole_error_cm=2.0, volume_ratio=30.0, sigma_cm=[1.0, 1.0, 2.0])
    assert calibration_summary([failed, ok])["hole_error_cm"] == {"mean": 2.0, "median": 2.0, "p90": 2.0}
