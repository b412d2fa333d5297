"""What π_RL did: where a failed trial ends (wedged, parked, outside Ŝ_u), the tip path, the per-evaluation sums, and
their report (rl_diagnostics.md|json, rl_paths.png)."""

from __future__ import annotations

import json
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import imageio.v3 as iio
import numpy as np
import pytest

from guapo_robosuite.environments import PegInHole, make_peg_in_hole
from guapo_robosuite.errors import ConfigError
from guapo_robosuite.experiments.evaluation import METHODS, evaluate, run_episode, summarize
from guapo_robosuite.experiments.rl_report import RL_JSON, RL_MD, RL_PNG, write_rl_report
from guapo_robosuite.experiments.trial_trace import path_points, trial_end
from guapo_robosuite.geometry.regions import BoxRegion
from tests.conftest import drive_tip_to


@pytest.fixture(scope="module")
def short_env() -> Iterator[PegInHole]:
    e = make_peg_in_hole(seed=0, horizon=5, use_wrist_camera=False)
    yield e
    e.close()


def test_a_failure_ends_wedged_parked_or_outside_by_the_envs_regions(env_no_camera: PegInHole) -> None:
    env = env_no_camera
    env.reseed(3)
    env.reset()
    hole = env.hole_pos_world
    off = np.array([0.045, 0.0, 0.0])  # Ŝ_u 4.5 cm beside the hole: S_u (±1.5 cm) and Ŝ_u do not meet
    env.set_S_u_hat(BoxRegion(hole + off, np.array([0.02, 0.02, 0.04]), 0.0, name="S_u_hat"))
    assert trial_end(env, False) == "outside"  # the start, ≥ 30 cm from the hole
    drive_tip_to(env, hole + off + np.array([0.0, 0.0, 0.02]), steps=200)
    assert env.S_u_hat is not None and env.S_u_hat.contains(env.peg_tip_pos_world)
    assert trial_end(env, False) == "parked"
    drive_tip_to(env, hole + np.array([0.0, 0.0, 0.01]), steps=60)  # 1 cm above the opening
    assert not env.S_g.contains(env.peg_tip_pos_world)
    assert trial_end(env, False) == "wedged"
    assert trial_end(env, True) is None
    env.set_S_u_hat(None)  # a method without Ŝ_u: away from the hole is outside
    drive_tip_to(env, hole + off + np.array([0.0, 0.0, 0.02]), steps=60)
    assert trial_end(env, False) == "outside"


def test_a_trial_records_its_end_and_its_tip_path_relative_to_the_hole(short_env: PegInHole) -> None:
    method = METHODS["mb-dope"](short_env, "simulated")
    record = run_episode(short_env, method, seed=11, trace=True)
    assert not record["success"] and record["end"] in ("parked", "outside") and record["steps"] == 5
    path = record["tip_path"]
    points = path_points(path)
    assert points.shape == (record["steps"] + 1, 3) and path["rl"] == "0" * record["steps"]  # π_RL never acts
    hole = short_env.hole_pos_world
    for point, tip in ((points[0], record["start_tip_pos_world"]), (points[-1], record["final_tip_pos_world"])):
        np.testing.assert_allclose(point, 1000.0 * (np.asarray(tip) - hole), atol=0.051)  # 0.1 mm rounding
    assert path["hole_width_mm"] == pytest.approx(1000.0 * short_env.config.hole_width_m)
    assert "tip_path" not in run_episode(short_env, method, seed=11)
    result = evaluate("mb-perfect", trials=2, env=short_env, progress=False, trace_trials=0)
    assert all("tip_path" not in e for e in result["episodes"]) and result["failure_ends"]["outside"] == 2
    with pytest.raises(ConfigError, match="trace_trials"):
        evaluate("mb-perfect", trials=1, env=short_env, progress=False, trace_trials=-1)


def _trial(success: bool, steps: int, rl_steps: int | None, end: str | None) -> dict[str, Any]:
    e: dict[str, Any] = {"success": success, "steps": steps, "end": end, "entered_S_u": success,
                         "entered_S_u_hat": None}
    return e if rl_steps is None else {**e, "rl_steps": rl_steps}


