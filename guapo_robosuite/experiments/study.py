"""``guapo reproduce``: the paper's study end to end — Table I, Fig. 4, generalisation and videos.

**Jobs.** A study with preset P and K seeds is a set of jobs, each a :class:`JobSpec` run by :func:`run_job`
(a picklable top-level function, so a process pool or a Ray cluster can run it):

=====================  =================================================================  ===================
job id                 what it does                                                        needs
=====================  =================================================================  ===================
``vae``                collect P.vae_demo_episodes scripted demos, train the β-VAE          —
``<learned>-seed<k>``  train GUAPO / SAC / Residual (P's schedule, training seed k), then   ``vae``
                       evaluate P.eval_trials trials at the training box pose ("fixed",
                       Table I) and P.generalisation_trials at new poses ("moved")
``<scripted>-seed<k>`` evaluate MB-Perfect, MB-DOPE, MB-Rand-Perfect, MB-Rand-DOPE            —
``generalisation-      the trained method at box positions outside the training range      ``<learned>-seed<k>``
<learned>-seed<k>``    (P.generalisation_box_*_range_m, no retraining)
``video-guapo-seed0``  GIFs of GUAPO's first P.video_episodes evaluation trials             ``guapo-seed0``
=====================  =================================================================  ===================

A *variant* row (``variants=``, :mod:`~guapo_robosuite.experiments.rows`; for example ``guapo-paper-sac``, GUAPO
with the paper's SAC exploration) adds ``<variant>-seed<k>`` and ``generalisation-<variant>-seed<k>`` jobs, run
like its method's with the variant's ``TrainConfig`` changes.

**Seeds.** Seed index k trains with seed ``k`` (training episodes draw their seeds from
``training_episode_seed(k, ·)``, a SeedSequence tagged apart from the evaluation's) and evaluates with
``EVAL_SEED_BASE + k`` (trial i: ``episode_seed(EVAL_SEED_BASE + k, i)``, the same box poses and perception
noise for every method of seed k); the out-of-range evaluation uses ``GENERALISATION_SEED_BASE + k`` and the
demo collection ``VAE_COLLECTION_SEED``. Training and evaluation seeds are therefore disjoint.

**Files.** A job never writes into the output folder ``DIR`` itself: it works in a scratch folder and returns
its result and its artifacts (file bytes), which the driver writes into ``DIR`` — so the output is the same
whichever engine (or machine) ran the job. ``DIR`` holds::

    table.md, table.csv, table.json      Table I: mean and Student-t 95 % CI over seeds, the paper's numbers beside
    curves.png                           Fig. 4: training success and steps to completion per iteration
    generalisation.md, generalisation.json
    diagnostics.md, diagnostics.json     behind Table I: hole-estimate error, Ŝ_u size and coverage, final tip to
                                         hole distance, training insertions (reporting.seed_diagnostics)
    videos/guapo-seed0-trial<i>.gif      Ŝ_u drawn, MB / RL marked, wrist view inset
    manifest.json                        versions, git commit, preset, seeds, engine, machine, wall time per job,
                                         failures with their tracebacks
    study.json                           the preset and detector of this folder (a rerun must match)
    jobs/<job id>.json                   each finished job's record (result, wall time, host); resume skips them
    runs/vae/vae.pt, runs/<learned>-seed<k>/run/   the β-VAE and each trained policy (evaluation files only)
    scratch/<job id>/                    local engine only: a running job's work folder, removed when it succeeds

**Resume.** Rerunning with the same ``DIR`` skips every job whose record says ``ok`` (and whose artifacts are
there); failed jobs run again, and with the local engine an interrupted training or collection continues from
its scratch folder; the ``.<name>.<random>.tmp`` files of writes a killed driver interrupted are deleted first
(outside ``scratch/``). A failed job is recorded with its traceback; the jobs that need it are skipped; all other
jobs run and the reports are written from what finished.
"""

from __future__ import annotations

import contextlib
import dataclasses
import datetime
import glob
import json
import logging
import os
import platform
import shutil
import socket
import subprocess
import sys
import tempfile
import time
import traceback
from collections.abc import Callable, Iterator, Mapping, Sequence
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import TYPE_CHECKING, Any

from guapo_robosuite.errors import ConfigError
from guapo_robosuite.experiments.evaluation import ALL_METHODS, LEARNED_METHODS
from guapo_robosuite.experiments.rows import VARIANTS, base_method, check_variants, learned_rows
from guapo_robosuite.fileio import atomic_write_bytes, atomic_write_json, remove_stale_temp_files
from guapo_robosuite.geometry import check_int

if TYPE_CHECKING:
    from guapo_robosuite.learning.training import TrainConfig

RECORDED_VAE_PATH = "vae.pt"
"""``vae_path`` as a learned job's record keeps it (the job's own copy, relative to its work folder)."""
#: Evaluation seed of seed index k: EVAL_SEED_BASE + k (training uses k itself).
EVAL_SEED_BASE = 10_000
#: Seed of the out-of-range evaluation of seed index k: GENERALISATION_SEED_BASE + k.
GENERALISATION_SEED_BASE = 20_000
#: Seed of the scripted demo collection for the β-VAE (shared by all seeds).
VAE_COLLECTION_SEED = 30_000
SCRIPTED_METHODS: tuple[str, ...] = tuple(m for m in ALL_METHODS if m not in LEARNED_METHODS)
#: The PegInHole box placement ranges used for training (the env defaults), metres.
TRAIN_BOX_X_RANGE_M = (-0.05, 0.10)
TRAIN_BOX_Y_RANGE_M = (-0.20, -0.10)
JOBS_DIR, RUNS_DIR, SCRATCH_DIR, VIDEOS_DIR = "jobs", "runs", "scratch", "videos"
STUDY_FILE, MANIFEST_FILE = "study.json", "manifest.json"
JOB_KINDS = ("vae", "learned", "scripted", "generalisation", "video")


