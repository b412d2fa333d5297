"""The β-VAE's architecture and training settings (paper §IV-C, §IV-D): :class:`VAETrainingConfig` and its presets.

Each field is declared once, with its admissible values and its unit (:mod:`guapo_robosuite.config`); the
``cpu`` preset is the defaults, the ``paper`` preset the paper's scale (160,000 frames, 12 epochs, §IV-D).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from guapo_robosuite.config import MAX_SEED, Config, setting
from guapo_robosuite.errors import ConfigError


@dataclass(frozen=True)
class VAETrainingConfig(Config):
    """Architecture and training settings of the β-VAE. Use :meth:`preset` for ``"cpu"`` / ``"paper"``."""

    latent_dim: int = setting(64, low=1, high=4096)
    """Size of the latent z, dimensionless (the paper's 64, §IV-C)."""
    beta: float = setting(1.0, low=0.0, low_open=True)
    """β, the weight of the KL term in L = L_rec + β·KL, dimensionless, > 0."""
    epochs: int = setting(10, low=1, high=1_000_000)
    """Passes over the training frames."""
    batch_size: int = setting(64, low=1, high=65_536)
    """Frames per gradient step."""
    learning_rate: float = setting(1e-3, low=0.0, low_open=True)
    """Adam step size."""
    max_frames: int | None = setting(20_000, low=2, high=100_000_000)
    """Most frames loaded from the dataset (a seeded uniform subset when it holds more); None: all.
    The paper trains on 160,000 (§IV-D)."""
    channels: tuple[int, int, int, int] = setting((16, 32, 64, 128), low=1, high=4096)
    """Output channels of the 4 stride-2 convolutions of the encoder (mirrored in the decoder)."""
    hidden_dim: int = setting(256, low=1, high=8192)
    """Width of the fully connected layer on either side of the latent."""
    pixel_noise_std: float = setting(0.1, low=0.0, low_open=True)
    """σ_x of the Gaussian image likelihood, in pixel intensity units (pixels scaled to [0, 1])."""
    joint_vel_noise_std: float = setting(0.5, low=0.0, low_open=True)
    """σ_v of the Gaussian joint-velocity likelihood, in units of the per-joint std (z-scored)."""
    val_fraction: float = setting(0.1, low=0.0, low_open=True, high=1.0, high_open=True)
    """Fraction of frames held out when the file's mask/valid is empty, in (0, 1)."""
    seed: int = setting(0, low=0, high=MAX_SEED)
    """Seed of initialisation, frame subset, split fallback, shuffling and sampling."""
    num_threads: int = setting(1, low=1, high=2)
    """torch intra-op threads during training (restored afterwards), 1 or 2. On this shared 2-core
    machine 1 thread measured 13× faster than 2 (0.10 vs 1.3 s per batch of 64) while another
    process held a core: OpenMP workers spin against the other load."""
    device: str = "cpu"
    """torch device for training ("cpu", "cuda", "cuda:0", ...); the checkpoint is always saved on the CPU."""
    recon_grid_frames: int = setting(8, low=1, high=1024)
    """Held-out frames shown in the reconstruction PNG (originals above reconstructions)."""
    preset_name: str = "cpu"
    """Label of the preset this config came from (informational)."""

    def check(self) -> None:
        if not (self.device == "cpu" or self.device.startswith("cuda")):
            raise ConfigError(f"VAETrainingConfig.device must be 'cpu' or 'cuda[:N]', got {self.device!r}")

    @classmethod
    def preset(cls, name: str = "cpu", **overrides: Any) -> VAETrainingConfig:
        """``"cpu"`` (default: minutes on 2 cores) or ``"paper"`` (160k frames, 12 epochs, §IV-D), with overrides."""
        if name not in PRESETS:
            raise ConfigError(f"unknown VAE preset {name!r}; choose one of {sorted(PRESETS)}")
        return cls(**PRESETS[name]).replace(preset_name=name, **overrides)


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
