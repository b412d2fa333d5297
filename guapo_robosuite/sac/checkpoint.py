"""Safe, atomic checkpoints of a SAC run: no pickle anywhere.

SB3's ``.zip`` and ``save_replay_buffer`` files hold cloudpickled objects, so loading an untrusted one can run code.
A checkpoint here is a folder written as a whole (into ``<name>.tmp``, then renamed; ``latest.json`` is replaced
atomically last), so a crash leaves either the previous checkpoint or the complete new one::

    checkpoints/iter_000012/
        meta.json        format, format_version, method, the TrainConfig (its ``detector`` is the one evaluation
                         uses by default), library versions, observation size; written last, with the SHA-256 of
                         each file below (``files_sha256``, checked when the file is loaded) and its own
                         ``content_sha256`` (a checkpoint without them, written before, loads with a warning)
        policy.pt        SACPolicy.state_dict() (actor, critic, critic_target)      torch.save, weights_only load
        optim.pt         actor / critic / entropy optimiser state, log α, torch RNG  torch.save, weights_only load
        replay.npz       the filled part of the replay buffer + pos, full             np.savez, allow_pickle=False
        state.json       counters, localisation, progress rows, numpy / python / action-space RNG states
    latest.json          {"checkpoint": "checkpoints/iter_000012", "iteration": 12}

Loading rebuilds the SAC object from the config (the caller does) and loads these states into it. A checkpoint of
another method or format raises :class:`~guapo_robosuite.errors.DataFileError` naming the file and the reason.
"""

from __future__ import annotations

import hashlib
import io
import json
import os
import random
import shutil
from pathlib import Path
from typing import Any

import numpy as np
import torch
from stable_baselines3 import SAC

from guapo_robosuite.compat import n_updates, set_n_updates
from guapo_robosuite.errors import ConfigError, DataFileError
from guapo_robosuite.io.atomic import atomic_write_bytes, atomic_write_json
from guapo_robosuite.io.content_hash import check_hash, json_with_hash, warn_missing_hash
from guapo_robosuite.io.header import FileFormat, check_header
from guapo_robosuite.io.provenance import file_sha256
from guapo_robosuite.io.torch_file import read_torch_file
from guapo_robosuite.sac.replay import ExecutedActionReplayBuffer

CHECKPOINT_FORMAT = "guapo-sac-checkpoint"
FORMAT_VERSION = 1
#: The header of ``meta.json`` (:mod:`guapo_robosuite.io.header`).
SAC_CHECKPOINT = FileFormat(CHECKPOINT_FORMAT, FORMAT_VERSION)
LATEST = "latest.json"
CHECKPOINTS_DIR = "checkpoints"
META, POLICY, OPTIM, REPLAY, STATE = "meta.json", "policy.pt", "optim.pt", "replay.npz", "state.json"
#: The entry of ``meta.json`` that maps each other file of the checkpoint to its SHA-256 (checked on load).
FILES_SHA256 = "files_sha256"


def _err(path: Path, why: str) -> DataFileError:
    return DataFileError(f"{str(path)!r}: {why}")


def _torch_bytes(obj: Any) -> bytes:
    buf = io.BytesIO()
    torch.save(obj, buf)
    return buf.getvalue()


def _json_bytes(obj: Any) -> bytes:
    return (json.dumps(obj, indent=2) + "\n").encode()


def verify_file(path: Path) -> None:
    """Refuse a file of checkpoint ``path.parent`` whose SHA-256 differs from the one its ``meta.json`` recorded
    (:class:`DataFileError` naming it); a checkpoint written before the hashes loads with a warning."""
    if not path.is_file():
        raise _err(path, "missing from the checkpoint")
    hashes = _load_json(path.parent / META).get(FILES_SHA256)
    if hashes is None:
        warn_missing_hash(path.parent, "SAC checkpoint")
        return
    if not isinstance(hashes, dict) or not isinstance(hashes.get(path.name), str):
        raise _err(path.parent / META, f"has no SHA-256 of {path.name} (corrupt)")
    if file_sha256(path) != hashes[path.name]:
        raise _err(path, f"corrupt: its SHA-256 differs from the one {META} recorded when it was written")


