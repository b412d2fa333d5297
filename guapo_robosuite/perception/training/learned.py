"""Training of the learned belief-map detector on domain-randomised renders (paper §IV-A).

The network, the input window, the pixel convention and the checkpoint format are those of
:mod:`guapo_robosuite.perception.learned` (inference); the renders come from
:class:`~guapo_robosuite.perception.training.synthetic.PerceptionScene`. The input window ``roi_px`` is computed
once by :func:`placement_roi_px` and stored in the checkpoint.

Training targets use the inference pixel convention: a keypoint at image pixel ``(x, y)`` sits at window-map
coordinates

    u = (x - x0 - (S - 1) / 2) / S,        v = (y - y0 - (S - 1) / 2) / S,

and its target map is ``B(r, c) = exp(-((c - u)² + (r - v)²) / (2 sigma²))`` with ``sigma = blob_sigma_cells``
(belief cells). Occluded or out-of-frame keypoints get an all-zero map. Every stage of
:class:`~guapo_robosuite.perception.learned.BeliefNet` is supervised:

    loss = sum_stages mean_{n,k,r,c} (1 + alpha B) (B_hat - B)²

(a foreground-weighted MSE, ``alpha = foreground_weight``; Adam with cosine learning-rate decay).

Interruption and resume (:func:`train_perception`, ``guapo train-perception --resume``): an unfinished run keeps
its partial state in ``<out>.partial/`` -- the config, the renders in chunk files of :data:`RENDER_CHUNK_IMAGES`
images, and after every epoch the full training state (network, optimiser, schedule and generator states; tensors
and plain data only, read with ``weights_only=True``). Every file is written atomically, so a kill loses at most
one chunk of renders or one epoch, and a resumed run (same config, CPU, same ``torch_threads``) ends with weights
bit-identical to an uninterrupted run's. The weights and their ``.json`` sidecar are written atomically at the end
(sidecar first, weights last) and the partial folder is then removed.
"""

from __future__ import annotations

import glob
import hashlib
import io
import json
import math
import os
import platform
import shutil
import time
from dataclasses import fields
from pathlib import Path
from typing import Any

import numpy as np
import torch
from numpy.typing import NDArray

from guapo_robosuite.environments.config import PegInHoleConfig
from guapo_robosuite.errors import ConfigError, DataFileError
from guapo_robosuite.geometry.validation import check_int
from guapo_robosuite.io.atomic import atomic_write_bytes, atomic_write_json, remove_stale_temp_files
from guapo_robosuite.perception.camera import CameraIntrinsics, invert_transform, look_at_T_world_cam, transform_points
from guapo_robosuite.perception.cuboid import NUM_KEYPOINTS, Cuboid
from guapo_robosuite.perception.detectors import KeypointPoseEstimator
from guapo_robosuite.perception.estimate import EstimatorConfig, PoseEstimate

# the network, its input transform and its checkpoint bytes are the inference module's own: training feeds the
# network exactly as LearnedDetector does, and writes the file load_checkpoint reads
from guapo_robosuite.perception.learned import (
    _INPUT_MEAN,
    _INPUT_STD,
    BeliefNet,
    LearnedDetector,
    PerceptionTrainingConfig,
    _checkpoint_bytes,
    _prepare_window,
    _to_input,
    save_checkpoint,
)

FloatArray = NDArray[np.float64]

#: Validation on the real PegInHole env uses ``robosuite.make(..., seed=VAL_ENV_SEED_BASE + seed)``; training data
#: come from ``np.random.default_rng([seed, 0])`` and the randomised validation images from ``[seed, 1]``.
VAL_ENV_SEED_BASE = 1_000_000


