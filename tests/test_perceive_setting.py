"""The ``perceive`` evaluation setting of a learned run: the training box pose, perception in every trial, no
localisation carried over; refused for a run trained on a moving box; ``guapo evaluate --setting perceive``."""

from __future__ import annotations

import json
import shutil
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest

from guapo_robosuite.cli import main
from guapo_robosuite.environments import PegInHole, make_peg_in_hole
from guapo_robosuite.errors import ConfigError
from guapo_robosuite.experiments.evaluation import evaluate
from guapo_robosuite.experiments.learned_methods import fixed_carries_localisation, load_learned_method
from guapo_robosuite.experiments.method import SETTINGS
from guapo_robosuite.geometry.regions import BoxRegion
from guapo_robosuite.guapo.switch import Localization
from guapo_robosuite.sac.checkpoint import STATE, resolve_checkpoint

HORIZON = 6


def _train(vae_file: str, out: Path, *extra: str) -> Path:
    assert main(["train", "--method", "guapo", "--vae", vae_file, "--iterations", "1", "--episodes-per-iteration", "1",
                 "--horizon", str(HORIZON), "--out", str(out), *extra]) == 0
    return out


@pytest.fixture(scope="module")
def short_env() -> Iterator[PegInHole]:
    e = make_peg_in_hole(seed=0, horizon=HORIZON)
    yield e
    e.close_renderers()
    e.close()


@pytest.fixture(scope="module")
def localised_run(vae_file: str, tmp_path_factory: pytest.TempPathFactory, short_env: PegInHole) -> tuple[Path, list[float]]:
    """A GUAPO run on a fixed box whose trainer state holds a loop closure (Algorithm 1's Ŝ_u ← S_u at the true
    hole, ``goal_localized``), as a run that inserted during training ends: (run folder, its box pose)."""
    run = _train(vae_file, tmp_path_factory.mktemp("guapo_fixed") / "run")
    state_path = resolve_checkpoint(run) / STATE
    state = json.loads(state_path.read_text())
    pose = state["box_pose"]
    short_env.set_box_pose(np.array(pose[:3]), float(pose[3]))
    hole = short_env.hole_pos_world
    region = BoxRegion(hole, np.array(short_env.config.S_u_half_extents_m), 0.0, name="S_u_hat")
    state["localization"] = Localization(region, hole, np.zeros(3), True, "success", tuple(pose)).to_dict()
    state_path.write_text(json.dumps(state))
    return run, pose


def test_perceive_runs_perception_every_trial_at_the_training_pose(
        localised_run: tuple[Path, list[float]], short_env: PegInHole) -> None:
    run, pose = localised_run
    assert SETTINGS == ("fixed", "perceive", "moved")
    results = {s: evaluate("guapo", trials=2, seed=7, env=short_env, progress=False, checkpoint=str(run), setting=s,
                           trace_trials=1) for s in SETTINGS}
    for setting in ("fixed", "perceive"):  # both at the training pose
        for e in results[setting]["episodes"]:
            np.testing.assert_allclose(e["box_pos_world"], pose[:3])
            assert e["box_yaw_rad"] == pytest.approx(pose[3])
    assert all("perception" not in e for e in results["fixed"]["episodes"])  # the localisation carried over
    perceived = results["perceive"]["episodes"]
    assert results["perceive"]["setting"] == "perceive" and all(e["perception"] for e in perceived)
    assert len({e["perception"]["hole_error_cm"] for e in perceived}) == 2  # each trial its own estimate
    assert all("perception" in e and not np.allclose(e["box_pos_world"], pose[:3]) for e in results["moved"]["episodes"])
    first, second = perceived
    assert len(first["tip_path"]["rl"]) == first["steps"] and first["tip_path"]["rl"].count("1") == first["rl_steps"]
    assert "tip_path" not in second  # trace_trials=1


def test_fixed_and_perceive_are_the_same_episodes_for_a_run_that_carries_no_localisation_over(
        localised_run: tuple[Path, list[float]], sac_run: Path, vae_file: str, tmp_path: Path,
        short_env: PegInHole) -> None:
    assert fixed_carries_localisation(localised_run[0], "guapo")  # Algorithm 1's ĥ: "fixed" perceives in no trial
    unlocalised = _train(vae_file, tmp_path / "run")  # a GUAPO run that never inserted
    for method, run in (("guapo", unlocalised), ("sac", sac_run)):
        assert not fixed_carries_localisation(run, method)
        fixed, perceive = (evaluate(method, trials=2, seed=7, env=short_env, progress=False, checkpoint=str(run),
                                    setting=s) for s in ("fixed", "perceive"))
        assert all(e["perception"] for e in fixed["episodes"])
        assert {**fixed, "setting": "perceive"} == perceive, method  # what a study's job records once for both


def test_perceive_and_fixed_are_refused_for_a_run_trained_on_a_moving_box(
        vae_file: str, tmp_path: Path, short_env: PegInHole) -> None:
    run = _train(vae_file, tmp_path / "run", "--box-placement", "random")
    for setting in ("fixed", "perceive"):
        with pytest.raises(ConfigError, match=f"box_placement='random': only setting='moved' applies .*{setting}"):
            load_learned_method("guapo", run, short_env, setting=setting)  # type: ignore[arg-type]
    assert load_learned_method("guapo", run, short_env, setting="moved").name == "guapo"


def test_guapo_evaluate_takes_setting_perceive(localised_run: tuple[Path, list[float]], tmp_path: Path,
                                              capsys: pytest.CaptureFixture[str]) -> None:
    run = tmp_path / "run"
    shutil.copytree(localised_run[0], run)
    out = tmp_path / "perceive.json"
    assert main(["evaluate", "--method", "guapo", "--checkpoint", str(run), "--setting", "perceive", "--trials", "1",
                 "--horizon", "3", "--no-progress", "--json", str(out)]) == 0
    result = json.loads(out.read_text())
    assert result["setting"] == "perceive" and result["episodes"][0]["perception"]
    with pytest.raises(SystemExit):  # the flag's choices are SETTINGS
        main(["evaluate", "--method", "guapo", "--checkpoint", str(run), "--setting", "nope"])
    assert "(choose from 'fixed', 'perceive', 'moved')" in capsys.readouterr().err