def _check_positive_int(owner: str, name: str, value: Any, minimum: int = 1) -> None:
    check_int(f"{owner}.{name}", value, minimum, numpy_ok=False)


@dataclass(frozen=True)
class StudyPreset:
    """The schedule of a study: training budget, evaluation sizes, β-VAE data and videos."""

    name: str
    """Label (``paper``, ``quick``, ``tiny`` or your own)."""
    iterations: int
    """Training iterations per learned method and seed (§IV-D: 60)."""
    episodes_per_iteration: int
    """Training episodes per iteration (§IV-D: 2)."""
    horizon: int
    """Maximum steps per episode, training and evaluation, 20 Hz (§IV-D: 1000)."""
    learning_starts: int
    """Env steps of uniform random agent actions before SAC updates start."""
    eval_trials: int = 30
    """Evaluation trials per method and seed for Table I (the paper: 30)."""
    generalisation_trials: int = 30
    """Trials per seed of each generalisation setting (new in-range poses; poses outside the range)."""
    generalisation_box_x_range_m: tuple[float, float] = TRAIN_BOX_X_RANGE_M
    """Box centre x range of the out-of-range evaluation, metres."""
    generalisation_box_y_range_m: tuple[float, float] = (-0.26, -0.20)
    """Box centre y range of the out-of-range evaluation, metres (training: −0.20..−0.10; this is 6 cm beyond)."""
    vae_demo_episodes: int = 800
    """Scripted demos collected for the β-VAE."""
    vae_demo_horizon: int = 300
    """Steps per demo."""
    vae_preset: str = "cpu"
    """``VAETrainingConfig.preset`` name (``cpu`` or ``paper``) the overrides below apply to."""
    vae_epochs: int = 10
    """β-VAE training epochs."""
    vae_max_frames: int | None = 20_000
    """Most frames the β-VAE trains on (None: all)."""
    vae_batch_size: int = 64
    """β-VAE minibatch size."""
    video_episodes: int = 3
    """GUAPO evaluation trials recorded as GIF (seed index 0)."""
    video_stride: int = 2
    """Record every ``video_stride``-th step (and the last)."""
    batch_size: int = 256
    """SAC minibatch size."""
    net_arch: tuple[int, ...] = (256, 256)
    """SAC actor and critic hidden layers."""

    def __post_init__(self) -> None:
        owner = "StudyPreset"
        if not isinstance(self.name, str) or not self.name:
            raise ConfigError(f"{owner}.name must be a non-empty string, got {self.name!r}")
        for name in ("iterations", "episodes_per_iteration", "horizon", "eval_trials", "generalisation_trials",
                     "vae_demo_episodes", "vae_demo_horizon", "vae_epochs", "vae_batch_size", "video_episodes",
                     "video_stride", "batch_size"):
            _check_positive_int(owner, name, getattr(self, name))
        _check_positive_int(owner, "learning_starts", self.learning_starts, minimum=0)
        if self.vae_max_frames is not None:
            _check_positive_int(owner, "vae_max_frames", self.vae_max_frames, minimum=2)
        if self.vae_preset not in ("cpu", "paper"):
            raise ConfigError(f"{owner}.vae_preset must be 'cpu' or 'paper', got {self.vae_preset!r}")
        for name in ("generalisation_box_x_range_m", "generalisation_box_y_range_m"):
            v = getattr(self, name)
            if (not isinstance(v, tuple) or len(v) != 2 or any(isinstance(x, bool) or not isinstance(x, (int, float))
                                                                for x in v) or not v[0] <= v[1]):
                raise ConfigError(f"{owner}.{name} must be a (low, high) tuple of numbers with low <= high, got {v!r}")
        arch = self.net_arch
        if not isinstance(arch, tuple) or not arch or any(isinstance(w, bool) or not isinstance(w, int) or w < 1
                                                          for w in arch):
            raise ConfigError(f"{owner}.net_arch must be a non-empty tuple of positive ints, got {arch!r}")

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready values (tuples become lists)."""
        return {f.name: list(v) if isinstance(v := getattr(self, f.name), tuple) else v for f in fields(self)}

    def replace(self, **changes: Any) -> StudyPreset:
        """A copy with ``changes``; unknown names raise :class:`ConfigError`."""
        unknown = sorted(set(changes) - {f.name for f in fields(self)})
        if unknown:
            raise ConfigError(f"unknown StudyPreset field(s) {unknown}")
        return dataclasses.replace(self, **changes)

    @property
    def buffer_size(self) -> int:
        """Replay capacity: the whole training budget (nothing is overwritten), at most SAC's default 120,000."""
        return min(120_000, self.iterations * self.episodes_per_iteration * self.horizon)


