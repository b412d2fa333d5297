"""The study folder's job records and identity: what a rerun skips, what it refuses, what a job is given.

**Resume.** Rerunning with the same folder skips every job whose record says ``ok`` (:func:`load_record`), unless
its artifacts are gone and a job still to run needs them (:func:`resumable_records`); failed jobs run again. A
record carries its content hash (:func:`store_record`): a damaged record is a :class:`DataFileError` naming it (the
artifacts, checkpoints and β-VAEs, carry their own). A finished learned job trained with another ``TrainConfig``
than this code would use, or a folder of another preset or detector (``study.json``), is refused naming the
difference. The ``.<name>.<random>.tmp`` files of writes a killed driver interrupted are deleted first (outside
``scratch/``, which each job cleans on its own resume).
"""

from __future__ import annotations

import json
import os
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from guapo_robosuite.environments.tasks import DEFAULT_TASK, UNRECORDED_TASK
from guapo_robosuite.errors import ConfigError
from guapo_robosuite.experiments.study.jobs import RECORDED_VAE_PATH, learned_train_config
from guapo_robosuite.experiments.study.plan import JOBS_DIR, RUNS_DIR, SCRATCH_DIR, STUDY_FILE, JobSpec, run_dir
from guapo_robosuite.experiments.study.preset import StudyPreset, recorded_preset
from guapo_robosuite.io.atomic import atomic_write_bytes, atomic_write_json, remove_stale_temp_files
from guapo_robosuite.io.content_hash import HASH_KEY, check_hash, json_with_hash, warn_missing_hash
from guapo_robosuite.io.resume import check_identity


def load_record(out: Path, spec: JobSpec, need_artifacts: bool = True) -> dict[str, Any] | None:
    """The job's finished record if it is valid (status ok, same spec, and, with ``need_artifacts``, its artifacts
    present), else None. The reports read only records, so ``--report-only`` passes ``need_artifacts=False``: a
    study folder without its ``runs/`` (the ones committed under ``docs/results/``) can be re-reported."""
    path = out / JOBS_DIR / f"{spec.job_id}.json"
    try:
        record: dict[str, Any] = json.loads(path.read_text())
    except (OSError, ValueError):
        return None
    if not isinstance(record, dict):
        return None
    if HASH_KEY in record:
        check_hash(record, path, "job record")
    else:  # a record written before the hashes (one warning for the folder)
        warn_missing_hash(path.parent, "study's job records")
    if record.get("status") != "ok" or normalised_spec(record.get("spec")) != spec.key():
        return None
    if need_artifacts and not all((out / rel).is_file() for rel in record.get("artifacts", [])):
        return None
    return record


def normalised_preset(preset: Any) -> Any:
    """A recorded preset dict as today's :meth:`StudyPreset.identity` writes it (a record in the flat layout of older
    versions loads through ``StudyPreset.LEGACY_KEYS``, one without a yaw range for the out-of-range group with the
    training yaw: :func:`~.preset.recorded_preset`); a dict that does not load is returned as it is."""
    if not isinstance(preset, Mapping):
        return preset
    try:
        return recorded_preset(preset).identity()
    except ConfigError:
        return preset


def normalised_spec(spec: Any) -> Any:
    """A recorded job spec with its preset normalised (:func:`normalised_preset`), to compare with ``JobSpec.key``."""
    return {**spec, "preset": normalised_preset(spec.get("preset"))} if isinstance(spec, Mapping) else spec


def _dotted(values: Mapping[str, Any], prefix: str = "") -> dict[str, Any]:
    """A nested config dict, JSON-normalised, as one level of dotted names (``{"sac.gamma": 0.99, ...}``)."""
    out: dict[str, Any] = {}
    for k, v in json.loads(json.dumps(values)).items():
        out.update(_dotted(v, f"{prefix}{k}.") if isinstance(v, dict) else {f"{prefix}{k}": v})
    return out


def check_train_config(spec: JobSpec, record: Mapping[str, Any]) -> None:
    """Refuse a finished learned job trained with another :class:`TrainConfig` than this code would use.

    The job spec holds the preset, not the code's defaults, so a changed default (say ``rl_action_scale``)
    would otherwise mix old and new trainings in one table without a word.
    """
    saved = (record.get("result") or {}).get("train_config")
    if spec.kind != "learned" or not isinstance(saved, dict):
        return
    from guapo_robosuite.training.config import recorded_train_config

    mine = _dotted(learned_train_config(spec, RECORDED_VAE_PATH).to_dict())
    try:  # a record in the flat layout of older versions is compared field by field (TrainConfig.LEGACY_KEYS)
        saved = _dotted(recorded_train_config(saved).to_dict())
    except ConfigError as exc:
        raise ConfigError(f"finished job {spec.job_id!r} has an unreadable train_config ({exc}); "
                          "use another --out, or delete its jobs/ record to retrain it") from None
    differing = sorted(k for k in set(mine) | set(saved) if mine.get(k) != saved.get(k))
    if differing:
        shown = ", ".join(f"{k}={saved.get(k)!r} (this code: {mine.get(k)!r})" for k in differing)
        raise ConfigError(
            f"finished job {spec.job_id!r} was trained with another TrainConfig: {shown}; "
            "use another --out, or delete its jobs/ record to retrain it"
        )


