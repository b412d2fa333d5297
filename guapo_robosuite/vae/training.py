"""Training the β-VAE off-line on demo frames (paper §IV-C, §IV-D: "160,000 datapoints for 12 epochs"), with
held-out validation and bit-exact resume: :func:`train_vae`.

The objective is the negative β-ELBO L = L_rec + β·KL of :mod:`~guapo_robosuite.vae.model`, minimised with Adam on
the training frames of :mod:`~guapo_robosuite.vae.data`; the files it writes are those of
:mod:`~guapo_robosuite.vae.checkpoint`.
"""

from __future__ import annotations

import glob
import json
import math
import os
import time
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import torch
from torch import Tensor, nn
from tqdm import tqdm

from guapo_robosuite.errors import ConfigError, DataFileError
from guapo_robosuite.io.atomic import atomic_write_bytes, remove_stale_temp_files
from guapo_robosuite.io.lock import OutputLock
from guapo_robosuite.io.provenance import file_sha256
from guapo_robosuite.io.resume import check_identity, decide_start
from guapo_robosuite.keys import JOINT_VEL_DIM
from guapo_robosuite.vae.checkpoint import (
    CHECKPOINT,
    PARTIAL,
    PARTIAL_REMEDY,
    partial_path,
    read_partial,
    recon_png_path,
    write_torch_file,
)
from guapo_robosuite.vae.config import VAETrainingConfig
from guapo_robosuite.vae.data import FrameSet, load_frames, to_input
from guapo_robosuite.vae.model import IMAGE_CHANNELS, IMAGE_SIZE, BetaVAE, beta_vae_terms

#: Smallest joint-velocity std used for normalisation (a joint that never moves), rad/s.
MIN_JOINT_VEL_STD = 1e-3


@torch.no_grad()
def evaluate(model: BetaVAE, frames: FrameSet, config: VAETrainingConfig, generator: torch.Generator) -> dict[str, float]:
    """Mean per-frame L_rec, KL, L = L_rec + β·KL and image MSE over ``frames`` (z sampled, seeded)."""
    model.eval()
    dev = model.jv_mean.device
    sums = {"recon": 0.0, "kl": 0.0, "image_mse": 0.0}
    for start in range(0, len(frames), 256):
        img = to_input(frames.images[start : start + 256].to(dev))
        jv = model.normalise_jv(frames.joint_vel[start : start + 256].to(dev))
        mu, logvar = model.encoder(img, jv)
        z = mu + torch.exp(0.5 * logvar) * torch.randn(mu.shape, generator=generator).to(dev)
        logits, jv_hat = model.decoder(z)
        recon, kl, mse = beta_vae_terms(img, jv, logits, jv_hat, mu, logvar, config.pixel_noise_std, config.joint_vel_noise_std)
        sums["recon"] += float(recon.sum())
        sums["kl"] += float(kl.sum())
        sums["image_mse"] += float(mse.sum())
    out = {k: v / len(frames) for k, v in sums.items()}
    out["loss"] = out["recon"] + config.beta * out["kl"]
    return out


@torch.no_grad()
def save_recon_grid(model: BetaVAE, frames: FrameSet, n: int, path: Path) -> Path:
    """A PNG with ``n`` frames: originals (top row) and reconstructions from μ (bottom row)."""
    import imageio.v3 as iio

    model.eval()
    idx = torch.linspace(0, len(frames) - 1, steps=min(n, len(frames))).round().long()
    orig = frames.images[idx]  # (n, 64, 64, 3) uint8
    dev = model.jv_mean.device
    mu, _ = model.encoder(to_input(orig.to(dev)), model.normalise_jv(frames.joint_vel[idx].to(dev)))
    logits, _ = model.decoder(mu)
    rec = (torch.sigmoid(logits).permute(0, 2, 3, 1) * 255).round().to(torch.uint8).cpu()  # (n, 64, 64, 3)
    pad = 2
    k, h, w = orig.shape[0], IMAGE_SIZE, IMAGE_SIZE
    grid = np.full((2 * h + 3 * pad, k * (w + pad) + pad, 3), 255, dtype=np.uint8)
    for i in range(k):
        x0 = pad + i * (w + pad)
        grid[pad : pad + h, x0 : x0 + w] = orig[i].numpy()
        grid[2 * pad + h : 2 * pad + 2 * h, x0 : x0 + w] = rec[i].numpy()
    big = np.kron(grid, np.ones((3, 3, 1), dtype=np.uint8))  # ×3 nearest upscaling for viewing
    return atomic_write_bytes(path, iio.imwrite("<bytes>", big, extension=".png"))


