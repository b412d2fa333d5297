"""The study's schedule (issue 32): estimates from earlier job records, the longest ready job first, and the ETA."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from guapo_robosuite.experiments.study.plan import JobSpec, plan_jobs
from guapo_robosuite.experiments.study.preset import PRESETS
from guapo_robosuite.experiments.study.schedule import (
    DEFAULT_RATES_S,
    Estimator,
    eta_s,
    format_eta,
    job_units,
    longest_first,
)

PAPER = PRESETS["paper"]


def _record(spec: JobSpec, wall: float, status: str = "ok") -> dict:
    return {"spec": json.loads(json.dumps(spec.key())), "status": status, "wall_time_s": wall}


class Fixed(Estimator):
    """Seconds per job id, for exact schedules."""

    def __init__(self, seconds: dict[str, float]) -> None:
        super().__init__()
        self.fixed = seconds

    def seconds(self, spec: JobSpec) -> float:
        return self.fixed[spec.job_id]


def _job(job_id: str, *deps: str) -> JobSpec:
    return JobSpec(job_id, "scripted", PRESETS["tiny"], "simulated", "mb-perfect", deps=deps)


def test_estimates_come_from_earlier_records_scaled_by_budget_else_from_the_paper_study() -> None:
    tiny = {s.job_id: s for s in plan_jobs(PRESETS["tiny"], 1, "simulated")}
    paper = {s.job_id: s for s in plan_jobs(PAPER, 1, "simulated")}
    assert job_units("learned", PAPER.to_dict()) == 120_000 and job_units("vae", PAPER.to_dict()) == 12 * 160_000
    fresh = Estimator()
    assert fresh.seconds(paper["sac-seed0"]) == pytest.approx(DEFAULT_RATES_S["learned", "sac"] * 120_000)
    assert fresh.seconds(paper["sac-seed0"]) / 60 == pytest.approx(72.6, rel=0.01)  # the paper study's mean
    # a tiny SAC job took 24 s for its 24 steps: 1 s per step, so a paper one would take 120,000 s
    learned = Estimator([_record(tiny["sac-seed0"], 24.0), _record(tiny["residual-seed0"], 999.0, status="failed")])
    assert learned.seconds(paper["sac-seed0"]) == pytest.approx(120_000.0)
    assert learned.seconds(paper["residual-seed0"]) == fresh.seconds(paper["residual-seed0"])  # failed: ignored
    assert Estimator([{"spec": {}, "status": "ok", "wall_time_s": 3}]).rates == {}  # unreadable records are skipped


def test_the_longest_ready_job_starts_first_and_ties_keep_the_plans_order() -> None:
    paper = plan_jobs(PAPER, 2, "simulated")
    ready = [s for s in paper if s.deps == ("vae",)]  # every training, once the β-VAE is done
    order = [s.job_id for s in longest_first(ready, Estimator())]
    assert order[:4] == ["sac-seed0", "sac-seed1", "residual-seed0", "residual-seed1"]
    assert order[-2:] == ["guapo-seed0", "guapo-seed1"]


def test_the_eta_plays_the_schedule_forward_with_no_idle_worker_while_a_job_is_ready() -> None:
    est = Fixed({"a": 10.0, "b": 6.0, "c": 4.0, "d": 3.0, "e": 5.0})
    jobs = [_job("c"), _job("b"), _job("a")]
    # longest first on two workers: a on one (0-10), b then c on the other (0-6, 6-10)
    assert eta_s(jobs, {}, [], 2, est) == 10.0
    assert eta_s(jobs, {}, [], 1, est) == 20.0
    # d needs a: it starts at 10 on the worker a frees, though the other is idle from 10
    assert eta_s([*jobs, _job("d", "a")], {}, [], 2, est) == 13.0
    # a running for 4 s ends at 6; e needs a job already finished
    assert eta_s([_job("b"), _job("e", "x")], {"a": (_job("a"), 4.0)}, ["x"], 2, est) == 11.0
    # a job whose need failed (neither finished, running nor to do) is left out, as the driver skips it
    assert eta_s([_job("b"), _job("e", "failed")], {}, [], 2, est) == 6.0
    assert format_eta(3 * 3600 + 5 * 60) == "3 h 05 min" and format_eta(125) == "2 min" and format_eta(7) == "7 s"


def test_on_the_paper_studys_records_the_schedule_ends_near_the_two_worker_bound() -> None:
    """The committed 5-seed paper study (72 jobs) with its own records as estimates, two workers: longest first ends
    within 3 % of the two-worker bound, and no later than the plan's order. Everything but the scripted rows needs the
    β-VAE, so while it trains (2 h) the other worker can do at most the scripted jobs: the bound is the VAE's time
    plus half of what remains after the scripted jobs that fit beside it (and at least the longest chain of needs)."""
    records = [json.loads(p.read_text()) for p in Path("docs/results/paper_study_5seeds/jobs").glob("*.json")]
    if not records:
        pytest.skip("the committed paper study's records are not in this checkout")
    est = Estimator(records)
    specs = plan_jobs(PAPER, 5, "simulated", ("guapo-paper-sac", "guapo-moving-box"))
    total = sum(est.seconds(s) for s in specs)
    assert len(specs) == 72 and total / 60 == pytest.approx(1215, rel=0.05)  # the 1,215 job-minutes
    by_id = {s.job_id: s for s in specs}

    def chain(s: JobSpec) -> float:
        return est.seconds(s) + max((chain(by_id[d]) for d in s.deps), default=0.0)

    vae = est.seconds(by_id["vae"])
    beside = min(vae, sum(est.seconds(s) for s in specs if not s.deps and s.job_id != "vae"))
    bound = max(vae + (total - vae - beside) / 2, max(chain(s) for s in specs))
    longest = eta_s(specs, {}, [], 2, est)
    plan_index = {s.job_id: i for i, s in enumerate(specs)}
    planned = eta_s(specs, {}, [], 2, est, order=lambda ready, e: sorted(ready, key=lambda s: plan_index[s.job_id]))
    assert bound <= longest <= 1.03 * bound and longest <= planned * 1.001, (bound, longest, planned)


def test_the_sessions_tiny_study_kept_both_workers_busy(tiny_study: tuple[Path, dict]) -> None:
    """The real two-worker study of the session (``guapo reproduce --preset tiny``), run by the driver's longest-first
    loop: every job finished, and two ran at once (the records' start and end times, to the second)."""
    from datetime import datetime

    out, result = tiny_study
    assert set(result["jobs"].values()) == {"ok"}
    spans = []
    for path in (out / "jobs").glob("*.json"):
        rec = json.loads(path.read_text())
        spans.append((datetime.fromisoformat(rec["started_at"]), datetime.fromisoformat(rec["finished_at"])))
    most = max(sum(s <= t < f for s, f in spans) for t, _ in spans)
    assert most == 2, most
