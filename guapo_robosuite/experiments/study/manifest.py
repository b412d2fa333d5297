"""``manifest.json``: what ran a study, where, with which versions, and how each job ended.

``driver_runs`` lists every ``reproduce`` run on the folder (a study spread over several runs keeps them all; a run
killed before its end has ``finished_at`` None).
"""

from __future__ import annotations

import json
import os
import platform
import socket
import sys
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from guapo_robosuite.experiments.study.jobs import now
from guapo_robosuite.experiments.study.plan import (
    EVAL_SEED_BASE,
    GENERALISATION_SEED_BASE,
    MANIFEST_FILE,
    VAE_COLLECTION_SEED,
    JobSpec,
)
from guapo_robosuite.experiments.study.preset import StudyPreset
from guapo_robosuite.io.atomic import atomic_write_json
from guapo_robosuite.io.provenance import versions
from guapo_robosuite.methods import ALL_METHODS

#: The libraries whose versions manifest.json records (beside python's).
STUDY_DISTRIBUTIONS = ("guapo_robosuite", "robosuite", "mujoco", "torch", "stable_baselines3", "gymnasium", "numpy",
                       "scipy", "matplotlib", "imageio", "ray")


def _versions() -> dict[str, str | None]:
    """The manifest's ``versions``: python and :data:`STUDY_DISTRIBUTIONS`."""
    return {"python": platform.python_version(), **versions(STUDY_DISTRIBUTIONS)}


def _machine() -> dict[str, Any]:
    return {"hostname": socket.gethostname(), "platform": platform.platform(), "machine": platform.machine(),
            "processor": platform.processor(), "cpu_count": os.cpu_count(), "python": sys.version.split()[0]}


def vae_entry(records: Mapping[str, dict[str, Any]]) -> dict[str, Any] | None:
    """The manifest's ``vae``: which β-VAE the study used and why. A shipped one's record (``source`` "shipped",
    file, digest, task, why: :mod:`~guapo_robosuite.experiments.study.vae_reuse`), ``{"source": "trained", "final":
    its validation figures}``, or None before the ``vae`` job finished."""
    rec = records.get("vae")
    if not rec or rec.get("status") != "ok":
        return None
    vae: dict[str, Any] = (rec.get("result") or {}).get("vae") or {}
    return vae if vae.get("source") == "shipped" else {"source": "trained", "final": vae.get("final")}


def write_manifest(root: Path, p: StudyPreset, seeds: int, detector: str, engine_info: dict[str, Any],
              specs: list[JobSpec], records: Mapping[str, dict[str, Any]], status: Mapping[str, str],
              resumed: set[str], started: str, commit: str | None, wall: float, prior_runs: list[dict[str, Any]],
              finished: bool = True, variants: Sequence[str] = (),
              methods: Sequence[str] = ALL_METHODS) -> dict[str, Any]:
    """Write ``manifest.json``; ``driver_runs`` lists every ``reproduce`` run on this folder, this one last."""
    jobs = {}
    for spec in specs:
        rec = records.get(spec.job_id, {})
        entry: dict[str, Any] = {"kind": spec.kind, "method": spec.method, "status": status[spec.job_id],
                                 "resumed": spec.job_id in resumed, "deps": list(spec.deps),
                                 "wall_time_s": rec.get("wall_time_s"), "host": rec.get("host"),
                                 "engine": rec.get("engine"), "git_commit": rec.get("git_commit"),
                                 "started_at": rec.get("started_at"),
                                 "finished_at": rec.get("finished_at")}
        if rec.get("status") == "failed":
            entry["error"] = rec.get("error")
            entry["traceback"] = rec.get("traceback")
        jobs[spec.job_id] = entry
    ks = list(range(seeds))
    manifest: dict[str, Any] = {
        "command": "guapo reproduce",
        "argv": sys.argv,
        "preset": p.to_dict(),
        "detector": detector,
        "task": specs[0].task if specs else None,
        "variants": list(variants),
        "methods": list(methods),
        "seeds": {"indices": ks, "training": ks, "evaluation": [EVAL_SEED_BASE + k for k in ks],
                  "generalisation": [GENERALISATION_SEED_BASE + k for k in ks], "vae_collection": VAE_COLLECTION_SEED,
                  "note": "training episode seeds: training_episode_seed(k, episode), a SeedSequence tagged apart "
                          "from the evaluation's episode_seed(EVAL_SEED_BASE + k, trial)"},
        "engine": engine_info,
        "vae": vae_entry(records),
        "versions": _versions(),
        "git_commit": commit,
        "machine": _machine(),
        "started_at": started,
        "finished_at": now() if finished else None,
        "wall_time_s": round(wall, 3) if finished else None,
        "job_wall_time_s_total": round(sum(float(r.get("wall_time_s") or 0.0) for r in records.values()), 3),
        "jobs": jobs,
        "failed": [j for j, s in status.items() if s == "failed"],
        "skipped": [j for j, s in status.items() if s == "skipped"],
        "outputs": sorted(str(f.relative_to(root)) for f in root.iterdir() if f.is_file()),
    }
    this_run = {k: manifest[k] for k in ("started_at", "finished_at", "wall_time_s", "git_commit")}
    manifest["driver_runs"] = [*prior_runs, {**this_run, "engine": engine_info.get("name"),
                                             "jobs_run": sum(s in ("ok", "failed") for s in status.values())}]
    atomic_write_json(root / MANIFEST_FILE, manifest)
    return manifest


def prior_driver_runs(root: Path) -> list[dict[str, Any]]:
    """The ``driver_runs`` of the folder's manifest (a study spread over several runs keeps them all).

    A run that was killed has ``finished_at`` None. A manifest without the list (older versions) gives one entry
    from its top-level times; an unreadable manifest gives none (the job records, not the manifest, hold the
    results).
    """
    try:
        old = json.loads((root / MANIFEST_FILE).read_text())
    except (OSError, UnicodeDecodeError, json.JSONDecodeError):
        return []
    if not isinstance(old, dict):
        return []
    runs = old.get("driver_runs")
    if isinstance(runs, list):
        return [r for r in runs if isinstance(r, dict)]
    return [{k: old.get(k) for k in ("started_at", "finished_at", "wall_time_s", "git_commit")}]


__all__ = ["STUDY_DISTRIBUTIONS", "prior_driver_runs", "write_manifest"]
