"""Byte-flip fuzzing of the package's artefacts (``guapo dev fuzz``): does a damaged file ever crash, hang, escape
with a traceback or load with changed contents?

Each trial copies an artefact, XORs one byte chosen among its *metadata* with a random non-zero value, and loads it
the way the package does, in a child process forked for the trial (the modules are imported once, in the parent):

* ``demos``: a demo file, opened and every demo loaded (:class:`~guapo_robosuite.demos.DemoFile`); its metadata is
  every non-zero byte outside the datasets' chunks (group and object headers, B-trees, heaps, attributes);
* ``vae``: a β-VAE checkpoint (:func:`~guapo_robosuite.vae.load_checkpoint`); ``policy``, ``optim``, ``replay``,
  ``meta``: a file of a SAC checkpoint, the whole checkpoint then read as training resumes it. A zip file's
  metadata is every byte outside its tensors' and arrays' data (headers, central directory, pickle, .npy headers);
  a JSON file's is every non-blank byte.

A trial's outcome: ``refused`` (the package's own one-line error), ``unchanged`` (loaded, the same content hash as
the intact file), ``silent change`` (loaded with other contents), ``traceback`` (another exception), ``crash``
(a signal) or ``hang`` (no answer within the timeout). Only the first two are acceptable.
"""

from __future__ import annotations

import dataclasses
import json
import random
import shutil
import struct
import traceback
import zipfile
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

from guapo_robosuite.io.child import run_in_fork

#: The outcomes a trial may have, the acceptable ones first.
OUTCOMES = ("refused", "unchanged", "silent change", "traceback", "crash", "hang")
#: The artefact kinds :func:`fuzz` flips.
KINDS = ("demos", "vae", "policy", "optim", "replay", "meta")
_SAC_FILES = {"policy": "policy.pt", "optim": "optim.pt", "replay": "replay.npz", "meta": "meta.json"}


def load_demos(path: Path) -> Any:
    """Everything a reader of a demo file gets: the file's description and every demo."""
    from guapo_robosuite.demos import DemoFile

    with DemoFile(path) as df:
        info = df.info
        return {"env_args": info.env_args, "collection": info.collection, "train": info.train, "valid": info.valid,
                "demos": {n: dataclasses.asdict(df.load_demo(n)) for n in df.demo_names}}


def load_vae(path: Path) -> Any:
    from guapo_robosuite.vae import load_checkpoint

    model, meta = load_checkpoint(path)
    return {"state_dict": model.state_dict(), "metadata": meta}


def load_sac_checkpoint(ckpt: Path) -> Any:
    """Every file of a SAC checkpoint, read as :func:`~guapo_robosuite.sac.checkpoint.restore_sac` reads it."""
    from guapo_robosuite.sac import checkpoint as sac

    return {"meta": sac.read_meta(ckpt), "policy": sac.load_policy_state(ckpt), "optim": sac.load_optim_state(ckpt),
            "replay": sac.load_replay_arrays(ckpt / sac.REPLAY), "state": sac.load_trainer_state(ckpt)}


# -- where the metadata is -----------------------------------------------------------------------
def hdf5_metadata_offsets(path: Path) -> list[int]:
    """The non-zero bytes of an HDF5 file outside its datasets' stored data."""
    import h5py

    data = Path(path).read_bytes()
    excluded: list[tuple[int, int]] = []

    def visit(name: str, obj: Any) -> None:
        if isinstance(obj, h5py.Dataset):
            if obj.chunks is not None:
                for i in range(obj.id.get_num_chunks()):
                    info = obj.id.get_chunk_info(i)
                    excluded.append((info.byte_offset, info.byte_offset + info.size))
            elif obj.id.get_offset() is not None:
                excluded.append((obj.id.get_offset(), obj.id.get_offset() + obj.id.get_storage_size()))

    with h5py.File(path, "r") as f:
        f.visititems(visit)
    mask = bytearray(b"\1") * len(data)
    for lo, hi in excluded:
        mask[lo:hi] = bytes(hi - lo)
    return [i for i, b in enumerate(data) if b and mask[i]]


def zip_metadata_offsets(path: Path) -> list[int]:
    """The non-zero bytes of a zip file (torch .pt, .npz) outside its tensors' and arrays' data."""
    data = Path(path).read_bytes()
    mask = bytearray(b"\1") * len(data)
    with zipfile.ZipFile(path) as z:
        for info in z.infolist():
            name_len, extra_len = struct.unpack_from("<HH", data, info.header_offset + 26)
            start = info.header_offset + 30 + name_len + extra_len
            if "/data/" in info.filename and not info.filename.endswith(".pkl"):
                lo = start  # a torch storage: all data
            elif info.filename.endswith(".npy"):
                lo = start + 128  # a .npy array: its header (padded to 128 bytes here) is metadata
            else:
                continue
            mask[lo:start + info.compress_size] = bytes(max(0, start + info.compress_size - lo))
    return [i for i, b in enumerate(data) if b and mask[i]]


def json_metadata_offsets(path: Path) -> list[int]:
    return [i for i, b in enumerate(Path(path).read_bytes()) if not chr(b).isspace()]


