"""Running one job of the study inside a worker: :func:`run_job` and a runner per job kind.

Each kind's job is described in the table of :mod:`guapo_robosuite.experiments.study`.

A job never writes into the study folder itself: it works in a scratch folder and returns its result and its
artifacts (file bytes, study-folder-relative), which the driver writes, so the output is the same whichever engine
(or machine) ran the job.
"""

from __future__ import annotations

import contextlib
import datetime
import glob
import logging
import os
import shutil
import socket
import tempfile
import time
import traceback
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import TYPE_CHECKING, Any

from guapo_robosuite.errors import ConfigError
from guapo_robosuite.experiments.rows import VARIANTS, base_method
from guapo_robosuite.experiments.study.plan import RUNS_DIR, VAE_COLLECTION_SEED, VIDEOS_DIR, JobSpec, run_dir
from guapo_robosuite.io.atomic import atomic_write_bytes, remove_stale_temp_files
from guapo_robosuite.io.provenance import git_commit

if TYPE_CHECKING:
    from guapo_robosuite.training import TrainConfig

#: What a local engine's fork server imports for the study's workers (engines.LocalEngine): this module, the trainer,
#: the β-VAE, SB3, ``torch._dynamo``, which torch imports at the first use of an optimiser (1–2 s), and last the
#: warm start (:mod:`~guapo_robosuite.environments.warm_start`: MuJoCo's asset cache and robosuite's numba functions,
#: 1–1.7 s of each worker's first env).
WORKER_PRELOAD = ("guapo_robosuite.experiments.study.jobs", "guapo_robosuite.training", "guapo_robosuite.vae",
                  "stable_baselines3", "torch._dynamo", "guapo_robosuite.environments.warm_start")
RECORDED_VAE_PATH = "vae.pt"
"""``vae_path`` as a learned job's record keeps it (the job's own copy, relative to its work folder)."""
Artifacts = dict[str, bytes]
#: A learned job's record key of its training's :meth:`~guapo_robosuite.controllers.step_clock.StepClock.breakdown`.
STEP_BREAKDOWN_KEY = "step_breakdown"
#: A learned job's record key of its ``perceive`` evaluation (the training pose, perception every trial); None for
#: a run trained on a moving box (no training pose), absent in records made before it.
PERCEIVE_KEY = "perceive"
#: In a ``perceive`` evaluation that is the ``fixed`` one's episodes (a run that carries no localisation over:
#: :func:`~guapo_robosuite.experiments.learned_methods.fixed_carries_localisation`), the setting they were played in.
SAME_EPISODES_KEY = "same_episodes_as"


def _env_changes(spec: JobSpec) -> dict[str, Any]:
    """The env changes (``TrainConfig.env_changes``) of the job's env: its learned row's (a variant may change them),
    else the preset's, which every scripted row and the β-VAE's demos share."""
    if spec.kind in ("learned", "generalisation", "video") and spec.train_seed is not None:
        return dict(learned_train_config(spec, RECORDED_VAE_PATH).env_changes)
    return dict(spec.preset.train.env_changes)


def _eval_env_kwargs(spec: JobSpec, **extra: Any) -> dict[str, Any]:
    return {"horizon": spec.preset.train.horizon, "task": spec.task, **_env_changes(spec), **extra}


def _job_vae(spec: JobSpec, work: Path) -> tuple[dict[str, Any], Artifacts]:
    from guapo_robosuite.demos.collection import collect
    from guapo_robosuite.experiments.study.vae_reuse import choose_shipped, shipped_record
    from guapo_robosuite.vae import recon_png_path, train_vae

    p = spec.preset
    guapo = JobSpec("guapo-seed0", "learned", p, spec.detector, "guapo", 0, 0, 0,  # the task the learned jobs train on
                    task=spec.task)
    shipped = choose_shipped(p, learned_train_config(guapo, RECORDED_VAE_PATH).env_config())
    if shipped is not None:  # vae_source 'shipped', or 'auto' with the same recipe and images (vae_reuse.py)
        result, data = shipped_record(*shipped)
        return {"vae": result}, {f"{RUNS_DIR}/vae/vae.pt": data}
    demos = work / "demos.hdf5"
    collection = collect(p.vae_demo_episodes, demos, seed=VAE_COLLECTION_SEED, resume=demos.exists(),
                         progress=False, env_kwargs={"task": spec.task, **_env_changes(spec)}, config=p.collection)
    config = p.vae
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
    from guapo_robosuite.sac.checkpoint import LATEST, META, POLICY, STATE, resolve_checkpoint

    ckpt = resolve_checkpoint(run)
    files = [run / LATEST, run / "vae.pt", run / "progress.csv", *(ckpt / n for n in (META, POLICY, STATE))]
    return {f"{prefix}/{f.relative_to(run).as_posix()}": f.read_bytes() for f in files}


