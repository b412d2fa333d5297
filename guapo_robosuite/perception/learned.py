"""A learned DOPE-style belief-map detector: the network, its checkpoint and its use as a detector (paper §IV-A).

The paper uses DOPE, "a simple neural network architecture that can be quickly trained with synthetic data and
domain randomization". This module is a small re-implementation of the idea (not of DOPE's code): a fully
convolutional network maps an RGB image to 9 belief maps (8 cuboid corners + centroid, order of ``cuboid.py``),
each trained to be a Gaussian blob at its keypoint. Everything after the maps (peaks, Gaussian fits, sampling, PnP,
Ŝ_u) is the shared :class:`~guapo_robosuite.perception.detectors.KeypointPoseEstimator`. This module is inference
only; the training (domain-randomised renders, targets, loss, resume) is
:mod:`guapo_robosuite.perception_training.learned`.

Input window (ROI):
    The global camera is fixed and the task states where the box can be (the placement ranges, i.e. the prior
    region). The network therefore looks only at a fixed window of the 320x240 frame that contains every keypoint
    the (widened) placement ranges can produce, plus a margin: ``roi_px = (x0, y0, w, h)`` in full-image pixels,
    computed once at training (:func:`~guapo_robosuite.perception_training.targets.placement_roi_px`) and stored in
    the checkpoint. The window is fed at full resolution (``input_downscale = 1``) or downscaled by an integer
    factor ``d`` (``cv2.INTER_AREA``: input pixel ``i`` averages image pixels ``x0 + i d ... x0 + i d + d - 1``).

Strides and the pixel convention:
    The network has output stride ``s_net = 4`` (two stride-2 convolutions), so one belief cell spans
    ``S = d * s_net`` image pixels. ``x0`` and ``y0`` are multiples of ``S``, and the window's maps are pasted into
    full-frame maps of shape ``(9, ceil(H / S), ceil(W / S))`` (zero outside the window), so that full-frame cell
    ``(r, c)`` is centred on image pixel ``(c, r) * S + (S - 1) / 2`` -- the convention of
    :func:`~guapo_robosuite.perception.keypoints.belief_to_image_gaussian` (and of the training targets).

Network (:class:`BeliefNet`): a 4-layer trunk (3x3 conv + BatchNorm + ReLU; two of them stride 2) followed by
``n_stages`` stages of four 3x3 convolutions with dilations 1, 2, 4, 8 (receptive field ~120 input pixels, enough
to see the whole box and decide which corner is which) and a 1x1 head to 9 maps. As in DOPE, each later stage
sees the trunk features concatenated with the previous stage's maps.

Checkpoint (``torch.load(path, weights_only=True)``): a dict ``{"format": FORMAT_NAME, "format_version": int,
"state_dict": {name: tensor}, "meta_json": str}``; ``meta_json`` holds the training config, the ROI, the image
size, versions, the seed, the validation figures and ``content_sha256`` (a hash of the tensors, checked on load).
"""

from __future__ import annotations

import hashlib
import io
import json
import os
from pathlib import Path
from typing import Any

import cv2
import numpy as np
import torch
from numpy.typing import NDArray
from torch import nn

from guapo_robosuite.errors import ConfigError, DataFileError
from guapo_robosuite.io.atomic import atomic_write_bytes
from guapo_robosuite.io.header import FileFormat, check_header
from guapo_robosuite.io.torch_file import read_torch_file
from guapo_robosuite.models import PERCEPTION_WEIGHTS, packaged_path
from guapo_robosuite.perception.camera import GlobalCameraView
from guapo_robosuite.perception.cuboid import NUM_KEYPOINTS
from guapo_robosuite.perception.learned_config import NET_STRIDE, PerceptionTrainingConfig

#: The checkpoint's header (:mod:`guapo_robosuite.io.header`).
CHECKPOINT_FORMAT = FileFormat("guapo_perception_dope", 1)
FORMAT_NAME = CHECKPOINT_FORMAT.name
FORMAT_VERSION = CHECKPOINT_FORMAT.version
#: The shipped weights, package data of :mod:`guapo_robosuite.models` (found with ``importlib.resources``, so a wheel
#: install has them too); written by ``guapo train-perception --out guapo_robosuite/models/perception_dope.pt``.
DEFAULT_WEIGHTS: Path = packaged_path(PERCEPTION_WEIGHTS)
#: The network's input normalisation, x = (rgb / 255 − INPUT_MEAN) / INPUT_STD, the same in training and inference.
INPUT_MEAN, INPUT_STD = 0.5, 0.25


