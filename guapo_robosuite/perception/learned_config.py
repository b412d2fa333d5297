"""The settings of the learned DOPE-style detector's training (:class:`PerceptionTrainingConfig`), apart from the
network (:mod:`~guapo_robosuite.perception.learned`), so that reading them imports no torch."""

from __future__ import annotations

from dataclasses import dataclass

from guapo_robosuite.config import MAX_SEED, Config, setting

#: Output stride of :class:`~guapo_robosuite.perception.learned.BeliefNet` relative to its input, pixels.
NET_STRIDE = 4


@dataclass(frozen=True)
class PerceptionTrainingConfig(Config):
    """Settings of :func:`~guapo_robosuite.perception_training.learned.train_perception` (defaults: the shipped
    weights, :data:`~guapo_robosuite.perception.learned.DEFAULT_WEIGHTS`). The checkpoint stores them; :class:`~guapo_robosuite.perception.learned.LearnedDetector` rebuilds the network and
    its input window from them."""

    n_train_images: int = setting(3000, low=1, high=10_000_000)
    """Domain-randomised training renders, images."""
    n_val_images: int = setting(200, low=0, high=1_000_000)
    """Held-out domain-randomised renders for the keypoint pixel error, images."""
    n_val_trials: int = setting(60, low=0, high=1_000_000)
    """Held-out resets of the real PegInHole env for the full-pipeline validation (hole error, coverage), trials."""
    input_downscale: int = setting(1, low=1, high=16)
    """Integer factor by which the input window is downscaled before the network (1 = full resolution)."""
    roi_margin_px: int = setting(12, low=0, high=1000)
    """Margin added around the projected placement area when computing the input window, image pixels."""
    box_xy_widen_m: float = setting(0.03, low=0.0)
    """Training box positions extend the task's placement ranges by this on each side, metres."""
    box_yaw_widen_rad: float = setting(0.1, low=0.0, high=0.3)
    """Training box yaws extend the task's yaw range by this on each side, radians."""
    epochs: int = setting(12, low=1, high=100_000)
    """Passes over the training images, epochs."""
    batch_size: int = setting(16, low=1, high=4096)
    """Images per optimisation step, images."""
    lr: float = setting(2e-3, low=0.0, low_open=True)
    """Initial Adam learning rate (cosine decay to ``lr * lr_final_fraction``), per step."""
    lr_final_fraction: float = setting(0.05, low=0.0, high=1.0)
    """Final learning rate as a fraction of ``lr``, unitless."""
    weight_decay: float = setting(1e-5, low=0.0)
    """Adam L2 weight decay, unitless."""
    foreground_weight: float = setting(10.0, low=0.0)
    """``alpha`` of the weighted MSE ``(1 + alpha B) (B_hat - B)²``, unitless (0 = plain MSE; without it the
    network sits at the all-zero map for hundreds of steps, since the blobs cover ~1 % of the cells)."""
    blob_sigma_cells: float = setting(1.0, low=0.0, low_open=True)
    """Std of the target Gaussian blobs, belief-map cells (one cell = input_downscale * 4 image pixels)."""
    channels: int = setting(48, low=4, high=1024)
    """Feature channels of the network, channels."""
    n_stages: int = setting(2, low=1, high=16)
    """Belief stages (DOPE-style refinement; each supervised), stages."""
    augment: bool = True
    """Photometric augmentation per batch (brightness, contrast, per-channel gain, pixel noise)."""
    seed: int = setting(0, low=0, high=MAX_SEED)
    """Training seed (data generation, initialisation and batching). Validation uses disjoint seeds (the constants
    of :mod:`guapo_robosuite.perception_training.learned`)."""
    torch_threads: int = setting(1, low=1, high=1024)
    """CPU threads for torch during training, threads. One is the default: on a shared 2-core machine two OpenMP
    threads that compete with other processes were measured 5-6x *slower* per step than one (spin-wait barriers)."""

    @property
    def stride_px(self) -> int:
        """Image pixels per belief cell, ``input_downscale * NET_STRIDE``."""
        return self.input_downscale * NET_STRIDE
