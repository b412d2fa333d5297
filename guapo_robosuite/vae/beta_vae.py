"""The β-VAE that gives π_RL its state (paper §IV-C, Fig. 2b; training details §IV-D).

π_RL sees the 64×64×3 wrist image and the 7 joint velocities, both fed into a β-VAE (Higgins et
al., 2017) pre-trained off-line ("160,000 datapoints for 12 epochs", §IV-D); the policy reads its
64-d latent. This module trains that model on a demo file (:mod:`guapo_robosuite.demos`) and
serves its frozen encoder.

Model (shapes for the default 64×64 input; C = ``channels``)::

    image x ∈ [0, 1]^{3×64×64}, joint velocities v ∈ R^7 (z-scored: ṽ = (v − m) / s)
    encoder:  x → 4 × [Conv 4×4 stride 2 + ReLU]: (C0,32,32) → (C1,16,16) → (C2,8,8) → (C3,4,4)
              → flatten (16·C3) ⊕ ṽ (7) → Linear + ReLU (hidden) → μ ∈ R^64, log σ² ∈ R^64
    decoder:  z → Linear + ReLU (hidden) → Linear (16·C3) → 4 × [ConvTranspose 4×4 stride 2]
              → x̂ = sigmoid(·) ∈ [0, 1]^{3×64×64};   hidden → Linear → v̂ ∈ R^7

Objective: the negative β-ELBO, per frame, with Gaussian likelihoods of fixed standard deviation
σ_x (pixels) and σ_v (normalised joint velocities), constants dropped::

    L = L_rec + β · KL
    L_rec = ‖x − x̂‖² / (2 σ_x²) + ‖ṽ − v̂‖² / (2 σ_v²)                       (nats)
    KL    = KL(q(z|x,v) ‖ N(0, I)) = ½ Σ_i (μ_i² + σ_i² − 1 − log σ_i²)     (nats)
    z     = μ + σ ⊙ ε,  ε ~ N(0, I)        (reparameterisation)

Only the ratio β · 2σ_x² matters against the image error; the paper gives no β, so β = 1 with
σ_x = 0.1 is the default. The RL state is the posterior mean μ (:class:`FrozenEncoder`).

Checkpoint (``torch.save`` of plain containers, loadable with ``torch.load(weights_only=True)``)::

    {"format": "guapo-beta-vae", "format_version": 1,
     "state_dict": {name: tensor},          # the whole BetaVAE (encoder + decoder + v normalisation)
     "metadata": {...}}                     # JSON-able: config, joint_vel_mean/std, dataset path and
                                            # SHA-256, split sizes, per-epoch history, final metrics

Resume file ``<out>.partial.pt`` (:func:`partial_path`), rewritten atomically after every epoch while
:func:`train_vae` runs and removed once the checkpoint is written; tensors and plain data only,
loaded with ``torch.load(weights_only=True)`` (:func:`read_partial`)::

    {"format": "guapo-beta-vae-partial", "format_version": 1,
     "epochs_done": int, "history": [row per finished epoch],
     "config": VAETrainingConfig.to_dict(), "dataset_path": str, "dataset_sha256": str,
     "train_seconds": float, "resumed_at_epochs": [int],
     "model": state_dict (CPU tensors), "optimizer": Adam state_dict,
     "rng": {"shuffle": torch.Generator state, "torch_cpu": torch.get_rng_state(),
             "torch_cuda": torch.cuda.get_rng_state() or None}}

``train_vae(..., resume=True)`` (``guapo train-vae --resume``) continues from it and ends with the same
weights, bit for bit on the CPU, as an uninterrupted run (see :func:`train_vae`).
"""

from __future__ import annotations

import contextlib
import dataclasses
import glob
import io
import json
import math
import os
import time
from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass, fields
from pathlib import Path
from typing import Any

import numpy as np
import torch
from numpy.typing import ArrayLike, NDArray
from torch import Tensor, nn
from torch.nn import functional as F

from guapo_robosuite.errors import ConfigError, DataFileError
from guapo_robosuite.io.header import FileFormat, check_header

CHECKPOINT_FORMAT = "guapo-beta-vae"
CHECKPOINT_VERSION = 1
PARTIAL_FORMAT = "guapo-beta-vae-partial"
PARTIAL_VERSION = 1
#: The headers of the checkpoint and of the resume file (:mod:`guapo_robosuite.io.header`).
CHECKPOINT = FileFormat(CHECKPOINT_FORMAT, CHECKPOINT_VERSION)
PARTIAL = FileFormat(PARTIAL_FORMAT, PARTIAL_VERSION)
#: What to do about a resume file that cannot be used (ends every such message).
_PARTIAL_REMEDY = "delete it, or rerun without --resume and with --force to start over"
IMAGE_SIZE = 64
IMAGE_CHANNELS = 3
JOINT_VEL_DIM = 7
#: Smallest joint-velocity std used for normalisation (a joint that never moves), rad/s.
MIN_JOINT_VEL_STD = 1e-3


