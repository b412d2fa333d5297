"""Smoke runs of every CLI command on a tiny budget, and their usage errors (exit status 2)."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest


def guapo(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", "guapo_robosuite.cli", *args], capture_output=True, text=True, timeout=600)


def test_evaluate_writes_the_documented_json(tmp_path: Path) -> None:
    out = tmp_path / "eval.json"
    proc = guapo("evaluate", "--method", "mb-perfect", "--trials", "2", "--seed", "0", "--json", str(out), "--no-progress")
    assert proc.returncode == 0, proc.stderr
    assert "Success rate" in proc.stdout
    result = json.loads(out.read_text())
    for key in ("method", "trials", "seed", "success_rate", "avg_steps_to_success", "entered_S_u", "entered_S_u_hat", "episodes"):
        assert key in result
    assert result["trials"] == 2 and len(result["episodes"]) == 2
    # the output exists now: refused without --force, with a one-line message and status 2
    again = guapo("evaluate", "--method", "mb-perfect", "--trials", "1", "--json", str(out))
    assert again.returncode == 2
    assert "exists" in again.stderr and "Traceback" not in again.stderr


@pytest.mark.parametrize(
    "args, fragment",
    [
        (["evaluate", "--method", "mb-psychic"], "invalid choice"),
        (["evaluate", "--method", "mb-perfect", "--trials", "0"], "positive integer"),
        (["evaluate", "--method", "mb-perfect", "--seed", "-3"], "non-negative"),
        (["bench", "env", "--steps", "many"], "positive integer"),
        (["frobnicate"], "invalid choice"),
    ],
)
def test_usage_errors_exit_2_without_traceback(args: list[str], fragment: str) -> None:
    proc = guapo(*args)
    assert proc.returncode == 2
    assert fragment in proc.stderr
    assert "Traceback" not in proc.stderr


def test_bench_env_runs_on_a_tiny_budget(tmp_path: Path) -> None:
    out = tmp_path / "bench.json"
    proc = guapo("bench", "env", "--steps", "5", "--skip-stock-path", "--json", str(out))
    assert proc.returncode == 0, proc.stderr
    result = json.loads(out.read_text())
    assert result["peg_in_hole_steps_per_s"] > 0 and result["stock_lift_wrist_camera_steps_per_s"] > 0
    assert result["ratio_vs_stock_lift"] == pytest.approx(
        result["peg_in_hole_steps_per_s"] / result["stock_lift_wrist_camera_steps_per_s"]
    )
