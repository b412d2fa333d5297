"""The study's driver: :func:`reproduce` runs (or resumes) the jobs of :func:`~.plan.plan_jobs` on an engine and
writes their records, the reports and the manifest.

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
    study.json                           the preset, detector and task of this folder (a rerun must match)
    jobs/<job id>.json                   each finished job's record (result, wall time, host); resume skips them
    runs/vae/vae.pt, runs/<learned>-seed<k>/run/   the β-VAE and each trained policy (evaluation files only)
    scratch/<job id>/                    local engine only: a running job's work folder, removed when it succeeds

**Resume.** Rerunning with the same ``DIR`` skips every job whose record says ``ok``, unless its artifacts are
gone and a job still to run needs them (:func:`~.records.resumable_records`: a folder restored from its committed
``jobs/`` and ``runs/vae/`` reruns only what it lacks); failed jobs run again, and with the local engine an
interrupted training or collection continues from its scratch folder; the ``.<name>.<random>.tmp`` files of writes
a killed driver interrupted are deleted first (outside ``scratch/``). A failed job is recorded with its traceback;
the jobs that need it are skipped; all other jobs run and the reports are written from what finished.
"""

from __future__ import annotations

import contextlib
import dataclasses
import os
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

from guapo_robosuite.environments.tasks import task_tier
from guapo_robosuite.errors import ConfigError
from guapo_robosuite.experiments.rows import check_variants
from guapo_robosuite.experiments.study.jobs import now, run_job
from guapo_robosuite.experiments.study.manifest import prior_driver_runs, write_manifest
from guapo_robosuite.experiments.study.plan import (
    MANIFEST_FILE,
    SCRATCH_DIR,
    STUDY_FILE,
    JobSpec,
    check_methods,
    plan_jobs,
)
from guapo_robosuite.experiments.study.preset import StudyPreset, get_preset
from guapo_robosuite.experiments.study.records import (
    check_study_file,
    finished_records,
    inputs_for,
    remove_stale_driver_temp_files,
    resumable_records,
    store_record,
    study_task,
)
from guapo_robosuite.experiments.study.report import build_reports
from guapo_robosuite.experiments.study.schedule import Estimator, eta_s, format_eta, longest_first
from guapo_robosuite.experiments.study.stop import POLL_S, StopRequest
from guapo_robosuite.geometry.validation import check_int
from guapo_robosuite.io.lock import OutputLock
from guapo_robosuite.io.provenance import git_commit

