"""The study's jobs (:class:`JobSpec`) and their order (:func:`plan_jobs`), seeds and folder names.

**Seeds.** Seed index k trains with seed ``k`` (training episodes draw their seeds from
``training_episode_seed(k, ·)``, a SeedSequence tagged apart from the evaluation's) and evaluates with
``EVAL_SEED_BASE + k`` (trial i: ``episode_seed(EVAL_SEED_BASE + k, i)``, the same box poses and perception
noise for every method of seed k); the out-of-range evaluation uses ``GENERALISATION_SEED_BASE + k`` and the
demo collection ``VAE_COLLECTION_SEED``. Training and evaluation seeds are therefore disjoint.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

from guapo_robosuite.environments.tasks import task_tier
from guapo_robosuite.errors import ConfigError
from guapo_robosuite.experiments.study.preset import StudyPreset
from guapo_robosuite.methods import ALL_METHODS, LEARNED_METHODS, PAPER_METHOD, SCRIPTED_METHODS

#: Evaluation seed of seed index k: EVAL_SEED_BASE + k (training uses k itself).
EVAL_SEED_BASE = 10_000
#: Seed of the out-of-range evaluation of seed index k: GENERALISATION_SEED_BASE + k.
GENERALISATION_SEED_BASE = 20_000
#: Seed of the scripted demo collection for the β-VAE (shared by all seeds).
VAE_COLLECTION_SEED = 30_000
#: The study folder's subfolders and files (docs/file_formats.md).
JOBS_DIR, RUNS_DIR, SCRATCH_DIR, VIDEOS_DIR = "jobs", "runs", "scratch", "videos"
STUDY_FILE, MANIFEST_FILE = "study.json", "manifest.json"
JOB_KINDS = ("vae", "learned", "scripted", "generalisation", "video")


@dataclass(frozen=True)
class JobSpec:
    """One job of the study (picklable: it crosses process and machine boundaries)."""

    job_id: str
    kind: str
    preset: StudyPreset
    detector: str
    method: str | None = None
    seed_index: int = 0
    train_seed: int | None = None
    eval_seed: int | None = None
    deps: tuple[str, ...] = ()
    inputs: Mapping[str, bytes] = field(default_factory=dict)
    """Files the job needs, path relative to its work folder → bytes (filled by the driver at submission)."""
    scratch_dir: str | None = None
    """Persistent work folder (local engine: resumable); None: a temporary folder."""
    task: str = ""
    """The env's task tier (:mod:`~guapo_robosuite.environments.tasks`) every job trains and evaluates on; ``""``: the
    preset's (``preset.train.task``). It is the study's, recorded in ``study.json`` (a folder holds one task), so it
    is not part of :meth:`key`."""

    def __post_init__(self) -> None:
        if not self.task:
            object.__setattr__(self, "task", self.preset.train.task)

    def key(self) -> dict[str, Any]:
        """What identifies the job's result (resume compares it): everything but inputs, scratch_dir and the task (the
        preset as :meth:`StudyPreset.identity`)."""
        return {
            "job_id": self.job_id, "kind": self.kind, "method": self.method, "seed_index": self.seed_index,
            "train_seed": self.train_seed, "eval_seed": self.eval_seed, "detector": self.detector,
            "preset": self.preset.identity(),
        }


def learned_job_id(method: str, k: int) -> str:
    """The job id of learned row ``method``'s training and evaluation for seed index ``k``."""
    return f"{method}-seed{k}"


def check_methods(methods: Sequence[str] | None) -> tuple[str, ...]:
    """The Table I rows a study runs: ``methods`` as a tuple of known, distinct names in the registry's order (None:
    all seven, :data:`~guapo_robosuite.methods.ALL_METHODS`); :class:`ConfigError` names the known ones otherwise."""
    if methods is None:
        return ALL_METHODS
    if isinstance(methods, str) or not all(isinstance(m, str) for m in methods):
        raise ConfigError(f"methods must be a list of names, got {methods!r}")
    unknown = [m for m in methods if m not in ALL_METHODS]
    if unknown or not methods or len(set(methods)) != len(methods):
        raise ConfigError(f"methods must be distinct names from {list(ALL_METHODS)} (at least one), got {list(methods)}")
    return tuple(m for m in ALL_METHODS if m in methods)


def plan_jobs(preset: StudyPreset, seeds: int, detector: str, variants: Sequence[str] = (),
              task: str | None = None, methods: Sequence[str] | None = None) -> list[JobSpec]:
    """Every job of the study, in scheduling priority order (the β-VAE, the method's rows, then the rest).

    The method's rows come first: GUAPO's training for every seed, then the ``variants``'
    (:data:`~guapo_robosuite.experiments.rows.VARIANTS`, job ids named after the variant), then their generalisation
    trials and the video; the end-to-end baselines' training and generalisation follow. GUAPO acts with RL only
    inside Ŝ_u, so its jobs take minutes where SAC and Residual take hours at the paper's budget; in this order an
    interrupted study (``--report-only``) already reports the method, and its generalisation, on every seed. The
    driver starts the ready jobs longest first (:mod:`~guapo_robosuite.experiments.study.schedule`); this order
    breaks its ties.
    Every job runs on the task tier ``task`` (None: the preset's, ``preset.train.task``). ``methods`` limits the
    paper's rows to those named (:func:`check_methods`; None: all seven); the variants run either way.
    """
    task = task_tier(preset.train.task if task is None else task).name  # a known tier, or a ConfigError naming them
    rows = check_methods(methods)
    paper = (PAPER_METHOD,) if PAPER_METHOD in rows else ()
    method_rows = (*paper, *variants)
    baselines = tuple(m for m in LEARNED_METHODS if m != PAPER_METHOD and m in rows)
    jobs = [JobSpec("vae", "vae", preset, detector)] if method_rows or baselines else []  # the learned rows' encoder

    def training(rows: Sequence[str]) -> list[JobSpec]:
        return [JobSpec(learned_job_id(m, k), "learned", preset, detector, m, k, k, EVAL_SEED_BASE + k, ("vae",))
                for k in range(seeds) for m in rows]

    def generalisation(rows: Sequence[str]) -> list[JobSpec]:
        return [JobSpec(f"generalisation-{m}-seed{k}", "generalisation", preset, detector, m, k, k,
                        GENERALISATION_SEED_BASE + k, (learned_job_id(m, k),)) for k in range(seeds) for m in rows]

    jobs += training(paper) + training(variants) + generalisation(method_rows)
    if paper:
        jobs.append(JobSpec(f"video-{PAPER_METHOD}-seed0", "video", preset, detector, PAPER_METHOD, 0, 0,
                            EVAL_SEED_BASE, (learned_job_id(PAPER_METHOD, 0),)))
    jobs += training(baselines) + generalisation(baselines)
    for k in range(seeds):
        for m in (m for m in SCRIPTED_METHODS if m in rows):
            jobs.append(JobSpec(f"{m}-seed{k}", "scripted", preset, detector, m, k, None, EVAL_SEED_BASE + k))
    return [dataclasses.replace(j, task=task) for j in jobs]


def run_dir(method: str, k: int) -> str:
    """The study-folder-relative run folder of learned row ``method``, seed index ``k``."""
    return f"{RUNS_DIR}/{learned_job_id(method, k)}/run"


__all__ = [
    "EVAL_SEED_BASE", "GENERALISATION_SEED_BASE", "JOB_KINDS", "SCRIPTED_METHODS", "VAE_COLLECTION_SEED", "JobSpec",
    "check_methods", "learned_job_id", "plan_jobs", "run_dir",
]
