"""Crash safety of `guapo train-perception`: SIGKILL and --resume, config mismatches, corrupt partial state."""

from __future__ import annotations

import json
import os
import random
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import torch

from guapo_robosuite.environments.config import PegInHoleConfig
from guapo_robosuite.errors import ConfigError, DataFileError
from guapo_robosuite.perception.learned import PerceptionTrainingConfig, load_checkpoint
from guapo_robosuite.perception_training import dataset, learned, targets
from guapo_robosuite.perception_training import partial as partial_files
from guapo_robosuite.perception_training.learned import train_perception
from guapo_robosuite.perception_training.partial import TRAIN_STATE_FILE, partial_state_dir
from tests.conftest import Guapo

REPO = Path(__file__).resolve().parents[1]
#: A tiny in-process run: 4 renders in 2 chunks of 2, 2 held-out renders, 2 epochs of 2 steps, no env trials.
TINY = PerceptionTrainingConfig(n_train_images=4, n_val_images=2, n_val_trials=0, epochs=2, batch_size=2,
                                channels=8, n_stages=1, seed=7)


#: The tests that read the module's :func:`interrupted` run, on one pytest-xdist worker so that it is made once.
ON_THE_INTERRUPTED_RUNS_WORKER = pytest.mark.xdist_group("fault_perception_interrupted")


class _Stop(Exception):
    """Stands for an interruption right after the first epoch's training state is written."""


