"""The β-VAE state representation of π_RL (paper §III-C, §IV-C, §IV-D): its model, training and frozen encoder.

:mod:`~guapo_robosuite.vae.beta_vae` holds it all; this package re-exports its public names.
"""

from __future__ import annotations

from guapo_robosuite.vae.beta_vae import (
    PRESETS,
    BetaVAE,
    FrozenEncoder,
    VAETrainingConfig,
    load_checkpoint,
    train_vae,
)

__all__ = ["PRESETS", "BetaVAE", "FrozenEncoder", "VAETrainingConfig", "load_checkpoint", "train_vae"]
