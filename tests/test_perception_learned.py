"""Tests of the learned DOPE-style detector: committed weights, detection on a fresh render, a tiny training run."""

from __future__ import annotations

import io
import json
from pathlib import Path

import numpy as np
import pytest
import torch

import guapo_robosuite  # noqa: F401  (registers PegInHole)
from guapo_robosuite.environments import make_peg_in_hole
from guapo_robosuite.errors import ConfigError, DataFileError
from guapo_robosuite.perception import CameraIntrinsics, GlobalCameraView, KeypointPoseEstimator
from guapo_robosuite.perception.keypoints import belief_to_image_gaussian, fit_gaussian
from guapo_robosuite.perception.learned import (
    DEFAULT_WEIGHTS,
    FORMAT_VERSION,
    LearnedDetector,
    PerceptionTrainingConfig,
    load_checkpoint,
)
from guapo_robosuite.perception_training.learned import VAL_ENV_SEED_BASE, train_perception
from guapo_robosuite.perception_training.targets import keypoint_targets

#: An env seed used neither for the training renders (numpy seeds [seed, 0/1]) nor for validation
#: (VAL_ENV_SEED_BASE + seed).
FRESH_ENV_SEED = 424_242


@pytest.fixture(scope="module")
def detector() -> LearnedDetector:
    return LearnedDetector()


def test_committed_weights_load_with_weights_only() -> None:
    assert DEFAULT_WEIGHTS.is_file(), f"committed weights missing: {DEFAULT_WEIGHTS}"
    obj = torch.load(DEFAULT_WEIGHTS, map_location="cpu", weights_only=True)
    assert obj["format_version"] == FORMAT_VERSION
    meta = json.loads(obj["meta_json"])
    assert FRESH_ENV_SEED != VAL_ENV_SEED_BASE + meta["seed"]
    assert DEFAULT_WEIGHTS.stat().st_size < 5_000_000
    sidecar = json.loads(DEFAULT_WEIGHTS.with_suffix(".json").read_text())
    assert sidecar["seed"] == meta["seed"]
    assert "hole_error_cm" in sidecar["validation"]["pipeline"]


def test_bad_weight_files_raise_data_file_error(tmp_path: Path) -> None:
    missing = tmp_path / "nope.pt"
    with pytest.raises(DataFileError, match="nope.pt"):
        LearnedDetector(missing)
    garbage = tmp_path / "garbage.pt"
    garbage.write_bytes(b"not a torch file at all")
    with pytest.raises(DataFileError, match="garbage.pt"):
        load_checkpoint(garbage)
    truncated = tmp_path / "truncated.pt"
    data = DEFAULT_WEIGHTS.read_bytes()
    truncated.write_bytes(data[: len(data) // 2])
    with pytest.raises(DataFileError, match="truncated.pt"):
        LearnedDetector(truncated)
    obj = torch.load(DEFAULT_WEIGHTS, map_location="cpu", weights_only=True)
    old = tmp_path / "old_version.pt"
    buffer = io.BytesIO()
    torch.save(dict(obj, format_version=FORMAT_VERSION + 99), buffer)
    old.write_bytes(buffer.getvalue())
    with pytest.raises(DataFileError, match="old_version.pt"):
        LearnedDetector(old)
    tampered = tmp_path / "tampered.pt"
    state = {k: v.clone() for k, v in obj["state_dict"].items()}
    first = sorted(k for k in state if state[k].is_floating_point())[0]
    state[first] += 1.0
    buffer = io.BytesIO()
    torch.save(dict(obj, state_dict=state), buffer)
    tampered.write_bytes(buffer.getvalue())
    with pytest.raises(DataFileError, match="tampered.pt"):
        LearnedDetector(tampered)


def test_config_validation_names_the_field() -> None:
    with pytest.raises(ConfigError, match="epochs"):
        PerceptionTrainingConfig(epochs=0)
    with pytest.raises(ConfigError, match="blob_sigma_cells"):
        PerceptionTrainingConfig(blob_sigma_cells=-1.0)
    with pytest.raises(ConfigError, match="input_downscale"):
        PerceptionTrainingConfig(input_downscale=1.5)  # type: ignore[arg-type]


def test_targets_follow_the_stride_convention() -> None:
    """A target blob, fitted and mapped back with belief_to_image_gaussian, lands on its keypoint."""
    roi, S = (16, 32, 64, 48), 4
    kp = np.full((1, 9, 2), 40.0)
    kp[0, 0] = [37.3, 51.8]
    maps = keypoint_targets(kp, np.ones((1, 9), bool), roi, S, 1.0)  # (1, 9, 12, 16)
    full = np.zeros((9, 240 // S, 320 // S), np.float32)
    full[:, roi[1] // S : roi[1] // S + 12, roi[0] // S : roi[0] // S + 16] = maps[0]
    r, c = np.unravel_index(np.argmax(full[0]), full[0].shape)
    fit = fit_gaussian(full[0], (int(r), int(c)), 5)
    assert fit is not None
    mean_px, _ = belief_to_image_gaussian(fit[0], fit[1], S)
    np.testing.assert_allclose(mean_px, kp[0, 0], atol=0.05)


def test_learned_detector_finds_the_box_in_a_fresh_render(detector: LearnedDetector) -> None:
    env = make_peg_in_hole(use_wrist_camera=False, seed=FRESH_ENV_SEED)
    try:
        env.reset()
        view = env.global_view()
        maps, stride = detector.belief_maps(view)
        assert maps.dtype == np.float32 and maps.shape == (9, -(-240 // stride), -(-320 // stride))
        est = KeypointPoseEstimator(detector, env.box_cuboid()).estimate(
            view, env.S_u, env.prior_region, np.random.default_rng(0)
        )
        error_cm = 100.0 * float(np.linalg.norm(est.mu_hole_world - env.hole_pos_world))
        print(
            f"\nlearned detector, env seed {FRESH_ENV_SEED}: hole error {error_cm:.2f} cm, "
            f"sigma {np.round(100 * est.sigma_hole_m, 2).tolist()} cm, covers S_u: "
            f"{est.S_u_hat.contains_region(env.S_u)}, failed: {est.failed} {est.reason}"
        )
        assert not est.failed, est.reason
        assert error_cm < 10.0
    finally:
        env.close_renderers()
        env.close()


def test_tiny_training_run_writes_a_loadable_checkpoint(tmp_path: Path) -> None:
    cfg = PerceptionTrainingConfig(
        n_train_images=4, n_val_images=2, n_val_trials=1, epochs=1, batch_size=2, channels=8, n_stages=1, seed=3
    )
    out = tmp_path / "tiny.pt"
    figures = train_perception(cfg, out, progress=False)
    assert out.is_file() and out.with_suffix(".json").is_file()
    assert figures["pipeline"]["n_trials"] == 1
    assert np.isfinite(figures["final_train_loss"])
    det = LearnedDetector(out)
    assert det.config == cfg
    maps, stride = det.belief_maps(_blank_view(det))
    assert maps.shape == (9, 240 // stride, 320 // stride)


def _blank_view(det: LearnedDetector) -> GlobalCameraView:

    W, H = det.image_size_px
    return GlobalCameraView(np.zeros((H, W, 3), np.uint8), CameraIntrinsics.from_fovy(45.0, W, H), np.eye(4))