def finished_records(out: Path, specs: Sequence[JobSpec], need_artifacts: bool = True) -> dict[str, dict[str, Any]]:
    """Job id → finished record, for the jobs of ``specs`` that :func:`load_record` accepts.

    Raises :class:`ConfigError` if a finished learned job was trained with another config (:func:`check_train_config`).
    """
    records = {}
    for s in specs:
        if (rec := load_record(out, s, need_artifacts)) is not None:
            check_train_config(s, rec)
            records[s.job_id] = rec
    return records


def resumable_records(out: Path, specs: Sequence[JobSpec]) -> tuple[dict[str, dict[str, Any]], dict[str, list[str]]]:
    """What a resume keeps: (job id → finished record, job id → missing files of the finished jobs that run again).

    A finished job whose files (its ``artifacts``) are gone runs again only where a job still to run needs them:
    a learned job's policy for its generalisation trials, the β-VAE for a training (and so on down the ``deps``).
    A folder restored from its committed records (``jobs/``, and ``runs/vae/`` where trainings remain) therefore
    reruns only the jobs that lack a record and what they need; the reports read the records alone.
    """
    records = finished_records(out, specs, need_artifacts=False)
    missing = {j: [rel for rel in r.get("artifacts", []) if not (out / rel).is_file()] for j, r in records.items()}
    missing = {j: files for j, files in missing.items() if files}
    deps = {s.job_id: s.deps for s in specs}
    rerun: set[str] = set()
    while True:
        running = {s.job_id for s in specs if s.job_id not in records} | rerun
        needed = {d for j in running for d in deps.get(j, ())}
        new = (needed & set(missing)) - rerun
        if not new:
            break
        rerun |= new
    return {j: r for j, r in records.items() if j not in rerun}, {j: missing[j] for j in sorted(rerun)}


def inputs_for(out: Path, spec: JobSpec) -> dict[str, bytes]:
    if spec.kind == "learned":
        return {"vae.pt": (out / RUNS_DIR / "vae" / "vae.pt").read_bytes()}
    if spec.kind in ("generalisation", "video"):
        assert spec.method is not None
        root = out / run_dir(spec.method, spec.seed_index)
        return {f.relative_to(out).as_posix(): f.read_bytes() for f in sorted(root.rglob("*")) if f.is_file()}
    return {}


def store_record(out: Path, record: dict[str, Any], engine_name: str) -> dict[str, Any]:
    """Write the job's artifacts, then its record (so a record implies its artifacts); returns the record."""
    arts: Mapping[str, bytes] = record.get("artifacts") or {}
    for rel in arts:
        if Path(rel).is_absolute() or ".." in Path(rel).parts:
            raise ConfigError(f"job {record.get('job_id')!r} returned an artifact outside the output folder: {rel!r}")
    if record.get("status") == "ok":
        for rel, data in arts.items():
            atomic_write_bytes(out / rel, data)
    stored = {**record, "artifacts": sorted(arts), "artifact_bytes": {k: len(v) for k, v in arts.items()},
              "engine": engine_name}
    stored = json_with_hash(stored)  # checked by load_record (the artifacts carry their own hashes)
    atomic_write_json(out / JOBS_DIR / f"{record['job_id']}.json", stored)
    return stored


def study_task(out: Path, new: str = DEFAULT_TASK) -> str:
    """The task tier of the study in ``out``: its ``study.json``'s (``UNRECORDED_TASK`` where it names none:
    :mod:`~guapo_robosuite.environments.tasks`), or ``new`` for a folder without a readable ``study.json``."""
    try:
        saved = json.loads((out / STUDY_FILE).read_text())
    except (OSError, ValueError):
        return new
    return str(saved.get("task", UNRECORDED_TASK)) if isinstance(saved, dict) else new


def check_study_file(out: Path, preset: StudyPreset, detector: str, task: str = DEFAULT_TASK) -> None:
    """The study's identity (preset, detector and task tier) must equal the one in ``study.json``
    (:func:`check_identity`, which names both values of each difference); a ``study.json`` without a task is
    :data:`~guapo_robosuite.environments.tasks.UNRECORDED_TASK`'s.

    An unreadable ``study.json`` (a driver killed before the atomic writes existed) is written afresh.
    """
    path = out / STUDY_FILE
    mine = {"preset": preset.identity(), "detector": detector, "task": task}
    if path.is_file():
        try:
            saved = json.loads(path.read_text())
        except ValueError:
            saved = None
        if isinstance(saved, dict):
            saved = {"task": UNRECORDED_TASK, **saved, "preset": normalised_preset(saved.get("preset"))}
            check_identity({k: saved.get(k) for k in mine}, json.loads(json.dumps(mine)), out,
                           what="preset, detector or task", remedy="use another --out")
    atomic_write_json(path, mine)


def remove_stale_driver_temp_files(out: Path) -> list[Path]:
    """Delete the ``.<name>.<random>.tmp`` files that a killed driver's atomic writes left anywhere in ``out``
    (reports, job records, artifacts), but not in ``scratch/``: each job cleans its own work folder on resume."""
    removed: list[Path] = []
    for folder, subdirs, _ in os.walk(out):
        if Path(folder) == out and SCRATCH_DIR in subdirs:
            subdirs.remove(SCRATCH_DIR)
        removed += remove_stale_temp_files(folder)
    return removed


__all__ = ["UNRECORDED_TASK", "check_study_file", "study_task", "check_train_config", "finished_records", "inputs_for", "load_record",
           "remove_stale_driver_temp_files", "resumable_records", "store_record"]