PRESETS: dict[str, StudyPreset] = {
    # §IV-D: 60 iterations × 2 episodes × 1000 steps; 160,000 VAE frames for 12 epochs; 30 trials.
    # The paper gives no β-VAE architecture: the study uses the package's default net (``cpu``), the one
    # GUAPO was tested with, at the paper's data budget; the wider ``train-vae --preset paper`` net takes
    # about 126 min for 12 epochs on one core here, the default net about 45 min (a one-off timing of one
    # training batch per net, 2026-12-15, not a committed benchmark).
    "paper": StudyPreset(
        name="paper", iterations=60, episodes_per_iteration=2, horizon=1000, learning_starts=1000,
        eval_trials=30, generalisation_trials=30, vae_demo_episodes=800, vae_demo_horizon=300,
        vae_preset="cpu", vae_epochs=12, vae_max_frames=160_000, vae_batch_size=64, video_episodes=3,
        video_stride=2,
    ),
    # ≤ 10 minutes on a 2-core CPU machine: a short horizon and a few iterations (the learners barely start;
    # the scripted methods show the picture: MB-Perfect ≫ MB-DOPE, random actions help a wrong estimate).
    "quick": StudyPreset(
        name="quick", iterations=3, episodes_per_iteration=2, horizon=200, learning_starts=200,
        eval_trials=30, generalisation_trials=10, vae_demo_episodes=10, vae_demo_horizon=200,
        vae_preset="cpu", vae_epochs=3, vae_max_frames=2_000, vae_batch_size=64, video_episodes=1,
        video_stride=2,
    ),
    # Tests only: seconds per job.
    "tiny": StudyPreset(
        name="tiny", iterations=1, episodes_per_iteration=1, horizon=24, learning_starts=8,
        eval_trials=2, generalisation_trials=1, vae_demo_episodes=2, vae_demo_horizon=24,
        vae_preset="cpu", vae_epochs=1, vae_max_frames=48, vae_batch_size=16, video_episodes=1,
        video_stride=3, batch_size=16, net_arch=(32, 32),
    ),
}


def get_preset(preset: str | StudyPreset) -> StudyPreset:
    """The preset called ``preset`` (or ``preset`` itself); :class:`ConfigError` lists the names otherwise."""
    if isinstance(preset, StudyPreset):
        return preset
    if preset not in PRESETS:
        raise ConfigError(f"unknown preset {preset!r}; choose one of {sorted(PRESETS)}")
    return PRESETS[preset]


# ------------------------------------------------------------------------------------------------
# job specs
# ------------------------------------------------------------------------------------------------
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

    def key(self) -> dict[str, Any]:
        """What identifies the job's result (resume compares it): everything but inputs and scratch_dir."""
        return {
            "job_id": self.job_id, "kind": self.kind, "method": self.method, "seed_index": self.seed_index,
            "train_seed": self.train_seed, "eval_seed": self.eval_seed, "detector": self.detector,
            "preset": self.preset.to_dict(),
        }


def learned_job_id(method: str, k: int) -> str:
    return f"{method}-seed{k}"


def plan_jobs(preset: StudyPreset, seeds: int, detector: str, variants: Sequence[str] = ()) -> list[JobSpec]:
    """Every job of the study, in scheduling priority order (the β-VAE, the method's rows, then the rest).

    The method's rows come first: GUAPO's training for every seed, then the ``variants``'
    (:data:`~guapo_robosuite.experiments.rows.VARIANTS`, job ids named after the variant), then their generalisation
    trials and the video; the end-to-end baselines' training and generalisation follow. GUAPO acts with RL only
    inside Ŝ_u, so its jobs take minutes where SAC and Residual take hours at the paper's budget; in this order an
    interrupted study (``--report-only``) already reports the method, and its generalisation, on every seed.
    """
    jobs = [JobSpec("vae", "vae", preset, detector)]
    method_rows = ("guapo", *variants)
    baselines = tuple(m for m in LEARNED_METHODS if m != "guapo")

    def training(rows: Sequence[str]) -> list[JobSpec]:
        return [JobSpec(learned_job_id(m, k), "learned", preset, detector, m, k, k, EVAL_SEED_BASE + k, ("vae",))
                for k in range(seeds) for m in rows]

    def generalisation(rows: Sequence[str]) -> list[JobSpec]:
        return [JobSpec(f"generalisation-{m}-seed{k}", "generalisation", preset, detector, m, k, k,
                        GENERALISATION_SEED_BASE + k, (learned_job_id(m, k),)) for k in range(seeds) for m in rows]

    jobs += training(("guapo",)) + training(variants) + generalisation(method_rows)
    jobs.append(JobSpec("video-guapo-seed0", "video", preset, detector, "guapo", 0, 0, EVAL_SEED_BASE,
                        (learned_job_id("guapo", 0),)))
    jobs += training(baselines) + generalisation(baselines)
    for k in range(seeds):
        for m in SCRIPTED_METHODS:
            jobs.append(JobSpec(f"{m}-seed{k}", "scripted", preset, detector, m, k, None, EVAL_SEED_BASE + k))
    return jobs


# ------------------------------------------------------------------------------------------------
# running one job (inside a worker)
# ------------------------------------------------------------------------------------------------
Artifacts = dict[str, bytes]


def _run_dir(method: str, k: int) -> str:
    return f"{RUNS_DIR}/{learned_job_id(method, k)}/run"


def _eval_env_kwargs(preset: StudyPreset, **extra: Any) -> dict[str, Any]:
    return {"horizon": preset.horizon, **extra}


