"""A study of some of Table I's rows (``--methods``) and a preset with changed fields (``--set FIELD=VALUE``)."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

import guapo_robosuite_cli
from guapo_robosuite.config import apply_overrides
from guapo_robosuite.errors import ConfigError
from guapo_robosuite.experiments.study import get_preset, plan_jobs
from guapo_robosuite.experiments.study.plan import check_methods
from guapo_robosuite.methods import ALL_METHODS


def test_overrides_are_read_as_each_fields_declared_kind() -> None:
    paper = get_preset("paper")
    changed = apply_overrides(paper, ["train.iterations=120", "train.sac.batch_size=128", "eval_trials=40",
                                      "generalisation_box_y_range_m=-0.3,-0.25", "train.sac.fast_update=false",
                                      "train.sac.exploration_noise=white",
                                      "eval_trials=41"])  # the later of two wins
    assert changed.train.iterations == 120 and changed.train.sac.batch_size == 128 and changed.eval_trials == 41
    assert changed.generalisation_box_y_range_m == (-0.3, -0.25)
    assert changed.train.sac.fast_update is False and changed.train.sac.exploration_noise == "white"
    assert changed.train.horizon == paper.train.horizon and changed.vae == paper.vae  # nothing else moved
    assert apply_overrides(paper, []) is paper


@pytest.mark.parametrize(("override", "message"), [
    ("train.iterationz=3", "no field 'train.iterationz'"),
    ("train.iterations=many", "train.iterations: expected an integer"),
    ("train.iterations=0", "iterations"),  # the config's own range check
    ("train.sac.exploration_noise=red", "exploration_noise"),
    ("iterations", "FIELD=VALUE"),
    ("train.sac.fast_update=maybe", "expected a bool"),
])
def test_a_bad_override_names_what_was_wrong(override: str, message: str) -> None:
    with pytest.raises(ConfigError, match=message):
        apply_overrides(get_preset("paper"), [override])


def test_a_study_of_some_rows_plans_only_their_jobs() -> None:
    tiny = get_preset("tiny")
    every = {s.job_id for s in plan_jobs(tiny, 2, "simulated")}
    some = plan_jobs(tiny, 2, "simulated", methods=["residual", "mb-perfect", "guapo"])
    ids = {s.job_id for s in some}
    assert ids < every and "vae" in ids and "video-guapo-seed0" in ids
    assert {s.method for s in some if s.method} == {"guapo", "residual", "mb-perfect"}
    assert {f"generalisation-residual-seed{k}" for k in range(2)} <= ids
    scripted_only = plan_jobs(tiny, 1, "simulated", methods=["mb-dope"])
    assert [s.job_id for s in scripted_only] == ["mb-dope-seed0"]  # no β-VAE without a learned row
    assert check_methods(None) == ALL_METHODS and check_methods(["guapo", "sac"]) == ("sac", "guapo")
    for bad in (["guapo", "guapo"], [], ["dagger"], "guapo"):
        with pytest.raises(ConfigError, match="methods must"):
            check_methods(bad)  # type: ignore[arg-type]


def test_reproduce_runs_and_reports_the_rows_named_with_the_fields_changed(tmp_path: Path,
                                                                          capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "study"
    status = guapo_robosuite_cli.main(["reproduce", "--preset", "tiny", "--seeds", "1", "--out", str(out),
                                       "--methods", "mb-perfect", "mb-dope", "--set", "eval_trials=3",
                                       "--no-progress"])
    assert status == 0, capsys.readouterr().err[-2000:]
    table = json.loads((out / "table.json").read_text())
    assert [r["method"] for r in table["rows"]] == ["mb-perfect", "mb-dope"]
    assert sorted(p.stem for p in (out / "jobs").iterdir()) == ["mb-dope-seed0", "mb-perfect-seed0"]
    record = json.loads((out / "jobs" / "mb-perfect-seed0.json").read_text())
    assert record["result"]["evaluation"]["trials"] == 3
    manifest = json.loads((out / "manifest.json").read_text())
    assert manifest["methods"] == ["mb-perfect", "mb-dope"] and manifest["preset"]["eval_trials"] == 3
    capsys.readouterr()
    # the preset with its fields changed is another study: the folder refuses the unchanged one
    assert guapo_robosuite_cli.main(["reproduce", "--preset", "tiny", "--seeds", "1", "--out", str(out),
                                     "--methods", "mb-perfect", "--no-progress"]) != 0
    assert "eval_trials" in capsys.readouterr().err
    assert guapo_robosuite_cli.main(["reproduce", "--preset", "tiny", "--seeds", "1", "--out", str(out),
                                     "--set", "eval_trails=3", "--no-progress"]) != 0
    assert "no field 'eval_trails'" in capsys.readouterr().err


def test_a_derived_setting_is_refused_naming_what_it_is_derived_from() -> None:
    """``clearance_m`` reads like a field but is computed from the hole's width and the peg's radius: the override and
    the flag say so instead of only listing the fields."""
    from guapo_robosuite.environments import PegInHoleConfig

    with pytest.raises(ConfigError, match=r"clearance_m is derived from other fields: .*hole_width_m"):
        apply_overrides(PegInHoleConfig(), ["clearance_m=0.001"])
    with pytest.raises(ConfigError, match=r"no field 'train.iterationz'; fields") as caught:
        apply_overrides(get_preset("paper"), ["train.iterationz=3"])
    assert "derived" not in str(caught.value)