def train_vae(
    dataset_path: str | os.PathLike[str],
    out_path: str | os.PathLike[str],
    config: VAETrainingConfig | None = None,
    progress: bool = True,
    force: bool = False,
    resume: bool = False,
) -> dict[str, Any]:
    """Train the β-VAE on ``dataset_path`` and write the checkpoint ``out_path`` and its PNG grid.

    Minimises L = L_rec + β·KL (:mod:`~guapo_robosuite.vae.model`) with Adam over ``config.epochs`` passes; after
    every epoch it evaluates L_rec, KL and image MSE on the held-out split. Returns the summary
    (also stored as the checkpoint's metadata): config, split, normalisation, per-epoch ``history``,
    ``final`` held-out figures, ``train_seconds``, ``dataset_sha256``, ``resumed_at_epochs``, output paths.

    Interruption and resume. After every epoch the whole training state is written atomically to the
    resume file :func:`~guapo_robosuite.vae.checkpoint.partial_path` (``<out>.partial.pt``; format in
    :mod:`~guapo_robosuite.vae.checkpoint`): weights,
    Adam state, epochs done, history, the states of the shuffling generator and of torch's global CPU
    (and CUDA) generator that samples z, the config and the dataset's SHA-256. (The frame subset and the
    split come from a NumPy generator seeded afresh from ``config.seed``, and each held-out evaluation
    from a fresh generator: neither carries state between epochs.) A run killed at any point — SIGKILL
    included — loses at most the epoch in flight, and ``out_path`` is never half-written: it is either
    absent (or the previous file) or the complete new checkpoint. With ``resume=True`` training continues
    after the last finished epoch, and the final checkpoint's weights (and the history) are bit-identical
    to those of an uninterrupted run with the same config on the same machine with the CPU device (the
    thread count is part of the config). On CUDA the same states are restored, but cuDNN kernels need
    not be deterministic. The final checkpoint is written atomically, then the resume file is removed.

    Output rules (the package's one rule, :func:`guapo_robosuite.io.resume.decide_start`, with the resume
    file as the run's state):

    * ``resume=True`` with a resume file: it must hold the same config (else :class:`ConfigError`
      naming each differing field, :func:`~guapo_robosuite.io.resume.check_identity`) and the same
      dataset bytes (else :class:`DataFileError`); a corrupt file raises :class:`DataFileError` naming
      it. An existing ``out_path`` is replaced at the end (the interrupted run was started to replace it).
    * ``resume=True`` without a resume file: a fresh run (the rules below apply).
    * an existing ``out_path`` raises :class:`OutputExistsError` unless ``force``;
    * without ``resume`` an existing resume file raises :class:`OutputExistsError` (so an
      interrupted run is not thrown away by mistake) unless ``force``, which deletes it.

    Temporary ``.<name>.*.tmp`` files beside the outputs, which a kill during an atomic write leaves
    behind, are deleted at the start, under the lock of ``out_path`` that the run holds
    (:class:`~guapo_robosuite.io.lock.OutputLock`): a second run on the same ``out_path`` is refused.
    """

    cfg = config or VAETrainingConfig.preset("cpu")
    if not isinstance(cfg, VAETrainingConfig):
        raise ConfigError(f"config must be a VAETrainingConfig, got {type(cfg).__name__}")
    out = Path(out_path)
    partial = partial_path(out)
    lock = OutputLock(out, "β-VAE checkpoint").acquire()  # one writer per checkpoint, held for the run
    try:
        saved = _prepare_outputs(out, partial, cfg, resume=resume, force=force)
    except BaseException:
        lock.release()
        raise
    old_threads = torch.get_num_threads()
    torch.set_num_threads(cfg.num_threads)
    try:
        t0 = time.perf_counter()
        train, val, split = load_frames(dataset_path, cfg)
        load_seconds = time.perf_counter() - t0
        dataset_sha = file_sha256(dataset_path)
        _check_dataset(saved, partial, dataset_path, dataset_sha)
        run = _start(cfg, train, saved, partial, str(Path(dataset_path).resolve()), dataset_sha)
        _run_epochs(run, train, val, cfg, partial, progress)
        train_seconds = run.seconds_before + (time.perf_counter() - run.clock_start)
        png = save_recon_grid(run.model, val, cfg.recon_grid_frames, recon_png_path(out))
        metadata = _metadata(run, cfg, split, train_seconds, load_seconds, png)
        write_torch_file(out, {**CHECKPOINT.header(), "state_dict": _cpu_state(run.model), "metadata": metadata})
        partial.unlink(missing_ok=True)  # only after the final checkpoint is in place
        return {"checkpoint": str(out), **metadata}
    finally:
        torch.set_num_threads(old_threads)
        lock.release()


