"""The study's schedule: how long each job should take, which ready job starts next, and when the study should end.

**Estimates.** A job's cost is a rate times its budget, in units of its kind: env steps of training for a learned
job (iterations × episodes × horizon), steps of its trials for an evaluation (trials × horizon: ``generalisation``,
``scripted``, ``video``) and frame-epochs for a trained β-VAE (epochs × frames; a shipped one costs a second). The
rate of a (kind, method) is the median of wall seconds per unit over earlier job records of that kind and method
(any preset: the units carry the budget), else :data:`DEFAULT_RATES_S`, the rates of the committed 5-seed paper
study (``docs/results/paper_study_5seeds/jobs``, two workers on a 2-core AMD EPYC).

**Order.** Of the jobs whose needs are met, the longest starts first (:func:`longest_first`; ties keep the plan's
order); the driver starts one whenever a worker is free, so no worker idles while a job is ready. Starting the long
SAC and Residual trainings first keeps the two workers busy to the end, where the plan's order (GUAPO's rows
first) would leave one worker alone with the last long training.

**ETA.** :func:`eta_s` plays the same rule forward from now on the estimates: the running jobs end at their
estimate less their elapsed time, each freed worker takes the longest job that is ready by then, and the study ends
when the last job does.
"""

from __future__ import annotations

import heapq
import statistics
from collections.abc import Callable, Iterable, Mapping, Sequence
from typing import Any

from guapo_robosuite.errors import ConfigError
from guapo_robosuite.experiments.study.plan import JobSpec
from guapo_robosuite.experiments.study.preset import StudyPreset

#: Wall seconds per unit of budget (module docstring) of each (kind, method), ``None`` standing for any other method
#: of the kind: the means of the paper study's records (SAC 72.6 min, Residual 48.0, GUAPO 8.6, a GUAPO variant
#: about 22 min for 120,000 steps; the β-VAE 122 min for 12 epochs of 160,000 frames).
DEFAULT_RATES_S: dict[tuple[str, str | None], float] = {
    ("learned", "sac"): 0.0363, ("learned", "residual"): 0.0240, ("learned", "guapo"): 0.0043,
    ("learned", None): 0.0113,
    ("generalisation", "guapo"): 0.0192, ("generalisation", None): 0.0130,
    ("scripted", "mb-dope"): 0.0072, ("scripted", "mb-rand-dope"): 0.0084, ("scripted", "mb-perfect"): 0.0008,
    ("scripted", None): 0.0022,
    ("video", None): 0.0200,
    ("vae", None): 0.0038,
}


def job_units(kind: str, preset: Mapping[str, Any]) -> float:
    """The budget of a job of ``kind`` under ``preset`` (a :meth:`StudyPreset.to_dict`, or a record's preset in the
    flat layout of older versions: read through :meth:`StudyPreset.from_dict`), in its kind's units."""
    p = StudyPreset.from_dict(preset)
    horizon = p.train.horizon
    if kind == "learned":
        return float(p.train.iterations * p.train.episodes_per_iteration * horizon)
    if kind == "generalisation":
        return float(p.generalisation_trials * horizon)
    if kind == "scripted":
        return float(p.eval_trials * horizon)
    if kind == "video":
        return float(p.video_episodes * horizon)
    if kind == "vae":
        if p.vae_source == "shipped":
            return 0.0
        frames = p.vae_demo_episodes * p.collection.horizon
        return float(p.vae.epochs * (min(frames, p.vae.max_frames) if p.vae.max_frames else frames))
    return 1.0


class Estimator:
    """Estimated wall seconds of jobs, from earlier job records (module docstring).

    Args:
        records: earlier job records (each with ``spec``, ``status`` and ``wall_time_s``); failed ones are ignored.
    """

    def __init__(self, records: Iterable[Mapping[str, Any]] = ()) -> None:
        rates: dict[tuple[str, str | None], list[float]] = {}
        for rec in records:
            spec, wall = rec.get("spec") or {}, rec.get("wall_time_s")
            if rec.get("status") != "ok" or not isinstance(wall, (int, float)) or "kind" not in spec:
                continue
            try:
                units = job_units(spec["kind"], spec["preset"])
            except (KeyError, TypeError, ConfigError):
                continue
            if units > 0:
                rates.setdefault((spec["kind"], spec.get("method")), []).append(float(wall) / units)
        self.rates = {k: statistics.median(v) for k, v in rates.items()}

    def rate(self, kind: str, method: str | None) -> float:
        """Seconds per unit of a (kind, method): from the records, else :data:`DEFAULT_RATES_S`."""
        for table in (self.rates, DEFAULT_RATES_S):
            for key in ((kind, method), (kind, None)):
                if key in table:
                    return table[key]
        return 1.0

    def seconds(self, spec: JobSpec) -> float:
        """The estimated wall seconds of ``spec`` (at least 1)."""
        return max(1.0, self.rate(spec.kind, spec.method) * job_units(spec.kind, spec.preset.to_dict()))


def longest_first(ready: Sequence[JobSpec], estimator: Estimator) -> list[JobSpec]:
    """``ready`` with the longest estimated job first (a stable sort: ties keep their order)."""
    return sorted(ready, key=lambda s: -estimator.seconds(s))


def eta_s(todo: Sequence[JobSpec], running: Mapping[str, tuple[JobSpec, float]], finished: Iterable[str],
          workers: int, estimator: Estimator,
          order: Callable[[Sequence[JobSpec], Estimator], list[JobSpec]] = longest_first) -> float:
    """Seconds from now until the last job should end (module docstring).

    Args:
        todo: the jobs not started yet (a job whose needs can never be met, being neither finished, running nor in
            ``todo``, is left out, as the driver skips it).
        running: job id → (spec, seconds it has run).
        finished: ids of the jobs done.
        workers: how many jobs run at once.
        order: which ready job a freed worker takes (the first of ``order(ready, estimator)``).
    """
    end: dict[str, float] = dict.fromkeys(finished, 0.0)
    free = [max(0.0, estimator.seconds(spec) - elapsed) for spec, elapsed in running.values()]
    for job_id, (spec, elapsed) in running.items():
        end[job_id] = max(0.0, estimator.seconds(spec) - elapsed)
    free += [0.0] * max(0, workers - len(free))
    heapq.heapify(free)
    known = set(end) | {s.job_id for s in todo}
    pending = [s for s in todo if all(d in known for d in s.deps)]
    last = max(end.values(), default=0.0)
    while pending:
        t = heapq.heappop(free)
        ready = [s for s in pending if all(d in end and end[d] <= t for d in s.deps)]
        if not ready:  # wait for the next needed job to end
            waits = [end[d] for s in pending for d in s.deps if d in end and end[d] > t]
            if not waits:
                break  # (cannot happen: every need is finished, running or pending)
            heapq.heappush(free, min(waits))
            continue
        job = order(ready, estimator)[0]
        pending.remove(job)
        end[job.job_id] = t + estimator.seconds(job)
        last = max(last, end[job.job_id])
        heapq.heappush(free, end[job.job_id])
    return last


def format_eta(seconds: float) -> str:
    """``1 h 05 min`` / ``12 min`` / ``40 s``."""
    if seconds >= 3600:
        return f"{int(seconds // 3600)} h {int(seconds % 3600 // 60):02d} min"
    return f"{int(round(seconds / 60))} min" if seconds >= 60 else f"{int(round(seconds))} s"


__all__ = ["DEFAULT_RATES_S", "Estimator", "eta_s", "format_eta", "job_units", "longest_first"]
