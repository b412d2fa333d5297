"""Calibrating a tier against the paper's scripted rows (experiments/calibration.py, ``guapo dev calibrate``) and the
Clopper–Pearson interval it reports."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from guapo_robosuite.errors import ConfigError
from guapo_robosuite.experiments.calibration import (
    PAPER_BANDS,
    calibrate_candidate,
    read_candidates,
    row_result,
    run_calibration,
)
from guapo_robosuite.experiments.statistics import clopper_pearson
from tests.conftest import Guapo


def test_clopper_pearson_gives_the_exact_binomial_interval() -> None:
    lo, hi = clopper_pearson(30, 30)
    assert hi == 1.0 and lo == pytest.approx(0.8843, abs=1e-4)  # (α/2)^(1/30)
    lo, hi = clopper_pearson(0, 30)
    assert lo == 0.0 and hi == pytest.approx(1 - 0.025 ** (1 / 30), abs=1e-9)
    lo, hi = clopper_pearson(26, 30)  # the paper's MB-Rand-Perfect: the band of PAPER_BANDS
    assert (round(lo, 2), round(hi, 2)) == (0.69, 0.96)
    with pytest.raises(ConfigError, match="successes must be an integer in"):
        clopper_pearson(31, 30)


def test_a_row_matches_the_paper_on_its_rate_band_and_steps() -> None:
    ok = [{"success": True, "steps": 160}] * 29 + [{"success": False, "steps": 1000}]
    assert row_result("mb-perfect", ok)["matches_paper"]
    slow = [{"success": True, "steps": 260}] * 30
    assert not row_result("mb-perfect", slow)["matches_paper"], "steps beyond +30 % of 158.3"
    assert row_result("mb-dope", [{"success": False, "steps": 1000}] * 10)["matches_paper"]
    assert set(PAPER_BANDS) == {"mb-perfect", "mb-dope", "mb-rand-perfect", "mb-rand-dope"}


def test_a_candidate_is_run_on_its_tier_with_its_fields() -> None:
    result = calibrate_candidate("x", "paper", {"horizon": 300}, trials=2, seeds=1, rows=("mb-perfect",))
    assert result["resolved_task"] == "paper", "a horizon does not change the task"
    row = result["rows"]["mb-perfect"]
    assert row["trials"] == 2 and row["successes"] == 2 and row["avg_steps_to_success"] < 300


def test_candidates_are_checked_before_anything_runs() -> None:
    with pytest.raises(ConfigError, match="unknown task 'nope'"):
        read_candidates([{"name": "a", "task": "nope"}])
    with pytest.raises(ConfigError, match="given twice"):
        read_candidates([{"name": "a"}, {"name": "a"}])
    with pytest.raises(ConfigError, match="unknown PegInHole setting"):
        read_candidates([{"name": "a", "fields": {"hole_widht_m": 0.03}}])


def test_a_rerun_keeps_finished_candidates_and_refuses_other_settings(tmp_path: Path) -> None:
    cands = read_candidates([{"name": "a", "task": "loose", "fields": {"horizon": 200}}])
    first = run_calibration(cands, str(tmp_path), trials=1, seeds=1, rows=("mb-perfect",), progress=False)
    again = run_calibration(cands, str(tmp_path), trials=1, seeds=1, rows=("mb-perfect",), progress=False)
    assert again == first
    assert "| a (loose) | horizon=200 |" in (tmp_path / "calibration.md").read_text()
    with pytest.raises(ConfigError, match="was run with"):
        run_calibration(cands, str(tmp_path), trials=2, seeds=1, rows=("mb-perfect",), progress=False)


def test_guapo_dev_calibrate_cli(guapo: Guapo, tmp_path: Path) -> None:
    spec = tmp_path / "c.json"
    spec.write_text(json.dumps([{"name": "tiny", "task": "snug", "fields": {"horizon": 250}}]))
    out = tmp_path / "out"
    args = ["dev", "calibrate", "--candidates", str(spec), "--out", str(out), "--trials", "1", "--rows", "mb-perfect",
            "--no-progress"]
    done = guapo(*args)
    assert done.returncode == 0, done.stderr
    assert "| tiny (snug) | horizon=250 |" in done.stdout
    assert json.loads((out / "calibration.json").read_text())["candidates"][0]["rows"]["mb-perfect"]["trials"] == 1
    spec.write_text("[{]")
    bad = guapo(*args[:-1], "--out", str(tmp_path / "o2"))
    assert bad.returncode == 2 and "cannot read the candidates" in bad.stderr and "Traceback" not in bad.stderr


def test_a_bad_noise_or_a_foreign_output_file_is_refused_by_name(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match="noise_std_m must be a finite number >= 0, got 'x'"):
        read_candidates([{"name": "a", "noise_std_m": "x"}])
    (tmp_path / "calibration.json").write_text("{not json")
    with pytest.raises(ConfigError, match="is not a calibration file this command wrote"):
        run_calibration(read_candidates([{"name": "a"}]), str(tmp_path), trials=1, seeds=1, rows=("mb-perfect",),
                        progress=False)
