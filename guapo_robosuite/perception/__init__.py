"""DOPE-style keypoint pose estimation with uncertainty, and the uncertain region Ŝ_u (paper §III-A, §IV-A).

Pipeline: belief maps (a :class:`Detector`) -> peaks -> one 2-D Gaussian per keypoint -> ``n`` sampled keypoint
sets -> ``n`` PnP poses -> hole-opening samples -> diagonal 3-D Gaussian -> Ŝ_u (:class:`PoseEstimate`).
This package is inference only: its modules (the learned detector's network and weights, ``learned``, included)
import neither the env, robosuite nor MuJoCo; regions are :class:`~guapo_robosuite.geometry.regions.BoxRegion`.
tests/test_architecture.py checks it, also in a fresh interpreter that loads them without the package's
``__init__``; importing them as part of the package still imports robosuite, through ``guapo_robosuite/__init__``,
which registers PegInHole. Perception run on the env is :mod:`guapo_robosuite.environments.perception`; the learned
detector's training, which renders the env, is :mod:`guapo_robosuite.perception_training`.
"""

from guapo_robosuite.perception.camera import (
    CameraIntrinsics,
    GlobalCameraView,
    invert_transform,
    look_at_T_world_cam,
    mujoco_cam_to_opencv,
    transform_points,
)
from guapo_robosuite.perception.cuboid import CENTROID_INDEX, NUM_KEYPOINTS, Cuboid
from guapo_robosuite.perception.detectors import (
    CalibrationScene,
    Detector,
    KeypointGaussians,
    KeypointPoseEstimator,
    SimulatedDetector,
    SimulatedDetectorConfig,
    calibrate,
)
from guapo_robosuite.perception.estimate import (
    EstimatorConfig,
    PoseEstimate,
    estimate_from_gaussians,
    membership_probability,
)
from guapo_robosuite.perception.keypoints import (
    Peak,
    belief_to_image_gaussian,
    find_peaks,
    fit_gaussian,
    floor_covariance,
    sample_keypoint_sets,
)
from guapo_robosuite.perception.pnp import MIN_POINTS, SUPPORTED_FLAGS, PnPResult, solve_pnp

__all__ = [
    "CENTROID_INDEX",
    "MIN_POINTS",
    "NUM_KEYPOINTS",
    "SUPPORTED_FLAGS",
    "CalibrationScene",
    "CameraIntrinsics",
    "Cuboid",
    "Detector",
    "EstimatorConfig",
    "GlobalCameraView",
    "KeypointGaussians",
    "KeypointPoseEstimator",
    "Peak",
    "PnPResult",
    "PoseEstimate",
    "SimulatedDetector",
    "SimulatedDetectorConfig",
    "belief_to_image_gaussian",
    "calibrate",
    "estimate_from_gaussians",
    "find_peaks",
    "fit_gaussian",
    "floor_covariance",
    "invert_transform",
    "look_at_T_world_cam",
    "membership_probability",
    "mujoco_cam_to_opencv",
    "sample_keypoint_sets",
    "solve_pnp",
    "transform_points",
]
