"""Validation of the learned detector (paper §IV-A, §V-B): the figures of
:func:`~guapo_robosuite.perception.detectors.calibrate` for any list of trials, the full pipeline on fresh resets of
the real PegInHole env, and the keypoint pixel error on held-out randomised renders.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import torch
from numpy.typing import NDArray

from guapo_robosuite.environments.config import PegInHoleConfig
from guapo_robosuite.geometry.validation import check_int
from guapo_robosuite.perception.cuboid import NUM_KEYPOINTS, Cuboid
from guapo_robosuite.perception.detectors import KeypointPoseEstimator
from guapo_robosuite.perception.estimate import EstimatorConfig, PoseEstimate
from guapo_robosuite.perception.learned import BeliefNet, LearnedDetector, to_input

FloatArray = NDArray[np.float64]


def summarize_estimates(
    estimates: list[PoseEstimate], holes_true_world: list[FloatArray], S_u_half_extents_m: FloatArray
) -> dict[str, Any]:
    """The figures of :func:`~guapo_robosuite.perception.detectors.calibrate`, for any list of trials.

    ``hole_error_cm`` {mean, median, p90} of |mu_hole - h_true| over successful trials; ``coverage``: fraction of
    all trials with ``S_u_hat ⊇ S_u_true`` (a failure returns the prior, which covers); ``volume_ratio``: mean
    vol(Ŝ_u)/vol(S_u) over successes; ``sigma_cm``: mean per-axis sigma over successes; ``failures`` and
    ``failure_reasons`` (reason prefix -> count); ``n_trials``.
    """
    from guapo_robosuite.geometry.regions import BoxRegion
    from guapo_robosuite.perception.metrics import calibration_summary, trial_record

    half = np.asarray(S_u_half_extents_m, dtype=np.float64)
    records = [
        trial_record(est, np.asarray(hole), BoxRegion(np.asarray(hole, dtype=np.float64), half, 0.0, "S_u"))
        for est, hole in zip(estimates, holes_true_world)
    ]
    return calibration_summary(records)


def evaluate_on_env(
    detector: LearnedDetector,
    n_trials: int,
    env_seed: int,
    estimator_config: EstimatorConfig | None = None,
    task_config: PegInHoleConfig | None = None,
    progress: bool = False,
) -> dict[str, Any]:
    """Full pipeline on fresh resets of the real PegInHole env (``robosuite.make(..., seed=env_seed)``).

    Each trial: ``env.reset()`` (random box pose), render the workspace camera, run
    ``KeypointPoseEstimator(detector, env.box_cuboid()).estimate(view, env.S_u, env.prior_region, rng)``.
    Returns :func:`summarize_estimates` plus ``env_seed`` and the per-trial hole errors (cm, NaN on failure).
    """
    from guapo_robosuite.environments.make import make_peg_in_hole

    check_int("n_trials", n_trials, 1)
    cfg = (task_config if task_config is not None else PegInHoleConfig()).replace(use_wrist_camera=False)
    env = make_peg_in_hole(cfg, seed=env_seed)
    rng = np.random.default_rng(env_seed)
    estimates: list[PoseEstimate] = []
    holes: list[FloatArray] = []
    try:
        estimator = KeypointPoseEstimator(detector, env.box_cuboid(), estimator_config)
        iterator: Any = range(n_trials)
        if progress:
            from tqdm import tqdm

            iterator = tqdm(iterator, desc="validating (PegInHole)", unit="trial", dynamic_ncols=True)
        for _ in iterator:
            env.reset()
            est = estimator.estimate(env.global_view(), env.S_u, env.prior_region, rng)
            estimates.append(est)
            holes.append(np.array(env.hole_pos_world))
    finally:
        env.close_renderers()
        env.close()
    out = summarize_estimates(estimates, holes, np.array(cfg.S_u_half_extents_m))
    out["env_seed"] = env_seed
    out["per_trial_hole_error_cm"] = [
        None if e.failed else round(100.0 * float(np.linalg.norm(e.mu_hole_world - h)), 3)
        for e, h in zip(estimates, holes)
    ]
    return out


def keypoint_figures(
    net: BeliefNet, images: torch.Tensor, keypoints_px: FloatArray, visible: NDArray[np.bool_],
    roi_px: tuple[int, int, int, int], stride_px: int, image_size_px: tuple[int, int],
) -> dict[str, Any]:
    """Keypoint pixel error (strongest peak + Gaussian fit, as the estimator) on held-out randomised renders."""
    from guapo_robosuite.perception.detectors import SimulatedDetector

    estimator = KeypointPoseEstimator(
        SimulatedDetector(Cuboid(np.ones(3), np.zeros(3))), Cuboid(np.ones(3), np.zeros(3))
    )  # only keypoint_gaussians() is used
    W, H = image_size_px
    S = stride_px
    errors: list[float] = []
    detected = 0
    net.eval()
    with torch.no_grad():
        for i0 in range(0, images.shape[0], 32):
            out = net(to_input(images[i0:i0 + 32]))[-1].numpy()  # (b, 9, h/S, w/S)
            for j in range(out.shape[0]):
                full = np.zeros((NUM_KEYPOINTS, -(-H // S), -(-W // S)), dtype=np.float32)
                full[:, roi_px[1] // S:roi_px[1] // S + out.shape[2], roi_px[0] // S:roi_px[0] // S + out.shape[3]] = out[j]
                g = estimator.keypoint_gaussians(full, S)
                vis = visible[i0 + j]
                ok = vis & g.valid
                detected += int(ok.sum())
                errors.extend(np.linalg.norm(g.means_px[ok] - keypoints_px[i0 + j][ok], axis=1).tolist())
    e = np.array(errors) if errors else np.array([np.nan])
    n_vis = int(visible.sum())
    return {
        "keypoint_error_px": {"mean": float(np.mean(e)), "median": float(np.median(e)),
                              "p90": float(np.percentile(e, 90))},
        "detection_rate": detected / n_vis if n_vis else float("nan"),
        "n_images": int(images.shape[0]),
    }


__all__ = ["evaluate_on_env", "keypoint_figures", "summarize_estimates"]
