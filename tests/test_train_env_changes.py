"""A training run's env changes (``TrainConfig.env_changes``, ``guapo train --env FIELD=VALUE``): recorded with the
run, applied to its env in training and in evaluation, refused where they would change the task."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from guapo_robosuite.cli import main
from guapo_robosuite.environments.make import make_peg_in_hole
from guapo_robosuite.errors import ConfigError
from guapo_robosuite.experiments.evaluation import evaluate
from guapo_robosuite.experiments.learned_methods import checkpoint_env_kwargs, load_learned_method
from guapo_robosuite.experiments.study import get_preset, learned_train_config, plan_jobs
from guapo_robosuite.training import TrainConfig
from guapo_robosuite.training.config import recorded_train_config

FAST = {"wrist_view_geoms": "task", "controller_dynamics": "control_step"}


def test_env_changes_compose_with_the_task_and_survive_a_record() -> None:
    config = TrainConfig(task="loose", env_changes=FAST)
    env = config.env_config()
    assert env.wrist_view_geoms == "task" and env.controller_dynamics == "control_step" and env.hole_width_m == 0.030
    assert recorded_train_config(json.loads(json.dumps(config.to_dict()))) == config
    assert TrainConfig().env_changes == {} and recorded_train_config({"method": "sac"}).env_changes == {}
    assert TrainConfig(env_changes={"box_yaw_range_rad": [0.0, 0.1]}).env_changes == {"box_yaw_range_rad": (0.0, 0.1)}


@pytest.mark.parametrize(("changes", "message"), [
    ({"wrist_view_geom": "task"}, "no field 'wrist_view_geom'"),
    ({"hole_width_m": 0.027}, "task tier's fields"),
    ({"horizon": 50}, "the run sets it"),
    ({"wrist_view_geoms": "some"}, "wrist_view_geoms"),
])
def test_env_changes_that_are_not_the_runs_to_make_are_refused(changes: dict[str, object], message: str) -> None:
    with pytest.raises(ConfigError, match=message):
        TrainConfig(env_changes=changes)


def test_a_study_runs_every_job_in_the_presets_changed_env() -> None:
    tiny = get_preset("tiny")
    fast = tiny.replace(train={"env_changes": FAST})
    for spec in plan_jobs(fast, 1, "simulated"):
        if spec.kind == "learned":
            assert learned_train_config(spec, "vae.pt").env_changes == FAST
    assert fast.identity() != tiny.identity()  # another study: a folder of the one refuses the other


def test_a_run_with_env_changes_is_evaluated_in_its_env(vae_file: str, tmp_path: Path) -> None:
    out = tmp_path / "run"
    assert main(["train", "--method", "guapo", "--vae", vae_file, "--task", "loose", "--iterations", "1",
                 "--episodes-per-iteration", "1", "--horizon", "6", "--out", str(out), "--no-progress",
                 "--env", "wrist_view_geoms=task", "--env", "controller_dynamics=control_step"]) == 0
    assert checkpoint_env_kwargs(out, "guapo") == {"task": "loose", **FAST}
    result = evaluate("guapo", trials=1, seed=600, env_kwargs={"horizon": 6}, progress=False, checkpoint=str(out))
    assert result["task"] == "loose" and result["trials"] == 1
    plain = make_peg_in_hole(seed=0, task="loose")
    try:
        with pytest.raises(ConfigError, match="trained with the env changes"):
            load_learned_method("guapo", out, plain)
    finally:
        plain.close_renderers()
        plain.close()
    assert main(["train", "--method", "guapo", "--vae", vae_file, "--out", str(tmp_path / "bad"), "--no-progress",
                 "--env", "hole_width_m=0.027"]) != 0
