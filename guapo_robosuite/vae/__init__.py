"""Learned components of GUAPO: the β-VAE state representation of π_RL (paper §IV-C, §IV-D)."""

from __future__ import annotations

from guapo_robosuite.learning.vae import (
    PRESETS,
    BetaVAE,
    FrozenEncoder,
    VAETrainingConfig,
    load_checkpoint,
    train_vae,
)

__all__ = ["PRESETS", "BetaVAE", "FrozenEncoder", "VAETrainingConfig", "load_checkpoint", "train_vae"]
