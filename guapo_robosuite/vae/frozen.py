"""The trained β-VAE encoder as π_RL's state function (paper §III-C, §IV-C): o^l = [z, q̇] takes z = μ(x, q̇), the
posterior mean of the frozen encoder, for the 64×64 wrist image x and the joint velocities q̇.
"""

from __future__ import annotations

import contextlib
import os
from collections.abc import Iterator, Mapping
from typing import Any

import numpy as np
import torch
from numpy.typing import ArrayLike, NDArray
from torch import Tensor, nn

from guapo_robosuite.errors import ConfigError
from guapo_robosuite.keys import JOINT_VEL_DIM
from guapo_robosuite.vae.checkpoint import load_checkpoint
from guapo_robosuite.vae.model import IMAGE_CHANNELS, IMAGE_SIZE, BetaVAE, Encoder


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
        """From a :func:`~guapo_robosuite.vae.training.train_vae` checkpoint (``torch.load(weights_only=True)``)."""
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
