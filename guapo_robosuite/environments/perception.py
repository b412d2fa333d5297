"""Perception on the PegInHole env: the "Run perception" line of Algorithm 1 (§III-A, §IV-A).

:class:`EnvPerception` renders the env's workspace camera, runs the keypoint pose estimator with the
chosen detector and returns a :class:`PoseEstimate` (pose samples, hole samples, μ̂_hole, σ, Ŝ_u).
A failure (too few keypoints, PnP failure, box out of view...) is a result, not an exception: its Ŝ_u
is the env's documented wide prior region (:attr:`PegInHole.prior_region`) and μ̂_hole is its centre.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from guapo_robosuite.errors import ConfigError
from guapo_robosuite.geometry.regions import BoxRegion
from guapo_robosuite.perception.camera import GlobalCameraView
from guapo_robosuite.perception.cuboid import Cuboid
from guapo_robosuite.perception.detectors import Detector, KeypointPoseEstimator, SimulatedDetector
from guapo_robosuite.perception.estimate import EstimatorConfig, PoseEstimate

if TYPE_CHECKING:
    from guapo_robosuite.environments.peg_in_hole import PegInHole

#: Detector names, as ``--detector`` takes them.
DETECTORS: tuple[str, ...] = ("learned", "simulated")


def make_detector(name: str, cuboid: Cuboid, seed: int | None = None) -> Detector:
    """``"simulated"``: belief maps synthesised around the true keypoints; ``"learned"``: the trained CNN."""
    if name == "simulated":
        return SimulatedDetector(cuboid, seed=seed)
    if name == "learned":
        from guapo_robosuite.perception.learned import LearnedDetector

        return LearnedDetector()
    raise ConfigError(f"unknown detector {name!r}; choose one of {list(DETECTORS)}")


class EnvPerception:
    """Runs the perception pipeline on an env's workspace camera.

    Args:
        env: the PegInHole env (its cuboid model, camera and prior region are used).
        detector: a detector name from :data:`DETECTORS` or a :class:`Detector`.
        seed: seeds the detector's noise (simulated) and the keypoint sampling.
        config: the estimator settings (number of samples, thresholds).
    """

    def __init__(
        self, env: PegInHole, detector: str | Detector, seed: int | None = None, config: EstimatorConfig | None = None
    ):
        self.cuboid = env.box_cuboid()
        self.detector = make_detector(detector, self.cuboid, seed) if isinstance(detector, str) else detector
        self.detector_name = detector if isinstance(detector, str) else type(detector).__name__
        self.estimator = KeypointPoseEstimator(self.detector, self.cuboid, config)
        self.rng = np.random.default_rng(seed)
        half = np.array(env.config.S_u_half_extents_m)
        self.S_u_template = BoxRegion(np.zeros(3), half, 0.0, name="S_u")

    def reseed(self, seed: int) -> None:
        """Restart the sampling (and, for the simulated detector, noise) streams from ``seed``."""
        self.rng = np.random.default_rng(seed)
        if isinstance(self.detector, SimulatedDetector):
            self.detector.reseed(seed + 1)

    def estimate(self, env: PegInHole, view: GlobalCameraView | None = None) -> PoseEstimate:
        """Estimate the hole, Ŝ_u and their uncertainty from ``view`` (rendered now if not given; the simulated
        detector reads no pixel, only the camera's intrinsics and pose, so for it the frame is not drawn: the same
        estimate without the workspace camera's renderer and its 320×240 full-scene frame)."""
        simulated = isinstance(self.detector, SimulatedDetector)
        view = env.global_view(render=not simulated) if view is None else view
        if isinstance(self.detector, SimulatedDetector):
            self.detector.set_truth(env.T_world_box)
        return self.estimator.estimate(view, self.S_u_template, env.prior_region, self.rng)
