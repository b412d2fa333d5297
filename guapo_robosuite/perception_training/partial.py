"""The partial state of an unfinished :func:`~guapo_robosuite.perception_training.learned.train_perception` run.

It lives in the folder ``<out>.partial`` (:func:`partial_state_dir`); every file is written atomically:

* ``config.json`` (:data:`PARTIAL_FORMAT`): the run's identity, the training config and the task config, and the
  SHA-256 of their canonical JSON (:func:`~guapo_robosuite.io.resume.identity_hash`), written first;
* ``renders_{train,val}_NNNNN.npz``: chunks of renders (:mod:`guapo_robosuite.perception_training.dataset`);
* ``train_state.pt`` (:data:`STATE_FORMAT`): after every epoch, tensors and plain data only (read with
  ``torch.load(weights_only=True)``): network, Adam and schedule state_dicts, epochs done, per-epoch losses, the
  generator states, the identity and its hash;
* ``eval.pt``: the trained weights for the full-pipeline validation (not resumed from).

Every partial file carries the identity and its hash. Reading one checks, in this order: its header
(:func:`~guapo_robosuite.io.header.check_header`), that the stored identity still has its hash (else the file is
corrupt: :class:`DataFileError`), and that it equals this run's (else :func:`~guapo_robosuite.io.resume.check_identity`
refuses with a :class:`ConfigError` naming each differing field, the task config's as ``task_config.<field>``).
"""

from __future__ import annotations

import io
import json
import os
from pathlib import Path
from typing import Any

import torch

from guapo_robosuite.environments.config import PegInHoleConfig
from guapo_robosuite.errors import DataFileError
from guapo_robosuite.io.atomic import atomic_write_bytes, atomic_write_json
from guapo_robosuite.io.header import FileFormat, check_header
from guapo_robosuite.io.resume import check_identity, identity_hash
from guapo_robosuite.io.torch_file import read_torch_file
from guapo_robosuite.perception.learned import BeliefNet, PerceptionTrainingConfig

#: The partial state of an unfinished ``train_perception(config, out)`` lives in the folder ``<out>.partial``.
PARTIAL_SUFFIX = ".partial"
#: ``<out>.partial/config.json``'s header.
PARTIAL_FORMAT = FileFormat("guapo_perception_partial", 1)
#: ``<out>.partial/train_state.pt``'s header.
STATE_FORMAT = FileFormat("guapo_perception_train_state", 1)
#: ``<out>.partial/config.json``: the run's config, written first (JSON).
PARTIAL_CONFIG_FILE = "config.json"
#: ``<out>.partial/train_state.pt``: the training state after the last finished epoch (``torch.save``).
TRAIN_STATE_FILE = "train_state.pt"
#: ``<out>.partial/eval.pt``: the trained weights, written for the full-pipeline validation to read (not resumed).
EVAL_CHECKPOINT_FILE = "eval.pt"
_SECTIONS = ("config", "task_config")


def partial_state_dir(out_path: str | os.PathLike[str]) -> Path:
    """The folder of the partial state of an unfinished ``train_perception(config, out_path)``: ``<out>.partial``."""
    out = Path(out_path)
    return out.with_name(out.name + PARTIAL_SUFFIX)


def run_identity(cfg: PerceptionTrainingConfig, task: PegInHoleConfig) -> tuple[dict[str, Any], str]:
    """``({"config": ..., "task_config": ...}, sha256)``: everything the renders and the training depend on."""
    ident: dict[str, Any] = json.loads(json.dumps({"config": cfg.to_dict(), "task_config": task.to_dict()}))
    return ident, identity_hash(ident)


def _flat(ident: dict[str, Any]) -> dict[str, Any]:
    """The identity as one level: the training config's fields by name, the task config's as ``task_config.<f>``."""
    return {**ident["config"], **{f"task_config.{k}": v for k, v in ident["task_config"].items()}}