def _job_vae(spec: JobSpec, work: Path) -> tuple[dict[str, Any], Artifacts]:
    from guapo_robosuite.demos.collection import collect
    from guapo_robosuite.learning.vae import VAETrainingConfig, recon_png_path, train_vae

    p = spec.preset
    demos = work / "demos.hdf5"
    collection = collect(p.vae_demo_episodes, demos, seed=VAE_COLLECTION_SEED, resume=demos.exists(),
                         progress=False, env_kwargs={"horizon": p.vae_demo_horizon})
    config = VAETrainingConfig.preset(p.vae_preset, epochs=p.vae_epochs, max_frames=p.vae_max_frames,
                                      batch_size=p.vae_batch_size, seed=0, num_threads=1)
    out = work / "vae.pt"
    # resume: a study killed during VAE training continues from the last finished epoch (same weights)
    summary = train_vae(demos, out, config, progress=False, force=True, resume=True)
    timing = ("out", "seconds", "frames_per_s")  # the result holds no wall times: it is the same on every engine
    collection = {k: v for k, v in collection.items() if k not in timing}
    arts = {f"{RUNS_DIR}/vae/vae.pt": out.read_bytes()}
    png = recon_png_path(out)
    if png.is_file():
        arts[f"{RUNS_DIR}/vae/vae_recon.png"] = png.read_bytes()
    keep = {k: v for k, v in summary.items() if k in ("final", "split")}
    return {"collection": collection, "vae": keep}, arts


def _sanitize_eval(result: dict[str, Any], checkpoint: str) -> dict[str, Any]:
    """The evaluation JSON with the checkpoint path given relative to DIR (scratch paths differ per engine)."""
    if "checkpoint" in result:
        result = {**result, "checkpoint": checkpoint}
    return result


def _bundle(run: Path, prefix: str) -> Artifacts:
    """The files an evaluation of the run needs (no replay buffer or optimiser state), keyed DIR-relative."""
    from guapo_robosuite.learning.checkpoint import LATEST, META, POLICY, STATE, resolve_checkpoint

    ckpt = resolve_checkpoint(run)
    files = [run / LATEST, run / "vae.pt", run / "progress.csv", *(ckpt / n for n in (META, POLICY, STATE))]
    return {f"{prefix}/{f.relative_to(run).as_posix()}": f.read_bytes() for f in files}


def _read_progress(path: Path) -> list[dict[str, Any]]:
    from guapo_robosuite.experiments.reporting import read_progress

    return read_progress(path)


def learned_train_config(spec: JobSpec, vae_path: str) -> TrainConfig:
    """The :class:`TrainConfig` of a learned job: the preset's schedule, a variant's changes (if the job's row is
    one), every other field the code's default.

    A finished job's record keeps it (``result["train_config"]``, with ``vae_path="vae.pt"``), and a rerun
    refuses a folder whose finished jobs were trained with another one (:func:`_check_train_config`).
    """
    from guapo_robosuite.learning.training import TrainConfig

    p = spec.preset
    assert spec.method is not None and spec.train_seed is not None
    changes = {"box_placement": "fixed", **(VARIANTS[spec.method].train_changes if spec.method in VARIANTS else {})}
    return TrainConfig(
        method=base_method(spec.method),  # type: ignore[arg-type]
        vae_path=vae_path, detector=spec.detector,  # type: ignore[arg-type]
        iterations=p.iterations, episodes_per_iteration=p.episodes_per_iteration, horizon=p.horizon,
        seed=spec.train_seed, learning_starts=p.learning_starts, batch_size=p.batch_size,
        buffer_size=p.buffer_size, net_arch=p.net_arch, **changes,
    )


def _job_learned(spec: JobSpec, work: Path) -> tuple[dict[str, Any], Artifacts]:
    from guapo_robosuite.experiments.evaluation import evaluate
    from guapo_robosuite.learning.training import train

    p = spec.preset
    assert spec.method is not None and spec.eval_seed is not None
    run = work / "run"
    config = learned_train_config(spec, str(work / "vae.pt"))
    summary = train(config, run, resume=True, progress=False)
    rel = _run_dir(spec.method, spec.seed_index)
    method = base_method(spec.method)
    # a run trained on a moving box has no training pose: its Table I cell is measured on new poses (perception in
    # every trial), the harder setting, and the record says so (``evaluation.setting``)
    table_setting = "fixed" if config.box_placement == "fixed" else "moved"
    fixed = evaluate(method, trials=p.eval_trials, seed=spec.eval_seed, env_kwargs=_eval_env_kwargs(p),
                     progress=False, detector=spec.detector, checkpoint=str(run), setting=table_setting)
    moved = evaluate(method, trials=p.generalisation_trials, seed=spec.eval_seed, env_kwargs=_eval_env_kwargs(p),
                     progress=False, detector=spec.detector, checkpoint=str(run), setting="moved")
    wall = ("wall_time_s", "total_wall_time_s")
    train_summary = {k: v for k, v in summary.items() if k not in ("out_dir", "checkpoint", "steps_per_s", "final")}
    train_summary["final"] = {k: v for k, v in (summary.get("final") or {}).items() if k not in wall}
    result = {
        "train": train_summary,
        "train_config": config.replace(vae_path=RECORDED_VAE_PATH).to_dict(),
        "progress": [{k: v for k, v in r.items() if k not in wall}
                     for r in _read_progress(run / "progress.csv")],
        "evaluation": _sanitize_eval(fixed, rel),
        "moved": _sanitize_eval(moved, rel),
    }
    return result, _bundle(run, rel)


def _job_scripted(spec: JobSpec, work: Path) -> tuple[dict[str, Any], Artifacts]:
    from guapo_robosuite.experiments.evaluation import evaluate

    assert spec.method is not None and spec.eval_seed is not None
    p = spec.preset
    result = evaluate(spec.method, trials=p.eval_trials, seed=spec.eval_seed, env_kwargs=_eval_env_kwargs(p),
                      progress=False, detector=spec.detector)
    return {"evaluation": result}, {}


