"""The β-VAE state representation of π_RL (paper §III-C, §IV-C, §IV-D).

π_RL sees the 64×64×3 wrist image and the 7 joint velocities, both fed into a β-VAE (Higgins et al., 2017)
pre-trained off-line ("160,000 datapoints for 12 epochs", §IV-D); the policy reads its 64-d latent.

* :mod:`~guapo_robosuite.vae.config`: :class:`VAETrainingConfig` and its :data:`PRESETS` (``cpu``, ``paper``).
* :mod:`~guapo_robosuite.vae.model`: :class:`BetaVAE` and the loss L = L_rec + β·KL of §IV-C.
* :mod:`~guapo_robosuite.vae.data`: the demo frames it is trained on, split into training and held-out frames.
* :mod:`~guapo_robosuite.vae.training`: :func:`train_vae`, its validation and its bit-exact resume.
* :mod:`~guapo_robosuite.vae.checkpoint`: the checkpoint and resume-file formats, :func:`load_checkpoint`.
* :mod:`~guapo_robosuite.vae.frozen`: :class:`FrozenEncoder`, the z of π_RL's state o^l = [z, q̇].

This package re-exports the public names.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from guapo_robosuite.lazy import lazy_exports

if TYPE_CHECKING:
    from guapo_robosuite.vae.checkpoint import load_checkpoint, partial_path, recon_png_path
    from guapo_robosuite.vae.config import PRESETS, VAETrainingConfig
    from guapo_robosuite.vae.frozen import FrozenEncoder
    from guapo_robosuite.vae.model import BetaVAE
    from guapo_robosuite.vae.training import train_vae

#: The re-exported names and their modules, imported on first use (:mod:`guapo_robosuite.lazy`).
__getattr__ = lazy_exports(__name__, {
    "load_checkpoint": "checkpoint", "partial_path": "checkpoint", "recon_png_path": "checkpoint",
    "PRESETS": "config", "VAETrainingConfig": "config", "FrozenEncoder": "frozen", "BetaVAE": "model",
    "train_vae": "training",
})

__all__ = ["PRESETS", "BetaVAE", "FrozenEncoder", "VAETrainingConfig", "load_checkpoint", "partial_path",
           "recon_png_path", "train_vae"]