def check_stored_identity(obj: dict[str, Any], ident: dict[str, Any], digest: str, path: Path) -> None:
    """The identity stored in a partial-state file must be intact (DataFileError) and equal ours (ConfigError)."""
    saved_hash = obj.get("config_sha256")
    if (not all(isinstance(obj.get(s), dict) for s in _SECTIONS) or not isinstance(saved_hash, str)
            or identity_hash({s: obj[s] for s in _SECTIONS}) != saved_hash):
        raise DataFileError(f"partial training file {str(path)!r}: its stored config is missing or fails its hash "
                            f"check (corrupt); delete {str(path.parent)!r} to start afresh")
    if saved_hash != digest:
        check_identity(_flat(obj), _flat(ident), path.parent,
                       remedy="use the same settings, or start afresh without resume")


def write_partial_config(path: Path, ident: dict[str, Any], digest: str) -> None:
    """``config.json``: the header, the identity and its hash."""
    atomic_write_json(path, {**PARTIAL_FORMAT.header(), **ident, "config_sha256": digest})


def read_partial_config(path: Path, ident: dict[str, Any], digest: str) -> None:
    """Check ``config.json`` against this run's identity (the module docstring's order)."""
    try:
        obj = json.loads(path.read_text())
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise DataFileError(f"partial training file {str(path)!r} is unreadable or corrupt: {exc}") from exc
    check_header(obj, PARTIAL_FORMAT, path, what="partial training file")
    check_stored_identity(obj, ident, digest, path)


def save_train_state(path: Path, ident: dict[str, Any], digest: str, epochs_done: int, net: BeliefNet,
                     opt: torch.optim.Optimizer, sched: Any, gen: torch.Generator, epoch_losses: list[float],
                     loss_ema: float, train_s: float) -> None:
    """The training state after ``epochs_done`` epochs: tensors and plain data only (``weights_only`` loadable)."""
    obj = {
        **STATE_FORMAT.header(),
        "config": ident["config"],
        "task_config": ident["task_config"],
        "config_sha256": digest,
        "epochs_done": epochs_done,
        "net": net.state_dict(),
        "optimizer": opt.state_dict(),
        "scheduler": sched.state_dict(),
        "generator_state": gen.get_state(),
        "torch_rng_state": torch.get_rng_state(),
        "epoch_losses": list(epoch_losses),
        "loss_ema": loss_ema,
        "train_time_s": train_s,
    }
    buffer = io.BytesIO()
    torch.save(obj, buffer)
    atomic_write_bytes(path, buffer.getvalue())


def _state_fields_ok(obj: dict[str, Any], epochs: int) -> bool:
    e, losses = obj.get("epochs_done"), obj.get("epoch_losses")
    return (isinstance(e, int) and 1 <= e <= epochs and isinstance(losses, list) and len(losses) == e
            and all(isinstance(v, float) for v in losses) and isinstance(obj.get("loss_ema"), float)
            and isinstance(obj.get("train_time_s"), float)
            and isinstance(obj.get("net"), dict) and all(isinstance(v, torch.Tensor) for v in obj["net"].values())
            and isinstance(obj.get("optimizer"), dict) and isinstance(obj.get("scheduler"), dict)
            and isinstance(obj.get("generator_state"), torch.Tensor)
            and isinstance(obj.get("torch_rng_state"), torch.Tensor))


def load_train_state(path: Path, ident: dict[str, Any], digest: str, epochs: int) -> dict[str, Any]:
    """Load and check :func:`save_train_state`'s file with ``torch.load(weights_only=True)``.

    Raises:
        DataFileError: naming the file, when it is corrupt, of another format or inconsistent.
        ConfigError: it was written for another config (names the fields).
    """
    obj = read_torch_file(path, "partial training state", "; delete it to redo the training from the saved renders")
    check_header(obj, STATE_FORMAT, path, what="partial training state")
    check_stored_identity(obj, ident, digest, path)
    if not _state_fields_ok(obj, epochs):
        raise DataFileError(f"partial training state {str(path)!r} lacks fields or has fields of the wrong type")
    return dict(obj)


__all__ = [
    "EVAL_CHECKPOINT_FILE", "PARTIAL_CONFIG_FILE", "PARTIAL_FORMAT", "PARTIAL_SUFFIX", "STATE_FORMAT",
    "TRAIN_STATE_FILE", "check_stored_identity", "load_train_state", "partial_state_dir", "read_partial_config",
    "run_identity", "save_train_state", "write_partial_config",
]