def _job_generalisation(spec: JobSpec, work: Path) -> tuple[dict[str, Any], Artifacts]:
    from guapo_robosuite.experiments.evaluation import evaluate

    assert spec.method is not None and spec.eval_seed is not None
    p = spec.preset
    rel = _run_dir(spec.method, spec.seed_index)
    env_kwargs = _eval_env_kwargs(p, box_x_range_m=p.generalisation_box_x_range_m,
                                  box_y_range_m=p.generalisation_box_y_range_m)
    result = evaluate(base_method(spec.method), trials=p.generalisation_trials, seed=spec.eval_seed,
                      env_kwargs=env_kwargs, progress=False, detector=spec.detector, checkpoint=str(work / rel), setting="moved")
    return {"evaluation": _sanitize_eval(result, rel), "env_kwargs": {k: list(v) if isinstance(v, tuple) else v
                                                                     for k, v in env_kwargs.items()}}, {}


def _job_video(spec: JobSpec, work: Path) -> tuple[dict[str, Any], Artifacts]:
    from guapo_robosuite.experiments.videos import record_videos

    assert spec.method is not None and spec.eval_seed is not None
    p = spec.preset
    rel = _run_dir(spec.method, spec.seed_index)
    videos = record_videos(spec.method, str(work / rel), spec.eval_seed, p.video_episodes, p.horizon,
                           stride=p.video_stride, detector=spec.detector, setting="fixed")
    arts: Artifacts = {}
    summaries = []
    for v in videos:
        path = f"{VIDEOS_DIR}/{spec.method}-seed{spec.seed_index}-trial{v['trial']}.gif"
        arts[path] = v.pop("gif")
        summaries.append({**v, "path": path})
    return {"videos": summaries}, arts


_RUNNERS: dict[str, Callable[[JobSpec, Path], tuple[dict[str, Any], Artifacts]]] = {
    "vae": _job_vae,
    "learned": _job_learned,
    "scripted": _job_scripted,
    "generalisation": _job_generalisation,
    "video": _job_video,
}


@contextlib.contextmanager
def _workdir(spec: JobSpec) -> Iterator[Path]:
    if spec.scratch_dir is None:
        with tempfile.TemporaryDirectory(prefix=f"guapo-{spec.job_id}-") as tmp:
            yield Path(tmp)
        return
    path = Path(spec.scratch_dir)
    path.mkdir(parents=True, exist_ok=True)
    yield path
    shutil.rmtree(path, ignore_errors=True)  # only reached on success: a failed job's scratch stays to resume


def _now() -> str:
    return datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds")


def run_job(spec: JobSpec) -> dict[str, Any]:
    """Run one job; never raises (an exception becomes ``status: "failed"`` with its traceback).

    Returns ``{"job_id", "spec", "status", "result", "artifacts": {DIR-relative path: bytes}, "wall_time_s",
    "host", "pid", "started_at", "finished_at"[, "error", "traceback"]}``.
    """
    t0 = time.perf_counter()
    record: dict[str, Any] = {"job_id": spec.job_id, "spec": spec.key(), "host": socket.gethostname(),
                              "pid": os.getpid(), "git_commit": _git_commit(), "started_at": _now()}
    try:
        import torch

        import guapo_robosuite  # noqa: F401  (registers PegInHole; sets MUJOCO_GL before any rendering)

        torch.set_num_threads(1)
        with contextlib.suppress(ImportError):
            from robosuite.utils.log_utils import ROBOSUITE_DEFAULT_LOGGER

            ROBOSUITE_DEFAULT_LOGGER.setLevel(logging.WARNING)  # no "Loading controller configuration" per env
        if spec.kind not in _RUNNERS:
            raise ConfigError(f"unknown job kind {spec.kind!r}; choose one of {list(_RUNNERS)}")
        with _workdir(spec) as work:
            for rel, data in spec.inputs.items():
                remove_stale_temp_files((work / rel).parent, glob.escape((work / rel).name))  # of a killed run
                atomic_write_bytes(work / rel, data)
            result, artifacts = _RUNNERS[spec.kind](spec, work)
        record.update(status="ok", result=result, artifacts=artifacts)
    except Exception as exc:  # noqa: BLE001 - the study goes on; the record carries the traceback
        record.update(status="failed", result=None, artifacts={}, error=f"{type(exc).__name__}: {exc}",
                      traceback=traceback.format_exc())
    record["wall_time_s"] = round(time.perf_counter() - t0, 3)
    record["finished_at"] = _now()
    return record


# ------------------------------------------------------------------------------------------------
# the driver
# ------------------------------------------------------------------------------------------------
def _load_record(out: Path, spec: JobSpec) -> dict[str, Any] | None:
    """The job's finished record if it is valid (status ok, same spec, artifacts present), else None."""
    path = out / JOBS_DIR / f"{spec.job_id}.json"
    try:
        record: dict[str, Any] = json.loads(path.read_text())
    except (OSError, ValueError):
        return None
    if not isinstance(record, dict) or record.get("status") != "ok" or record.get("spec") != spec.key():
        return None
    if not all((out / rel).is_file() for rel in record.get("artifacts", [])):
        return None
    return record


