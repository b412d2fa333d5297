"""The ``paper`` tier is the default, and nothing written before tiers changes meaning: a checkpoint, a demo file, a
study folder or a shipped encoder that records no task is the ``loose`` tier's (``tasks.UNRECORDED_TASK``)."""

from __future__ import annotations

import json
import shutil
from pathlib import Path
from typing import Any

import pytest

from guapo_robosuite.demos.hdf5_writer import comparable_env_args
from guapo_robosuite.environments.tasks import DEFAULT_TASK, UNRECORDED_TASK, task_config, task_name_of
from guapo_robosuite.errors import ConfigError
from guapo_robosuite.experiments.evaluation import evaluate
from guapo_robosuite.experiments.learned_methods import checkpoint_task
from guapo_robosuite.experiments.study import PRESETS, reproduce
from guapo_robosuite.experiments.study.preset import recorded_preset
from guapo_robosuite.experiments.study.records import study_task
from guapo_robosuite.experiments.study.vae_reuse import choose_shipped, encoder_task
from guapo_robosuite.experiments.trained_policy import load_policy
from guapo_robosuite.io.content_hash import json_with_hash
from guapo_robosuite.training import TrainConfig
from guapo_robosuite.training.config import recorded_train_config

REPO = Path(__file__).resolve().parents[1]
#: The committed study folders (docs/results/) run before tiers existed, on what is now ``loose`` (their study.json
#: names no task), and those run on a tier.
COMMITTED_STUDIES = sorted(p.parent.name for p in (REPO / "docs/results").glob("*/study.json")
                           if "task" not in json.loads(p.read_text()))
TIERED_STUDIES = sorted(p.parent.name for p in (REPO / "docs/results").glob("*/study.json")
                        if "task" in json.loads(p.read_text()))
#: Fields PegInHoleConfig gained with the task tiers: a file written before them lacks them.
TIER_FIELDS = ("peg_contact_margin_m", "controller", "impedance", "attractor_xy_align_tol_m",
               "attractor_xy_release_tol_m", "scripted_noise_std_m", "start_hand_pos_world")


def test_the_default_task_is_paper_and_unrecorded_is_loose() -> None:
    assert DEFAULT_TASK == "paper" and UNRECORDED_TASK == "loose"
    assert TrainConfig().task == TrainConfig.from_dict({"method": "sac"}).task == "paper"
    assert recorded_train_config({"method": "sac", "task": "snug"}).task == "snug"
    with pytest.raises(ConfigError, match="must be a mapping"):
        recorded_train_config(["sac"])  # type: ignore[arg-type]


def test_a_checkpoint_without_a_task_is_evaluated_on_loose(sac_run: Path, tmp_path: Path) -> None:
    run = tmp_path / "run"
    shutil.copytree(sac_run, run)
    assert checkpoint_task(run, "sac") == DEFAULT_TASK  # trained by `guapo train` without --task
    for meta_path in run.glob("checkpoints/*/meta.json"):
        meta = json.loads(meta_path.read_text())
        del meta["config"]["task"]  # as written before tiers
        meta_path.write_text(json.dumps(json_with_hash(meta)))
    assert checkpoint_task(run, "sac") == "loose"
    with pytest.raises(ConfigError, match="trained on the task 'loose', but the evaluation env is the task 'paper'"):
        evaluate("sac", trials=1, checkpoint=str(run), env_kwargs={"horizon": 5, "task": "paper"}, progress=False)
    policy = load_policy(run, horizon=5)  # the env made for the run is its own task's
    try:
        assert task_name_of(policy.env.config) == "loose"
    finally:
        policy.close()


