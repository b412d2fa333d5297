"""Does the frozen β-VAE latent locate the hole? A linear probe of π_RL's state (``guapo probe-latent``).

Inside Ŝ_u, π_RL sees only φ = [μ(wrist image, joint velocities), joint velocities] (paper §IV-C). If the hole's
position relative to the peg tip can be read from φ, a policy on φ can centre the peg; if not, it can only search.
This probe measures that directly:

1. For ``box_poses`` box poses (env resets from a training-side seed), drive the peg tip with the attractor to
   ``frames_per_pose`` targets o + δ around the hole opening o, δ uniform in S_u's upper half
   (|δ_x|, |δ_y| ≤ ``lateral_range_m``, 0 ≤ δ_z ≤ ``height_max_m``, world frame), and record the wrist frame,
   the joint velocities and the reached offset d = p_tip − o (world frame, metres).
2. Encode each frame with the frozen encoder (μ), and fit a ridge regression d ≈ W [μ, q̇] + b on the frames of the
   training box poses (features z-scored on that split; the ridge weight chosen by leave-one-pose-out
   cross-validation on the training poses).
3. Report, on the held-out box poses, the lateral error ‖d̂_xy − d_xy‖ (RMSE and median, mm), the vertical error
   |d̂_z − d_z| (RMSE and median, mm), and the same for a baseline that predicts the training mean of d.

The hand holds its orientation (``hold_orientation``), so world x, y are also the hand's lateral axes. Use
training-side seeds only (the default is not one that ``guapo evaluate`` uses).
"""

from __future__ import annotations

import time
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from guapo_robosuite.config import MAX_SEED, Config, setting
from guapo_robosuite.keys import JOINT_VEL_KEY, WRIST_IMAGE_KEY

FloatArray = NDArray[np.float64]

#: Candidate ridge weights (on z-scored features), picked by leave-one-pose-out cross-validation.
RIDGE_ALPHAS: tuple[float, ...] = (1e-2, 1e-1, 1.0, 10.0, 100.0, 1000.0)
#: A target counts as reached within this distance of the tip, metres.
REACH_TOLERANCE_M = 0.0015


@dataclass(frozen=True)
class ProbeConfig(Config):
    """Sampling, split and regression settings of :func:`probe_latent`."""

    box_poses: int = setting(12, low=2, high=10_000)
    """Number of box poses (env resets), each a group of the train/test split; at least 2 (one to fit, one to
    test)."""
    frames_per_pose: int = setting(40, low=1, high=10_000)
    """Tip targets, hence frames, per box pose."""
    lateral_range_m: float = setting(0.015, low=0.0, high=1.0, high_open=True)
    """Largest |δ_x|, |δ_y| of a target from the hole opening, world frame, metres (S_u's lateral half-extent)."""
    height_max_m: float = setting(0.04, low=0.0, high=1.0, high_open=True)
    """Largest height δ_z of a target above the opening, metres (S_u's vertical half-extent)."""
    max_steps_per_target: int = setting(40, low=1, high=100_000)
    """Most 20 Hz steps spent driving the tip to one target; the frame is taken where the tip then is."""
    test_fraction: float = setting(0.25, low=0.0, low_open=True, high=1.0, high_open=True)
    """Fraction of box poses held out for the error report, in (0, 1); at least one pose each side."""
    seed: int = setting(200, low=0, high=MAX_SEED)
    """Seed of the box poses and the targets (a training-side seed)."""
    env_kwargs: Mapping[str, Any] = field(default_factory=dict)
    """Extra PegInHole settings (e.g. ``PegInHoleConfig.TILTED_WRIST_CAMERA``)."""


def _drive_to(env: Any, attractor: Any, target_world: FloatArray, max_steps: int) -> dict[str, Any]:
    """Step the attractor towards ``target_world`` (peg tip, world metres) until reached or ``max_steps``; the last obs."""
    obs: dict[str, Any] = {}
    for _ in range(max_steps):
        tip = env.peg_tip_pos_world
        if obs and np.linalg.norm(tip - target_world) < REACH_TOLERANCE_M:
            break
        obs, _, _, _ = env.step(attractor.action(tip, target_world))
    return obs