def _check_train_config(spec: JobSpec, record: Mapping[str, Any]) -> None:
    """Refuse a finished learned job trained with another :class:`TrainConfig` than this code would use.

    The job spec holds the preset, not the code's defaults, so a changed default (say ``rl_action_scale``)
    would otherwise mix old and new trainings in one table without a word.
    """
    saved = (record.get("result") or {}).get("train_config")
    if spec.kind != "learned" or not isinstance(saved, dict):
        return
    mine = json.loads(json.dumps(learned_train_config(spec, RECORDED_VAE_PATH).to_dict()))
    differing = sorted(k for k in set(mine) | set(saved) if mine.get(k) != saved.get(k))
    if differing:
        shown = ", ".join(f"{k}={saved.get(k)!r} (this code: {mine.get(k)!r})" for k in differing)
        raise ConfigError(
            f"finished job {spec.job_id!r} was trained with another TrainConfig: {shown}; "
            "use another --out, or delete its jobs/ record to retrain it"
        )


def _finished_records(out: Path, specs: Sequence[JobSpec]) -> dict[str, dict[str, Any]]:
    """Job id → finished record, for the jobs of ``specs`` that :func:`_load_record` accepts.

    Raises :class:`ConfigError` if a finished learned job was trained with another config (:func:`_check_train_config`).
    """
    records = {}
    for s in specs:
        if (rec := _load_record(out, s)) is not None:
            _check_train_config(s, rec)
            records[s.job_id] = rec
    return records


def _inputs_for(out: Path, spec: JobSpec) -> dict[str, bytes]:
    if spec.kind == "learned":
        return {"vae.pt": (out / RUNS_DIR / "vae" / "vae.pt").read_bytes()}
    if spec.kind in ("generalisation", "video"):
        assert spec.method is not None
        root = out / _run_dir(spec.method, spec.seed_index)
        return {f.relative_to(out).as_posix(): f.read_bytes() for f in sorted(root.rglob("*")) if f.is_file()}
    return {}


def _store(out: Path, record: dict[str, Any], engine_name: str) -> dict[str, Any]:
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
    atomic_write_json(out / JOBS_DIR / f"{record['job_id']}.json", stored)
    return stored


def _git_commit() -> str | None:
    try:
        res = subprocess.run(["git", "rev-parse", "HEAD"], cwd=Path(__file__).resolve().parent, capture_output=True,
                             text=True, timeout=10, check=False)
    except (OSError, subprocess.SubprocessError):
        return None
    return res.stdout.strip() or None if res.returncode == 0 else None


def _versions() -> dict[str, str | None]:
    import importlib.metadata as md

    out: dict[str, str | None] = {"python": platform.python_version()}
    for dist in ("guapo_robosuite", "robosuite", "mujoco", "torch", "stable_baselines3", "gymnasium", "numpy",
                 "scipy", "matplotlib", "imageio", "ray"):
        try:
            out[dist] = md.version(dist)
        except md.PackageNotFoundError:
            out[dist] = None
    return out


def _machine() -> dict[str, Any]:
    return {"hostname": socket.gethostname(), "platform": platform.platform(), "machine": platform.machine(),
            "processor": platform.processor(), "cpu_count": os.cpu_count(), "python": sys.version.split()[0]}


def _check_study_file(out: Path, preset: StudyPreset, detector: str) -> None:
    path = out / STUDY_FILE
    mine = {"preset": preset.to_dict(), "detector": detector}
    if path.is_file():
        try:
            saved = json.loads(path.read_text())
        except ValueError:
            saved = None
        if isinstance(saved, dict) and (saved.get("preset") != mine["preset"] or saved.get("detector") != detector):
            raise ConfigError(
                f"{str(out)!r} holds a study with another preset or detector (preset "
                f"{(saved.get('preset') or {}).get('name')!r}, detector {saved.get('detector')!r}); use another --out"
            )
    atomic_write_json(path, mine)


def _remove_stale_temp_files(out: Path) -> list[Path]:
    """Delete the ``.<name>.<random>.tmp`` files that a killed driver's atomic writes left anywhere in ``out``
    (reports, job records, artifacts), but not in ``scratch/``: each job cleans its own work folder on resume."""
    removed: list[Path] = []
    for folder, subdirs, _ in os.walk(out):
        if Path(folder) == out and SCRATCH_DIR in subdirs:
            subdirs.remove(SCRATCH_DIR)
        removed += remove_stale_temp_files(folder)
    return removed


def _build_reports(out: Path, preset: StudyPreset, seeds: int, detector: str,
                   records: Mapping[str, dict[str, Any]], variants: Sequence[str] = ()) -> dict[str, Any]:
    from guapo_robosuite.experiments import reporting

    def result_of(job_id: str, key: str = "evaluation") -> dict[str, Any] | None:
        rec = records.get(job_id)
        if rec is None or rec.get("status") != "ok":
            return None
        res: dict[str, Any] | None = rec["result"].get(key)
        return res

    ks = list(range(seeds))
    per_method = {m: [result_of(f"{m}-seed{k}") for k in ks] for m in (*ALL_METHODS, *variants)}
    info = {"preset": preset.name, "seeds": ks, "evaluation_seeds": [EVAL_SEED_BASE + k for k in ks],
            "detector": detector, "variants": {v: {"method": VARIANTS[v].method,
                                                   "train_changes": dict(VARIANTS[v].train_changes)}
                                               for v in variants}, "eval_trials": preset.eval_trials, "horizon": preset.horizon}
    rows = reporting.table_rows(per_method)
    reporting.write_table(out, rows, info)
    progress = {m: [r["result"]["progress"] if (r := records.get(learned_job_id(m, k))) and r["status"] == "ok" else None
                    for k in ks] for m in learned_rows(variants)}  # per seed, None: not finished
    reporting.write_diagnostics(out, per_method, progress, info)
    curves = {m: [rows for rows in runs if rows is not None] for m, runs in progress.items()}
    reporting.write_curves(out, curves, f"Training curves (Fig. 4), preset {preset.name}: mean over {seeds} seed(s)"
                           + (", band: 95% CI" if seeds > 1 else ""), horizon=preset.horizon)
    gen = {m: {"fixed": per_method[m], "moved": [result_of(learned_job_id(m, k), "moved") for k in ks],
               "outside": [result_of(f"generalisation-{m}-seed{k}") for k in ks]} for m in learned_rows(variants)}
    reporting.write_generalisation(out, gen, {
        **info, "generalisation_trials": preset.generalisation_trials,
        "generalisation_seeds": [GENERALISATION_SEED_BASE + k for k in ks],
        "train_box_x_range_m": list(TRAIN_BOX_X_RANGE_M), "train_box_y_range_m": list(TRAIN_BOX_Y_RANGE_M),
        "outside_box_x_range_m": list(preset.generalisation_box_x_range_m),
        "outside_box_y_range_m": list(preset.generalisation_box_y_range_m),
    })
    return {"rows": rows}