# ----------------------------------------------------------------------------------------------
# geometry of the input window
# ----------------------------------------------------------------------------------------------
def placement_roi_px(
    task_config: PegInHoleConfig,
    box_xy_widen_m: float,
    box_yaw_widen_rad: float,
    margin_px: int,
    align_px: int,
) -> tuple[int, int, int, int]:
    """The fixed input window ``(x0, y0, w, h)`` (full-image pixels) that holds every reachable keypoint.

    The box corners and centroid are projected through the nominal workspace camera for a grid of box poses
    spanning the widened placement ranges; their bounding box is grown by ``margin_px`` and snapped outwards to
    multiples of ``align_px`` (``x0, y0, w, h`` all multiples), then clipped to the image.
    """
    c = task_config
    W, H = c.global_camera_width_px, c.global_camera_height_px
    intr = CameraIntrinsics.from_fovy(c.global_camera_fovy_deg, W, H)
    T_cam_world = invert_transform(look_at_T_world_cam(c.global_camera_pos_world, c.global_camera_target_world))
    cuboid = Cuboid(np.array([c.box_size_xy_m, c.box_size_xy_m, c.box_height_m]), np.zeros(3))
    z = TABLE_TOP_Z_M + c.box_height_m / 2
    pts = []
    for x in np.linspace(c.box_x_range_m[0] - box_xy_widen_m, c.box_x_range_m[1] + box_xy_widen_m, 5):
        for y in np.linspace(c.box_y_range_m[0] - box_xy_widen_m, c.box_y_range_m[1] + box_xy_widen_m, 5):
            for yaw in np.linspace(c.box_yaw_range_rad[0] - box_yaw_widen_rad,
                                   c.box_yaw_range_rad[1] + box_yaw_widen_rad, 9):
                T = np.eye(4)
                T[:3, :3] = [[math.cos(yaw), -math.sin(yaw), 0.0], [math.sin(yaw), math.cos(yaw), 0.0], [0, 0, 1]]
                T[:3, 3] = [x, y, z]
                pts.append(intr.project(transform_points(T_cam_world @ T, cuboid.keypoints_box())))
    p = np.concatenate(pts)  # (n, 2)
    if not np.all(np.isfinite(p)):
        raise ConfigError("the placement area is not in front of the workspace camera")
    lo = np.floor((p.min(axis=0) - margin_px) / align_px) * align_px
    hi = np.ceil((p.max(axis=0) + margin_px + 1) / align_px) * align_px
    lo = np.maximum(lo, 0)
    hi = np.minimum(hi, [W // align_px * align_px, H // align_px * align_px])
    x0, y0 = int(lo[0]), int(lo[1])
    w, h = int(hi[0] - lo[0]), int(hi[1] - lo[1])
    if w < align_px or h < align_px:
        raise ConfigError("the placement area does not project into the workspace image")
    return x0, y0, w, h


#: The PegInHole table top height, metres (``TABLE_OFFSET_M[2]`` of the env).
TABLE_TOP_Z_M = 0.8


def keypoint_targets(
    keypoints_px: FloatArray,
    visible: NDArray[np.bool_],
    roi_px: tuple[int, int, int, int],
    stride_px: int,
    sigma_cells: float,
) -> NDArray[np.float32]:
    """Target belief maps for the window, (N, 9, h / S, w / S) float32 (formula in the module docstring).

    Args:
        keypoints_px: (N, 9, 2) keypoints, full-image pixels.
        visible: (N, 9) bool; invisible keypoints get zero maps.
        roi_px: the input window ``(x0, y0, w, h)``, full-image pixels, multiples of ``stride_px``.
        stride_px: image pixels per belief cell ``S``.
        sigma_cells: blob std, belief cells.
    """
    x0, y0, w, h = roi_px
    S = stride_px
    hh, ww = h // S, w // S
    off = (S - 1) / 2.0
    u = (keypoints_px[..., 0] - x0 - off) / S  # (N, 9) window-map column
    v = (keypoints_px[..., 1] - y0 - off) / S  # (N, 9) window-map row
    cols = np.arange(ww, dtype=np.float64)
    rows = np.arange(hh, dtype=np.float64)
    inv = 1.0 / (2.0 * sigma_cells**2)
    gx = np.exp(-((cols[None, None, :] - np.nan_to_num(u)[..., None]) ** 2) * inv)  # (N, 9, ww)
    gy = np.exp(-((rows[None, None, :] - np.nan_to_num(v)[..., None]) ** 2) * inv)  # (N, 9, hh)
    maps = gy[..., :, None] * gx[..., None, :]  # (N, 9, hh, ww)
    maps *= np.asarray(visible, dtype=np.float64)[..., None, None]
    maps[maps < 1e-6] = 0.0  # no float32 denormals (they make CPU arithmetic ~10x slower)
    return maps.astype(np.float32)


# ----------------------------------------------------------------------------------------------
# augmentation
# ----------------------------------------------------------------------------------------------
def _augment(x01: torch.Tensor, gen: torch.Generator) -> torch.Tensor:
    """Photometric augmentation of (B, 3, h, w) images in [0, 1]: contrast, brightness, channel gain, noise."""
    b = x01.shape[0]

    def u(lo: float, hi: float, *shape: int) -> torch.Tensor:
        return lo + (hi - lo) * torch.rand(*shape, generator=gen)

    mean = x01.mean(dim=(1, 2, 3), keepdim=True)
    x = (x01 - mean) * u(0.6, 1.4, b, 1, 1, 1) + mean  # contrast
    x = x * u(0.9, 1.1, b, 3, 1, 1) + u(-0.15, 0.15, b, 1, 1, 1)  # channel gain, brightness
    x = x + u(0.0, 0.04, b, 1, 1, 1) * torch.randn(x.shape, generator=gen)  # pixel noise
    return x.clamp(0.0, 1.0)


# ----------------------------------------------------------------------------------------------
# validation (definitions as detectors.calibrate)
# ----------------------------------------------------------------------------------------------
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


def _keypoint_figures(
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
            out = net(_to_input(images[i0:i0 + 32]))[-1].numpy()  # (b, 9, h/S, w/S)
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


# ----------------------------------------------------------------------------------------------
# training: the partial state of an unfinished run (see train_perception)
# ----------------------------------------------------------------------------------------------
#: The partial state of an unfinished ``train_perception(config, out)`` lives in the folder ``<out>.partial``.
PARTIAL_SUFFIX = ".partial"
PARTIAL_FORMAT_NAME = "guapo_perception_partial"
PARTIAL_FORMAT_VERSION = 1
#: ``<out>.partial/config.json``: the run's config, written first (JSON).
PARTIAL_CONFIG_FILE = "config.json"
#: ``<out>.partial/train_state.pt``: the training state after the last finished epoch (``torch.save``).
TRAIN_STATE_FILE = "train_state.pt"
#: ``<out>.partial/eval.pt``: the trained weights, written for the full-pipeline validation to read (not resumed).
EVAL_CHECKPOINT_FILE = "eval.pt"
#: Renders per chunk file ``<out>.partial/renders_{train,val}_NNNNN.npz``: a kill while rendering loses at most this
#: many images (at the default 128x112-pixel window a chunk is ~10.8 MB and ~25 s of rendering on one core; the
#: default 3000 training renders take ~130 MB in 12 chunks).
RENDER_CHUNK_IMAGES = 250


def partial_state_dir(out_path: str | os.PathLike[str]) -> Path:
    """The folder of the partial state of an unfinished ``train_perception(config, out_path)``: ``<out>.partial``."""
    out = Path(out_path)
    return out.with_name(out.name + PARTIAL_SUFFIX)


def _identity(cfg: PerceptionTrainingConfig, task: PegInHoleConfig) -> tuple[dict[str, Any], str]:
    """``({"config": ..., "task_config": ...}, sha256)``: everything the renders and the training depend on."""
    ident: dict[str, Any] = json.loads(json.dumps({"config": cfg.to_dict(), "task_config": task.to_dict()}))
    return ident, _identity_hash(ident)


def _identity_hash(ident: dict[str, Any]) -> str:
    return hashlib.sha256(json.dumps(ident, sort_keys=True).encode()).hexdigest()


def _check_identity(saved: dict[str, Any], saved_hash: object, ident: dict[str, Any], digest: str, path: Path) -> None:
    """The config stored in a partial-state file must be intact (DataFileError) and equal ours (ConfigError)."""
    sections = ("config", "task_config")
    if (not all(isinstance(saved.get(s), dict) for s in sections) or not isinstance(saved_hash, str)
            or _identity_hash({s: saved[s] for s in sections}) != saved_hash):
        raise DataFileError(f"partial training file {str(path)!r}: its stored config is missing or fails its hash "
                            f"check (corrupt); delete {str(path.parent)!r} to start afresh")
    if saved_hash == digest:
        return
    differ = []
    for s in sections:
        prefix = "" if s == "config" else "task_config."
        a, b = saved[s], ident[s]
        differ += [f"{prefix}{k}: saved {a.get(k)!r} vs now {b.get(k)!r}" for k in sorted(set(a) | set(b))
                   if a.get(k) != b.get(k)]
    raise ConfigError(
        f"cannot resume the partial training state {str(path.parent)!r} with a different config "
        f"({', '.join(differ) or 'config hash differs'}); use the same settings, or start afresh without resume"
    )


def _read_partial_config(path: Path, ident: dict[str, Any], digest: str) -> None:
    try:
        obj = json.loads(path.read_text())
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise DataFileError(f"partial training file {str(path)!r} is unreadable or corrupt: {exc}") from exc
    _check_partial_header(obj, "partial training file", path, PARTIAL_FORMAT_NAME, PARTIAL_FORMAT_VERSION, ident, digest)


def _check_partial_header(obj: Any, what: str, path: Path, format_name: str, format_version: int,
                          ident: dict[str, Any], digest: str) -> None:
    """A partial file's format name, format version and config identity, or a :class:`DataFileError` naming it."""
    if not isinstance(obj, dict) or obj.get("format") != format_name:
        raise DataFileError(f"{what} {str(path)!r} is not a {format_name} file")
    if obj.get("format_version") != format_version:
        raise DataFileError(f"{what} {str(path)!r} has format_version {obj.get('format_version')!r}; "
                            f"this package reads version {format_version}")
    _check_identity(obj, obj.get("config_sha256"), ident, digest, path)


def _chunk_path(partial: Path, kind: str, index: int) -> Path:
    return partial / f"renders_{kind}_{index:05d}.npz"


def _save_chunk(path: Path, images: NDArray[np.uint8], keypoints: FloatArray, visible: NDArray[np.bool_], start: int,
                scene_seed: int, rng: np.random.Generator, digest: str, render_s: float) -> None:
    """One chunk of renders and the generator state after it (``np.savez`` to memory, then an atomic write)."""
    buffer = io.BytesIO()
    np.savez(buffer, images=images, keypoints_px=keypoints, visible=visible, start=np.int64(start),
             scene_seed=np.int64(scene_seed), rng_state=np.array(json.dumps(rng.bit_generator.state)),
             config_sha256=np.array(digest), render_s=np.float64(render_s))
    atomic_write_bytes(path, buffer.getvalue())


def _load_chunk(path: Path, digest: str, hw: tuple[int, int]) -> dict[str, Any]:
    """A chunk written by :func:`_save_chunk` (``allow_pickle=False``), checked; DataFileError names the file."""
    keys = ("images", "keypoints_px", "visible", "start", "scene_seed", "rng_state", "config_sha256", "render_s")
    try:
        with np.load(path, allow_pickle=False) as z:
            missing = [k for k in keys if k not in z.files]
            if missing:
                raise DataFileError(f"partial render file {str(path)!r} lacks {missing}")
            c = {k: z[k] for k in keys}
        rng_state = json.loads(str(c["rng_state"]))
    except DataFileError:
        raise
    except Exception as exc:  # zipfile / numpy / json raise many types for corrupt or truncated files
        raise DataFileError(f"partial render file {str(path)!r} is corrupt or unreadable: {exc}") from exc
    if str(c["config_sha256"]) != digest:
        raise DataFileError(f"partial render file {str(path)!r} was rendered for a different config")
    n = c["images"].shape[0] if c["images"].ndim == 4 else -1
    if (c["images"].dtype != np.uint8 or c["images"].shape[1:] != (*hw, 3) or n < 1
            or c["keypoints_px"].shape != (n, NUM_KEYPOINTS, 2) or c["visible"].shape != (n, NUM_KEYPOINTS)
            or c["visible"].dtype != np.bool_ or not isinstance(rng_state, dict)):
        raise DataFileError(f"partial render file {str(path)!r} has arrays of the wrong shape or type")
    c["rng_state"] = rng_state
    return c


def _render_set(kind: str, n: int, seed_seq: list[int], partial: Path, digest: str, roi: tuple[int, int, int, int],
                randomization: Any, task: PegInHoleConfig, progress: bool) -> tuple[Any, int, float]:
    """``generate_dataset(n, default_rng(seed_seq), roi, ...)``, rendered in chunks saved under ``partial``.

    The same random stream as :func:`~guapo_robosuite.perception.training.synthetic.generate_dataset` (one scene
    seeded by the generator's first draw, then one ``scene.sample(rng)`` per image), so the data do not depend on
    chunking or interruptions. Chunks already on disk are loaded; rendering goes on from the generator state saved
    with the last one, in a new scene with the saved scene seed (``PerceptionScene.randomize`` redraws the whole
    scene from the generator, so a new scene renders the same images).

    Returns:
        ``(SyntheticDataset, chunks reused, render seconds of all chunks)``.
    """
    from tqdm import tqdm

    from guapo_robosuite.perception.training.synthetic import PerceptionScene, SyntheticDataset

    x0, y0, w, h = roi
    images = np.zeros((n, h, w, 3), dtype=np.uint8)
    keypoints = np.zeros((n, NUM_KEYPOINTS, 2))
    visible = np.zeros((n, NUM_KEYPOINTS), dtype=bool)
    rng = np.random.default_rng(seed_seq)
    done, index, render_s = 0, 0, 0.0
    scene_seed: int | None = None
    while (path := _chunk_path(partial, kind, index)).exists():
        c = _load_chunk(path, digest, (h, w))
        m = int(c["images"].shape[0])
        if int(c["start"]) != done or done + m > n:
            raise DataFileError(f"partial render file {str(path)!r} holds images {int(c['start'])}..."
                                f"{int(c['start']) + m - 1}; expected a chunk starting at {done} of {n} images")
        images[done:done + m], keypoints[done:done + m], visible[done:done + m] = (
            c["images"], c["keypoints_px"], c["visible"])
        try:
            rng.bit_generator.state = c["rng_state"]
        except (TypeError, ValueError, KeyError) as exc:
            raise DataFileError(f"partial render file {str(path)!r} has an invalid generator state: {exc}") from exc
        scene_seed, render_s = int(c["scene_seed"]), render_s + float(c["render_s"])
        done, index = done + m, index + 1
    reused = index
    if done < n:
        t0 = time.time()
        if scene_seed is None:
            scene_seed = int(rng.integers(2**31))  # the first draw, as generate_dataset
        scene = PerceptionScene(robots="Panda", task_config=task, seed=scene_seed, randomization=randomization)
        bar = tqdm(total=n, initial=done, desc=f"rendering {kind}", unit="img", disable=not progress,
                   dynamic_ncols=True)
        try:
            scene.reset()
            while done < n:
                m = min(RENDER_CHUNK_IMAGES, n - done)
                for i in range(done, done + m):
                    s = scene.sample(rng)
                    images[i] = s.image[y0:y0 + h, x0:x0 + w]
                    keypoints[i] = s.keypoints_px
                    visible[i] = s.visible
                    bar.update(1)
                dt = time.time() - t0
                _save_chunk(_chunk_path(partial, kind, index), images[done:done + m], keypoints[done:done + m],
                            visible[done:done + m], done, scene_seed, rng, digest, dt)
                t0, render_s, done, index = time.time(), render_s + dt, done + m, index + 1
        finally:
            bar.close()
            scene.close_renderers()
            scene.close()
    image_size = (task.global_camera_width_px, task.global_camera_height_px)
    return SyntheticDataset(images, keypoints, visible, roi, image_size), reused, render_s


STATE_FORMAT_NAME = "guapo_perception_train_state"
STATE_FORMAT_VERSION = 1


def _save_train_state(path: Path, ident: dict[str, Any], digest: str, epochs_done: int, net: BeliefNet,
                      opt: torch.optim.Optimizer, sched: Any, gen: torch.Generator, epoch_losses: list[float],
                      loss_ema: float, train_s: float) -> None:
    """The training state after ``epochs_done`` epochs: tensors and plain data only (``weights_only`` loadable)."""
    obj = {
        "format": STATE_FORMAT_NAME,
        "format_version": STATE_FORMAT_VERSION,
        "config": ident["config"],
        "task_config": ident["task_config"],
        "config_sha256": digest,
        "epochs_done": epochs_done,
        "net": net.state_dict(),
        "optimizer": opt.state_dict(),
        "scheduler": sched.state_dict(),
        "generator_state": gen.get_state(),
        "torch_rng_state": torch.get_rng_state(),
        "epoch_losses": list(epoch_losses),
        "loss_ema": loss_ema,
        "train_time_s": train_s,
    }
    buffer = io.BytesIO()
    torch.save(obj, buffer)
    atomic_write_bytes(path, buffer.getvalue())


def _load_train_state(path: Path, ident: dict[str, Any], digest: str, epochs: int) -> dict[str, Any]:
    """Load and check :func:`_save_train_state`'s file with ``torch.load(weights_only=True)``.

    Raises:
        DataFileError: naming the file, when it is corrupt, of another format or inconsistent.
        ConfigError: it was written for another config (names the fields).
    """
    try:
        obj = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as exc:  # torch raises many types for corrupt/truncated/unsafe files
        first_line = (str(exc).strip().splitlines() or [type(exc).__name__])[0]
        raise DataFileError(f"partial training state {str(path)!r} is corrupt or not a torch file; delete it to redo "
                            f"the training from the saved renders (torch: {first_line})") from exc
    _check_partial_header(obj, "partial training state", path, STATE_FORMAT_NAME, STATE_FORMAT_VERSION, ident, digest)
    e = obj.get("epochs_done")
    losses = obj.get("epoch_losses")
    ok = (isinstance(e, int) and 1 <= e <= epochs and isinstance(losses, list) and len(losses) == e
          and all(isinstance(v, float) for v in losses) and isinstance(obj.get("loss_ema"), float)
          and isinstance(obj.get("train_time_s"), float)
          and isinstance(obj.get("net"), dict) and all(isinstance(v, torch.Tensor) for v in obj["net"].values())
          and isinstance(obj.get("optimizer"), dict) and isinstance(obj.get("scheduler"), dict)
          and isinstance(obj.get("generator_state"), torch.Tensor)
          and isinstance(obj.get("torch_rng_state"), torch.Tensor))
    if not ok:
        raise DataFileError(f"partial training state {str(path)!r} lacks fields or has fields of the wrong type")
    return obj


# ----------------------------------------------------------------------------------------------
# training
# ----------------------------------------------------------------------------------------------
def default_command(config: PerceptionTrainingConfig, out_path: str | os.PathLike[str]) -> str:
    """The CLI line equivalent to ``train_perception(config, out_path)`` for the default settings."""
    return f"guapo train-perception --out {out_path} --seed {config.seed}"


def _python_call(cfg: PerceptionTrainingConfig, out_path: str | os.PathLike[str], resume: bool) -> str:
    """``train_perception(PerceptionTrainingConfig(<seed and the non-default fields>), out[, resume=True])``."""
    args = {f.name: getattr(cfg, f.name) for f in fields(cfg) if f.name == "seed" or getattr(cfg, f.name) != f.default}
    text = ", ".join(f"{k}={v!r}" for k, v in args.items())
    return f"train_perception(PerceptionTrainingConfig({text}), {str(out_path)!r}{', resume=True' if resume else ''})"


def train_perception(
    config: PerceptionTrainingConfig,
    out_path: str | os.PathLike[str],
    progress: bool = True,
    task_config: PegInHoleConfig | None = None,
    command: str | None = None,
    resume: bool = False,
) -> dict[str, Any]:
    """Generate randomised renders, train :class:`BeliefNet`, validate the full pipeline, write the checkpoint.

    Steps: (1) ``n_train_images`` + ``n_val_images`` renders of :class:`~guapo_robosuite.perception.training.synthetic.
    PerceptionScene` (seeds ``[seed, 0]`` and ``[seed, 1]``; the stream of ``generate_dataset``); (2) ``epochs`` of
    Adam on the stage-summed MSE to Gaussian-blob targets (tqdm bar over steps); (3) keypoint pixel error on the
    held-out renders; (4) the full pipeline (:func:`evaluate_on_env`) on ``n_val_trials`` resets of the real env
    with seed ``VAL_ENV_SEED_BASE + seed``; (5) the sidecar ``out_path.with_suffix('.json')`` (command, seed, wall
    time, machine, figures) and then ``out_path`` itself, both atomic. The weights file is written last: when it
    exists the run is complete.

    Partial state (crash safety): while it runs, the folder ``<out>.partial`` (:func:`partial_state_dir`) holds,
    each file written atomically (to memory, then a temporary file renamed over the target):

    * ``config.json``: the training and task configs and a SHA-256 of them (written first);
    * ``renders_train_NNNNN.npz`` / ``renders_val_NNNNN.npz``: chunks of at most :data:`RENDER_CHUNK_IMAGES`
      renders (``images`` uint8 (n, h, w, 3), ``keypoints_px``, ``visible``, ``start``, the scene seed and the
      numpy generator state after the chunk, the config hash), read with ``allow_pickle=False``;
    * ``train_state.pt``: after every epoch, tensors and plain data only (read with ``torch.load(weights_only=
      True)``): the network, Adam and cosine-schedule state_dicts, the epochs done, the per-epoch mean losses, the
      state of the torch generator that draws the batch order and the augmentation, the global torch RNG state,
      the configs as dicts and their hash;
    * ``eval.pt``: the trained weights for step (4) to load (not resumed from).

    On success the folder is removed. A kill loses at most one chunk of renders, one epoch, or the validation.

    Args:
        config: the training settings.
        out_path: the weights file to write.
        progress: show tqdm bars.
        task_config: the PegInHole settings (camera, box, placement ranges); default :class:`PegInHoleConfig`.
        command: the command line recorded in the sidecar (default :func:`default_command`).
        resume: continue from ``<out>.partial`` if it exists (else start there). Its configs must equal
            ``config`` and ``task_config`` (:class:`ConfigError` names the differing fields; a corrupt file gives
            :class:`DataFileError` naming it). With the same ``torch_threads`` on CPU the resumed run's final weights
            are bit-identical to an uninterrupted run's: the renders are reused or continued from the saved
            generator state, and the epoch loop restarts from the saved network, optimiser, schedule and generator
            states. Without ``resume`` an existing ``<out>.partial`` is discarded and the run starts afresh (the
            CLI refuses that without ``--force``).

    Returns:
        The figures: ``{"pipeline": ..., "keypoints_randomized": ..., "final_train_loss", "wall_time_s", ...}``.
    """
    from tqdm import tqdm

    from guapo_robosuite import __version__
    from guapo_robosuite.perception.training.synthetic import RandomizationConfig

    if not isinstance(config, PerceptionTrainingConfig):
        raise ConfigError(f"config must be a PerceptionTrainingConfig, got {type(config).__name__}")
    out = Path(out_path)
    t_start = time.time()
    cfg = config
    task = (task_config if task_config is not None else PegInHoleConfig()).replace(use_wrist_camera=False)
    S = cfg.stride_px
    roi = placement_roi_px(task, cfg.box_xy_widen_m, cfg.box_yaw_widen_rad, cfg.roi_margin_px, align_px=4 * S)
    image_size = (task.global_camera_width_px, task.global_camera_height_px)
    randomization = RandomizationConfig(box_xy_widen_m=cfg.box_xy_widen_m, box_yaw_widen_rad=cfg.box_yaw_widen_rad)
    # ----- partial state: check (resume) or discard
    ident, digest = _identity(cfg, task)
    partial = partial_state_dir(out)
    # the temporary files of atomic writes that a kill interrupted (``.NAME.*.tmp``, see fileio)
    for target in (out, out.with_suffix(".json")):
        remove_stale_temp_files(target.parent, glob.escape(target.name))
    remove_stale_temp_files(partial)
    if resume and partial.exists() and not partial.is_dir():
        raise DataFileError(f"partial training state {str(partial)!r} is not a folder")
    if resume and (partial / PARTIAL_CONFIG_FILE).exists():
        _read_partial_config(partial / PARTIAL_CONFIG_FILE, ident, digest)
    elif not resume and partial.is_dir():
        shutil.rmtree(partial)
    elif not resume and partial.exists():
        partial.unlink()
    partial.mkdir(parents=True, exist_ok=True)
    if not (partial / PARTIAL_CONFIG_FILE).exists():
        atomic_write_json(partial / PARTIAL_CONFIG_FILE, {"format": PARTIAL_FORMAT_NAME,
                                                          "format_version": PARTIAL_FORMAT_VERSION, **ident,
                                                          "config_sha256": digest})
    prev_threads = torch.get_num_threads()
    torch.set_num_threads(cfg.torch_threads)
    torch.set_flush_denormal(True)
    try:
        # ----- data
        train, chunks_train, render_train_s = _render_set(
            "train", cfg.n_train_images, [cfg.seed, 0], partial, digest, roi, randomization, task, progress)
        val, chunks_val, render_val_s = (
            _render_set("val", cfg.n_val_images, [cfg.seed, 1], partial, digest, roi, randomization, task, progress)
            if cfg.n_val_images else (None, 0, 0.0))
        t_data = time.time() - t_start

        def to_tensor(images: NDArray[np.uint8]) -> torch.Tensor:
            windows = [_prepare_window(im, (0, 0, roi[2], roi[3]), cfg.input_downscale) for im in images]
            return torch.from_numpy(np.stack(windows)).permute(0, 3, 1, 2).contiguous()  # (N, 3, h/d, w/d) uint8

        x_train = to_tensor(train.images)
        y_train = torch.from_numpy(keypoint_targets(train.keypoints_px, train.visible, roi, S, cfg.blob_sigma_cells))
        # ----- training
        torch.manual_seed(cfg.seed)
        gen = torch.Generator().manual_seed(cfg.seed)
        net = BeliefNet(cfg.channels, cfg.n_stages)
        opt = torch.optim.Adam(net.parameters(), lr=cfg.lr, weight_decay=cfg.weight_decay)
        n = x_train.shape[0]
        steps_per_epoch = max(1, math.ceil(n / cfg.batch_size))
        total = steps_per_epoch * cfg.epochs
        sched = torch.optim.lr_scheduler.CosineAnnealingLR(opt, T_max=total, eta_min=cfg.lr * cfg.lr_final_fraction)
        loss_ema = float("nan")
        epoch_losses: list[float] = []
        start_epoch, train_s_before = 0, 0.0
        state_path = partial / TRAIN_STATE_FILE
        if resume and state_path.exists():
            st = _load_train_state(state_path, ident, digest, cfg.epochs)
            try:
                net.load_state_dict(st["net"])
                opt.load_state_dict(st["optimizer"])
                sched.load_state_dict(st["scheduler"])
                gen.set_state(st["generator_state"])
                torch.set_rng_state(st["torch_rng_state"])
            except (RuntimeError, KeyError, TypeError, ValueError, IndexError) as exc:
                raise DataFileError(f"partial training state {str(state_path)!r} does not fit the network: {exc}"
                                    ) from exc
            start_epoch, epoch_losses = st["epochs_done"], list(st["epoch_losses"])
            loss_ema, train_s_before = st["loss_ema"], st["train_time_s"]
        t_train_start = time.time()
        bar = tqdm(total=total, initial=start_epoch * steps_per_epoch, desc="training", unit="step",
                   disable=not progress, dynamic_ncols=True)
        net.train()
        try:
            for _epoch in range(start_epoch, cfg.epochs):
                perm = torch.randperm(n, generator=gen)
                running = 0.0
                for s in range(steps_per_epoch):
                    idx = perm[s * cfg.batch_size:(s + 1) * cfg.batch_size]
                    if idx.numel() < 2 and n >= 2:  # BatchNorm needs > 1 sample
                        continue
                    xb = x_train[idx].float() / 255.0
                    if cfg.augment:
                        xb = _augment(xb, gen)
                    xb = (xb - _INPUT_MEAN) / _INPUT_STD
                    yb = y_train[idx]
                    weight = 1.0 + cfg.foreground_weight * yb
                    outputs = net(xb)
                    loss = sum((weight * (o - yb) ** 2).mean() for o in outputs)
                    assert isinstance(loss, torch.Tensor)
                    opt.zero_grad(set_to_none=True)
                    loss.backward()
                    opt.step()
                    sched.step()
                    lv = float(loss.item())
                    running += lv
                    loss_ema = lv if math.isnan(loss_ema) else 0.95 * loss_ema + 0.05 * lv
                    bar.update(1)
                    bar.set_postfix(loss=f"{loss_ema:.2e}", epoch=_epoch + 1)
                epoch_losses.append(running / steps_per_epoch)
                _save_train_state(state_path, ident, digest, _epoch + 1, net, opt, sched, gen, epoch_losses, loss_ema,
                                  train_s_before + time.time() - t_train_start)
        finally:
            bar.close()
        net.eval()
        t_train = train_s_before + time.time() - t_train_start
        # ----- validation
        figures: dict[str, Any] = {}
        if val is not None:
            figures["keypoints_randomized"] = _keypoint_figures(
                net, to_tensor(val.images), val.keypoints_px, val.visible, roi, S, image_size
            )
        meta: dict[str, Any] = {
            "config": cfg.to_dict(),
            "task_config": task.to_dict(),
            "roi_px": list(roi),
            "image_size_px": list(image_size),
            "stride_px": S,
            "seed": cfg.seed,
            "data_seeds": {"train": [cfg.seed, 0], "val_randomized": [cfg.seed, 1],
                           "val_env": VAL_ENV_SEED_BASE + cfg.seed},
            "torch_version": torch.__version__,
            "package_version": __version__,
            "epoch_mean_loss": [round(v, 8) for v in epoch_losses],
        }
        if cfg.n_val_trials:
            eval_path = partial / EVAL_CHECKPOINT_FILE
            save_checkpoint(eval_path, net, dict(meta, validation={}))  # evaluate through a saved file itself
            detector = LearnedDetector(eval_path)
            figures["pipeline"] = evaluate_on_env(detector, cfg.n_val_trials, VAL_ENV_SEED_BASE + cfg.seed,
                                                  task_config=task, progress=progress)
        wall = time.time() - t_start
        figures.update(
            final_train_loss=epoch_losses[-1] if epoch_losses else float("nan"),
            data_time_s=round(t_data, 1),
            render_time_s=round(render_train_s + render_val_s, 1),
            train_time_s=round(t_train, 1),
            wall_time_s=round(wall, 1),
        )
        meta["validation"] = figures
        weights = _checkpoint_bytes(net, meta)
        record = {
            "command": command if command is not None else default_command(cfg, out_path),
            "python_call": _python_call(cfg, out_path, resume),
            "seed": cfg.seed,
            "config": cfg.to_dict(),
            "wall_time_s": round(wall, 1),
            "resumed": {"epochs_reused": start_epoch, "render_chunks_reused": chunks_train + chunks_val},
            "machine": {
                "platform": platform.platform(),
                "processor": platform.processor() or platform.machine(),
                "cpu_count": os.cpu_count(),
                "torch_threads": cfg.torch_threads,
                "device": "cpu",
            },
            "torch_version": torch.__version__,
            "package_version": __version__,
            "weights_file": out.name,
            "weights_bytes": len(weights),
            "roi_px": list(roi),
            "stride_px": S,
            "validation": figures,
        }
        atomic_write_json(out.with_suffix(".json"), record)
        atomic_write_bytes(out, weights)  # last: the weights file marks a finished run
        shutil.rmtree(partial, ignore_errors=True)
        return figures
    finally:
        torch.set_num_threads(prev_threads)
        torch.set_flush_denormal(False)


__all__ = [
    "RENDER_CHUNK_IMAGES",
    "TRAIN_STATE_FILE",
    "VAL_ENV_SEED_BASE",
    "evaluate_on_env",
    "keypoint_targets",
    "partial_state_dir",
    "placement_roi_px",
    "summarize_estimates",
    "train_perception",
]