# ----------------------------------------------------------------------------------------------
# network
# ----------------------------------------------------------------------------------------------
def _conv(c_in: int, c_out: int, stride: int = 1, dilation: int = 1) -> nn.Sequential:
    return nn.Sequential(
        nn.Conv2d(c_in, c_out, 3, stride=stride, padding=dilation, dilation=dilation, bias=False),
        nn.BatchNorm2d(c_out),
        nn.ReLU(inplace=True),
    )


class BeliefNet(nn.Module):
    """Fully convolutional belief-map network: (B, 3, h, w) -> list of ``n_stages`` maps (B, 9, h/4, w/4).

    ``h`` and ``w`` must be multiples of 4. The last list entry is the final prediction.
    """

    def __init__(self, channels: int = 48, n_stages: int = 2) -> None:
        super().__init__()
        c = channels
        self.trunk = nn.Sequential(_conv(3, 16, 2), _conv(16, 32), _conv(32, c, 2), _conv(c, c))
        self.stages = nn.ModuleList(
            nn.Sequential(
                _conv(c if s == 0 else c + NUM_KEYPOINTS, c),
                _conv(c, c, dilation=2),
                _conv(c, c, dilation=4),
                _conv(c, c, dilation=8),
                nn.Conv2d(c, NUM_KEYPOINTS, 1),
            )
            for s in range(n_stages)
        )

    def forward(self, x: torch.Tensor) -> list[torch.Tensor]:
        features = self.trunk(x)  # (B, c, h/4, w/4)
        outputs: list[torch.Tensor] = []
        for stage in self.stages:
            inp = features if not outputs else torch.cat([features, outputs[-1]], dim=1)
            outputs.append(stage(inp))  # (B, 9, h/4, w/4)
        return outputs


