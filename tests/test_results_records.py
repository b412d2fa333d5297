"""The paper study's page gives what the committed job records say: each per-seed row of the paper study's SAC and
Residual tables is the row that ``docs/results/scripts/baseline_jobs.py rows`` builds from ``jobs/*.json``."""

from __future__ import annotations

import importlib.util
import json
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
STUDY = REPO / "docs" / "results" / "paper_study_5seeds"
PAGE = REPO / "docs" / "results" / "paper_study_5seeds.md"


def _baseline_jobs():
    spec = importlib.util.spec_from_file_location("baseline_jobs", REPO / "docs/results/scripts/baseline_jobs.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@pytest.mark.parametrize("method", ["sac", "residual"])
def test_paper_study_rows_match_the_records(method: str) -> None:
    bj = _baseline_jobs()
    seeds = len(json.loads((STUDY / "manifest.json").read_text())["seeds"]["indices"])
    section = PAGE.read_text(encoding="utf-8").split(f"\n{method}:\n\n", 1)[1].split("\n\n", 1)[0]
    for seed in range(seeds):
        row = bj.seed_row(STUDY, method, seed)
        assert row in section.splitlines(), f"{PAGE.name}, {method} seed {seed}: expected the row\n{row}"


def test_seed_row_counts_insertions_from_progress(tmp_path: Path) -> None:
    """A made-up record: 2 episodes per iteration, successes 0, 0.5, 1 -> 3 insertions, the first in iteration 2;
    a seed without a record reads "not run yet"."""
    bj = _baseline_jobs()
    (tmp_path / "jobs").mkdir()
    ev = {"success_rate": 0.9, "avg_steps_to_success": 41.25, "entered_S_u": 1.0, "entered_S_u_hat": 1.0}
    rec = {"status": "ok", "spec": {"preset": {"episodes_per_iteration": 2}},
           "result": {"progress": [{"iteration": i + 1, "success": s} for i, s in enumerate([0.0, 0.5, 1.0])],
                      "evaluation": ev}}
    (tmp_path / "jobs" / "sac-seed0.json").write_text(json.dumps(rec))
    assert bj.seed_row(tmp_path, "sac", 0) == "| 0 | 3 | 2 | 90.0 % | 41.2 | 100.0 % | 100.0 % | not run yet |"
    assert bj.seed_row(tmp_path, "sac", 1).startswith("| 1 | not run yet |")