@dataclass
class _Run:
    """What the epochs of one :func:`train_vae` call change, and what its resume file and checkpoint record."""

    model: BetaVAE
    optimizer: torch.optim.Adam
    shuffle: torch.Generator
    """Draws each epoch's permutation of the training frames (z is sampled from torch's global generator)."""
    device: torch.device
    jv_mean: Tensor
    """m of ṽ = (v − m) / s over the training frames, rad/s, (7,)."""
    jv_std: Tensor
    """s of ṽ = (v − m) / s, rad/s, (7,), at least :data:`MIN_JOINT_VEL_STD`."""
    dataset_path: str
    dataset_sha256: str
    history: list[dict[str, float]] = field(default_factory=list)
    start_epoch: int = 0
    seconds_before: float = 0.0
    """Training seconds of the runs this one resumes."""
    resumed_at: list[int] = field(default_factory=list)
    clock_start: float = 0.0
    """``time.perf_counter()`` when this call's first epoch started."""


def _prepare_outputs(out: Path, partial: Path, cfg: VAETrainingConfig, *, resume: bool, force: bool) -> dict[str, Any] | None:
    """The resume decision (:func:`~guapo_robosuite.io.resume.decide_start`, the resume file as the run's state):
    the checked resume file's contents when resuming, else None (a refused resume file is deleted with ``force``);
    leftovers of killed atomic writes beside the outputs are removed."""
    saved: dict[str, Any] | None = None
    plan = decide_start(out, partial, resume=resume, force=force)
    if plan.resume:
        saved = read_partial(partial)
        check_identity(saved["config"], cfg.to_dict(), partial)
    if out.suffix != ".pt":
        raise ConfigError(f"out_path must end in .pt, got {str(out)!r}")
    if plan.discard_state:
        partial.unlink()
    for target in (out, partial, recon_png_path(out)):
        remove_stale_temp_files(target.parent, glob.escape(target.name))
    return saved


def _check_dataset(saved: Mapping[str, Any] | None, partial: Path, dataset_path: str | os.PathLike[str], sha: str) -> None:
    """A resumed run must read the bytes it was trained on (SHA-256 ``sha`` against the resume file's)."""
    if saved is not None and saved["dataset_sha256"] != sha:
        raise DataFileError(
            f"cannot resume from {str(partial)!r}: the dataset {str(dataset_path)!r} is not the one it was "
            f"trained on (SHA-256 {sha[:12]}… vs {saved['dataset_sha256'][:12]}… recorded, "
            f"from {saved.get('dataset_path')!r}); resume with that dataset, or rerun without --resume and "
            "with --force to start over"
        )