def collect_probe_frames(config: ProbeConfig) -> dict[str, NDArray[Any]]:
    """Frames around the opening: ``images`` (N, 64, 64, 3) uint8, ``joint_vel`` (N, 7) rad/s, ``offset_m`` (N, 3)
    tip − opening (world frame, metres), ``pose`` (N,) the box-pose index of each frame."""

    from guapo_robosuite.controllers.attractor import Attractor
    from guapo_robosuite.environments.make import make_peg_in_hole

    cfg = config
    kwargs = {"horizon": 10**6, **dict(cfg.env_kwargs)}
    env = make_peg_in_hole(seed=cfg.seed, box_placement="random", ignore_done=True, **kwargs)
    rng = np.random.default_rng(cfg.seed)
    attractor = Attractor()
    images, jvs, offsets, poses = [], [], [], []
    try:
        for pose in range(cfg.box_poses):
            env.reset()
            hole = env.hole_pos_world
            # first come down over the opening from the start pose (far outside S_u)
            _drive_to(env, attractor, hole + np.array([0.0, 0.0, cfg.height_max_m]), 200)
            for _ in range(cfg.frames_per_pose):
                delta = np.array([
                    rng.uniform(-cfg.lateral_range_m, cfg.lateral_range_m),
                    rng.uniform(-cfg.lateral_range_m, cfg.lateral_range_m),
                    rng.uniform(0.0, cfg.height_max_m),
                ])
                obs = _drive_to(env, attractor, hole + delta, cfg.max_steps_per_target)
                images.append(np.asarray(obs[WRIST_IMAGE_KEY], dtype=np.uint8))
                jvs.append(np.asarray(obs[JOINT_VEL_KEY], dtype=np.float64))
                offsets.append(env.peg_tip_pos_world - hole)
                poses.append(pose)
    finally:
        env.close_renderers()
        env.close()
    return {
        "images": np.stack(images),
        "joint_vel": np.stack(jvs),
        "offset_m": np.stack(offsets),
        "pose": np.asarray(poses, dtype=np.int64),
    }


def _ridge_fit(X: FloatArray, Y: FloatArray, alpha: float) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
    """(W, b, mean, std) of Y ≈ ((X − mean) / std) W + b, ridge weight ``alpha`` on W (not on b)."""
    mean = X.mean(axis=0)
    std = X.std(axis=0)
    std[std < 1e-8] = 1.0
    Z = (X - mean) / std
    b = Y.mean(axis=0)
    W = np.linalg.solve(Z.T @ Z + alpha * np.eye(Z.shape[1]), Z.T @ (Y - b))
    return W, b, mean, std


def _ridge_predict(model: tuple[FloatArray, FloatArray, FloatArray, FloatArray], X: FloatArray) -> FloatArray:
    W, b, mean, std = model
    return np.asarray(((X - mean) / std) @ W + b)


def _errors_mm(pred_m: FloatArray, true_m: FloatArray) -> dict[str, float]:
    """Lateral and vertical errors of predicted offsets (N, 3), millimetres."""
    err = (pred_m - true_m) * 1000.0
    lateral = np.linalg.norm(err[:, :2], axis=1)
    vertical = np.abs(err[:, 2])
    return {
        "lateral_rmse_mm": float(np.sqrt(np.mean(lateral**2))),
        "lateral_median_mm": float(np.median(lateral)),
        "x_rmse_mm": float(np.sqrt(np.mean(err[:, 0] ** 2))),
        "y_rmse_mm": float(np.sqrt(np.mean(err[:, 1] ** 2))),
        "vertical_rmse_mm": float(np.sqrt(np.mean(vertical**2))),
        "vertical_median_mm": float(np.median(vertical)),
    }


def fit_and_score(features: FloatArray, offset_m: FloatArray, pose: NDArray[np.int64], test_poses: NDArray[np.int64]) -> dict[str, Any]:
    """Ridge probe from ``features`` (N, F) to ``offset_m`` (N, 3), fitted on the poses not in ``test_poses``."""
    test = np.isin(pose, test_poses)
    X_tr, Y_tr, g_tr = features[~test], offset_m[~test], pose[~test]
    X_te, Y_te = features[test], offset_m[test]
    groups = np.unique(g_tr)
    cv: dict[str, float | None] = {}
    for alpha in RIDGE_ALPHAS:
        sq = []
        for g in groups if len(groups) > 1 else []:
            model = _ridge_fit(X_tr[g_tr != g], Y_tr[g_tr != g], alpha)
            sq.append(np.sum((_ridge_predict(model, X_tr[g_tr == g]) - Y_tr[g_tr == g]) ** 2, axis=1))
        cv[repr(alpha)] = float(np.sqrt(np.mean(np.concatenate(sq)))) * 1000.0 if sq else None
    best = min(RIDGE_ALPHAS, key=lambda a: cv[repr(a)] or 0.0) if len(groups) > 1 else 1.0
    model = _ridge_fit(X_tr, Y_tr, best)
    baseline = np.broadcast_to(Y_tr.mean(axis=0), Y_te.shape)
    return {
        "ridge_alpha": best,
        "cv_rmse_mm_by_alpha": cv,
        "train_frames": int((~test).sum()),
        "test_frames": int(test.sum()),
        "probe": _errors_mm(_ridge_predict(model, X_te), Y_te),
        "probe_train": _errors_mm(_ridge_predict(model, X_tr), Y_tr),
        "mean_baseline": _errors_mm(baseline, Y_te),
    }