@pytest.fixture(scope="module")
def interrupted(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The output path of a TINY run stopped after epoch 1: ``<out>.partial`` holds renders and a training state."""
    out = tmp_path_factory.mktemp("interrupted") / "w.pt"
    real_save = learned.save_train_state

    def save_then_stop(*args: object, **kwargs: object) -> None:
        real_save(*args, **kwargs)  # type: ignore[arg-type]
        raise _Stop

    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(learned, "save_train_state", save_then_stop)
        mp.setattr(dataset, "RENDER_CHUNK_IMAGES", 2)
        with pytest.raises(_Stop):
            train_perception(TINY, out, progress=False)
    partial = partial_state_dir(out)
    assert not out.exists()
    assert sorted(p.name for p in partial.iterdir()) == [
        "config.json", "renders_train_00000.npz", "renders_train_00001.npz", "renders_val_00000.npz", TRAIN_STATE_FILE
    ]
    return out


def _copy_run(out: Path, dest: Path) -> Path:
    """A private copy of the interrupted run's partial folder; returns the new output path."""
    dest.mkdir(parents=True, exist_ok=True)
    shutil.copytree(partial_state_dir(out), partial_state_dir(dest / out.name))
    return dest / out.name


def _assert_same_weights(a: Path, b: Path) -> None:
    state_a, meta_a = load_checkpoint(a)
    state_b, meta_b = load_checkpoint(b)
    assert state_a.keys() == state_b.keys()
    unequal = [k for k in state_a if not torch.equal(state_a[k], state_b[k])]
    assert not unequal, f"tensors differ after resume: {unequal}"
    assert meta_a["epoch_mean_loss"] == meta_b["epoch_mean_loss"]


def test_sigkill_then_resume_matches_an_uninterrupted_run(guapo: Guapo, tmp_path: Path) -> None:
    """Kill the CLI at a random point after epoch 1's state exists; --resume ends with the uninterrupted weights.

    An epoch here is one step of 16 images (~0.25-0.9 s on a shared 2-core machine), so the seeded delay of up to
    1.5 s lands in one of epochs 2-8 or in one of the state writes; the 7 epochs left take longer than that.
    """
    flags = ["--images", "16", "--epochs", "8", "--val-images", "0", "--val-trials", "0", "--seed", "4"]
    logs = tmp_path / "logs"
    logs.mkdir()

    def cli(out: Path, *extra: str, log: str) -> subprocess.Popen[bytes]:
        with open(logs / log, "wb") as err:
            return subprocess.Popen(
                [sys.executable, "-m", "guapo_robosuite.cli", "train-perception", "--out", str(out), *flags, *extra],
                cwd=REPO, stdout=subprocess.DEVNULL, stderr=err,
            )

    ref, out = tmp_path / "ref" / "w.pt", tmp_path / "run" / "w.pt"
    ref.parent.mkdir()
    out.parent.mkdir()
    victim = cli(out, log="victim.log")
    state = partial_state_dir(out) / TRAIN_STATE_FILE
    delay = random.Random(20_240_611).uniform(0.0, 1.5)
    try:
        deadline = time.monotonic() + 240
        while not state.exists() and victim.poll() is None and time.monotonic() < deadline:
            time.sleep(0.02)
        assert state.exists(), f"no epoch finished: {(logs / 'victim.log').read_text()[-2000:]}"
        time.sleep(delay)
        os.kill(victim.pid, signal.SIGKILL)
        victim.wait(timeout=30)
    finally:
        if victim.poll() is None:
            victim.kill()
            victim.wait()
    assert victim.returncode == -signal.SIGKILL, f"the run finished within {delay:.2f} s of epoch 1; lengthen it"
    # the output is absent or complete, never half-written
    if out.exists():
        load_checkpoint(out)
    sidecar = out.with_suffix(".json")
    if sidecar.exists():
        json.loads(sidecar.read_text())
    # without --resume the unfinished run is refused; with it, it completes
    refused = guapo("train-perception", "--out", str(out), *flags)
    assert refused.returncode == 2 and "--resume" in refused.stderr, refused.stderr[-2000:]
    # the uninterrupted run, by the console script's main in this process
    assert (done := guapo("train-perception", "--out", str(ref), *flags)).returncode == 0, done.stderr[-2000:]
    # the rerun after the kill, by the console script's main in this process
    resumed = guapo("train-perception", "--out", str(out), *flags, "--resume")
    assert resumed.returncode == 0, resumed.stderr[-2000:]
    assert out.is_file() and sidecar.is_file()
    assert not partial_state_dir(out).exists()
    strays = [p for p in tmp_path.rglob("*") if p.name.endswith(".tmp")]
    assert not strays, strays
    record = json.loads(sidecar.read_text())
    assert record["resumed"]["epochs_reused"] >= 1 and record["resumed"]["render_chunks_reused"] == 1
    assert "--resume" in record["command"]
    _assert_same_weights(out, ref)


@ON_THE_INTERRUPTED_RUNS_WORKER
def test_resume_in_process_matches_an_uninterrupted_run(interrupted: Path, tmp_path: Path) -> None:
    out = _copy_run(interrupted, tmp_path / "resumed")
    figures = train_perception(TINY, out, progress=False, resume=True)
    assert not partial_state_dir(out).exists()
    record = json.loads(out.with_suffix(".json").read_text())
    assert record["resumed"] == {"epochs_reused": 1, "render_chunks_reused": 3}
    assert figures["keypoints_randomized"]["n_images"] == 2
    ref = tmp_path / "ref" / "w.pt"
    train_perception(TINY, ref, progress=False)
    _assert_same_weights(out, ref)


@ON_THE_INTERRUPTED_RUNS_WORKER
def test_resumed_rendering_continues_the_random_stream(interrupted: Path, tmp_path: Path) -> None:
    """A chunk rendered after a restart (new scene, saved generator state) equals the uninterrupted chunk, and the
    chunks together equal ``generate_dataset`` with the same seed (the data of earlier checkpoints)."""
    from guapo_robosuite.perception_training.dataset import generate_dataset
    from guapo_robosuite.perception_training.synthetic import RandomizationConfig

    out = _copy_run(interrupted, tmp_path / "rerender")
    partial = partial_state_dir(out)
    original = dict(np.load(partial / "renders_train_00001.npz", allow_pickle=False))
    (partial / "renders_train_00001.npz").unlink()
    task = PegInHoleConfig().replace(use_wrist_camera=False)
    roi = targets.placement_roi_px(task, TINY.box_xy_widen_m, TINY.box_yaw_widen_rad, TINY.roi_margin_px,
                                   align_px=4 * TINY.stride_px)
    randomization = RandomizationConfig(box_xy_widen_m=TINY.box_xy_widen_m, box_yaw_widen_rad=TINY.box_yaw_widen_rad)
    _, digest = partial_files.run_identity(TINY, task)
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(dataset, "RENDER_CHUNK_IMAGES", 2)
        data, reused, _ = dataset.render_set("train", 4, [TINY.seed, 0], partial, digest, roi, randomization, task,
                                              False)
    assert reused == 1
    again = dict(np.load(partial / "renders_train_00001.npz", allow_pickle=False))
    for key in ("images", "keypoints_px", "visible", "start", "scene_seed", "rng_state"):
        np.testing.assert_array_equal(again[key], original[key], err_msg=key)
    direct = generate_dataset(4, np.random.default_rng([TINY.seed, 0]), roi, randomization, task)
    np.testing.assert_array_equal(data.images, direct.images)
    np.testing.assert_array_equal(data.keypoints_px, direct.keypoints_px)
    np.testing.assert_array_equal(data.visible, direct.visible)


@ON_THE_INTERRUPTED_RUNS_WORKER
def test_resume_with_another_config_is_refused_naming_the_fields(interrupted: Path, tmp_path: Path,
                                                                 guapo: Guapo) -> None:
    out = _copy_run(interrupted, tmp_path / "other")
    with pytest.raises(ConfigError, match=r"epochs: saved 2 vs now 3.*lr: saved 0\.002 vs now 0\.001"):
        train_perception(PerceptionTrainingConfig(**dict(TINY.to_dict(), epochs=3, lr=1e-3)), out, progress=False,
                         resume=True)
    with pytest.raises(ConfigError, match=r"task_config\.box_height_m"):
        train_perception(TINY, out, progress=False, resume=True,
                         task_config=PegInHoleConfig(box_height_m=PegInHoleConfig().box_height_m + 0.01))
    # the training state's own check (for a folder whose config.json was lost)
    ident, digest = partial_files.run_identity(PerceptionTrainingConfig(**dict(TINY.to_dict(), seed=8)), PegInHoleConfig())
    with pytest.raises(ConfigError, match=r"seed: saved 7 vs now 8"):
        partial_files.load_train_state(partial_state_dir(out) / TRAIN_STATE_FILE, ident, digest, TINY.epochs)
    # the CLI says the same in one line, exit status 2
    cli_out = tmp_path / "cli" / "w.pt"
    cli_out.parent.mkdir()
    shutil.copytree(partial_state_dir(out), partial_state_dir(cli_out))
    proc = guapo("train-perception", "--out", str(cli_out), "--images", "5", "--resume")
    # the library's field name becomes the flag the user typed (cli.name_flags)
    assert proc.returncode == 2 and "--images: saved 4 vs now 5" in proc.stderr, proc.stderr[-2000:]
    assert "Traceback" not in proc.stderr
    assert partial_state_dir(out).is_dir()  # nothing was discarded


@ON_THE_INTERRUPTED_RUNS_WORKER
@pytest.mark.parametrize(
    "victim, damage",
    [
        (TRAIN_STATE_FILE, "truncate"),
        (TRAIN_STATE_FILE, "garbage"),
        ("renders_train_00001.npz", "truncate"),
        ("renders_val_00000.npz", "garbage"),
        ("config.json", "truncate"),
    ],
)
def test_corrupt_partial_state_names_the_file(interrupted: Path, tmp_path: Path, victim: str, damage: str) -> None:
    out = _copy_run(interrupted, tmp_path / "corrupt")
    path = partial_state_dir(out) / victim
    data = path.read_bytes()
    path.write_bytes(data[: len(data) // 2] if damage == "truncate" else os.urandom(len(data)))
    with pytest.raises(DataFileError, match=victim.replace(".", r"\.")):
        train_perception(TINY, out, progress=False, resume=True)
    assert not out.exists()


@ON_THE_INTERRUPTED_RUNS_WORKER
def test_tampered_training_state_fails_its_config_hash(interrupted: Path, tmp_path: Path) -> None:
    out = _copy_run(interrupted, tmp_path / "tampered")
    path = partial_state_dir(out) / TRAIN_STATE_FILE
    obj = torch.load(path, weights_only=True)
    obj["config"]["epochs"] = 99
    torch.save(obj, path)
    with pytest.raises(DataFileError, match=r"train_state\.pt.*hash"):
        train_perception(TINY, out, progress=False, resume=True)


@ON_THE_INTERRUPTED_RUNS_WORKER
def test_without_resume_the_partial_state_is_discarded(interrupted: Path, tmp_path: Path) -> None:
    out = _copy_run(interrupted, tmp_path / "fresh")
    def stop(*args: object, **kwargs: object) -> None:
        raise _Stop

    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(learned, "render_set", stop)
        with pytest.raises(_Stop):
            train_perception(TINY, out, progress=False)
    assert [p.name for p in partial_state_dir(out).iterdir()] == ["config.json"]
