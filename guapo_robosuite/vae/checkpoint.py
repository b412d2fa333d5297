"""The β-VAE's files: the checkpoint :func:`~guapo_robosuite.vae.training.train_vae` writes and
:func:`load_checkpoint` reads, and the resume file of an interrupted run.

Checkpoint (``torch.save`` of plain containers, loadable with ``torch.load(weights_only=True)``)::

    {"format": "guapo-beta-vae", "format_version": 1,
     "state_dict": {name: tensor},          # the whole BetaVAE (encoder + decoder + v normalisation)
     "metadata": {...},                     # JSON-able: config, joint_vel_mean/std, dataset path and
                                            # SHA-256, split sizes, per-epoch history, final metrics
     "content_sha256": str}                 # of all the rest (guapo_robosuite.io.content_hash), checked on load;
                                            # a file without it (written before) loads with a MissingHashWarning

Resume file ``<out>.partial.pt`` (:func:`partial_path`), rewritten atomically after every epoch while
:func:`~guapo_robosuite.vae.training.train_vae` runs and removed once the checkpoint is written; tensors and plain data only,
loaded with ``torch.load(weights_only=True)`` (:func:`read_partial`)::

    {"format": "guapo-beta-vae-partial", "format_version": 1,
     "epochs_done": int, "history": [row per finished epoch],
     "config": VAETrainingConfig.to_dict(), "dataset_path": str, "dataset_sha256": str,
     "train_seconds": float, "resumed_at_epochs": [int],
     "model": state_dict (CPU tensors), "optimizer": Adam state_dict,
     "rng": {"shuffle": torch.Generator state, "torch_cpu": torch.get_rng_state(),
             "torch_cuda": torch.cuda.get_rng_state() or None},
     "content_sha256": str}

``train_vae(..., resume=True)`` (``guapo train-vae --resume``) continues from it and ends with the same
weights, bit for bit on the CPU, as an uninterrupted run (see :func:`~guapo_robosuite.vae.training.train_vae`).
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

from torch import Tensor

from guapo_robosuite.errors import ConfigError, DataFileError
from guapo_robosuite.io.atomic import atomic_write_bytes
from guapo_robosuite.io.content_hash import check_hash
from guapo_robosuite.io.header import FileFormat, check_header
from guapo_robosuite.io.torch_file import read_torch_file, torch_bytes
from guapo_robosuite.vae.config import VAETrainingConfig
from guapo_robosuite.vae.model import BetaVAE

CHECKPOINT_FORMAT = "guapo-beta-vae"
CHECKPOINT_VERSION = 1
PARTIAL_FORMAT = "guapo-beta-vae-partial"
PARTIAL_VERSION = 1
#: The headers of the checkpoint and of the resume file (:mod:`guapo_robosuite.io.header`).
CHECKPOINT = FileFormat(CHECKPOINT_FORMAT, CHECKPOINT_VERSION)
PARTIAL = FileFormat(PARTIAL_FORMAT, PARTIAL_VERSION)
#: What to do about a resume file that cannot be used (ends every such message).
PARTIAL_REMEDY = "delete it, or rerun without --resume and with --force to start over"


def recon_png_path(out_path: str | os.PathLike[str]) -> Path:
    """Where :func:`~guapo_robosuite.vae.training.train_vae` writes the reconstruction grid: ``<stem>_recon.png``
    next to the checkpoint."""
    p = Path(out_path)
    return p.with_name(f"{p.stem}_recon.png")


def partial_path(out_path: str | os.PathLike[str]) -> Path:
    """The resume file of a :func:`~guapo_robosuite.vae.training.train_vae` run writing ``out_path``:
    ``<out>.partial.pt`` beside it."""
    p = Path(out_path)
    return p.with_name(f"{p.name}.partial.pt")


def read_partial(path: str | os.PathLike[str]) -> dict[str, Any]:
    """The contents of a resume file (:func:`partial_path`), checked; :class:`DataFileError` names the file on any problem.

    Loaded with ``torch.load(map_location="cpu", weights_only=True)``: tensors and plain Python data only.
    """
    p = Path(path)

    def err(what: str) -> DataFileError:
        return DataFileError(f"{str(p)!r}: {what}; {PARTIAL_REMEDY}")

    if p.is_dir():
        raise err("is a directory, not a partial VAE run")
    state = read_torch_file(p, "partial VAE run", f"; {PARTIAL_REMEDY}")
    check_header(state, PARTIAL, p, hint=f"; {PARTIAL_REMEDY}")
    check_hash(state, p, "partial VAE run")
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


def write_torch_file(path: Path, contents: dict[str, Any]) -> None:
    """``torch.save`` of ``contents`` (tensors and plain data) and their content hash, written atomically to ``path``."""
    atomic_write_bytes(path, torch_bytes(contents))


def load_checkpoint(path: str | os.PathLike[str]) -> tuple[BetaVAE, dict[str, Any]]:
    """The trained :class:`BetaVAE` (eval mode) and its metadata; :class:`DataFileError` names the file on any problem."""
    p = Path(path)

    def err(what: str) -> DataFileError:
        return DataFileError(f"{str(p)!r}: {what}")

    if not p.exists():
        raise err("no such file (train one with `guapo train-vae`)")
    if p.is_dir():
        raise err("is a directory, not a VAE checkpoint")
    ckpt = read_torch_file(p, "β-VAE checkpoint")
    check_header(ckpt, CHECKPOINT, p)
    check_hash(ckpt, p, "β-VAE checkpoint")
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
