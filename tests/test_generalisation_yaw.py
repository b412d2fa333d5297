"""The study's out-of-range generalisation group turns the box beyond the training yaw, and records written before it
did keep their meaning (a study.json or job record without ``generalisation_box_yaw_range_rad`` ran the group at the
training yaw, ``preset.recorded_preset``)."""

from __future__ import annotations

import json
import math
import shutil
from pathlib import Path
from typing import Any

import pytest

from guapo_robosuite.errors import ConfigError
from guapo_robosuite.experiments.study import PRESETS, reproduce
from guapo_robosuite.experiments.study.preset import TRAIN_BOX_YAW_RANGE_RAD, recorded_preset
from guapo_robosuite.experiments.study.records import normalised_preset
from guapo_robosuite.geometry.workspace import WORKSPACE
from guapo_robosuite_cli import main

REPO = Path(__file__).resolve().parents[1]
FIELD = "generalisation_box_yaw_range_rad"


def test_new_presets_turn_the_box_beyond_the_training_yaw_but_short_of_the_square_hole_repeat() -> None:
    assert TRAIN_BOX_YAW_RANGE_RAD == WORKSPACE.box_yaw_range_rad == (-math.pi / 8, math.pi / 8)
    for name in ("paper", "quick", "tiny"):
        low, high = getattr(PRESETS[name], FIELD)
        assert (low, high) == (0.45, 0.75)
        assert math.pi / 8 < low < high < math.pi / 4  # outside ±π/8 and its π/2 repeat: yaws never trained on
    with pytest.raises(ConfigError, match=FIELD):
        PRESETS["tiny"].replace(**{FIELD: (0.75, 0.45)})


def test_a_record_without_the_yaw_range_loads_with_the_training_yaw() -> None:
    today = PRESETS["paper"].to_dict()
    before = {k: v for k, v in today.items() if k != FIELD}
    assert getattr(recorded_preset(before), FIELD) == TRAIN_BOX_YAW_RANGE_RAD
    assert getattr(recorded_preset(today), FIELD) == (0.45, 0.75)  # a recorded range is kept
    assert normalised_preset(before) != PRESETS["paper"].identity()  # an old record is not today's group
    assert normalised_preset(before)[FIELD] == list(TRAIN_BOX_YAW_RANGE_RAD)
    with pytest.raises(ConfigError, match="mapping"):
        recorded_preset(["paper"])  # type: ignore[arg-type]


def test_a_committed_study_is_refused_under_todays_preset_naming_the_yaw(tmp_path: Path) -> None:
    """docs/results/reproduce_quick predates the field: its own recorded preset still reports it (test_records_without
    _a_task.py), today's ``quick`` preset, whose out-of-range group turns the box, is refused naming the field, and
    ``--set`` with the training yaw re-reports it from the command line."""
    out = tmp_path / "reproduce_quick"
    shutil.copytree(REPO / "docs/results/reproduce_quick", out, ignore=shutil.ignore_patterns("videos", "*.png"))
    assert FIELD not in json.loads((out / "study.json").read_text())["preset"]
    with pytest.raises(ConfigError, match=f"{FIELD}: saved .* vs now \\[0.45, 0.75\\]"):
        reproduce("quick", 1, out, progress=False, report_only=True)
    low, high = TRAIN_BOX_YAW_RANGE_RAD
    args = ["reproduce", "--preset", "quick", "--seeds", "1", "--report-only", "--no-progress", "--out", str(out)]
    assert main([*args, "--set", f"{FIELD}={low!r},{high!r}"]) == 0
    table = json.loads((out / "table.json").read_text())["rows"]
    assert table == json.loads((REPO / "docs/results/reproduce_quick/table.json").read_text())["rows"]


def test_the_generalisation_job_places_the_box_at_the_out_of_range_yaw(tiny_study: tuple[Path, dict[str, Any]]) -> None:
    out, _ = tiny_study
    low, high = getattr(PRESETS["tiny"], FIELD)
    record = json.loads((out / "jobs" / "generalisation-guapo-seed0.json").read_text())
    assert record["result"]["env_kwargs"]["box_yaw_range_rad"] == [low, high]
    yaws = [e["box_yaw_rad"] for e in record["result"]["evaluation"]["episodes"]]
    assert yaws and all(low <= y <= high for y in yaws)
    trained = json.loads((out / "jobs" / "guapo-seed0.json").read_text())["result"]["moved"]["episodes"]
    assert all(abs(e["box_yaw_rad"]) <= math.pi / 8 for e in trained)  # the in-range group stays in ±π/8
    md = (out / "generalisation.md").read_text()
    assert "yaw ∈ [-0.39, 0.39] rad" in md and "yaw ∈ [0.45, 0.75] rad" in md
    gen = json.loads((out / "generalisation.json").read_text())
    assert gen["outside_box_yaw_range_rad"] == [low, high] and gen["train_box_yaw_range_rad"] == [-math.pi / 8, math.pi / 8]