def _load_torch(path: Path) -> Any:
    verify_file(path)
    return read_torch_file(path, "SAC checkpoint file")


def _load_json(path: Path) -> dict[str, Any]:
    if not path.is_file():
        raise _err(path, "missing")
    try:
        data = json.loads(path.read_text())
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise _err(path, f"not valid JSON: {exc}") from exc
    if not isinstance(data, dict):
        raise _err(path, "must hold a JSON object")
    return data


# ------------------------------------------------------------------------------------------------
# RNG states
# ------------------------------------------------------------------------------------------------
def capture_rng(model: SAC) -> dict[str, Any]:
    """JSON-ready states of numpy's global RNG (replay sampling, robosuite), python's, and the action space's."""
    kind, keys, pos, has_gauss, cached = np.random.get_state(legacy=True)  # type: ignore[misc]
    py = random.getstate()
    space_rng = model.action_space.np_random  # warm-up random actions
    return {
        "numpy": {"kind": kind, "keys": [int(k) for k in keys], "pos": int(pos), "has_gauss": int(has_gauss), "cached": float(cached)},
        "python": [py[0], list(py[1]), py[2]],
        "action_space": space_rng.bit_generator.state,
    }


def restore_rng(model: SAC, state: dict[str, Any], torch_state: torch.Tensor) -> None:
    """Inverse of :func:`capture_rng` plus torch's CPU generator."""
    n = state["numpy"]
    np.random.set_state((n["kind"], np.array(n["keys"], dtype=np.uint32), n["pos"], n["has_gauss"], n["cached"]))
    py = state["python"]
    random.setstate((py[0], tuple(py[1]), py[2]))
    model.action_space.np_random.bit_generator.state = state["action_space"]
    torch.set_rng_state(torch_state)


# ------------------------------------------------------------------------------------------------
# save
# ------------------------------------------------------------------------------------------------
def save_checkpoint(run_dir: Path, name: str, model: SAC, meta: dict[str, Any], state: dict[str, Any]) -> Path:
    """Write checkpoint ``run_dir/checkpoints/<name>`` as a whole and point ``latest.json`` at it.

    ``meta`` must hold ``method`` and ``config``; ``state`` is the trainer's JSON state (counters, localisation,
    progress rows). Older checkpoints are removed once the new one is in place. Returns the checkpoint folder.
    """
    root = run_dir / CHECKPOINTS_DIR
    final = root / name
    tmp = root / f"{name}.tmp"
    if tmp.exists():
        shutil.rmtree(tmp)
    tmp.mkdir(parents=True)
    buffer = model.replay_buffer
    if not isinstance(buffer, ExecutedActionReplayBuffer):
        raise DataFileError("the model's replay buffer must be an ExecutedActionReplayBuffer to be checkpointed")
    optim: dict[str, Any] = {
        "actor": model.actor.optimizer.state_dict(),
        "critic": model.critic.optimizer.state_dict(),
        "torch_rng": torch.get_rng_state(),
    }
    if model.ent_coef_optimizer is not None and model.log_ent_coef is not None:
        optim["ent_coef"] = model.ent_coef_optimizer.state_dict()
        optim["log_ent_coef"] = model.log_ent_coef.detach().clone()
    buf = io.BytesIO()
    np.savez(buf, **buffer.state_arrays())
    counters = {"num_timesteps": int(model.num_timesteps), "n_updates": n_updates(model)}
    files = {
        POLICY: _torch_bytes(model.policy.state_dict()),
        OPTIM: _torch_bytes(optim),
        REPLAY: buf.getvalue(),
        STATE: _json_bytes({**state, "counters": counters, "rng": capture_rng(model)}),
    }
    for file_name, data in files.items():
        atomic_write_bytes(tmp / file_name, data)
    # meta.json last, with the SHA-256 of every other file (checked on load) and its own content hash
    hashes = {file_name: hashlib.sha256(data).hexdigest() for file_name, data in files.items()}
    atomic_write_json(tmp / META, json_with_hash({**SAC_CHECKPOINT.header(), **meta, FILES_SHA256: hashes}))
    if final.exists():
        shutil.rmtree(final)
    os.replace(tmp, final)
    atomic_write_json(run_dir / LATEST, {"checkpoint": f"{CHECKPOINTS_DIR}/{name}", "iteration": state.get("iteration")})
    for old in root.iterdir():
        if old.name != name and old.is_dir():
            shutil.rmtree(old)
    return final