if TYPE_CHECKING:
    from tqdm import tqdm

    from guapo_robosuite.experiments.engines import LocalEngine, RayEngine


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
    task: str | None = None,
    methods: Sequence[str] | None = None,
) -> dict[str, Any]:
    """Run (or resume) the study into ``out``; see the module docstring for the files and
    :mod:`guapo_robosuite.experiments.study` for the jobs.

    Args:
        preset: ``"paper"``, ``"quick"``, ``"tiny"`` or a :class:`StudyPreset`.
        seeds: K, the number of seeds (indices 0..K-1); each cell of the tables is over these K.
        out: the output folder; rerunning with it skips the finished jobs (a different preset or detector
            raises :class:`ConfigError`).
        detector: perception of the methods that perceive, ``"simulated"`` or ``"learned"``.
        ray_address: run the jobs on the Ray cluster at this address (``"auto"``, ``"host:port"``); None: a
            local process pool of ``workers`` processes (engines.LocalEngine: forked by a fork server where the
            platform has one, else spawned).
        workers: local pool size (ignored with Ray, whose capacity is the cluster's CPUs).
        progress: show a progress bar across jobs and a line per finished job.
        report_only: run nothing: rebuild the tables, curves and generalisation report from the jobs finished so
            far (safe while another ``reproduce`` works on the folder; it writes neither the manifest nor job
            files). It reads the job records only, so a folder without its ``runs/`` (a committed study's
            ``jobs/``) is re-reported too. The folder must hold a study of this preset and detector.
        variants: extra learned rows (:data:`~guapo_robosuite.experiments.rows.VARIANTS`), each trained and
            evaluated for every seed. They may be added to a folder whose other jobs are finished: only the new
            rows' jobs run.
        task: the env's task tier (:mod:`~guapo_robosuite.environments.tasks`) of every job, recorded in
            ``study.json`` and the manifest; a folder of another task is refused, naming both. None: the folder's
            own task (:func:`~.records.study_task`), the preset's (``preset.train.task``: ``loose`` for ``quick`` and
            ``tiny``, the default tier for ``paper``) for a new folder.
        methods: the rows of Table I to run and report (:func:`~.plan.check_methods`; None: all seven). Like
            ``variants``, rows may be added to a folder later: only their jobs run.

    Returns ``{"out", "rows" (Table I rows), "jobs": {job id: status}, "failed", "skipped", "wall_time_s",
    "manifest"}``. Failed jobs do not raise: they are listed (tracebacks in manifest.json).
    """
    p = get_preset(preset)
    variants = check_variants(variants)
    methods = check_methods(methods)
    root = _study_folder(out, seeds, workers, detector, report_only)
    # one driver per folder, held for the run (report_only only reads, and may run beside a driver)
    with contextlib.nullcontext() if report_only else OutputLock(root, "study folder"):
        task = study_task(root, p.train.task) if task is None else task_tier(task).name  # a known tier, or ConfigError
        check_study_file(root, p, detector, task)
        t0 = time.perf_counter()
        specs = plan_jobs(p, seeds, detector, variants, task, methods)
        if report_only:
            return _report_only(root, p, seeds, detector, specs, t0, variants, methods)
        remove_stale_driver_temp_files(root)
        records, without_files = resumable_records(root, specs)
        run = _DriverRun(root, p, seeds, detector, tuple(variants), methods, specs, started=now(),
                         commit=git_commit(),  # this run's: a later checkout must not relabel it
                         prior_runs=prior_driver_runs(root), records=records, without_files=without_files)
        return run.execute(ray_address, workers, progress, t0)


def _study_folder(out: str | os.PathLike[str], seeds: int, workers: int, detector: str, report_only: bool) -> Path:
    """The checked output folder (created unless ``report_only``, which needs a study there already)."""
    from guapo_robosuite.environments.perception import DETECTORS

    check_int("reproduce.seeds", seeds, 1, numpy_ok=False)
    check_int("reproduce.workers", workers, 1, numpy_ok=False)
    if detector not in DETECTORS:
        raise ConfigError(f"detector must be one of {list(DETECTORS)}, got {detector!r}")
    root = Path(out)
    if root.exists() and not root.is_dir():
        raise ConfigError(f"out {str(root)!r} exists and is not a folder")
    if report_only and not (root / STUDY_FILE).is_file():
        raise ConfigError(f"out {str(root)!r} holds no study ({STUDY_FILE} is missing): nothing to report")
    root.mkdir(parents=True, exist_ok=True)
    return root