# ------------------------------------------------------------------------------------------------
# configuration
# ------------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class VAETrainingConfig:
    """Architecture and training settings of the β-VAE. Use :meth:`preset` for ``"cpu"`` / ``"paper"``."""

    latent_dim: int = 64
    """Size of the latent z, dimensionless (the paper's 64, §IV-C)."""
    beta: float = 1.0
    """β, the weight of the KL term in L = L_rec + β·KL, dimensionless, > 0."""
    epochs: int = 10
    """Passes over the training frames."""
    batch_size: int = 64
    """Frames per gradient step."""
    learning_rate: float = 1e-3
    """Adam step size."""
    max_frames: int | None = 20_000
    """Most frames loaded from the dataset (a seeded uniform subset when it holds more); None: all.
    The paper trains on 160,000 (§IV-D)."""
    channels: tuple[int, ...] = (16, 32, 64, 128)
    """Output channels of the 4 stride-2 convolutions of the encoder (mirrored in the decoder)."""
    hidden_dim: int = 256
    """Width of the fully connected layer on either side of the latent."""
    pixel_noise_std: float = 0.1
    """σ_x of the Gaussian image likelihood, in pixel intensity units (pixels scaled to [0, 1])."""
    joint_vel_noise_std: float = 0.5
    """σ_v of the Gaussian joint-velocity likelihood, in units of the per-joint std (z-scored)."""
    val_fraction: float = 0.1
    """Fraction of frames held out when the file's mask/valid is empty, in (0, 1)."""
    seed: int = 0
    """Seed of initialisation, frame subset, split fallback, shuffling and sampling."""
    num_threads: int = 1
    """torch intra-op threads during training (restored afterwards), 1 or 2. On this shared 2-core
    machine 1 thread measured 13× faster than 2 (0.10 vs 1.3 s per batch of 64) while another
    process held a core: OpenMP workers spin against the other load."""
    device: str = "cpu"
    """torch device for training ("cpu", "cuda", "cuda:0", ...); the checkpoint is always saved on the CPU."""
    recon_grid_frames: int = 8
    """Held-out frames shown in the reconstruction PNG (originals above reconstructions)."""
    preset_name: str = "cpu"
    """Label of the preset this config came from (informational)."""

    def __post_init__(self) -> None:
        def positive_int(name: str) -> None:
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int) or v < 1:
                raise ConfigError(f"VAETrainingConfig.{name} must be a positive integer, got {v!r}")

        def positive_float(name: str) -> None:
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not 0 < v <= np.finfo(np.float64).max:
                raise ConfigError(f"VAETrainingConfig.{name} must be a positive finite number, got {v!r}")

        for name in ("latent_dim", "epochs", "batch_size", "hidden_dim", "num_threads", "recon_grid_frames"):
            positive_int(name)
        for name in ("beta", "learning_rate", "pixel_noise_std", "joint_vel_noise_std"):
            positive_float(name)
        if self.max_frames is not None and (
            isinstance(self.max_frames, bool) or not isinstance(self.max_frames, int) or self.max_frames < 2
        ):
            raise ConfigError(f"VAETrainingConfig.max_frames must be None or an integer >= 2, got {self.max_frames!r}")
        if (
            not isinstance(self.channels, tuple)
            or len(self.channels) != 4
            or any(isinstance(c, bool) or not isinstance(c, int) or c < 1 for c in self.channels)
        ):
            raise ConfigError(f"VAETrainingConfig.channels must be a tuple of 4 positive ints, got {self.channels!r}")
        if isinstance(self.val_fraction, bool) or not isinstance(self.val_fraction, (int, float)) or not 0 < self.val_fraction < 1:
            raise ConfigError(f"VAETrainingConfig.val_fraction must be in (0, 1), got {self.val_fraction!r}")
        if isinstance(self.seed, bool) or not isinstance(self.seed, int) or self.seed < 0:
            raise ConfigError(f"VAETrainingConfig.seed must be a non-negative integer, got {self.seed!r}")
        if self.num_threads > 2:
            raise ConfigError(f"VAETrainingConfig.num_threads must be <= 2 on this machine, got {self.num_threads!r}")
        if not isinstance(self.device, str) or not (self.device == "cpu" or self.device.startswith("cuda")):
            raise ConfigError(f"VAETrainingConfig.device must be 'cpu' or 'cuda[:N]', got {self.device!r}")
        if not isinstance(self.preset_name, str):
            raise ConfigError(f"VAETrainingConfig.preset_name must be a string, got {self.preset_name!r}")

    @classmethod
    def preset(cls, name: str = "cpu", **overrides: Any) -> VAETrainingConfig:
        """``"cpu"`` (default: minutes on 2 cores) or ``"paper"`` (160k frames, 12 epochs, §IV-D), with overrides."""
        if name not in PRESETS:
            raise ConfigError(f"unknown VAE preset {name!r}; choose one of {sorted(PRESETS)}")
        known = {f.name for f in fields(cls)}
        unknown = sorted(set(overrides) - known)
        if unknown:
            raise ConfigError(f"unknown VAETrainingConfig field(s) {unknown}; known fields are {sorted(known)}")
        return dataclasses.replace(cls(**PRESETS[name]), preset_name=name, **overrides)

    def replace(self, **changes: Any) -> VAETrainingConfig:
        known = {f.name for f in fields(self)}
        unknown = sorted(set(changes) - known)
        if unknown:
            raise ConfigError(f"unknown VAETrainingConfig field(s) {unknown}; known fields are {sorted(known)}")
        return dataclasses.replace(self, **changes)

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready values (tuples become lists)."""
        return {f.name: list(v) if isinstance(v := getattr(self, f.name), tuple) else v for f in fields(self)}

    @classmethod
    def from_dict(cls, values: Mapping[str, Any]) -> VAETrainingConfig:
        known = {f.name for f in fields(cls)}
        unknown = sorted(set(values) - known)
        if unknown:
            raise ConfigError(f"unknown VAETrainingConfig field(s) {unknown}")
        kwargs: dict[str, Any] = {k: tuple(v) if isinstance(v, list) else v for k, v in values.items()}
        return cls(**kwargs)


#: Preset name → field values. ``cpu``: a small net on ≤20k frames, 10 epochs, 1 thread (minutes on a CPU);
#: ``paper``: the paper's scale (§IV-D: 160,000 frames, 12 epochs), a wider net.
PRESETS: dict[str, dict[str, Any]] = {
    "cpu": {},  # the VAETrainingConfig defaults
    "paper": {
        "epochs": 12,
        "max_frames": 160_000,
        "batch_size": 128,
        "channels": (32, 64, 128, 256),
        "hidden_dim": 512,
        "learning_rate": 5e-4,
    },
}


# ------------------------------------------------------------------------------------------------
# model
# ------------------------------------------------------------------------------------------------
class Encoder(nn.Module):
    """q(z | x, v): images (B, 3, 64, 64) float in [0, 1] and ṽ (B, 7) → μ, log σ² (B, latent)."""

    def __init__(self, latent_dim: int, channels: Sequence[int], hidden_dim: int) -> None:
        super().__init__()
        c = list(channels)
        self.conv = nn.Sequential(
            nn.Conv2d(IMAGE_CHANNELS, c[0], 4, 2, 1), nn.ReLU(),  # (c0, 32, 32)
            nn.Conv2d(c[0], c[1], 4, 2, 1), nn.ReLU(),  # (c1, 16, 16)
            nn.Conv2d(c[1], c[2], 4, 2, 1), nn.ReLU(),  # (c2, 8, 8)
            nn.Conv2d(c[2], c[3], 4, 2, 1), nn.ReLU(),  # (c3, 4, 4)
        )  # fmt: skip
        self.flat_dim = c[3] * 4 * 4
        self.fc = nn.Linear(self.flat_dim + JOINT_VEL_DIM, hidden_dim)
        self.mu = nn.Linear(hidden_dim, latent_dim)
        self.logvar = nn.Linear(hidden_dim, latent_dim)

    def forward(self, image: Tensor, jv: Tensor) -> tuple[Tensor, Tensor]:
        h = self.conv(image).flatten(1)  # (B, 16·c3)
        h = F.relu(self.fc(torch.cat([h, jv], dim=1)))  # (B, hidden)
        return self.mu(h), self.logvar(h)  # (B, latent) each


class Decoder(nn.Module):
    """p(x, v | z): z (B, latent) → image logits (B, 3, 64, 64), v̂ (B, 7)."""

    def __init__(self, latent_dim: int, channels: Sequence[int], hidden_dim: int) -> None:
        super().__init__()
        c = list(channels)
        self.c_top = c[3]
        self.fc = nn.Linear(latent_dim, hidden_dim)
        self.fc_img = nn.Linear(hidden_dim, c[3] * 4 * 4)
        self.jv = nn.Linear(hidden_dim, JOINT_VEL_DIM)
        self.deconv = nn.Sequential(
            nn.ConvTranspose2d(c[3], c[2], 4, 2, 1), nn.ReLU(),  # (c2, 8, 8)
            nn.ConvTranspose2d(c[2], c[1], 4, 2, 1), nn.ReLU(),  # (c1, 16, 16)
            nn.ConvTranspose2d(c[1], c[0], 4, 2, 1), nn.ReLU(),  # (c0, 32, 32)
            nn.ConvTranspose2d(c[0], IMAGE_CHANNELS, 4, 2, 1),  # (3, 64, 64) logits
        )  # fmt: skip

    def forward(self, z: Tensor) -> tuple[Tensor, Tensor]:
        h = F.relu(self.fc(z))  # (B, hidden)
        img = self.deconv(F.relu(self.fc_img(h)).view(-1, self.c_top, 4, 4))  # (B, 3, 64, 64)
        return img, self.jv(h)  # logits, v̂ (B, 7)


class BetaVAE(nn.Module):
    """Encoder + decoder + the joint-velocity normalisation (buffers ``jv_mean``, ``jv_std``, rad/s)."""

    jv_mean: Tensor  # (7,) buffer
    jv_std: Tensor  # (7,) buffer

    def __init__(self, latent_dim: int = 64, channels: Sequence[int] = (16, 32, 64, 128), hidden_dim: int = 256) -> None:
        super().__init__()
        self.latent_dim = latent_dim
        self.encoder = Encoder(latent_dim, channels, hidden_dim)
        self.decoder = Decoder(latent_dim, channels, hidden_dim)
        self.register_buffer("jv_mean", torch.zeros(JOINT_VEL_DIM))
        self.register_buffer("jv_std", torch.ones(JOINT_VEL_DIM))

    @classmethod
    def from_config(cls, config: VAETrainingConfig) -> BetaVAE:
        return cls(config.latent_dim, config.channels, config.hidden_dim)

    def normalise_jv(self, jv: Tensor) -> Tensor:
        """ṽ = (v − m) / s, (B, 7)."""
        return (jv - self.jv_mean) / self.jv_std

    def forward(self, image: Tensor, jv_norm: Tensor) -> tuple[Tensor, Tensor, Tensor, Tensor]:
        """(image (B,3,64,64) in [0,1], ṽ (B,7)) → (image logits, v̂, μ, log σ²); z is sampled."""
        mu, logvar = self.encoder(image, jv_norm)
        z = mu + torch.exp(0.5 * logvar) * torch.randn_like(mu)  # reparameterisation
        logits, jv_hat = self.decoder(z)
        return logits, jv_hat, mu, logvar


def beta_vae_terms(
    image: Tensor,
    jv_norm: Tensor,
    logits: Tensor,
    jv_hat: Tensor,
    mu: Tensor,
    logvar: Tensor,
    pixel_noise_std: float,
    joint_vel_noise_std: float,
) -> tuple[Tensor, Tensor, Tensor]:
    """Per-frame (B,) terms: L_rec (nats), KL (nats), image MSE per pixel value — see the module docstring."""
    x_hat = torch.sigmoid(logits)
    sq_img = (x_hat - image).pow(2).flatten(1).sum(1)  # (B,)
    sq_jv = (jv_hat - jv_norm).pow(2).sum(1)  # (B,)
    recon = sq_img / (2 * pixel_noise_std**2) + sq_jv / (2 * joint_vel_noise_std**2)
    kl = 0.5 * (mu.pow(2) + logvar.exp() - 1.0 - logvar).sum(1)  # (B,)
    return recon, kl, sq_img / image[0].numel()


# ------------------------------------------------------------------------------------------------
# data
# ------------------------------------------------------------------------------------------------
@dataclass
class FrameSet:
    """Frames in memory: images uint8 (N, 64, 64, 3), joint velocities float32 (N, 7)."""

    images: Tensor
    joint_vel: Tensor

    def __len__(self) -> int:
        return int(self.images.shape[0])


def load_frames(dataset_path: str | os.PathLike[str], config: VAETrainingConfig) -> tuple[FrameSet, FrameSet, dict[str, Any]]:
    """Train and held-out frames of a demo file (obs/ of every demo), with split details.

    The held-out split is the file's ``mask/valid`` demos; when that is empty, a seeded random
    ``val_fraction`` of the frames. With ``max_frames`` a seeded uniform subset is kept.
    """
    from guapo_robosuite.demos import IMAGE_KEY, JOINT_VEL_KEY, DemoFile

    path = Path(dataset_path)
    rng = np.random.default_rng(config.seed)
    with DemoFile(path) as df:
        info = df.info
        if info.total < 2:
            raise DataFileError(f"{str(path)!r}: holds {info.total} frame(s); the VAE needs at least 2")
        keep = np.ones(info.total, dtype=bool)
        if config.max_frames is not None and info.total > config.max_frames:
            keep[:] = False
            keep[rng.choice(info.total, size=config.max_frames, replace=False)] = True
        images, jvs, is_valid = [], [], []
        offset = 0
        valid_names = set(info.valid)
        for name in info.demo_names:
            n = info.num_samples[name]
            sel = keep[offset : offset + n]
            offset += n
            if not sel.any():
                continue
            img = df.read(name, f"obs/{IMAGE_KEY}")  # (n, H, W, 3) uint8
            if img.shape[1:] != (IMAGE_SIZE, IMAGE_SIZE, IMAGE_CHANNELS):
                raise DataFileError(f"{str(path)!r}: data/{name}/obs/{IMAGE_KEY} is {img.shape[1:]}, the VAE needs (64, 64, 3)")
            jv = df.read(name, f"obs/{JOINT_VEL_KEY}")  # (n, 7)
            if jv.shape[1:] != (JOINT_VEL_DIM,):
                raise DataFileError(f"{str(path)!r}: data/{name}/obs/{JOINT_VEL_KEY} is {jv.shape[1:]}, expected (7,)")
            images.append(img[sel])
            jvs.append(jv[sel].astype(np.float32))
            is_valid.append(np.full(int(sel.sum()), name in valid_names))
    all_img = np.concatenate(images)
    all_jv = np.concatenate(jvs)
    valid_mask = np.concatenate(is_valid)
    split = "mask/valid"
    if valid_mask.all() or not valid_mask.any():
        split = f"random {config.val_fraction:.0%} of frames (mask/valid empty)"
        n_val = max(1, int(round(config.val_fraction * len(all_img))))
        valid_mask = np.zeros(len(all_img), dtype=bool)
        valid_mask[rng.choice(len(all_img), size=n_val, replace=False)] = True
    if not np.all(np.isfinite(all_jv)):
        raise DataFileError(f"{str(path)!r}: joint velocities hold NaN or inf")
    train = FrameSet(torch.from_numpy(all_img[~valid_mask]), torch.from_numpy(all_jv[~valid_mask]))
    val = FrameSet(torch.from_numpy(all_img[valid_mask]), torch.from_numpy(all_jv[valid_mask]))
    details = {"split": split, "train_frames": len(train), "val_frames": len(val), "file_frames": info.total}
    return train, val, details


def _to_input(images_u8: Tensor) -> Tensor:
    """uint8 (B, H, W, 3) → float (B, 3, H, W) in [0, 1], channels-last memory (no transpose copy)."""
    return images_u8.permute(0, 3, 1, 2).float().div_(255.0)


# ------------------------------------------------------------------------------------------------
# training
# ------------------------------------------------------------------------------------------------
@torch.no_grad()
def evaluate(model: BetaVAE, frames: FrameSet, config: VAETrainingConfig, generator: torch.Generator) -> dict[str, float]:
    """Mean per-frame L_rec, KL, L = L_rec + β·KL and image MSE over ``frames`` (z sampled, seeded)."""
    model.eval()
    dev = model.jv_mean.device
    sums = {"recon": 0.0, "kl": 0.0, "image_mse": 0.0}
    for start in range(0, len(frames), 256):
        img = _to_input(frames.images[start : start + 256].to(dev))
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


def recon_png_path(out_path: str | os.PathLike[str]) -> Path:
    """Where :func:`train_vae` writes the reconstruction grid: ``<stem>_recon.png`` next to the checkpoint."""
    p = Path(out_path)
    return p.with_name(f"{p.stem}_recon.png")


@torch.no_grad()
def save_recon_grid(model: BetaVAE, frames: FrameSet, n: int, path: Path) -> Path:
    """A PNG with ``n`` frames: originals (top row) and reconstructions from μ (bottom row)."""
    import imageio.v3 as iio

    from guapo_robosuite.io.atomic import atomic_write_bytes

    model.eval()
    idx = torch.linspace(0, len(frames) - 1, steps=min(n, len(frames))).round().long()
    orig = frames.images[idx]  # (n, 64, 64, 3) uint8
    dev = model.jv_mean.device
    mu, _ = model.encoder(_to_input(orig.to(dev)), model.normalise_jv(frames.joint_vel[idx].to(dev)))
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


def partial_path(out_path: str | os.PathLike[str]) -> Path:
    """The resume file of a :func:`train_vae` run writing ``out_path``: ``<out>.partial.pt`` beside it."""
    p = Path(out_path)
    return p.with_name(f"{p.name}.partial.pt")


def read_partial(path: str | os.PathLike[str]) -> dict[str, Any]:
    """The contents of a resume file (:func:`partial_path`), checked; :class:`DataFileError` names the file on any problem.

    Loaded with ``torch.load(map_location="cpu", weights_only=True)``: tensors and plain Python data only.
    """
    p = Path(path)

    def err(what: str) -> DataFileError:
        return DataFileError(f"{str(p)!r}: {what}; {_PARTIAL_REMEDY}")

    if p.is_dir():
        raise err("is a directory, not a partial VAE run")
    try:
        state = torch.load(p, map_location="cpu", weights_only=True)
    except Exception as exc:  # UnpicklingError, RuntimeError, EOFError, OSError, ... for bad files
        raise err(f"not a loadable partial VAE run (empty, truncated, corrupt, or holds non-tensor objects): {exc}") from exc
    check_header(state, PARTIAL, p, hint=f"; {_PARTIAL_REMEDY}")
    config, done, history = state.get("config"), state.get("epochs_done"), state.get("history")
    if not isinstance(config, dict) or not isinstance(config.get("epochs"), int):
        raise err("'config' is missing or invalid")
    if isinstance(done, bool) or not isinstance(done, int) or not 1 <= done <= config["epochs"]:
        raise err(f"'epochs_done' must be an integer in 1..{config['epochs']}, got {done!r}")
    if not isinstance(history, list) or len(history) != done or not all(isinstance(h, dict) for h in history):
        raise err(f"'history' must be a list of {done} per-epoch rows")
    if not isinstance(state.get("dataset_sha256"), str):
        raise err("'dataset_sha256' is missing")
    model, opt, rng = state.get("model"), state.get("optimizer"), state.get("rng")
    if not isinstance(model, dict) or not model or not all(isinstance(v, Tensor) for v in model.values()):
        raise err("'model' must map names to tensors")
    if not isinstance(opt, dict) or "state" not in opt or "param_groups" not in opt:
        raise err("'optimizer' is not an optimizer state_dict")
    if (
        not isinstance(rng, dict)
        or not isinstance(rng.get("shuffle"), Tensor)
        or not isinstance(rng.get("torch_cpu"), Tensor)
        or not (rng.get("torch_cuda") is None or isinstance(rng.get("torch_cuda"), Tensor))
    ):
        raise err("'rng' must hold the 'shuffle', 'torch_cpu' (and 'torch_cuda' or None) generator states")
    seconds = state.get("train_seconds")
    if isinstance(seconds, bool) or not isinstance(seconds, (int, float)):
        raise err("'train_seconds' is missing")
    resumes = state.get("resumed_at_epochs")
    if not isinstance(resumes, list) or not all(isinstance(e, int) for e in resumes):
        raise err("'resumed_at_epochs' must be a list of epoch numbers")
    return state


def train_vae(
    dataset_path: str | os.PathLike[str],
    out_path: str | os.PathLike[str],
    config: VAETrainingConfig | None = None,
    progress: bool = True,
    force: bool = False,
    resume: bool = False,
) -> dict[str, Any]:
    """Train the β-VAE on ``dataset_path`` and write the checkpoint ``out_path`` and its PNG grid.

    Minimises L = L_rec + β·KL (module docstring) with Adam over ``config.epochs`` passes; after
    every epoch it evaluates L_rec, KL and image MSE on the held-out split. Returns the summary
    (also stored as the checkpoint's metadata): config, split, normalisation, per-epoch ``history``,
    ``final`` held-out figures, ``train_seconds``, ``dataset_sha256``, ``resumed_at_epochs``, output paths.

    Interruption and resume. After every epoch the whole training state is written atomically to the
    resume file :func:`partial_path` (``<out>.partial.pt``; format in the module docstring): weights,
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

    Output rules:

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
    behind, are deleted at the start: two runs must not write the same ``out_path`` at once.
    """
    from tqdm import tqdm

    from guapo_robosuite.io.atomic import atomic_write_bytes, remove_stale_temp_files
    from guapo_robosuite.io.provenance import file_sha256
    from guapo_robosuite.io.resume import check_identity, decide_start

    cfg = config or VAETrainingConfig.preset("cpu")
    if not isinstance(cfg, VAETrainingConfig):
        raise ConfigError(f"config must be a VAETrainingConfig, got {type(cfg).__name__}")
    out = Path(out_path)
    partial = partial_path(out)
    saved: dict[str, Any] | None = None
    plan = decide_start(out, partial, resume=resume, force=force)
    if plan.resume:
        saved = read_partial(partial)
        check_identity(saved["config"], cfg.to_dict(), partial)
    if out.suffix != ".pt":
        raise ConfigError(f"out_path must end in .pt, got {str(out)!r}")
    if plan.discard_state:
        partial.unlink()
    png_path = recon_png_path(out)
    for target in (out, partial, png_path):
        remove_stale_temp_files(target.parent, glob.escape(target.name))

    old_threads = torch.get_num_threads()
    torch.set_num_threads(cfg.num_threads)
    try:
        t0 = time.perf_counter()
        train, val, split = load_frames(dataset_path, cfg)
        load_seconds = time.perf_counter() - t0
        dataset_sha = file_sha256(dataset_path)
        if saved is not None and saved["dataset_sha256"] != dataset_sha:
            raise DataFileError(
                f"cannot resume from {str(partial)!r}: the dataset {str(dataset_path)!r} is not the one it was "
                f"trained on (SHA-256 {dataset_sha[:12]}… vs {saved['dataset_sha256'][:12]}… recorded, "
                f"from {saved.get('dataset_path')!r}); resume with that dataset, or rerun without --resume and "
                "with --force to start over"
            )
        torch.manual_seed(cfg.seed)
        model = BetaVAE.from_config(cfg)
        jv_mean = train.joint_vel.mean(0)  # (7,)
        jv_std = train.joint_vel.std(0).clamp_min(MIN_JOINT_VEL_STD)  # (7,)
        model.jv_mean.copy_(jv_mean)
        model.jv_std.copy_(jv_std)
        dev = torch.device(cfg.device)
        model.to(dev)
        opt = torch.optim.Adam(model.parameters(), lr=cfg.learning_rate)
        gen = torch.Generator().manual_seed(cfg.seed)  # shuffling; z is sampled from torch's global generator
        eval_gen_seed = cfg.seed + 1
        history: list[dict[str, float]] = []
        start_epoch, seconds_before, resumed_at = 0, 0.0, []
        if saved is not None:
            try:
                model.load_state_dict(saved["model"], strict=True)
                opt.load_state_dict(saved["optimizer"])
                gen.set_state(saved["rng"]["shuffle"])
                torch.set_rng_state(saved["rng"]["torch_cpu"])
                if dev.type == "cuda":
                    if saved["rng"]["torch_cuda"] is None:
                        raise ValueError("no CUDA generator state was saved")
                    torch.cuda.set_rng_state(saved["rng"]["torch_cuda"], dev)
            except (RuntimeError, ValueError, KeyError, TypeError, IndexError) as exc:
                raise DataFileError(
                    f"{str(partial)!r}: the saved training state does not fit this model/optimizer: {exc}; "
                    f"{_PARTIAL_REMEDY}"
                ) from exc
            start_epoch = int(saved["epochs_done"])
            history = list(saved["history"])
            seconds_before = float(saved["train_seconds"])
            resumed_at = [*saved["resumed_at_epochs"], start_epoch]
        t_train = time.perf_counter()
        n = len(train)
        steps_per_epoch = math.ceil(n / cfg.batch_size)
        bar = tqdm(
            total=cfg.epochs * steps_per_epoch,
            initial=start_epoch * steps_per_epoch,
            desc="train-vae",
            unit="batch",
            disable=not progress,
        )
        if progress and start_epoch:
            bar.write(f"resuming after epoch {start_epoch}/{cfg.epochs} from {partial}")
        try:  # the bar is closed on an interruption too, so a message after it starts on its own line
            for epoch in range(start_epoch, cfg.epochs):
                model.train()
                perm = torch.randperm(n, generator=gen)
                tot, tot_rec, tot_kl = 0.0, 0.0, 0.0
                for start in range(0, n, cfg.batch_size):
                    idx = perm[start : start + cfg.batch_size]
                    img = _to_input(train.images[idx].to(dev))  # (B, 3, 64, 64)
                    jv = model.normalise_jv(train.joint_vel[idx].to(dev))  # (B, 7)
                    logits, jv_hat, mu, logvar = model(img, jv)
                    recon, kl, _ = beta_vae_terms(img, jv, logits, jv_hat, mu, logvar, cfg.pixel_noise_std, cfg.joint_vel_noise_std)
                    loss = (recon + cfg.beta * kl).mean()
                    opt.zero_grad(set_to_none=True)
                    loss.backward()
                    opt.step()
                    b = len(idx)
                    tot += float(loss.detach()) * b
                    tot_rec += float(recon.detach().sum())
                    tot_kl += float(kl.detach().sum())
                    bar.update(1)
                ev = evaluate(model, val, cfg, torch.Generator().manual_seed(eval_gen_seed))
                row = {
                    "epoch": epoch + 1,
                    "train_loss": tot / n,
                    "train_recon": tot_rec / n,
                    "train_kl": tot_kl / n,
                    "val_loss": ev["loss"],
                    "val_recon": ev["recon"],
                    "val_kl": ev["kl"],
                    "val_image_mse": ev["image_mse"],
                }
                history.append(row)
                progress_state = {
                    **PARTIAL.header(),
                    "epochs_done": epoch + 1,
                    "config": cfg.to_dict(),
                    "dataset_path": str(Path(dataset_path).resolve()),
                    "dataset_sha256": dataset_sha,
                    "history": history,
                    "train_seconds": seconds_before + (time.perf_counter() - t_train),
                    "resumed_at_epochs": resumed_at,
                    "model": {k: v.detach().cpu().clone() for k, v in model.state_dict().items()},
                    "optimizer": opt.state_dict(),
                    "rng": {
                        "shuffle": gen.get_state(),
                        "torch_cpu": torch.get_rng_state(),
                        "torch_cuda": torch.cuda.get_rng_state(dev) if dev.type == "cuda" else None,
                    },
                }
                buf = io.BytesIO()
                torch.save(progress_state, buf)
                atomic_write_bytes(partial, buf.getvalue())
                del progress_state, buf
                bar.set_postfix(val_recon=f"{ev['recon']:.1f}", val_kl=f"{ev['kl']:.1f}", mse=f"{ev['image_mse']:.4f}")
                if progress:
                    bar.write(
                        f"epoch {epoch + 1}/{cfg.epochs}: held-out recon {ev['recon']:.2f} nats, KL {ev['kl']:.2f} nats, "
                        f"image MSE {ev['image_mse']:.5f}"
                    )
        finally:
            bar.close()
        train_seconds = seconds_before + (time.perf_counter() - t_train)
        png = save_recon_grid(model, val, cfg.recon_grid_frames, png_path)
        final = {k: history[-1][k] for k in ("val_loss", "val_recon", "val_kl", "val_image_mse")}
        metadata: dict[str, Any] = {
            "config": cfg.to_dict(),
            "latent_dim": cfg.latent_dim,
            "image_shape": [IMAGE_SIZE, IMAGE_SIZE, IMAGE_CHANNELS],
            "joint_vel_dim": JOINT_VEL_DIM,
            "joint_vel_mean": jv_mean.tolist(),
            "joint_vel_std": jv_std.tolist(),
            "dataset_path": str(Path(dataset_path).resolve()),
            "dataset_sha256": dataset_sha,
            **split,
            "history": history,
            "final": final,
            "train_seconds": train_seconds,
            "load_seconds": load_seconds,
            "resumed_at_epochs": resumed_at,
            "recon_png": str(png),
            "torch_version": str(torch.__version__),
            "created_unix": time.time(),
        }
        metadata = json.loads(json.dumps(metadata))  # plain JSON types only (weights_only loading)
        ckpt = {
            **CHECKPOINT.header(),
            "state_dict": {k: v.detach().cpu().clone() for k, v in model.state_dict().items()},
            "metadata": metadata,
        }
        buf = io.BytesIO()
        torch.save(ckpt, buf)
        atomic_write_bytes(out, buf.getvalue())
        partial.unlink(missing_ok=True)  # only after the final checkpoint is in place
        return {"checkpoint": str(out), **metadata}
    finally:
        torch.set_num_threads(old_threads)


# ------------------------------------------------------------------------------------------------
# loading and the frozen encoder
# ------------------------------------------------------------------------------------------------
def load_checkpoint(path: str | os.PathLike[str]) -> tuple[BetaVAE, dict[str, Any]]:
    """The trained :class:`BetaVAE` (eval mode) and its metadata; :class:`DataFileError` names the file on any problem."""
    p = Path(path)

    def err(what: str) -> DataFileError:
        return DataFileError(f"{str(p)!r}: {what}")

    if not p.exists():
        raise err("no such file (train one with `guapo train-vae`)")
    if p.is_dir():
        raise err("is a directory, not a VAE checkpoint")
    try:
        ckpt = torch.load(p, map_location="cpu", weights_only=True)
    except Exception as exc:  # torch raises many types for bad files (UnpicklingError, RuntimeError, EOFError, ...)
        raise err(f"not a loadable VAE checkpoint (empty, truncated, corrupt, or holds non-tensor objects): {exc}") from exc
    check_header(ckpt, CHECKPOINT, p)
    state, meta = ckpt.get("state_dict"), ckpt.get("metadata")
    if not isinstance(state, dict) or not all(isinstance(v, Tensor) for v in state.values()):
        raise err("'state_dict' must map names to tensors")
    if not isinstance(meta, dict) or "config" not in meta:
        raise err("'metadata' with the training 'config' is missing")
    try:
        cfg = VAETrainingConfig.from_dict(meta["config"])
    except (ConfigError, TypeError) as exc:
        raise err(f"metadata['config'] is invalid: {exc}") from exc
    model = BetaVAE.from_config(cfg)
    try:
        model.load_state_dict(state, strict=True)
    except RuntimeError as exc:
        raise err(f"weights do not fit the stored architecture: {exc}") from exc
    model.eval()
    return model, meta


class FrozenEncoder:
    """The trained encoder as π_RL's state function: (wrist image, joint velocities) → μ (paper §IV-C).

    Frozen: eval mode, ``requires_grad=False``, run under ``torch.inference_mode``. The input
    scalings are folded into the weights at load time — the first convolution takes raw uint8 values
    (weights ÷ 255) and the first linear layer takes raw joint velocities (W' = W/s, b' = b − W'm) —
    so a call does no normalisation passes. A (64, 64, 3) uint8 HWC array becomes a (1, 3, 64, 64)
    channels-last view without a transpose copy; the one unavoidable copy is uint8 → float32.

    Threads: a call runs with ``num_threads`` torch threads (default 1; the global setting is
    switched for the call and restored, ~0.1 ms, skipped when it already matches; None leaves it).
    On this shared 2-core machine, with another process busy on one core, 2 threads took 68 ms for
    one frame and 140 ms for 64 frames, against 0.6 ms and 12 ms with 1 thread.

    Per-call cost measured on this machine (torch 2.13 CPU, 1 thread, the ``cpu`` preset net
    trained on 20 collected episodes): median 0.6–0.75 ms (p90 under 0.95 ms) for one frame, the
    NumPy → torch → NumPy round trip included, and 11–12 ms for a batch of 64.
    """

    def __init__(self, model: BetaVAE, metadata: Mapping[str, Any] | None = None, num_threads: int | None = 1) -> None:
        if num_threads is not None and (isinstance(num_threads, bool) or not isinstance(num_threads, int) or num_threads < 1):
            raise ConfigError(f"num_threads must be None or a positive integer, got {num_threads!r}")
        self.num_threads = num_threads
        enc = model.encoder
        self.metadata: dict[str, Any] = dict(metadata or {})
        self.latent_dim = int(model.latent_dim)
        with torch.no_grad():
            folded = Encoder(model.latent_dim, [m.out_channels for m in enc.conv if isinstance(m, nn.Conv2d)], enc.fc.out_features)
            folded.load_state_dict(enc.state_dict())
            first = folded.conv[0]
            assert isinstance(first, nn.Conv2d)
            first.weight.div_(255.0)  # raw uint8 pixel values in
            w_jv = folded.fc.weight[:, enc.flat_dim :]  # (hidden, 7) view
            w_jv.div_(model.jv_std)  # W' = W / s
            folded.fc.bias.sub_(w_jv @ model.jv_mean)  # b' = b − W' m
        folded.eval()
        folded.requires_grad_(False)
        self._enc: Encoder = folded.to(memory_format=torch.channels_last)  # type: ignore[call-overload]

    @classmethod
    def load(cls, path: str | os.PathLike[str], num_threads: int | None = 1) -> FrozenEncoder:
        """From a :func:`train_vae` checkpoint (``torch.load(weights_only=True)``)."""
        model, meta = load_checkpoint(path)
        return cls(model, meta, num_threads=num_threads)

    @contextlib.contextmanager
    def _threads(self) -> Iterator[None]:
        prev = torch.get_num_threads()
        if self.num_threads is None or prev == self.num_threads:
            yield
            return
        torch.set_num_threads(self.num_threads)
        try:
            yield
        finally:
            torch.set_num_threads(prev)

    @property
    def module(self) -> nn.Module:
        """The folded, frozen encoder (takes raw uint8-valued float images, raw joint velocities)."""
        return self._enc

    def encode_tensor(self, images_u8: Tensor, joint_vel: Tensor) -> Tensor:
        """μ (B, latent) float32 of uint8 images (B, 64, 64, 3) and joint velocities (B, 7), rad/s."""
        with self._threads(), torch.inference_mode():
            x = images_u8.permute(0, 3, 1, 2).float()  # (B, 3, 64, 64), channels-last strides
            mu, _ = self._enc(x, joint_vel.float())
            return mu

    def __call__(self, image: ArrayLike, joint_vel: ArrayLike) -> NDArray[np.float32]:
        """μ of one frame ((64,64,3) uint8, (7,)) → (latent,), or of a batch ((B,64,64,3), (B,7)) → (B, latent)."""
        img = np.asarray(image)
        jv = np.asarray(joint_vel, dtype=np.float32)
        single = img.ndim == 3
        if img.dtype != np.uint8 or img.shape[-3:] != (IMAGE_SIZE, IMAGE_SIZE, IMAGE_CHANNELS) or img.ndim not in (3, 4):
            raise ConfigError(f"image must be uint8 (64, 64, 3) or (B, 64, 64, 3), got {img.dtype} {img.shape}")
        expected_jv = (JOINT_VEL_DIM,) if single else (img.shape[0], JOINT_VEL_DIM)
        if jv.shape != expected_jv:
            raise ConfigError(f"joint_vel must have shape {expected_jv} for an image of shape {img.shape}, got {jv.shape}")
        if single:
            img, jv = img[None], jv[None]
        if not img.flags.writeable:  # torch.from_numpy needs a writable buffer; the data are not modified
            img = img.copy()
        if not jv.flags.writeable:
            jv = jv.copy()
        with self._threads(), torch.inference_mode():
            x = torch.from_numpy(img).permute(0, 3, 1, 2).float()  # (B, 3, 64, 64) channels-last
            mu, _ = self._enc(x, torch.from_numpy(jv))
        out: NDArray[np.float32] = mu.numpy()
        return out[0] if single else out
