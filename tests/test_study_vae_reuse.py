"""A study takes a shipped β-VAE only with the same recipe and images of the same task (issue 32), and says so."""

from __future__ import annotations

import hashlib
from pathlib import Path

import pytest

from guapo_robosuite.errors import ConfigError
from guapo_robosuite.experiments.study import JobSpec, run_job
from guapo_robosuite.experiments.study.manifest import vae_entry
from guapo_robosuite.experiments.study.preset import PRESETS
from guapo_robosuite.experiments.study.vae_reuse import choose_shipped, encoder_task, image_differences, same_recipe
from guapo_robosuite.models import default_vae_path

PAPER = PRESETS["paper"]


def test_the_paper_recipe_on_the_loose_task_is_the_shipped_encoders_so_auto_takes_it() -> None:
    assert same_recipe("vae.pt", PAPER) and not same_recipe("vae_quick.pt", PAPER)
    assert not same_recipe("vae.pt", PAPER.replace(vae_epochs=11))  # another recipe: another encoder
    assert encoder_task("vae.pt") == encoder_task("vae_quick.pt") == "loose"
    auto = PAPER.replace(vae_source="auto")
    name, why = choose_shipped(auto, "loose")
    assert name == "vae.pt" and "recipe" in why
    assert choose_shipped(PAPER, "loose") is None  # vae_source='train' trains
    assert choose_shipped(PRESETS["quick"].replace(vae_source="auto"), "loose") is None  # no shipped one of its recipe


def test_images_of_another_task_retrain_with_auto_and_are_refused_with_shipped() -> None:
    differ = image_differences("loose", "paper")
    assert any(d.startswith("hole_width_m=0.028") for d in differ) and image_differences("loose", "loose") == []
    auto = PAPER.replace(vae_source="auto")
    assert choose_shipped(auto, "snug") is None  # no shipped encoder of the snug tier's images: it trains its own
    assert choose_shipped(auto.replace(vae_epochs=11), "paper") is None  # nor of another recipe
    with pytest.raises(ConfigError, match=r"vae\.pt saw the images of the 'loose' task.*hole_width_m.*vae_tight\.pt"):
        choose_shipped(PAPER.replace(vae_source="shipped"), "tight")


@pytest.mark.parametrize("task", ["paper", "tight"])
def test_auto_takes_the_tiers_own_encoder_which_its_study_made(task: str) -> None:
    name, why = choose_shipped(PAPER.replace(vae_source="auto"), task) or ("", "")
    assert name == f"vae_{task}.pt" and encoder_task(name) == task and repr(task) in why
    assert choose_shipped(PAPER.replace(vae_source="shipped", shipped_vae=name), task) == (name, "vae_source='shipped'")
    # the file is the one the tier's study committed as its vae job's output (docs/results/)
    study = {"paper": "paper_tier_5seeds", "tight": "tight_tier_3seeds"}[task]
    committed = Path(__file__).parents[1] / "docs" / "results" / study / "runs" / "vae" / "vae.pt"
    assert default_vae_path(name).read_bytes() == committed.read_bytes()


def test_an_auto_vae_job_returns_the_shipped_file_and_the_manifest_says_why() -> None:
    # the committed paper study's recipe and task (loose): no collection, no training
    record = run_job(JobSpec("vae", "vae", PAPER.replace(vae_source="auto"), "simulated", task="loose"))
    assert record["status"] == "ok", record.get("traceback")
    data = default_vae_path("vae.pt").read_bytes()
    assert record["artifacts"] == {"runs/vae/vae.pt": data}  # the shipped file itself: nothing collected or trained
    vae = record["result"]["vae"]
    assert vae["source"] == "shipped" and vae["sha256"] == hashlib.sha256(data).hexdigest() and vae["task"] == "loose"
    assert vae_entry({"vae": record}) == vae
    assert vae_entry({"vae": {"status": "ok", "result": {"vae": {"final": {"val_loss": 1.0}}}}}) == {
        "source": "trained", "final": {"val_loss": 1.0}}
    assert vae_entry({}) is None