@dataclass
class _DriverRun:
    """One ``reproduce`` run on a folder: the jobs' statuses as they change, and their records.

    A job's status is ``resumed`` (finished by an earlier run), ``pending``, ``running``, ``ok``, ``failed`` or
    ``skipped`` (a job it needs failed or was skipped).
    """

    root: Path
    preset: StudyPreset
    seeds: int
    detector: str
    variants: tuple[str, ...]
    methods: tuple[str, ...]
    specs: list[JobSpec]
    started: str
    commit: str | None
    prior_runs: list[dict[str, Any]]
    records: dict[str, dict[str, Any]]
    without_files: dict[str, list[str]] = field(default_factory=dict)
    """Finished jobs that run again: job id → its files that are gone, which a job still to run needs
    (:func:`~.records.resumable_records`)."""
    status: dict[str, str] = field(default_factory=dict)
    engine_info: dict[str, Any] = field(default_factory=lambda: {"name": "none (every job was finished)"})

    def __post_init__(self) -> None:
        self.resumed = set(self.records)
        self.todo = [s for s in self.specs if s.job_id not in self.records]
        self.status = {s.job_id: "resumed" if s.job_id in self.resumed else "pending" for s in self.specs}

    def execute(self, ray_address: str | None, workers: int, progress: bool, t0: float) -> dict[str, Any]:
        """Run the jobs still to do, then write the reports and the manifest; the result of :func:`reproduce`."""
        from tqdm import tqdm

        from guapo_robosuite.experiments.engines import make_engine
        from guapo_robosuite.experiments.study.jobs import WORKER_PRELOAD

        engine = make_engine(run_job, ray_address, workers, preload=WORKER_PRELOAD) if self.todo else None
        if engine is not None:
            self.engine_info = _engine_info(engine, ray_address)
        # this run is on record from its start: a driver killed before its end is listed as unfinished next time
        self.manifest(0.0, finished=False)
        bar = tqdm(total=len(self.specs), initial=len(self.resumed), desc=f"reproduce {self.preset.name}", unit="job",
                   disable=not progress)
        if self.resumed and progress:
            tqdm.write(f"resume: {len(self.resumed)} of {len(self.specs)} jobs already finished in {self.root}")
        if progress:
            for job_id, files in self.without_files.items():
                shown = ", ".join(files[:2]) + (f" and {len(files) - 2} more" if len(files) > 2 else "")
                tqdm.write(f"rerun {job_id}: finished, but its files are gone ({shown}) and a job still to run needs them")
        aborted = True  # an exception (Ctrl-C included) stops the running jobs; their next run resumes them
        try:
            if engine is not None:
                self.run_all(engine, bar, progress)
            aborted = False
        finally:
            bar.close()
            if engine is not None:
                engine.close(abort=aborted)
            for spec in self.todo:
                self.status[spec.job_id] = "skipped" if self.status[spec.job_id] == "pending" else self.status[spec.job_id]
            with contextlib.suppress(OSError):
                (self.root / SCRATCH_DIR).rmdir()  # only if empty: a failed job's scratch folder stays for the rerun
            finished = {k: v for k, v in self.records.items() if v.get("status") == "ok"}
            report = build_reports(self.root, self.preset, self.seeds, self.detector, finished, self.variants,
                                   self.specs[0].task if self.specs else None, self.methods)
            manifest = self.manifest(time.perf_counter() - t0)
        return {"out": str(self.root), "rows": report["rows"], "jobs": self.status, "failed": self.having("failed"),
                "skipped": self.having("skipped"), "wall_time_s": manifest["wall_time_s"],
                "manifest": str(self.root / MANIFEST_FILE)}

    def run_all(self, engine: LocalEngine | RayEngine, bar: tqdm[Any], progress: bool) -> None:
        """Submit every job whose needs are met, the longest first (:mod:`~.schedule`), as the engine has room,
        until none is left or can start; with ``progress``, the ETA from the estimates at each change. Ctrl-C is
        answered between two waits on the engine (:mod:`~.stop`)."""
        estimator = Estimator(self.records.values())  # this folder's earlier records, else the paper study's rates
        started: dict[str, tuple[JobSpec, float]] = {}
        with StopRequest() as stop:
            while self.todo or engine.pending():
                stop.check()
                self.next_jobs(engine, bar, progress, estimator, started)
                if not engine.pending():
                    break  # nothing runs and nothing can start (cannot happen with plan_jobs' dependencies)
                finished: list[tuple[Any, dict[str, Any]]] = []
                while not finished:
                    stop.check()
                    finished = engine.wait(timeout_s=POLL_S)
                for spec, record in finished:
                    self.finish(spec, record, engine.name, bar, progress)

    def next_jobs(self, engine: LocalEngine | RayEngine, bar: tqdm[Any], progress: bool, estimator: Estimator,
                  started: dict[str, tuple[JobSpec, float]]) -> None:
        """Start the jobs whose needs are met, the longest first, as the engine has room; with ``progress``, the
        ETA."""
        from tqdm import tqdm

        self.skip_blocked(bar, progress)
        ready = [s for s in self.todo if all(self.status.get(d) in ("ok", "resumed") for d in s.deps)]
        ready = longest_first(ready, estimator)
        while ready and engine.pending() < engine.capacity:
            spec = ready.pop(0)
            self.todo.remove(spec)
            scratch = str(self.root / SCRATCH_DIR / spec.job_id) if engine.name == "local" else None
            engine.submit(dataclasses.replace(spec, inputs=inputs_for(self.root, spec), scratch_dir=scratch))
            self.status[spec.job_id] = "running"
            started[spec.job_id] = (spec, time.perf_counter())
        if progress and engine.pending():
            now_s = time.perf_counter()
            running = {j: (sp, now_s - t) for j, (sp, t) in started.items() if self.status[j] == "running"}
            eta = eta_s(self.todo, running, self.having("ok") + self.having("resumed"), engine.capacity, estimator)
            tqdm.write(f"ETA {format_eta(eta)} ({len(self.todo)} jobs to start, {len(running)} running)")
        bar.set_postfix_str(f"running: {', '.join(self.having('running'))}")

    def skip_blocked(self, bar: tqdm[Any], progress: bool) -> None:
        """Mark ``skipped`` the jobs to do that need a failed or skipped job (they cannot run)."""
        from tqdm import tqdm

        for spec in list(self.todo):
            bad = [d for d in spec.deps if self.status.get(d) in ("failed", "skipped")]
            if bad:
                self.todo.remove(spec)
                self.status[spec.job_id] = "skipped"
                bar.update(1)
                if progress:
                    tqdm.write(f"skipped {spec.job_id}: needs {', '.join(bad)}")

    def finish(self, spec: JobSpec, record: dict[str, Any], engine_name: str, bar: tqdm[Any], progress: bool) -> None:
        """Store a job's record (and artifacts) in the folder and take its status."""
        from tqdm import tqdm

        stored = store_record(self.root, record, engine_name)
        self.records[spec.job_id] = stored
        self.status[spec.job_id] = str(stored["status"])
        bar.update(1)
        if progress:
            what = f"{stored['wall_time_s']:.1f} s" if stored["status"] == "ok" else stored.get("error", "")
            tqdm.write(f"{stored['status']:>6} {spec.job_id} ({what})")

    def having(self, status: str) -> list[str]:
        """The ids of the jobs with ``status``, in plan order."""
        return [j for j, s in self.status.items() if s == status]

    def manifest(self, wall_s: float, finished: bool = True) -> dict[str, Any]:
        return write_manifest(self.root, self.preset, self.seeds, self.detector, self.engine_info, self.specs,
                              self.records, self.status, self.resumed, self.started, self.commit, wall_s,
                              self.prior_runs, finished=finished, variants=self.variants, methods=self.methods)


