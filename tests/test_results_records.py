"""The study page gives what the committed job records say: each per-seed row of the SAC and Residual tables, for
the paper study and the learned-detector study, is the row that ``docs/results/scripts/baseline_jobs.py rows``
builds from ``jobs/*.json``; and that script enters a job in a study's manifest once."""

from __future__ import annotations

import importlib.util
import json
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
STUDY = REPO / "docs" / "results" / "paper_study_5seeds"
LEARNED = REPO / "docs" / "results" / "learned_study_3seeds"
PAGE = REPO / "docs" / "results" / "paper_study_5seeds.md"
#: Each study's records, and the page heading after which its per-method tables come.
STUDIES = {"paper": (STUDY, "# The 5-seed paper study"),
           "learned": (LEARNED, "### SAC and Residual with the learned detector")}


def _baseline_jobs():
    spec = importlib.util.spec_from_file_location("baseline_jobs", REPO / "docs/results/scripts/baseline_jobs.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@pytest.mark.parametrize("study", sorted(STUDIES))
@pytest.mark.parametrize("method", ["sac", "residual"])
def test_study_rows_match_the_records(study: str, method: str) -> None:
    bj = _baseline_jobs()
    folder, heading = STUDIES[study]
    seeds = len(json.loads((folder / "manifest.json").read_text())["seeds"]["indices"])
    after = PAGE.read_text(encoding="utf-8").split(heading, 1)[1]
    section = after.split(f"\n{method}:\n\n", 1)[1].split("\n\n", 1)[0]
    for seed in range(seeds):
        row = bj.seed_row(folder, method, seed)
        assert row in section.splitlines(), f"{PAGE.name}, {study} study, {method} seed {seed}: expected\n{row}"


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


def test_manifest_enters_a_job_once_and_catches_up_on_stale_pending(tmp_path: Path) -> None:
    """Two runs of the script in one work folder: the second report enters only its own job as a driver run; a job
    the manifest still calls pending although its finished record is committed becomes ok, with its own engine."""
    bj = _baseline_jobs()
    specs = [type("Spec", (), {"job_id": j, "kind": "learned", "method": "sac", "deps": ("vae",)})() for j in "abc"]
    rec = {j: {"wall_time_s": 60.0, "host": "h", "git_commit": "c", "engine": "local",
               "started_at": f"2026-01-01T0{i}:00:00+00:00", "finished_at": f"2026-01-01T0{i}:01:00+00:00"}
           for i, j in enumerate("abc")}
    (tmp_path / "manifest.json").write_text(json.dumps({"jobs": {j: {"status": "pending"} for j in "abc"},
                                                        "driver_runs": []}))
    bj._add_to_manifest(tmp_path, specs, {"a": rec["a"]}, ["a"])
    bj._add_to_manifest(tmp_path, specs, rec, ["b"])  # c: finished by another driver, still pending
    manifest = json.loads((tmp_path / "manifest.json").read_text())
    assert [(r["started_at"], r["jobs_run"]) for r in manifest["driver_runs"]] == [
        (rec["a"]["started_at"], 1), (rec["b"]["started_at"], 1)]
    assert {j: (e["status"], e["engine"]) for j, e in manifest["jobs"].items()} == {
        "a": ("ok", bj.ENGINE), "b": ("ok", bj.ENGINE), "c": ("ok", "local")}
    bj._add_to_manifest(tmp_path, specs, rec, [])  # a report rerun with nothing new
    assert json.loads((tmp_path / "manifest.json").read_text())["driver_runs"] == manifest["driver_runs"]


def test_a_record_is_new_once(tmp_path: Path) -> None:
    """A work folder that holds an earlier run's entered record and a new one: only the new one is copied and
    returned; a rerun of a report that stopped before its manifest finds it new again, and once the manifest has
    entered it, nothing is new; a failed job is never copied."""
    bj = _baseline_jobs()
    out, committed = tmp_path / "out", tmp_path / "committed"
    for folder in (out / "jobs", committed / "jobs"):
        folder.mkdir(parents=True)
    records = {}
    for i, (job, status) in enumerate((("old", "ok"), ("fresh", "ok"), ("broken", "failed"))):
        records[job] = {"status": status, "job_id": job, "started_at": f"2026-01-01T0{i}:00:00+00:00",
                        "finished_at": f"2026-01-01T0{i}:01:00+00:00"}
        (out / "jobs" / f"{job}.json").write_text(json.dumps(records[job]))
    (committed / "jobs" / "old.json").write_bytes((out / "jobs" / "old.json").read_bytes())
    (committed / "manifest.json").write_text(json.dumps(
        {"jobs": {"old": {"status": "ok", "started_at": records["old"]["started_at"]}}, "driver_runs": []}))
    assert bj.copy_new_records(out, committed, ["old", "fresh", "broken", "missing"]) == ["fresh"]
    assert json.loads((committed / "jobs" / "fresh.json").read_text())["job_id"] == "fresh"
    assert not (committed / "jobs" / "broken.json").exists()
    assert bj.copy_new_records(out, committed, ["old", "fresh", "broken"]) == ["fresh"]  # not entered yet
    spec = type("Spec", (), {"job_id": "fresh", "kind": "learned", "method": "sac", "deps": ("vae",)})()
    bj._add_to_manifest(committed, [spec], {"fresh": records["fresh"]}, ["fresh"])
    assert bj.copy_new_records(out, committed, ["old", "fresh", "broken"]) == []


#: docs/tasks.md's aim-tolerance tables: each column's committed record (docs/results/aim_tolerance/).
AIM_TABLES = {
    "| aim error | `loose`": ["loose", "paper", "snug", "tight"],
    "| aim error | the tier": ["tight_misses", "tight_soft1500", "tight_stiff6000", "tight_stiff12000", "tight_mu01"],
}


@pytest.mark.parametrize("header", sorted(AIM_TABLES))
def test_the_aim_tolerance_tables_give_their_records(header: str) -> None:
    """Each ``k/8`` cell of the two tables in docs/tasks.md is the insertions its ``guapo dev aim`` JSON records at
    that error, and each record's settings are what the page's command says (8 directions, 400 steps, seed 100)."""
    lines = (REPO / "docs" / "tasks.md").read_text().splitlines()
    start = next(i for i, line in enumerate(lines) if line.startswith(header))
    records = [json.loads((REPO / "docs/results/aim_tolerance" / f"{name}.json").read_text())
               for name in AIM_TABLES[header]]
    rows = 0
    for line in lines[start + 2:]:
        cells = [c.strip() for c in line.strip().strip("|").split("|")]
        if not line.startswith("|") or not cells[1].endswith("/8"):
            break
        error_mm = 0.0 if cells[0] == "0" else float(cells[0].removesuffix(" mm"))
        for cell, record in zip(cells[1:], records, strict=True):
            row = next(r for r in record["rows"] if r["error_mm"] == error_mm)
            assert cell == f"{row['successes']}/{row['trials']}", (header, error_mm, record["settings"])
        rows += 1
    assert rows >= 5
    for record in records:
        s = record["settings"]
        assert (s["directions"], s["horizon"], s["seed"]) == (8, 400, 100)
