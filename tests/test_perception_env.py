"""Perception on the real env: MB-DOPE baselines, the calibration command, failures as results."""

from __future__ import annotations

import json
from pathlib import Path

import cv2
import numpy as np
import pytest

from guapo_robosuite.environments import PegInHole, make_peg_in_hole
from guapo_robosuite.environments.perception import EnvPerception
from guapo_robosuite.experiments.evaluation import evaluate
from guapo_robosuite.experiments.perception_evaluation import evaluate_perception
from tests.conftest import Guapo


@pytest.fixture(scope="module")
def env() -> PegInHole:
    return make_peg_in_hole(use_wrist_camera=False, horizon=150)


def test_simulated_detector_on_env_renders_covers_S_u(env: PegInHole) -> None:
    result = evaluate_perception("simulated", trials=30, seed=1, env=env, progress=False)
    print("simulated detector on env renders:", result["hole_error_cm"], result["coverage_S_u_hat"])
    assert result["coverage_S_u_hat"] >= 0.9
    assert 1.0 <= result["hole_error_cm"]["mean"] <= 6.0
    assert result["volume_ratio_S_u_hat"] > 1.0
    assert len(result["records"]) == 30


def test_box_out_of_view_is_a_failure_result_with_the_prior(env: PegInHole) -> None:
    env.reset()
    env.set_box_pose(np.array([3.0, 3.0, 0.84]), 0.0)  # far off the table, out of the camera's view
    est = EnvPerception(env, "simulated", seed=0).estimate(env)
    assert est.failed and est.reason
    assert est.S_u_hat == env.prior_region
    np.testing.assert_allclose(est.mu_hole_world, env.prior_region.center_world)


def test_mb_dope_fills_S_u_hat_and_counts_perception(env: PegInHole) -> None:
    result = evaluate("mb-dope", trials=2, seed=0, env=env, progress=False, detector="simulated")
    assert result["entered_S_u_hat"] is not None
    assert result["detector"] == "simulated"
    assert result["perception_failures"] == 0
    for episode in result["episodes"]:
        assert episode["perception"]["hole_error_cm"] > 0.0
        assert isinstance(episode["entered_S_u_hat"], bool)


def test_evaluate_perception_cli_writes_json_and_figure(guapo: Guapo, tmp_path: Path) -> None:
    out, fig = tmp_path / "p.json", tmp_path / "fig.png"
    proc = guapo("evaluate-perception", "--detector", "simulated", "--trials", "3", "--json", str(out), "--figure",
                 str(fig), "--no-progress")
    assert proc.returncode == 0, proc.stderr
    result = json.loads(out.read_text())
    for key in ("detector", "trials", "failures", "hole_error_cm", "coverage_S_u_hat", "volume_ratio_S_u_hat"):
        assert key in result
    assert set(result["hole_error_cm"]) == {"mean", "median", "p90"}
    image = cv2.imread(str(fig))
    assert image is not None and image.shape == (480, 640, 3)
