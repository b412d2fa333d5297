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


def test_collect_train_vae_train_and_evaluate_a_learned_method(tmp_path: Path) -> None:
    demos, vae, run, ev = tmp_path / "d.hdf5", tmp_path / "vae.pt", tmp_path / "run", tmp_path / "ev.json"
    proc = guapo("collect", "--episodes", "2", "--out", str(demos), "--horizon", "30")
    assert proc.returncode == 0, proc.stderr
    again = guapo("collect", "--episodes", "2", "--out", str(demos))
    assert again.returncode == 2 and "resume" in again.stderr and "Traceback" not in again.stderr
    proc = guapo("train-vae", "--dataset", str(demos), "--out", str(vae), "--epochs", "1")
    assert proc.returncode == 0, proc.stderr
    assert vae.is_file() and (tmp_path / "vae_recon.png").is_file()
    proc = guapo(
        "train", "--method", "guapo", "--vae", str(vae), "--detector", "simulated", "--iterations", "1",
        "--episodes-per-iteration", "1", "--horizon", "20", "--out", str(run),
    )
    assert proc.returncode == 0, proc.stderr
    assert (run / "progress.csv").is_file()
    refused = guapo("train", "--method", "guapo", "--vae", str(vae), "--out", str(run), "--horizon", "20")
    assert refused.returncode == 2 and "Traceback" not in refused.stderr
    proc = guapo("evaluate", "--method", "guapo", "--checkpoint", str(run), "--trials", "1", "--horizon", "40",
                 "--json", str(ev), "--no-progress")
    assert proc.returncode == 0, proc.stderr
    result = json.loads(ev.read_text())
    assert result["method"] == "guapo" and result["setting"] == "fixed" and len(result["episodes"]) == 1
    assert result["episodes"][0]["steps"] <= 40
    wrong = guapo("evaluate", "--method", "sac", "--checkpoint", str(run), "--trials", "1", "--no-progress")
    assert wrong.returncode == 2 and "Traceback" not in wrong.stderr
    missing = guapo("evaluate", "--method", "guapo", "--trials", "1", "--no-progress")
    assert missing.returncode == 2 and "checkpoint" in missing.stderr
    png = tmp_path / "fig4.png"
    proc = guapo("curves", str(run), "--out", str(png))
    assert proc.returncode == 0, proc.stderr
    assert "guapo (1 iterations)" in proc.stdout
    import imageio.v3 as iio

    assert iio.imread(png).shape == (400, 1000, 4)  # 10 x 4 in at 100 dpi, RGBA
    not_a_run = guapo("curves", str(tmp_path), "--out", str(tmp_path / "x.png"))
    assert not_a_run.returncode == 2 and "Traceback" not in not_a_run.stderr


def test_train_perception_on_a_tiny_budget(tmp_path: Path) -> None:
    out = tmp_path / "w.pt"
    proc = guapo("train-perception", "--out", str(out), "--images", "4", "--epochs", "1", "--val-images", "2",
                 "--val-trials", "1")
    assert proc.returncode == 0, proc.stderr
    assert out.is_file() and out.with_suffix(".json").is_file()
    assert "guapo train-perception" in json.loads(out.with_suffix(".json").read_text())["command"]
    again = guapo("train-perception", "--out", str(out), "--images", "4")
    assert again.returncode == 2 and "exists" in again.stderr


def test_bench_train_runs_on_a_tiny_budget(tmp_path: Path) -> None:
    out = tmp_path / "bench_train.json"
    proc = guapo("bench", "train", "--steps", "20", "--skip-naive", "--json", str(out))
    assert proc.returncode == 0, proc.stderr
    result = json.loads(out.read_text())
    assert result["guapo"]["steps_per_s"] > 0


def test_reproduce_runs_the_tiny_preset_and_resumes(tmp_path: Path) -> None:
    out = tmp_path / "study"
    proc = guapo("reproduce", "--preset", "tiny", "--seeds", "1", "--out", str(out), "--no-progress")
    assert proc.returncode == 0, proc.stderr
    rows = json.loads((out / "table.json").read_text())["rows"]
    assert [r["method"] for r in rows] == ["mb-perfect", "mb-dope", "mb-rand-perfect", "mb-rand-dope", "sac", "residual", "guapo"]
    again = guapo("reproduce", "--preset", "tiny", "--seeds", "1", "--out", str(out), "--no-progress")
    assert again.returncode == 0, again.stderr
    bad = guapo("reproduce", "--preset", "huge", "--out", str(out))
    assert bad.returncode == 2 and "invalid choice" in bad.stderr


def test_explore_runs_on_a_tiny_budget_and_reports_its_settings(tmp_path: Path) -> None:
    out = tmp_path / "explore.json"
    proc = guapo("explore", "--episodes", "2", "--horizon", "40", "--seed", "3", "--rl-action-scale", "0.4", "--json", str(out))
    assert proc.returncode == 0, proc.stderr
    result = json.loads(out.read_text())
    assert result["settings"]["rl_action_scale"] == 0.4 and result["settings"]["seed"] == 3
    assert result["episodes"] == 2 and 0 <= result["successes"] <= 2
    assert len(result["steps_to_success"]) == result["successes"]
    assert 0.0 <= result["rl_fraction"] <= 1.0
    # 40 steps from >= 30 cm away: the attractor has not brought the tip down to the opening yet
    assert result["min_depth_below_opening_m"] < 0.0 and result["over_opening_steps"] == 0
    bad = guapo("explore", "--S-u-half-extents", "0.01", "-0.01", "0.04")
    assert bad.returncode == 2 and "S_u_half_extents_m" in bad.stderr and "Traceback" not in bad.stderr


def test_train_flags_default_to_the_train_config() -> None:
    from guapo_robosuite.cli import build_parser
    from guapo_robosuite.learning.training import TrainConfig

    args = build_parser().parse_args(["train", "--method", "guapo", "--vae", "v.pt", "--out", "o"])
    flags = ("detector", "iterations", "episodes_per_iteration", "horizon", "seed", "box_placement",
             "covariance_scale", "rl_action_scale", "attractor_funnel_slope")
    assert all(getattr(args, f) is None for f in flags)  # TrainConfig's defaults apply, nothing is duplicated
    assert TrainConfig(vae_path="v.pt").iterations == 60