def probe_latent(encoder: Any, config: ProbeConfig | None = None, encoder_path: str | None = None) -> dict[str, Any]:
    """Run the probe (module docstring) with ``encoder`` (a :class:`~guapo_robosuite.vae.frozen.FrozenEncoder`,
    or the path of a ``guapo train-vae`` checkpoint); a JSON-ready result."""
    from guapo_robosuite.environments.config import PegInHoleConfig
    from guapo_robosuite.environments.tasks import DEFAULT_TASK, task_config, task_name_of

    cfg = config if config is not None else ProbeConfig()
    if isinstance(encoder, (str, bytes)) or hasattr(encoder, "__fspath__"):
        from guapo_robosuite.vae.frozen import FrozenEncoder

        encoder_path = str(encoder)
        encoder = FrozenEncoder.load(encoder_path)
    start = time.perf_counter()
    frames = collect_probe_frames(cfg)
    collect_s = time.perf_counter() - start
    mu = np.asarray(encoder(frames["images"], frames["joint_vel"].astype(np.float32)), dtype=np.float64)
    features = np.concatenate([mu, frames["joint_vel"]], axis=1)
    rng = np.random.default_rng(cfg.seed + 1)
    n_test = min(cfg.box_poses - 1, max(1, int(round(cfg.test_fraction * cfg.box_poses))))
    test_poses = np.sort(rng.choice(cfg.box_poses, size=n_test, replace=False))
    result = fit_and_score(features, frames["offset_m"], frames["pose"], test_poses)
    env_fields = dict(cfg.env_kwargs)
    env_cfg = task_config(env_fields.pop("task", DEFAULT_TASK),
                          **{k: v for k, v in env_fields.items() if k in PegInHoleConfig.__dataclass_fields__})
    off = frames["offset_m"]
    return {
        "frame": "world (tip minus hole opening)",
        "task": task_name_of(env_cfg),
        "camera": {
            "wrist_camera_pos_hand_m": list(env_cfg.wrist_camera_pos_hand_m),
            "wrist_camera_tilt_deg": env_cfg.wrist_camera_tilt_deg,
            "wrist_camera_fovy_deg": env_cfg.wrist_camera_fovy_deg,
        },
        "encoder": {"path": encoder_path, "latent_dim": int(mu.shape[1])},
        "settings": cfg.to_dict(),
        "test_poses": [int(p) for p in test_poses],
        "offset_range_mm": {"min": (off.min(axis=0) * 1000).round(2).tolist(), "max": (off.max(axis=0) * 1000).round(2).tolist()},
        "collect_seconds": round(collect_s, 2),
        **result,
    }


def format_probe(result: Mapping[str, Any]) -> str:
    """Two lines: the probe's and the mean baseline's held-out errors."""
    lines = [f"camera {result['camera']}; {result['train_frames']} train / {result['test_frames']} test frames, "
             f"ridge alpha {result['ridge_alpha']}"]
    for name in ("probe", "mean_baseline"):
        e = result[name]
        lines.append(
            f"{name:13s}: lateral RMSE {e['lateral_rmse_mm']:.2f} mm (median {e['lateral_median_mm']:.2f}), "
            f"vertical RMSE {e['vertical_rmse_mm']:.2f} mm (median {e['vertical_median_mm']:.2f})"
        )
    return "\n".join(lines)


def wrist_contact_sheet(
    path: str, offsets_m: list[tuple[float, float, float]], mounts: Mapping[str, Mapping[str, Any]], seed: int = 200,
    scale: int = 3,
) -> str:
    """A PNG of wrist frames: one row per mount (PegInHole settings), one column per tip offset from the opening
    (world frame, metres), each frame enlarged ``scale`` times (nearest neighbour); written atomically."""
    import io

    from PIL import Image, ImageDraw

    from guapo_robosuite.controllers.attractor import Attractor
    from guapo_robosuite.environments.make import make_peg_in_hole
    from guapo_robosuite.io.atomic import atomic_write_bytes

    rows = []
    for label, kwargs in mounts.items():
        env = make_peg_in_hole(seed=seed, box_placement="fixed", ignore_done=True, horizon=10**6, **dict(kwargs))
        env.reset()
        attractor = Attractor()
        row = []
        try:
            for off in offsets_m:
                _drive_to(env, attractor, env.hole_pos_world + np.asarray(off), 150)
                img = Image.fromarray(env.render_wrist()).resize((64 * scale, 64 * scale), Image.Resampling.NEAREST)
                ImageDraw.Draw(img).text((3, 3), f"{label} d=({off[0]*1000:.0f},{off[1]*1000:.0f},{off[2]*1000:.0f})mm",
                                         fill=(0, 0, 0))
                row.append(np.asarray(img))
        finally:
            env.close_renderers()
            env.close()
        rows.append(np.concatenate(row, axis=1))
    buf = io.BytesIO()
    Image.fromarray(np.concatenate(rows, axis=0)).save(buf, format="PNG")
    atomic_write_bytes(path, buf.getvalue())
    return path
