"""Training of the learned belief-map detector on domain-randomised renders (paper §IV-A).

The network, the input window, the pixel convention and the checkpoint format are those of
:mod:`guapo_robosuite.perception.learned` (inference); the renders come from
:class:`~guapo_robosuite.perception_training.synthetic.PerceptionScene`. The input window ``roi_px`` is computed
once by :func:`~guapo_robosuite.perception_training.targets.placement_roi_px` and stored in the checkpoint.

Training targets use the inference pixel convention: a keypoint at image pixel ``(x, y)`` sits at window-map
coordinates

    u = (x - x0 - (S - 1) / 2) / S,        v = (y - y0 - (S - 1) / 2) / S,

and its target map is ``B(r, c) = exp(-((c - u)² + (r - v)²) / (2 sigma²))`` with ``sigma = blob_sigma_cells``
(belief cells). Occluded or out-of-frame keypoints get an all-zero map. Every stage of
:class:`~guapo_robosuite.perception.learned.BeliefNet` is supervised:

    loss = sum_stages mean_{n,k,r,c} (1 + alpha B) (B_hat - B)²

(a foreground-weighted MSE, ``alpha = foreground_weight``; Adam with cosine learning-rate decay).

Interruption and resume (:func:`train_perception`, ``guapo train-perception --resume``): an unfinished run keeps
its partial state in ``<out>.partial/`` -- the config, the renders in chunk files of
:data:`~guapo_robosuite.perception_training.dataset.RENDER_CHUNK_IMAGES` images, and after every epoch the full training state (network, optimiser, schedule and generator states; tensors
and plain data only, read with ``weights_only=True``). Every file is written atomically, so a kill loses at most
one chunk of renders or one epoch, and a resumed run (same config, CPU, same ``torch_threads``) ends with weights
bit-identical to an uninterrupted run's. The weights and their ``.json`` sidecar are written atomically at the end
(sidecar first, weights last) and the partial folder is then removed.
"""

from __future__ import annotations

import glob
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
from guapo_robosuite.io.atomic import atomic_write_bytes, atomic_write_json, remove_stale_temp_files

# the network, its input transform and its checkpoint bytes are the inference module's own: training feeds the
# network exactly as LearnedDetector does, and writes the file load_checkpoint reads
from guapo_robosuite.perception.learned import (
    INPUT_MEAN,
    INPUT_STD,
    BeliefNet,
    LearnedDetector,
    PerceptionTrainingConfig,
    checkpoint_bytes,
    prepare_window,
    save_checkpoint,
)
from guapo_robosuite.perception_training.dataset import render_set
from guapo_robosuite.perception_training.partial import (
    EVAL_CHECKPOINT_FILE,
    PARTIAL_CONFIG_FILE,
    TRAIN_STATE_FILE,
    load_train_state,
    partial_state_dir,
    read_partial_config,
    run_identity,
    save_train_state,
    write_partial_config,
)
from guapo_robosuite.perception_training.targets import keypoint_targets, placement_roi_px
from guapo_robosuite.perception_training.validation import evaluate_on_env, keypoint_figures

FloatArray = NDArray[np.float64]