def test_summarize_sums_pi_rl_steps_share_and_failure_ends() -> None:
    learned = [_trial(True, 50, 10, None), _trial(True, 30, 4, None), _trial(False, 100, 60, "wedged"),
               _trial(False, 100, 0, "outside"), _trial(False, 100, 100, "wedged")]
    s = summarize("guapo", 5, 0, learned)
    assert s["rl_steps_per_success"] == 7.0
    assert s["rl_step_share"] == pytest.approx(174 / 380)
    assert s["failure_ends"] == {"wedged": 2, "parked": 0, "outside": 1}
    scripted = summarize("mb-dope", 2, 0, [_trial(False, 10, None, "parked"), _trial(False, 10, None, "outside")])
    assert scripted["rl_steps_per_success"] is None and scripted["rl_step_share"] is None
    assert scripted["failure_ends"] == {"wedged": 0, "parked": 1, "outside": 1}
    no_success = summarize("guapo", 1, 0, [_trial(False, 20, 5, "parked")])
    assert no_success["rl_steps_per_success"] is None and no_success["rl_step_share"] == 0.25


def _evaluation(per_success: float | None, share: float, ends: dict[str, int], traced: bool) -> dict[str, Any]:
    path = {"xyz_mm": "40.0,0.0,20.0 10.0,2.0,5.0 0.5,0.2,-31.0", "rl": "01", "hole_width_mm": 28.0,
            "chamfer_mm": 1.0, "peg_radius_mm": 12.0, "box_yaw_rad": 0.3}
    episodes = [{"success": True, "steps": 2, **({"tip_path": path} if traced else {})}]
    return {"rl_steps_per_success": per_success, "rl_step_share": share, "failure_ends": ends, "episodes": episodes}


def test_rl_report_reduces_seeds_and_shows_na_where_a_row_has_no_value(tmp_path: Path) -> None:
    ends0, ends1 = {"wedged": 1, "parked": 2, "outside": 0}, {"wedged": 0, "parked": 3, "outside": 1}
    data = {
        "guapo": {"fixed": [_evaluation(5.0, 0.1, ends0, True), _evaluation(7.0, 0.3, ends1, False)],
                  "perceive": [_evaluation(40.0, 0.5, ends1, True), None],
                  "moved": [_evaluation(None, 0.9, ends0, False), _evaluation(None, 0.7, ends0, False)],
                  "outside": [{"success_rate": 0.0, "episodes": []}, None]},  # a record from before these keys
        "guapo-moving-box": {"fixed": [None, None], "perceive": [None, None],
                             "moved": [_evaluation(20.0, 0.4, ends1, True), None], "outside": [None, None]},
    }
    doc = write_rl_report(tmp_path, data, {"preset": "hand", "task": "paper", "detector": "simulated", "seeds": [0, 1]})
    rows = {(r["method"], r["setting"]): r for r in json.loads((tmp_path / RL_JSON).read_text())["rows"]}
    assert rows == {(r["method"], r["setting"]): r for r in doc["rows"]}
    fixed = rows[("guapo", "fixed")]
    assert fixed["rl_steps_per_success"]["mean"] == 6.0 and fixed["rl_steps_per_success"]["per_seed"] == [5.0, 7.0]
    assert fixed["rl_step_share"]["mean"] == pytest.approx(0.2)
    assert fixed["failure_ends"] == {"total": {"wedged": 1, "parked": 5, "outside": 1}, "per_seed": [ends0, ends1]}
    assert rows[("guapo", "perceive")]["n_seeds"] == 1 and rows[("guapo", "perceive")]["failure_ends"]["per_seed"][1] is None
    assert rows[("guapo", "moved")]["rl_steps_per_success"]["mean"] is None  # no success in either seed
    assert rows[("guapo", "outside")]["failure_ends"]["total"] is None
    assert rows[("guapo", "outside")]["rl_step_share"]["mean"] is None
    assert rows[("guapo-moving-box", "perceive")]["n_seeds"] == 0
    md = (tmp_path / RL_MD).read_text().splitlines()
    line = next(x for x in md if x.startswith("| GUAPO (box moves every episode) | training box pose, perception"))
    assert line.count("n/a") == 5  # steps, share, ends, and each of the two seeds
    assert "| 1/5/1 | 1/2/0; 0/3/1 |" in next(x for x in md if x.startswith("| GUAPO | training box pose |"))
    assert "(3 trial(s))" in md[-1]  # guapo fixed and perceive, moving-box moved: each first seed's traced trial
    png = iio.imread(tmp_path / RL_PNG)
    assert png.shape[0] > 300 and png.shape[1] > 1000 and png.std() > 0
    none = tmp_path / "none"
    none.mkdir()
    write_rl_report(none, {"sac": {"fixed": [None]}}, {"seeds": [0]})  # nothing traced: a figure that says so
    assert "(0 trial(s))" in (none / RL_MD).read_text() and iio.imread(none / RL_PNG).std() > 0
