"""The task tier on every command that builds an env: recorded in checkpoints and demo files, used by default when a
checkpoint is evaluated, and a mismatch refused naming both tiers; a run that names no β-VAE takes the one trained on
its tier's images."""

from __future__ import annotations

import hashlib
import json
from pathlib import Path

import pytest

from guapo_robosuite.demos import DemoFile
from guapo_robosuite.demos.collection import collect
from guapo_robosuite.errors import ConfigError, DataFileError
from guapo_robosuite.experiments.evaluation import evaluate
from guapo_robosuite.experiments.study.vae_reuse import encoder_task
from guapo_robosuite.models import TASK_VAES, task_vae_path
from guapo_robosuite.training import SACConfig, TrainConfig, train
from guapo_robosuite.training.config import recorded_train_config
from tests.conftest import Guapo


@pytest.fixture(scope="module")
def snug_run(tmp_path_factory: pytest.TempPathFactory, vae_file: str) -> Path:
    out = tmp_path_factory.mktemp("snug") / "run"
    config = TrainConfig(method="guapo", task="snug", detector="simulated", vae_path=vae_file, iterations=1,
                         episodes_per_iteration=1, horizon=15, sac=SACConfig(learning_starts=5, batch_size=8))
    train(config, out, progress=False)
    return out


def test_a_checkpoint_records_its_task_and_is_evaluated_on_it(snug_run: Path) -> None:
    meta = json.loads(next(snug_run.glob("checkpoints/*/meta.json")).read_text())
    assert meta["config"]["task"] == "snug"
    result = evaluate("guapo", trials=1, checkpoint=str(snug_run), env_kwargs={"horizon": 10}, progress=False)
    assert result["task"] == "snug"


def test_evaluating_a_checkpoint_on_another_task_is_refused_naming_both(snug_run: Path) -> None:
    with pytest.raises(ConfigError, match="trained on the task 'snug', but the evaluation env is the task 'tight'"):
        evaluate("guapo", trials=1, checkpoint=str(snug_run), env_kwargs={"horizon": 10, "task": "tight"},
                 progress=False)


def test_a_run_without_a_vae_takes_the_encoder_of_its_tasks_images(tmp_path: Path) -> None:
    assert {task: encoder_task(name) for task, name in TASK_VAES.items()} == {t: t for t in TASK_VAES}
    out = tmp_path / "tight"
    config = TrainConfig(method="guapo", task="tight", detector="simulated", iterations=1, episodes_per_iteration=1,
                         horizon=8, sac=SACConfig(learning_starts=4, batch_size=4))
    train(config, out, progress=False)
    shipped = task_vae_path("tight").read_bytes()
    assert (out / "vae.pt").read_bytes() == shipped  # the run's copy: vae_tight.pt, not the loose tier's vae.pt
    meta = json.loads(next(out.glob("checkpoints/*/meta.json")).read_text())
    assert hashlib.sha256(shipped).hexdigest() in json.dumps(meta)
    refusal = r"no β-VAE trained on the 'snug' task's images.*loose, paper, tight.*--vae"
    with pytest.raises(DataFileError, match=refusal):
        train(config.replace(task="snug"), tmp_path / "snug", progress=False)
    assert not (tmp_path / "snug").exists()  # refused before the run folder is made


def test_a_checkpoint_without_a_task_is_the_loose_task() -> None:
    assert recorded_train_config({"method": "sac"}).task == "loose"
    with pytest.raises(ConfigError, match="task"):
        TrainConfig(task="tighter")


def test_a_demo_file_records_its_task(tmp_path: Path) -> None:
    path = tmp_path / "d.hdf5"
    collect(episodes=1, out=str(path), seed=0, env_kwargs={"horizon": 5, "task": "tight"}, progress=False)
    env_args = DemoFile.inspect(path).env_args
    assert env_args["task"] == "tight"
    assert env_args["env_kwargs"]["hole_width_m"] == pytest.approx(0.025)
    again = collect(episodes=2, out=str(path), resume=True, env_kwargs={"horizon": 5, "task": "tight"}, progress=False)
    assert again["total_demos"] == 2
    with pytest.raises(ConfigError, match="env_args differ"):
        collect(episodes=3, out=str(path), resume=True, env_kwargs={"horizon": 5, "task": "snug"}, progress=False)


def test_evaluate_and_collect_take_a_task_flag(guapo: Guapo, tmp_path: Path) -> None:
    out = tmp_path / "ev.json"
    args = ["evaluate", "--method", "mb-perfect", "--task", "tight", "--trials", "1", "--horizon", "300", "--json",
            str(out), "--no-progress"]
    done = guapo(*args)
    assert done.returncode == 0, done.stderr
    assert json.loads(out.read_text())["task"] == "tight"
    bad = guapo(*args[:3], "--task", "tighter")
    assert bad.returncode == 2 and "invalid choice: 'tighter'" in bad.stderr


def test_the_latent_probe_runs_on_a_tier() -> None:
    from guapo_robosuite.experiments.latent_probe import ProbeConfig, probe_latent
    from guapo_robosuite.vae import FrozenEncoder
    from guapo_robosuite.vae.model import BetaVAE

    result = probe_latent(FrozenEncoder(BetaVAE()), ProbeConfig(box_poses=3, frames_per_pose=4, max_steps_per_target=10,
                                                                env_kwargs={"task": "tight"}))
    assert result["task"] == "tight"


def test_a_video_of_a_checkpoint_is_recorded_on_its_task(snug_run: Path, tmp_path: Path) -> None:
    from guapo_robosuite.experiments.videos import write_video

    # another task than the run's is refused when the method loads, so a video that loads is of the run's own task
    result = write_video(tmp_path / "v.gif", None, str(snug_run), env_kwargs={"horizon": 4}, stride=4)
    assert result["method"] == "guapo" and (tmp_path / "v.gif").is_file()
    with pytest.raises(ConfigError, match="trained on the task 'snug', but the evaluation env is the task 'tight'"):
        write_video(tmp_path / "w.gif", None, str(snug_run), env_kwargs={"horizon": 4, "task": "tight"})