#: Validation on the real PegInHole env uses ``robosuite.make(..., seed=VAL_ENV_SEED_BASE + seed)``; training data
#: come from ``np.random.default_rng([seed, 0])`` and the randomised validation images from ``[seed, 1]``.
VAL_ENV_SEED_BASE = 1_000_000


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

    Steps: (1) ``n_train_images`` + ``n_val_images`` renders of :class:`~guapo_robosuite.perception_training.synthetic.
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
    from guapo_robosuite import __version__
    from guapo_robosuite.perception_training.synthetic import RandomizationConfig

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
    ident, digest = run_identity(cfg, task)
    partial = _open_partial_state(out, resume, ident, digest)
    prev_threads = torch.get_num_threads()
    torch.set_num_threads(cfg.torch_threads)
    torch.set_flush_denormal(True)
    try:
        # ----- data
        train, chunks_train, render_train_s = render_set(
            "train", cfg.n_train_images, [cfg.seed, 0], partial, digest, roi, randomization, task, progress)
        val, chunks_val, render_val_s = (
            render_set("val", cfg.n_val_images, [cfg.seed, 1], partial, digest, roi, randomization, task, progress)
            if cfg.n_val_images else (None, 0, 0.0))
        t_data = time.time() - t_start
        x_train = _to_tensor(train.images, roi, cfg.input_downscale)
        y_train = torch.from_numpy(keypoint_targets(train.keypoints_px, train.visible, roi, S, cfg.blob_sigma_cells))
        # ----- training
        net, epoch_losses, start_epoch, t_train = _train_epochs(cfg, x_train, y_train, partial / TRAIN_STATE_FILE,
                                                                ident, digest, resume, progress)
        # ----- validation
        figures: dict[str, Any] = {}
        if val is not None:
            figures["keypoints_randomized"] = keypoint_figures(
                net, _to_tensor(val.images, roi, cfg.input_downscale), val.keypoints_px, val.visible, roi, S,
                image_size)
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
        weights = checkpoint_bytes(net, meta)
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


def _open_partial_state(out: Path, resume: bool, ident: dict[str, Any], digest: str) -> Path:
    """``<out>.partial``, ready for the run: the leftovers of killed atomic writes removed; with ``resume`` its
    ``config.json`` checked against this run's identity, without it an existing one discarded; ``config.json``
    written if absent."""
    partial = partial_state_dir(out)
    for target in (out, out.with_suffix(".json")):  # the temporary files of atomic writes that a kill interrupted
        remove_stale_temp_files(target.parent, glob.escape(target.name))
    remove_stale_temp_files(partial)
    if resume and partial.exists() and not partial.is_dir():
        raise DataFileError(f"partial training state {str(partial)!r} is not a folder")
    if resume and (partial / PARTIAL_CONFIG_FILE).exists():
        read_partial_config(partial / PARTIAL_CONFIG_FILE, ident, digest)
    elif not resume and partial.is_dir():
        shutil.rmtree(partial)
    elif not resume and partial.exists():
        partial.unlink()
    partial.mkdir(parents=True, exist_ok=True)
    if not (partial / PARTIAL_CONFIG_FILE).exists():
        write_partial_config(partial / PARTIAL_CONFIG_FILE, ident, digest)
    return partial


def _to_tensor(images: NDArray[np.uint8], roi: tuple[int, int, int, int], downscale: int) -> torch.Tensor:
    """Window crops (N, h, w, 3) as the network's uint8 input (N, 3, h/d, w/d), downscaled as at inference."""
    windows = [prepare_window(im, (0, 0, roi[2], roi[3]), downscale) for im in images]
    return torch.from_numpy(np.stack(windows)).permute(0, 3, 1, 2).contiguous()


def _train_epochs(
    cfg: PerceptionTrainingConfig, x_train: torch.Tensor, y_train: torch.Tensor, state_path: Path,
    ident: dict[str, Any], digest: str, resume: bool, progress: bool,
) -> tuple[BeliefNet, list[float], int, float]:
    """Adam with cosine decay on the stage-summed, foreground-weighted MSE (the module docstring), from the saved
    training state when resuming; the state is saved after every epoch. Returns ``(net in eval mode, per-epoch
    mean losses, epochs reused, training seconds of all sessions)``."""
    from tqdm import tqdm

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
    if resume and state_path.exists():
        st = load_train_state(state_path, ident, digest, cfg.epochs)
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
                xb = (xb - INPUT_MEAN) / INPUT_STD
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
            save_train_state(state_path, ident, digest, _epoch + 1, net, opt, sched, gen, epoch_losses, loss_ema,
                             train_s_before + time.time() - t_train_start)
    finally:
        bar.close()
    net.eval()
    return net, epoch_losses, start_epoch, train_s_before + time.time() - t_train_start


__all__ = ["VAL_ENV_SEED_BASE", "default_command", "train_perception"]