# ------------------------------------------------------------------------------------------------
# load
# ------------------------------------------------------------------------------------------------
def resolve_checkpoint(path: str | os.PathLike[str]) -> Path:
    """A checkpoint folder from a run folder (via ``latest.json``) or a checkpoint folder itself."""
    p = Path(path)
    if (p / META).is_file():
        return p
    latest = p / LATEST
    if not latest.is_file():
        raise _err(p, f"neither a checkpoint folder (no {META}) nor a training run folder (no {LATEST})")
    pointer = _load_json(latest).get("checkpoint")
    if not isinstance(pointer, str):
        raise _err(latest, "has no 'checkpoint' entry")
    ckpt = p / pointer
    if not (ckpt / META).is_file():
        raise _err(latest, f"points at {pointer!r}, which is not a complete checkpoint")
    return ckpt


def latest_iteration(run_dir: str | os.PathLike[str]) -> int | None:
    """The iteration of a run folder's last whole checkpoint (``latest.json``), or None where it has none yet."""
    try:
        iteration = _load_json(Path(run_dir) / LATEST).get("iteration")
    except DataFileError:
        return None
    return iteration if isinstance(iteration, int) and not isinstance(iteration, bool) else None


def read_meta(ckpt_dir: Path, method: str | None = None) -> dict[str, Any]:
    """The checkpoint's metadata, checked for format, version and (if given) method."""
    path = ckpt_dir / META
    meta = _load_json(path)
    check_header(meta, SAC_CHECKPOINT, path)
    check_hash(meta, path, "checkpoint metadata", required=FILES_SHA256 in meta)  # (both are written together)
    if method is not None and meta.get("method") != method:
        raise _err(path, f"is a checkpoint of method {meta.get('method')!r}, not {method!r}")
    if not isinstance(meta.get("config"), dict):
        raise _err(path, "has no 'config' object")
    return meta


#: meta.json's record of the env a run was trained in, a dict of ``robosuite.make`` arguments (``{"robots":
#: "Panda"}``) that may gain keys; a checkpoint written before it was recorded was trained on the Panda.
ENV_IDENTITY, UNRECORDED_ENV = "env", {"robots": "Panda"}


def trained_env(meta: dict[str, Any]) -> dict[str, Any]:
    """The env identity a checkpoint's meta.json records (:data:`ENV_IDENTITY`)."""
    return dict(meta.get(ENV_IDENTITY, UNRECORDED_ENV))


def check_trained_env(meta: dict[str, Any], env: dict[str, Any], ckpt_dir: Path) -> None:
    """``env`` (the same keys) must be the one the run was trained in, else a ConfigError naming both."""
    trained = trained_env(meta)
    differ = sorted(k for k, v in trained.items() if env.get(k) != v)
    if differ:
        raise ConfigError(f"{str(ckpt_dir / META)!r} was trained with " + ", ".join(f"{k}={trained[k]!r}" for k in differ)
                          + ", but the env has " + ", ".join(f"{k}={env.get(k)!r}" for k in differ)
                          + ": make the env with the run's")


def load_policy_state(ckpt_dir: Path) -> dict[str, torch.Tensor]:
    """The SACPolicy state_dict (weights_only load)."""
    state = _load_torch(ckpt_dir / POLICY)
    if not isinstance(state, dict) or not all(isinstance(v, torch.Tensor) for v in state.values()):
        raise _err(ckpt_dir / POLICY, "must map parameter names to tensors")
    return state


def load_into_policy(policy: torch.nn.Module, ckpt_dir: Path) -> None:
    """Load policy.pt into ``policy``; a shape or key mismatch is a DataFileError naming the file."""
    try:
        policy.load_state_dict(load_policy_state(ckpt_dir), strict=True)
    except RuntimeError as exc:
        raise _err(ckpt_dir / POLICY, f"weights do not fit the network built from the config: {exc}") from exc