def test_a_demo_file_without_a_task_compares_as_loose() -> None:
    loose = task_config("loose").to_dict()
    written_before_tiers = {"env_name": "PegInHole", "type": 1,
                            "env_kwargs": {k: v for k, v in loose.items() if k not in TIER_FIELDS}}
    loose_now = {"env_name": "PegInHole", "type": 1, "task": "loose", "env_kwargs": loose}
    paper_now = {"env_name": "PegInHole", "type": 1, "task": "paper", "env_kwargs": task_config("paper").to_dict()}
    assert comparable_env_args(written_before_tiers) == comparable_env_args(loose_now)
    assert comparable_env_args(written_before_tiers) != comparable_env_args(paper_now)


def test_the_shipped_encoders_are_loose_and_the_quick_preset_takes_its_own() -> None:
    assert encoder_task("vae.pt") == encoder_task("vae_quick.pt") == "loose"  # their sidecars name no task
    quick = PRESETS["quick"]
    assert quick.train.task == PRESETS["tiny"].train.task == "loose" and PRESETS["paper"].train.task == DEFAULT_TASK
    assert choose_shipped(quick, quick.train.task) is not None
    assert quick.identity()["train"] == {k: v for k, v in quick.to_dict()["train"].items() if k != "task"}


def _report_a_copy(name: str, tmp_path: Path) -> tuple[Path, dict[str, Any], dict[str, Any], dict[str, Any]]:
    """``reproduce(..., report_only=True)`` on a copy of the committed study folder ``name`` (without its videos and
    figures), for its recorded preset, seeds, detector and variants: (the copy, its study.json, its committed
    table.json, reproduce's result)."""
    src = REPO / "docs/results" / name
    out = tmp_path / name
    shutil.copytree(src, out, ignore=shutil.ignore_patterns("videos", "*.png"))
    saved = json.loads((src / "study.json").read_text())
    table = json.loads((src / "table.json").read_text())
    variants = tuple(table.get("variants") or ())
    methods = tuple(r["method"] for r in table["rows"] if r["method"] not in variants)
    result = reproduce(recorded_preset(saved["preset"]), len(table["seeds"]), out, detector=saved["detector"],
                       progress=False, report_only=True, variants=variants, methods=methods)
    return out, saved, table, result


@pytest.mark.parametrize("name", COMMITTED_STUDIES)
def test_a_committed_study_folder_is_loose_and_reports_as_before(name: str, tmp_path: Path) -> None:
    src = REPO / "docs/results" / name
    out, saved, table, result = _report_a_copy(name, tmp_path)
    assert "task" not in saved and study_task(out) == "loose"
    assert json.loads((out / "table.json").read_text())["task"] == "loose"
    assert "task `loose`" in (out / "table.md").read_text()
    rl = json.loads((out / "rl_diagnostics.json").read_text())["rows"]  # records from before π_RL's figures: n/a
    assert rl and all(r["rl_steps_per_success"]["mean"] is None and r["failure_ends"]["total"] is None for r in rl)
    assert (out / "rl_paths.png").is_file() and "n/a" in (out / "rl_diagnostics.md").read_text()
    gen = json.loads((out / "generalisation.json").read_text())["rows"]
    assert all(r["n_seeds"] == 0 for r in gen if r["setting"] == "perceive")
    if (src / "jobs").is_dir():  # every finished job still loads, and the table is the committed one
        assert result["pending"] == [] and json.loads(json.dumps(result["rows"])) == table["rows"]


@pytest.mark.parametrize("name", TIERED_STUDIES)
def test_a_committed_tiered_study_folder_reports_its_committed_tables(name: str, tmp_path: Path) -> None:
    """``--report-only`` on a copy of a committed study run on a tier: its task, and the committed Table I rows."""
    src = REPO / "docs/results" / name
    out, saved, table, result = _report_a_copy(name, tmp_path)
    assert study_task(out) == saved["task"] == table["task"]
    assert result["pending"] == [] and json.loads(json.dumps(result["rows"])) == table["rows"]
    assert json.loads((out / "rl_diagnostics.json").read_text()) == json.loads((src / "rl_diagnostics.json").read_text())