def prepare_window(image: NDArray[np.uint8], roi_px: tuple[int, int, int, int], downscale: int) -> NDArray[np.uint8]:
    """The network's input window: ``roi_px`` = (x0, y0, w, h) cropped from a full frame (H, W, 3) and downscaled by
    ``downscale`` (INTER_AREA) to (h / downscale, w / downscale, 3), as in training and inference alike."""
    x0, y0, w, h = roi_px
    crop = image[y0:y0 + h, x0:x0 + w]
    if downscale == 1:
        return np.ascontiguousarray(crop)
    return np.asarray(cv2.resize(crop, (w // downscale, h // downscale), interpolation=cv2.INTER_AREA))


def to_input(batch_uint8: torch.Tensor) -> torch.Tensor:
    """(B, 3, h, w) uint8 -> float32 x = (rgb / 255 − :data:`INPUT_MEAN`) / :data:`INPUT_STD`, the network's input."""
    return (batch_uint8.float() / 255.0 - INPUT_MEAN) / INPUT_STD


# ----------------------------------------------------------------------------------------------
# checkpoint
# ----------------------------------------------------------------------------------------------
def _state_hash(state: dict[str, torch.Tensor]) -> str:
    h = hashlib.sha256()
    for name in sorted(state):
        t = state[name].detach().cpu().contiguous()
        h.update(name.encode())
        h.update(str(tuple(t.shape)).encode())
        h.update(str(t.dtype).encode())
        h.update(t.numpy().tobytes())
    return h.hexdigest()


def checkpoint_bytes(net: BeliefNet, meta: dict[str, Any]) -> bytes:
    """The serialised checkpoint ``{format, format_version, state_dict, meta_json}`` (``torch.save`` to memory), the
    bytes :func:`save_checkpoint` writes; ``meta`` gains ``content_sha256``, the hash of the weights."""
    state = {k: v.detach().cpu().clone() for k, v in net.state_dict().items()}
    meta = dict(meta, content_sha256=_state_hash(state))
    buffer = io.BytesIO()
    torch.save(
        {**CHECKPOINT_FORMAT.header(), "state_dict": state, "meta_json": json.dumps(meta)},
        buffer,
    )
    return buffer.getvalue()


def save_checkpoint(path: str | os.PathLike[str], net: BeliefNet, meta: dict[str, Any]) -> Path:
    """Write ``{format, format_version, state_dict, meta_json}`` atomically (``torch.save`` to memory first)."""
    return atomic_write_bytes(path, checkpoint_bytes(net, meta))


def load_checkpoint(path: str | os.PathLike[str]) -> tuple[dict[str, torch.Tensor], dict[str, Any]]:
    """Load ``(state_dict, meta)`` with ``torch.load(weights_only=True)``.

    Raises:
        DataFileError: naming the file, when it is missing, unreadable, corrupt, of another format or version,
            or its tensors do not match the stored content hash.
    """
    p = Path(path)
    if not p.is_file():
        raise DataFileError(
            f"perception weights file {str(p)!r} not found; create it with `guapo train-perception --out {p}`"
        )
    obj = read_torch_file(p, "perception weights file", f"; retrain with `guapo train-perception --out {p}`")
    check_header(obj, CHECKPOINT_FORMAT, p, what="perception weights file",
                 hint=f"; retrain with `guapo train-perception --out {p}`")
    state, meta_json = obj.get("state_dict"), obj.get("meta_json")
    if not isinstance(state, dict) or not all(isinstance(v, torch.Tensor) for v in state.values()):
        raise DataFileError(f"perception weights file {str(p)!r} has no valid state_dict")
    try:
        meta = json.loads(meta_json) if isinstance(meta_json, str) else None
    except json.JSONDecodeError as exc:
        raise DataFileError(f"perception weights file {str(p)!r} has unreadable metadata: {exc}") from exc
    if not isinstance(meta, dict):
        raise DataFileError(f"perception weights file {str(p)!r} has no metadata")
    if meta.get("content_sha256") != _state_hash(state):
        raise DataFileError(f"perception weights file {str(p)!r} failed its content hash check (corrupt)")
    for key in ("config", "roi_px", "image_size_px"):
        if key not in meta:
            raise DataFileError(f"perception weights file {str(p)!r} lacks metadata field {key!r}")
    return state, meta


# ----------------------------------------------------------------------------------------------
# detector
# ----------------------------------------------------------------------------------------------
class LearnedDetector:
    """The trained belief-map network as a :class:`~guapo_robosuite.perception.detectors.Detector`.

    Args:
        weights_path: a checkpoint written by
            :func:`~guapo_robosuite.perception_training.learned.train_perception`; default the weights shipped with
            the package (:data:`DEFAULT_WEIGHTS`, ``guapo_robosuite/models/perception_dope.pt``).

    Raises:
        DataFileError: the weights file is missing, corrupt or incompatible (message names the file).
    """

    def __init__(self, weights_path: str | os.PathLike[str] = DEFAULT_WEIGHTS) -> None:
        self.weights_path = Path(weights_path)
        state, meta = load_checkpoint(self.weights_path)
        try:
            self.config = PerceptionTrainingConfig.from_dict(meta["config"])
            self.net = BeliefNet(self.config.channels, self.config.n_stages)
            self.net.load_state_dict(state)
        except (ConfigError, RuntimeError, TypeError) as exc:
            raise DataFileError(f"perception weights file {str(self.weights_path)!r} does not fit the network: {exc}") from exc
        self.net.eval()
        self.meta = meta
        x0, y0, w, h = (int(v) for v in meta["roi_px"])
        self.roi_px = (x0, y0, w, h)
        W, H = (int(v) for v in meta["image_size_px"])
        self.image_size_px = (W, H)
        self.stride_px = self.config.stride_px

    def belief_maps(self, view: GlobalCameraView) -> tuple[NDArray[np.float32], int]:
        """Full-frame belief maps (9, ceil(H/S), ceil(W/S)) float32 and the stride ``S`` in image pixels.

        Raises:
            ConfigError: the view's image size differs from the training image size.
        """
        H, W = view.image.shape[:2]
        if (W, H) != self.image_size_px:
            raise ConfigError(
                f"LearnedDetector was trained on {self.image_size_px[0]}x{self.image_size_px[1]} images, got {W}x{H}"
            )
        window = prepare_window(view.image, self.roi_px, self.config.input_downscale)  # (h/d, w/d, 3)
        x = to_input(torch.from_numpy(window).permute(2, 0, 1)[None])
        with torch.no_grad():
            out = self.net(x)[-1][0].numpy()  # (9, h/S, w/S)
        S = self.stride_px
        full = np.zeros((NUM_KEYPOINTS, -(-H // S), -(-W // S)), dtype=np.float32)
        x0, y0 = self.roi_px[0] // S, self.roi_px[1] // S
        full[:, y0:y0 + out.shape[1], x0:x0 + out.shape[2]] = out
        return full, S


__all__ = [
    "DEFAULT_WEIGHTS",
    "CHECKPOINT_FORMAT",
    "INPUT_MEAN",
    "INPUT_STD",
    "FORMAT_NAME",
    "FORMAT_VERSION",
    "NET_STRIDE",
    "BeliefNet",
    "LearnedDetector",
    "PerceptionTrainingConfig",
    "checkpoint_bytes",
    "load_checkpoint",
    "prepare_window",
    "save_checkpoint",
    "to_input",
]