def _read_progress(path: Path) -> list[dict[str, Any]]:
    from guapo_robosuite.experiments.curves import read_progress

    return read_progress(path)


def learned_train_config(spec: JobSpec, vae_path: str) -> TrainConfig:
    """The :class:`TrainConfig` of a learned job: the preset's (``StudyPreset.train``) with the job's method, seed,
    β-VAE, detector and task and a replay holding the whole budget, then a variant's changes (if the job's row is one).

    A finished job's record keeps it (``result["train_config"]``, with ``vae_path="vae.pt"``), and a rerun
    refuses a folder whose finished jobs were trained with another one (:func:`~.records.check_train_config`).
    """
    p = spec.preset
    assert spec.method is not None and spec.train_seed is not None
    config = p.train.replace(
        method=base_method(spec.method), vae_path=vae_path, detector=spec.detector, seed=spec.train_seed,
        box_placement="fixed", task=spec.task, sac={"buffer_size": p.buffer_size},
    )
    config = config.replace(**VARIANTS[spec.method].train_changes) if spec.method in VARIANTS else config
    return config.with_task_defaults()  # the record holds the numbers the job's task decided (π_RL's range)


def _job_learned(spec: JobSpec, work: Path) -> tuple[dict[str, Any], Artifacts]:
    from guapo_robosuite.experiments.evaluation import evaluate
    from guapo_robosuite.experiments.learned_methods import fixed_carries_localisation
    from guapo_robosuite.training import train

    p = spec.preset
    assert spec.method is not None and spec.eval_seed is not None
    run = work / "run"
    config = learned_train_config(spec, str(work / "vae.pt"))
    summary = train(config, run, resume=True, progress=False)
    rel = run_dir(spec.method, spec.seed_index)
    method = base_method(spec.method)
    # a run trained on a moving box has no training pose: its Table I cell is measured on new poses (perception in
    # every trial), the harder setting, and the record says so (``evaluation.setting``)
    table_setting = "fixed" if config.box_placement == "fixed" else "moved"
    fixed = evaluate(method, trials=p.eval_trials, seed=spec.eval_seed, env_kwargs=_eval_env_kwargs(spec),
                     progress=False, detector=spec.detector, checkpoint=str(run), setting=table_setting)
    # the training pose with perception every trial, no localisation carried over: where π_RL searches Ŝ_u. A run
    # that carries none over (SAC, Residual, a GUAPO run that never inserted) perceives in every "fixed" trial too:
    # the same episodes, so its result is recorded once more under this setting rather than played again.
    perceive = None
    if table_setting == "fixed":
        if fixed_carries_localisation(run, method):
            perceive = evaluate(method, trials=p.eval_trials, seed=spec.eval_seed, env_kwargs=_eval_env_kwargs(spec),
                                progress=False, detector=spec.detector, checkpoint=str(run), setting="perceive")
        else:
            perceive = {**fixed, "setting": "perceive", SAME_EPISODES_KEY: "fixed"}
    moved = evaluate(method, trials=p.generalisation_trials, seed=spec.eval_seed, env_kwargs=_eval_env_kwargs(spec),
                     progress=False, detector=spec.detector, checkpoint=str(run), setting="moved")
    wall = ("wall_time_s", "total_wall_time_s")
    timing = ("out_dir", "checkpoint", "steps_per_s", "final", "step_breakdown")
    train_summary = {k: v for k, v in summary.items() if k not in timing}
    train_summary["final"] = {k: v for k, v in (summary.get("final") or {}).items() if k not in wall}
    result = {
        "train": train_summary,
        "train_config": config.replace(vae_path=RECORDED_VAE_PATH).to_dict(),
        "progress": [{k: v for k, v in r.items() if k not in wall}
                     for r in _read_progress(run / "progress.csv")],
        "evaluation": _sanitize_eval(fixed, rel),
        PERCEIVE_KEY: None if perceive is None else _sanitize_eval(perceive, rel),
        "moved": _sanitize_eval(moved, rel),
        STEP_BREAKDOWN_KEY: summary["step_breakdown"],  # run_job moves it out of the result into the record
    }
    return result, _bundle(run, rel)