def restore_sac(model: SAC, ckpt_dir: Path) -> dict[str, Any]:
    """Load every state of a checkpoint into a SAC rebuilt from its config; returns the trainer's state.json."""
    load_into_policy(model.policy, ckpt_dir)
    optim = load_optim_state(ckpt_dir)
    path = ckpt_dir / OPTIM
    try:
        model.actor.optimizer.load_state_dict(optim["actor"])
        model.critic.optimizer.load_state_dict(optim["critic"])
        if model.ent_coef_optimizer is not None and model.log_ent_coef is not None:
            if "ent_coef" not in optim:
                raise _err(path, "has no entropy optimiser state but the config learns the entropy coefficient")
            model.ent_coef_optimizer.load_state_dict(optim["ent_coef"])
            with torch.no_grad():
                model.log_ent_coef.copy_(optim["log_ent_coef"])
    except (RuntimeError, ValueError, KeyError) as exc:
        if isinstance(exc, DataFileError):
            raise
        raise _err(path, f"optimiser state does not fit the model: {exc}") from exc
    _load_replay(model, ckpt_dir / REPLAY)
    state = load_trainer_state(ckpt_dir)
    try:
        counters = state["counters"]
        model.num_timesteps = int(counters["num_timesteps"])
        set_n_updates(model, int(counters["n_updates"]))
        restore_rng(model, state["rng"], optim["torch_rng"])
    except (KeyError, TypeError, ValueError) as exc:
        raise _err(ckpt_dir / STATE, f"malformed counters or RNG state: {exc}") from exc
    return state


def load_optim_state(ckpt_dir: Path) -> dict[str, Any]:
    """optim.pt, checked (its SHA-256, then its entries)."""
    optim = _load_torch(ckpt_dir / OPTIM)
    if not isinstance(optim, dict) or not {"actor", "critic", "torch_rng"} <= set(optim):
        raise _err(ckpt_dir / OPTIM, "must hold 'actor', 'critic' and 'torch_rng'")
    return optim


def load_trainer_state(ckpt_dir: Path) -> dict[str, Any]:
    """state.json, checked against its SHA-256."""
    verify_file(ckpt_dir / STATE)
    return _load_json(ckpt_dir / STATE)


def load_replay_arrays(path: Path) -> dict[str, np.ndarray]:
    """The arrays of replay.npz, checked (its SHA-256, then a plain-array .npz with every array a buffer needs)."""
    verify_file(path)
    try:
        with np.load(path, allow_pickle=False) as data:
            arrays = {k: np.array(data[k]) for k in data.files}
    except Exception as exc:  # OSError, ValueError, EOFError, zipfile.BadZipFile, zlib.error, ... for a damaged file
        raise _err(path, f"not a readable .npz of plain arrays ({type(exc).__name__}: {exc})") from None
    need = ("observations", "next_observations", "actions", "rewards", "dones", "timeouts", "pos", "full", "buffer_size")
    missing = [k for k in need if k not in arrays]
    if missing:
        raise _err(path, f"missing arrays {missing}")
    return arrays


def _load_replay(model: SAC, path: Path) -> None:
    buffer = model.replay_buffer
    if not isinstance(buffer, ExecutedActionReplayBuffer):
        raise DataFileError("the model's replay buffer must be an ExecutedActionReplayBuffer")
    arrays = load_replay_arrays(path)
    n = arrays["observations"].shape[0]
    if int(arrays["buffer_size"]) != buffer.buffer_size:
        raise _err(path, f"buffer_size {int(arrays['buffer_size'])} differs from the config's {buffer.buffer_size}")
    expect = {
        "observations": buffer.observations.shape[1:],
        "next_observations": buffer.next_observations.shape[1:],
        "actions": buffer.actions.shape[1:],
        "rewards": buffer.rewards.shape[1:],
        "dones": buffer.dones.shape[1:],
        "timeouts": buffer.timeouts.shape[1:],
        **({"discounts": buffer.discounts.shape[1:]} if "discounts" in arrays else {}),
    }
    for key, shape in expect.items():
        if arrays[key].shape != (n, *shape):
            raise _err(path, f"array {key!r} has shape {arrays[key].shape}, expected {(n, *shape)}")
    buffer.load_state_arrays(arrays)