def reproduce(
    preset: str | StudyPreset,
    seeds: int,
    out: str | os.PathLike[str],
    detector: str = "simulated",
    ray_address: str | None = None,
    workers: int = 2,
    progress: bool = True,
    report_only: bool = False,
    variants: Sequence[str] = (),
) -> dict[str, Any]:
    """Run (or resume) the study into ``out``; see the module docstring for the jobs and files.

    Args:
        preset: ``"paper"``, ``"quick"``, ``"tiny"`` or a :class:`StudyPreset`.
        seeds: K, the number of seeds (indices 0..K-1); each cell of the tables is over these K.
        out: the output folder; rerunning with it skips the finished jobs (a different preset or detector
            raises :class:`ConfigError`).
        detector: perception of the methods that perceive, ``"simulated"`` or ``"learned"``.
        ray_address: run the jobs on the Ray cluster at this address (``"auto"``, ``"host:port"``); None: a
            local ``spawn`` process pool of ``workers`` processes.
        workers: local pool size (ignored with Ray, whose capacity is the cluster's CPUs).
        progress: show a progress bar across jobs and a line per finished job.
        report_only: run nothing: rebuild the tables, curves and generalisation report from the jobs finished so
            far (safe while another ``reproduce`` works on the folder; it writes neither the manifest nor job
            files). The folder must hold a study of this preset and detector.
        variants: extra learned rows (:data:`~guapo_robosuite.experiments.rows.VARIANTS`), each trained and
            evaluated for every seed. They may be added to a folder whose other jobs are finished: only the new
            rows' jobs run.

    Returns ``{"out", "rows" (Table I rows), "jobs": {job id: status}, "failed", "skipped", "wall_time_s",
    "manifest"}``. Failed jobs do not raise: they are listed (tracebacks in manifest.json).
    """
    from tqdm import tqdm

    from guapo_robosuite.experiments.engines import RayEngine, make_engine
    from guapo_robosuite.perception.perceive import DETECTORS

    p = get_preset(preset)
    variants = check_variants(variants)
    _check_positive_int("reproduce", "seeds", seeds)
    _check_positive_int("reproduce", "workers", workers)
    if detector not in DETECTORS:
        raise ConfigError(f"detector must be one of {list(DETECTORS)}, got {detector!r}")
    root = Path(out)
    if root.exists() and not root.is_dir():
        raise ConfigError(f"out {str(root)!r} exists and is not a folder")
    if report_only and not (root / STUDY_FILE).is_file():
        raise ConfigError(f"out {str(root)!r} holds no study ({STUDY_FILE} is missing): nothing to report")
    root.mkdir(parents=True, exist_ok=True)
    _check_study_file(root, p, detector)
    t0 = time.perf_counter()
    specs = plan_jobs(p, seeds, detector, variants)
    if report_only:
        return _report_only(root, p, seeds, detector, specs, t0, variants)
    _remove_stale_temp_files(root)
    started, commit = _now(), _git_commit()  # this run's: a later checkout must not relabel it
    prior_runs = _prior_driver_runs(root)
    records = _finished_records(root, specs)
    resumed = set(records)
    todo = [s for s in specs if s.job_id not in records]
    status: dict[str, str] = {s.job_id: "resumed" if s.job_id in resumed else "pending" for s in specs}
    engine = make_engine(run_job, ray_address, workers) if todo else None
    engine_info: dict[str, Any] = {"name": "none (every job was finished)"}
    if engine is not None:
        engine_info = {"name": engine.name, "capacity": engine.capacity}
        if isinstance(engine, RayEngine):
            engine_info["address"] = ray_address
            with contextlib.suppress(Exception):
                engine_info["cluster"] = engine.cluster()
    # this run is on record from its start: a driver killed before its end is listed as unfinished next time
    _manifest(root, p, seeds, detector, engine_info, specs, records, status, resumed, started, commit, 0.0,
              prior_runs, finished=False, variants=variants)
    bar = tqdm(total=len(specs), initial=len(resumed), desc=f"reproduce {p.name}", unit="job", disable=not progress)
    if resumed and progress:
        tqdm.write(f"resume: {len(resumed)} of {len(specs)} jobs already finished in {root}")
    try:
        while todo or (engine is not None and engine.pending()):
            assert engine is not None
            for spec in list(todo):  # the dependents of a failed job cannot run
                bad = [d for d in spec.deps if status.get(d) in ("failed", "skipped")]
                if bad:
                    todo.remove(spec)
                    status[spec.job_id] = "skipped"
                    bar.update(1)
                    if progress:
                        tqdm.write(f"skipped {spec.job_id}: needs {', '.join(bad)}")
            ready = [s for s in todo if all(status.get(d) in ("ok", "resumed") for d in s.deps)]
            while ready and engine.pending() < engine.capacity:
                spec = ready.pop(0)
                todo.remove(spec)
                scratch = str(root / SCRATCH_DIR / spec.job_id) if engine.name == "local" else None
                engine.submit(dataclasses.replace(spec, inputs=_inputs_for(root, spec), scratch_dir=scratch))
                status[spec.job_id] = "running"
            if not engine.pending():
                break  # nothing runs and nothing can start (cannot happen with plan_jobs' dependencies)
            running = [j for j, s in status.items() if s == "running"]
            bar.set_postfix_str(f"running: {', '.join(running)}")
            for spec, record in engine.wait():
                stored = _store(root, record, engine.name)
                records[spec.job_id] = stored
                status[spec.job_id] = str(stored["status"])
                bar.update(1)
                if progress:
                    what = f"{stored['wall_time_s']:.1f} s" if stored["status"] == "ok" else stored.get("error", "")
                    tqdm.write(f"{stored['status']:>6} {spec.job_id} ({what})")
    finally:
        bar.close()
        if engine is not None:
            engine.close()
        for spec in todo:
            status[spec.job_id] = "skipped" if status[spec.job_id] == "pending" else status[spec.job_id]
        with contextlib.suppress(OSError):
            (root / SCRATCH_DIR).rmdir()  # only if empty: a failed job's scratch folder stays for the rerun
        finished = {k: v for k, v in records.items() if v.get("status") == "ok"}
        report = _build_reports(root, p, seeds, detector, finished, variants)
        manifest = _manifest(root, p, seeds, detector, engine_info, specs, records, status, resumed, started,
                             commit, time.perf_counter() - t0, prior_runs, variants=variants)
    failed = [j for j, s in status.items() if s == "failed"]
    skipped = [j for j, s in status.items() if s == "skipped"]
    return {"out": str(root), "rows": report["rows"], "jobs": status, "failed": failed, "skipped": skipped,
            "wall_time_s": manifest["wall_time_s"], "manifest": str(root / MANIFEST_FILE)}


