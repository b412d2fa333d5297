"""The β-VAE's off-line data (paper §IV-D): the frames of a demo file (:mod:`guapo_robosuite.demos`), split into
training and held-out frames, and their conversion to network input.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch
from torch import Tensor

from guapo_robosuite.errors import DataFileError
from guapo_robosuite.keys import JOINT_VEL_DIM
from guapo_robosuite.vae.config import VAETrainingConfig
from guapo_robosuite.vae.model import IMAGE_CHANNELS, IMAGE_SIZE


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


def to_input(images_u8: Tensor) -> Tensor:
    """uint8 (B, H, W, 3) → float (B, 3, H, W) in [0, 1], channels-last memory (no transpose copy)."""
    return images_u8.permute(0, 3, 1, 2).float().div_(255.0)