def _engine_info(engine: LocalEngine | RayEngine, ray_address: str | None) -> dict[str, Any]:
    """The manifest's ``engine``: its name and capacity (with Ray: the address and, if it answers, the cluster)."""
    from guapo_robosuite.experiments.engines import RayEngine

    info: dict[str, Any] = {"name": engine.name, "capacity": engine.capacity}
    if isinstance(engine, RayEngine):
        info["address"] = ray_address
        with contextlib.suppress(Exception):
            info["cluster"] = engine.cluster()
    return info


def _report_only(root: Path, p: StudyPreset, seeds: int, detector: str, specs: list[JobSpec],
                 t0: float, variants: Sequence[str] = (), methods: Sequence[str] | None = None) -> dict[str, Any]:
    """:func:`reproduce` with ``report_only``: the reports from the finished jobs; the others are ``pending``
    (a job that failed is pending too: only finished records are read; manifest.json holds the failure). The
    reports need the job records only, not the trained files under ``runs/``."""
    records = finished_records(root, specs, need_artifacts=False)
    status = {s.job_id: "ok" if s.job_id in records else "pending" for s in specs}
    report = build_reports(root, p, seeds, detector, records, variants, specs[0].task if specs else None, methods)
    return {"out": str(root), "rows": report["rows"], "jobs": status, "failed": [], "skipped": [],
            "pending": [j for j, s in status.items() if s == "pending"],
            "wall_time_s": time.perf_counter() - t0, "manifest": None, "report_only": True}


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


__all__ = ["reproduce", "summary_lines"]