def _report_only(root: Path, p: StudyPreset, seeds: int, detector: str, specs: list[JobSpec],
                 t0: float, variants: Sequence[str] = ()) -> dict[str, Any]:
    """:func:`reproduce` with ``report_only``: the reports from the finished jobs; the others are ``pending``
    (a job that failed is pending too: only finished records are read; manifest.json holds the failure)."""
    records = _finished_records(root, specs)
    status = {s.job_id: "ok" if s.job_id in records else "pending" for s in specs}
    report = _build_reports(root, p, seeds, detector, records, variants)
    return {"out": str(root), "rows": report["rows"], "jobs": status, "failed": [], "skipped": [],
            "pending": [j for j, s in status.items() if s == "pending"],
            "wall_time_s": time.perf_counter() - t0, "manifest": None, "report_only": True}


def _manifest(root: Path, p: StudyPreset, seeds: int, detector: str, engine_info: dict[str, Any],
              specs: list[JobSpec], records: Mapping[str, dict[str, Any]], status: Mapping[str, str],
              resumed: set[str], started: str, commit: str | None, wall: float, prior_runs: list[dict[str, Any]],
              finished: bool = True, variants: Sequence[str] = ()) -> dict[str, Any]:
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
        "variants": list(variants),
        "seeds": {"indices": ks, "training": ks, "evaluation": [EVAL_SEED_BASE + k for k in ks],
                  "generalisation": [GENERALISATION_SEED_BASE + k for k in ks], "vae_collection": VAE_COLLECTION_SEED,
                  "note": "training episode seeds: training_episode_seed(k, episode), a SeedSequence tagged apart "
                          "from the evaluation's episode_seed(EVAL_SEED_BASE + k, trial)"},
        "engine": engine_info,
        "versions": _versions(),
        "git_commit": commit,
        "machine": _machine(),
        "started_at": started,
        "finished_at": _now() if finished else None,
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


def _prior_driver_runs(root: Path) -> list[dict[str, Any]]:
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


def summary_lines(result: Mapping[str, Any]) -> list[str]:
    """A few lines for the CLI: where the files are, failures."""
    if result.get("report_only"):
        done = sum(s == "ok" for s in result["jobs"].values())
        lines = [f"{result['out']}: table.*, curves.png, generalisation.*, diagnostics.* rebuilt from "
                 f"{done} of {len(result['jobs'])} finished jobs"]
        if result["pending"]:
            lines.append(f"not finished yet: {', '.join(result['pending'])} (a failed job is listed here too; "
                         "manifest.json has its error)")
    else:
        lines = [f"{result['out']}: table.*, curves.png, generalisation.*, diagnostics.*, videos/, "
                 f"manifest.json ({result['wall_time_s']:.0f} s)"]
    if result["failed"]:
        lines.append(f"failed jobs: {', '.join(result['failed'])} (tracebacks in {result['manifest']})")
    if result["skipped"]:
        lines.append(f"skipped (a job they need failed): {', '.join(result['skipped'])}")
    return lines


__all__ = ["PRESETS", "JobSpec", "StudyPreset", "get_preset", "plan_jobs", "reproduce", "run_job", "summary_lines"]