def _job_scripted(spec: JobSpec, work: Path) -> tuple[dict[str, Any], Artifacts]:
    from guapo_robosuite.experiments.evaluation import evaluate

    assert spec.method is not None and spec.eval_seed is not None
    p = spec.preset
    # no tip paths: π_RL never acts here, and a 1000-step path is some 14 kB (the trials still record their end)
    result = evaluate(spec.method, trials=p.eval_trials, seed=spec.eval_seed, env_kwargs=_eval_env_kwargs(spec),
                      progress=False, detector=spec.detector, trace_trials=0)
    return {"evaluation": result}, {}


def _job_generalisation(spec: JobSpec, work: Path) -> tuple[dict[str, Any], Artifacts]:
    from guapo_robosuite.experiments.evaluation import evaluate

    assert spec.method is not None and spec.eval_seed is not None
    p = spec.preset
    rel = run_dir(spec.method, spec.seed_index)
    env_kwargs = _eval_env_kwargs(spec, box_x_range_m=p.generalisation_box_x_range_m,
                                  box_y_range_m=p.generalisation_box_y_range_m,
                                  box_yaw_range_rad=p.generalisation_box_yaw_range_rad)
    result = evaluate(base_method(spec.method), trials=p.generalisation_trials, seed=spec.eval_seed,
                      env_kwargs=env_kwargs, progress=False, detector=spec.detector, checkpoint=str(work / rel), setting="moved")
    return {"evaluation": _sanitize_eval(result, rel), "env_kwargs": {k: list(v) if isinstance(v, tuple) else v
                                                                     for k, v in env_kwargs.items()}}, {}


def _job_video(spec: JobSpec, work: Path) -> tuple[dict[str, Any], Artifacts]:
    from guapo_robosuite.experiments.videos import record_videos

    assert spec.method is not None and spec.eval_seed is not None
    p = spec.preset
    rel = run_dir(spec.method, spec.seed_index)
    videos = record_videos(spec.method, str(work / rel), spec.eval_seed, p.video_episodes, p.train.horizon,
                           stride=p.video_stride, detector=spec.detector, setting="fixed",
                           env_kwargs={"task": spec.task, **_env_changes(spec)})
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


def now() -> str:
    """The UTC time now, ISO 8601 to the second (the records' and the manifest's times)."""
    return datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds")


def run_job(spec: JobSpec) -> dict[str, Any]:
    """Run one job; never raises (an exception becomes ``status: "failed"`` with its traceback).

    Returns ``{"job_id", "spec", "status", "result", "artifacts": {DIR-relative path: bytes}, "wall_time_s",
    "host", "pid", "started_at", "finished_at"[, "error", "traceback"]}``, and for a learned job
    ``"step_breakdown"``: where its training's steps went (:mod:`~guapo_robosuite.controllers.step_clock`).
    """
    t0 = time.perf_counter()
    record: dict[str, Any] = {"job_id": spec.job_id, "spec": spec.key(), "host": socket.gethostname(),
                              "pid": os.getpid(), "git_commit": git_commit(), "started_at": now()}
    try:
        import torch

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
        if STEP_BREAKDOWN_KEY in result:  # wall times: the record's, not the result's (the same on every engine)
            record[STEP_BREAKDOWN_KEY] = result.pop(STEP_BREAKDOWN_KEY)
        record.update(status="ok", result=result, artifacts=artifacts)
    except Exception as exc:  # noqa: BLE001 - the study goes on; the record carries the traceback
        record.update(status="failed", result=None, artifacts={}, error=f"{type(exc).__name__}: {exc}",
                      traceback=traceback.format_exc())
    record["wall_time_s"] = round(time.perf_counter() - t0, 3)
    record["finished_at"] = now()
    return record


__all__ = ["PERCEIVE_KEY", "RECORDED_VAE_PATH", "SAME_EPISODES_KEY", "STEP_BREAKDOWN_KEY", "Artifacts",
           "learned_train_config", "now", "run_job"]