def _start(cfg: VAETrainingConfig, train: FrameSet, saved: Mapping[str, Any] | None, partial: Path, dataset_path: str,
           dataset_sha: str) -> _Run:
    """The seeded initial model, optimiser and shuffling generator, with the resume file's states put back."""
    torch.manual_seed(cfg.seed)
    model = BetaVAE.from_config(cfg)
    jv_mean = train.joint_vel.mean(0)  # (7,)
    jv_std = train.joint_vel.std(0).clamp_min(MIN_JOINT_VEL_STD)  # (7,)
    model.jv_mean.copy_(jv_mean)
    model.jv_std.copy_(jv_std)
    dev = torch.device(cfg.device)
    model.to(dev)
    opt = torch.optim.Adam(model.parameters(), lr=cfg.learning_rate)
    gen = torch.Generator().manual_seed(cfg.seed)
    run = _Run(model, opt, gen, dev, jv_mean, jv_std, dataset_path, dataset_sha)
    if saved is not None:
        _restore(run, saved, partial)
    return run


def _restore(run: _Run, saved: Mapping[str, Any], partial: Path) -> None:
    """Weights, Adam state, generator states, history and epoch count of the resume file ``partial``."""
    try:
        run.model.load_state_dict(saved["model"], strict=True)
        run.optimizer.load_state_dict(saved["optimizer"])
        run.shuffle.set_state(saved["rng"]["shuffle"])
        torch.set_rng_state(saved["rng"]["torch_cpu"])
        if run.device.type == "cuda":
            if saved["rng"]["torch_cuda"] is None:
                raise ValueError("no CUDA generator state was saved")
            torch.cuda.set_rng_state(saved["rng"]["torch_cuda"], run.device)
    except (RuntimeError, ValueError, KeyError, TypeError, IndexError) as exc:
        raise DataFileError(
            f"{str(partial)!r}: the saved training state does not fit this model/optimizer: {exc}; {PARTIAL_REMEDY}"
        ) from exc
    run.start_epoch = int(saved["epochs_done"])
    run.history = list(saved["history"])
    run.seconds_before = float(saved["train_seconds"])
    run.resumed_at = [*saved["resumed_at_epochs"], run.start_epoch]


def _run_epochs(run: _Run, train: FrameSet, val: FrameSet, cfg: VAETrainingConfig, partial: Path, progress: bool) -> None:
    """Epochs ``run.start_epoch + 1 .. cfg.epochs``: train, validate, then rewrite the resume file ``partial``."""
    run.clock_start = time.perf_counter()
    steps_per_epoch = math.ceil(len(train) / cfg.batch_size)
    bar = tqdm(total=cfg.epochs * steps_per_epoch, initial=run.start_epoch * steps_per_epoch, desc="train-vae",
               unit="batch", disable=not progress)
    if progress and run.start_epoch:
        bar.write(f"resuming after epoch {run.start_epoch}/{cfg.epochs} from {partial}")
    try:  # the bar is closed on an interruption too, so a message after it starts on its own line
        for epoch in range(run.start_epoch, cfg.epochs):
            sums = _train_epoch(run, train, cfg, bar)
            ev = evaluate(run.model, val, cfg, torch.Generator().manual_seed(cfg.seed + 1))
            n = len(train)
            run.history.append({
                "epoch": epoch + 1,
                "train_loss": sums["loss"] / n,
                "train_recon": sums["recon"] / n,
                "train_kl": sums["kl"] / n,
                "val_loss": ev["loss"],
                "val_recon": ev["recon"],
                "val_kl": ev["kl"],
                "val_image_mse": ev["image_mse"],
            })
            write_torch_file(partial, _partial_contents(run, cfg, epoch + 1))
            bar.set_postfix(val_recon=f"{ev['recon']:.1f}", val_kl=f"{ev['kl']:.1f}", mse=f"{ev['image_mse']:.4f}")
            if progress:
                bar.write(f"epoch {epoch + 1}/{cfg.epochs}: held-out recon {ev['recon']:.2f} nats, KL {ev['kl']:.2f} "
                          f"nats, image MSE {ev['image_mse']:.5f}")
    finally:
        bar.close()


