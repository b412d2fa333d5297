"""Where a run's steps go (issue 32): the step clock's sums in ``train``'s summary, its checkpoints and the study's
job records, and ``guapo dev bench train``'s floor beside them."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import pytest

import guapo_robosuite  # noqa: F401  (registers PegInHole)
from guapo_robosuite.controllers.step_clock import PARTS, StepClock, format_breakdown
from guapo_robosuite.sac.checkpoint import resolve_checkpoint
from guapo_robosuite.training import TrainConfig, train


def test_the_breakdown_sums_its_parts_to_the_wall_time_and_restores_from_its_json() -> None:
    clock = StepClock(render=1.0, control=0.5, physics=0.25, encode=0.125, update=2.0, wall=5.0, steps=100)
    b = clock.breakdown()
    assert list(b["seconds"]) == list(PARTS) and b["seconds"]["other"] == pytest.approx(1.125)
    assert sum(b["seconds"].values()) == pytest.approx(b["wall_s"])
    assert b["per_step_ms"]["update"] == pytest.approx(20.0) and b["steps"] == 100
    again = StepClock()
    again.restore(json.loads(json.dumps(b)))
    assert again == clock
    again.restore(None)
    assert again == StepClock()
    # timers of a loaded machine may sum past the wall time: other is then 0, never negative
    assert StepClock(update=2.0, wall=1.0, steps=1).breakdown()["seconds"]["other"] == 0.0
    lines = format_breakdown(b)
    assert len(lines) == 1 + len(PARTS) and "100 steps" in lines[0] and "update" in lines[5]


def test_a_sac_run_reports_where_its_steps_went_in_its_summary_and_checkpoint(vae_file: str, tmp_path: Path) -> None:
    config = TrainConfig.from_dict(dict(method="sac", vae_path=vae_file, detector="simulated", horizon=40,
                                        iterations=1, learning_starts=20, batch_size=32, buffer_size=1000,
                                        net_arch=(32, 32), seed=3))
    summary = train(config, tmp_path / "run", progress=False)
    b: dict[str, Any] = summary["step_breakdown"]
    assert b["steps"] == summary["env_steps"] == 80  # 2 episodes of 40 steps
    # SAC renders and encodes at every step and updates after learning_starts; the lean path times control and physics
    assert all(b["seconds"][p] > 0 for p in ("render", "control", "physics", "encode", "update")), b
    assert sum(b["seconds"].values()) == pytest.approx(b["wall_s"], abs=1e-3)
    assert b["per_step_ms"]["render"] == pytest.approx(1e3 * b["seconds"]["render"] / 80, rel=1e-3)
    state = json.loads((resolve_checkpoint(tmp_path / "run") / "state.json").read_text())
    assert state["step_breakdown"] == b


def test_a_studys_learned_job_records_its_breakdown_beside_its_result(tiny_study: tuple[Path, dict]) -> None:
    out, _ = tiny_study
    for job in ("guapo-seed0", "sac-seed0", "residual-seed0"):
        record = json.loads((out / "jobs" / f"{job}.json").read_text())
        b = record["step_breakdown"]
        assert "step_breakdown" not in record["result"] and "step_breakdown" not in record["result"]["train"]
        assert b["steps"] == record["result"]["train"]["env_steps"] and b["wall_s"] <= record["wall_time_s"]
        assert set(b["seconds"]) == set(PARTS)
    assert "step_breakdown" not in json.loads((out / "jobs" / "mb-dope-seed0.json").read_text())