# -- one trial ---------------------------------------------------------------------------------
def _answer(load: Callable[[Path], Any], target: Path) -> str:
    """What a trial's child answers: ``ok <content hash>``, ``refused <message>`` or ``traceback <exception>``."""
    from guapo_robosuite.errors import GuapoError
    from guapo_robosuite.io.content_hash import content_sha256

    try:
        return "ok " + content_sha256(load(target))
    except GuapoError as exc:
        return "refused " + str(exc).replace("\n", " ")[:300]
    except BaseException as exc:  # noqa: BLE001 (what the fuzz looks for)
        return "traceback " + "".join(traceback.format_exception_only(type(exc), exc)).replace("\n", " ")[:300]


def run_forked(load: Callable[[Path], Any], target: Path, timeout_s: float) -> tuple[str, str]:
    """(outcome kind, detail) of ``load(target)`` in a forked child: ``ok <hash>``, ``refused``, ``traceback``,
    ``crash`` (the signal) or ``hang``."""
    outcome, text = run_in_fork(lambda: _answer(load, target), timeout_s)
    if outcome != "ok":
        return ("traceback" if outcome == "error" else outcome), text
    kind, _, detail = text.partition(" ")
    return kind, detail


@dataclasses.dataclass
class Target:
    """One artefact to flip: the file, the folder a trial copies (the file's own, or the checkpoint folder), the
    loader (given the copied file) and the file's metadata offsets."""

    kind: str
    path: Path
    load: Callable[[Path], Any]
    offsets: list[int]
    copy_folder: bool = False


def targets(demo_file: Path | None, vae: Path | None, sac_checkpoint: Path | None) -> dict[str, Target]:
    """The fuzz targets of the given artefacts (None: that kind is left out). The loaders' modules are imported here,
    once, so that each forked trial only loads."""
    import guapo_robosuite.demos  # noqa: F401
    import guapo_robosuite.sac.checkpoint  # noqa: F401
    import guapo_robosuite.vae  # noqa: F401

    out: dict[str, Target] = {}
    if demo_file is not None:
        out["demos"] = Target("demos", Path(demo_file), load_demos, hdf5_metadata_offsets(Path(demo_file)))
    if vae is not None:
        out["vae"] = Target("vae", Path(vae), load_vae, zip_metadata_offsets(Path(vae)))
    if sac_checkpoint is not None:
        for kind, name in _SAC_FILES.items():
            path = Path(sac_checkpoint) / name
            offsets = json_metadata_offsets(path) if name.endswith(".json") else zip_metadata_offsets(path)
            out[kind] = Target(kind, path, lambda p: load_sac_checkpoint(p.parent), offsets, copy_folder=True)
    return out


def fuzz(found: Mapping[str, Target], flips: Mapping[str, int], workdir: Path, seed: int = 0,
         timeout_s: float = 60.0) -> dict[str, Any]:
    """``flips[kind]`` one-byte flips of each target; returns per kind the count of each outcome and the trials
    whose outcome is not acceptable (offset, value, detail). ``workdir`` holds the copies (emptied after each)."""
    rng = random.Random(seed)
    summary: dict[str, Any] = {"seed": seed, "timeout_s": timeout_s, "kinds": {}}
    for kind, n in flips.items():
        t = found[kind]
        reference = run_forked(t.load, t.path, timeout_s)
        if reference[0] != "ok":
            raise RuntimeError(f"the intact {kind} file does not load: {reference}")
        counts = dict.fromkeys(OUTCOMES, 0)
        bad: list[dict[str, Any]] = []
        for _ in range(n):
            offset, value = rng.choice(t.offsets), rng.randrange(1, 256)
            trial = workdir / "trial"
            shutil.rmtree(trial, ignore_errors=True)
            if t.copy_folder:
                shutil.copytree(t.path.parent, trial)
                copy = trial / t.path.name
            else:
                trial.mkdir(parents=True)
                copy = Path(shutil.copy2(t.path, trial / t.path.name))
            with open(copy, "r+b") as f:
                f.seek(offset)
                old = f.read(1)[0]
                f.seek(offset)
                f.write(bytes([old ^ value]))
            outcome, detail = run_forked(t.load, copy, timeout_s)
            if outcome == "ok":
                outcome = "unchanged" if detail == reference[1] else "silent change"
            counts[outcome] += 1
            if outcome not in OUTCOMES[:2]:
                bad.append({"offset": offset, "xor": value, "outcome": outcome, "detail": detail})
        summary["kinds"][kind] = {"trials": n, "metadata_bytes": len(t.offsets), "counts": counts, "bad": bad}
    shutil.rmtree(workdir / "trial", ignore_errors=True)
    return summary


def format_fuzz(summary: Mapping[str, Any]) -> str:
    lines = [f"{'kind':8s} {'trials':>6s} " + " ".join(f"{o:>13s}" for o in OUTCOMES)]
    for kind, s in summary["kinds"].items():
        lines.append(f"{kind:8s} {s['trials']:6d} " + " ".join(f"{s['counts'][o]:13d}" for o in OUTCOMES))
    return "\n".join(lines)


def dump(summary: Mapping[str, Any]) -> str:
    return json.dumps(summary, indent=2)


__all__ = ["KINDS", "OUTCOMES", "Target", "dump", "format_fuzz", "fuzz", "hdf5_metadata_offsets",
           "json_metadata_offsets", "load_demos", "load_sac_checkpoint", "load_vae", "run_forked", "targets",
           "zip_metadata_offsets"]