def _train_epoch(run: _Run, train: FrameSet, cfg: VAETrainingConfig, bar: Any) -> dict[str, float]:
    """One Adam pass over the shuffled training frames minimising mean L = L_rec + β·KL per batch; the sums over the
    epoch's frames of L, L_rec and KL (nats)."""
    model, dev = run.model, run.device
    model.train()
    n = len(train)
    perm = torch.randperm(n, generator=run.shuffle)
    tot, tot_rec, tot_kl = 0.0, 0.0, 0.0
    for start in range(0, n, cfg.batch_size):
        idx = perm[start : start + cfg.batch_size]
        img = to_input(train.images[idx].to(dev))  # (B, 3, 64, 64)
        jv = model.normalise_jv(train.joint_vel[idx].to(dev))  # (B, 7)
        logits, jv_hat, mu, logvar = model(img, jv)
        recon, kl, _ = beta_vae_terms(img, jv, logits, jv_hat, mu, logvar, cfg.pixel_noise_std, cfg.joint_vel_noise_std)
        loss = (recon + cfg.beta * kl).mean()
        run.optimizer.zero_grad(set_to_none=True)
        loss.backward()
        run.optimizer.step()
        tot += float(loss.detach()) * len(idx)
        tot_rec += float(recon.detach().sum())
        tot_kl += float(kl.detach().sum())
        bar.update(1)
    return {"loss": tot, "recon": tot_rec, "kl": tot_kl}


def _cpu_state(model: nn.Module) -> dict[str, Tensor]:
    return {k: v.detach().cpu().clone() for k, v in model.state_dict().items()}


def _partial_contents(run: _Run, cfg: VAETrainingConfig, epochs_done: int) -> dict[str, Any]:
    """The resume file after ``epochs_done`` epochs (format in :mod:`~guapo_robosuite.vae.checkpoint`)."""
    return {
        **PARTIAL.header(),
        "epochs_done": epochs_done,
        "config": cfg.to_dict(),
        "dataset_path": run.dataset_path,
        "dataset_sha256": run.dataset_sha256,
        "history": run.history,
        "train_seconds": run.seconds_before + (time.perf_counter() - run.clock_start),
        "resumed_at_epochs": run.resumed_at,
        "model": _cpu_state(run.model),
        "optimizer": run.optimizer.state_dict(),
        "rng": {
            "shuffle": run.shuffle.get_state(),
            "torch_cpu": torch.get_rng_state(),
            "torch_cuda": torch.cuda.get_rng_state(run.device) if run.device.type == "cuda" else None,
        },
    }


def _metadata(run: _Run, cfg: VAETrainingConfig, split: Mapping[str, Any], train_seconds: float, load_seconds: float,
              png: Path) -> dict[str, Any]:
    """The checkpoint's JSON-able metadata (plain JSON types only, for ``weights_only`` loading)."""
    final = {k: run.history[-1][k] for k in ("val_loss", "val_recon", "val_kl", "val_image_mse")}
    metadata: dict[str, Any] = {
        "config": cfg.to_dict(),
        "latent_dim": cfg.latent_dim,
        "image_shape": [IMAGE_SIZE, IMAGE_SIZE, IMAGE_CHANNELS],
        "joint_vel_dim": JOINT_VEL_DIM,
        "joint_vel_mean": run.jv_mean.tolist(),
        "joint_vel_std": run.jv_std.tolist(),
        "dataset_path": run.dataset_path,
        "dataset_sha256": run.dataset_sha256,
        **split,
        "history": run.history,
        "final": final,
        "train_seconds": train_seconds,
        "load_seconds": load_seconds,
        "resumed_at_epochs": run.resumed_at,
        "recon_png": str(png),
        "torch_version": str(torch.__version__),
        "created_unix": time.time(),
    }
    out: dict[str, Any] = json.loads(json.dumps(metadata))
    return out
