"""Shared fixtures. Env construction costs about a second, so one env serves a module where it can."""

from __future__ import annotations

import os
import shutil

os.environ.setdefault("MUJOCO_GL", "egl")

from collections.abc import Iterator  # noqa: E402
from pathlib import Path  # noqa: E402
from typing import Any  # noqa: E402

import numpy as np  # noqa: E402
import pytest  # noqa: E402

import guapo_robosuite  # noqa: E402,F401  (registers PegInHole with robosuite and gymnasium)
from guapo_robosuite.environments import PegInHole, make_peg_in_hole  # noqa: E402


def drive_tip_to(env: PegInHole, target_world: np.ndarray, steps: int, gain: float = 0.8) -> dict:
    """Proportional Δx toward a peg-tip target, saturated at 3 cm per step; returns the last info."""
    info: dict = {}
    for _ in range(steps):
        d = (np.asarray(target_world) - env.peg_tip_pos_world) * gain
        n = np.linalg.norm(d)
        if n > 0.03:
            d *= 0.03 / n
        _, _, done, info = env.step(np.clip(d / env.config.action_scale_m, -1, 1))
        if done:
            break
    return info


@pytest.fixture(scope="module")
def env() -> Iterator[PegInHole]:
    e = make_peg_in_hole(seed=0)
    yield e
    e.close_renderers()
    e.close()


@pytest.fixture(scope="module")
def env_no_camera() -> Iterator[PegInHole]:
    e = make_peg_in_hole(seed=0, use_wrist_camera=False)
    yield e
    e.close()


@pytest.fixture(scope="module")
def vae_file(tmp_path_factory: pytest.TempPathFactory) -> str:
    """A β-VAE checkpoint with random weights in train_vae's file format; enough to exercise training."""
    import torch

    from guapo_robosuite.vae import BetaVAE, VAETrainingConfig
    from guapo_robosuite.vae.checkpoint import CHECKPOINT_FORMAT, CHECKPOINT_VERSION

    torch.manual_seed(0)
    cfg = VAETrainingConfig.preset("cpu")
    model = BetaVAE.from_config(cfg)
    path = tmp_path_factory.mktemp("vae") / "vae.pt"
    torch.save({"format": CHECKPOINT_FORMAT, "format_version": CHECKPOINT_VERSION, "state_dict": model.state_dict(),
                "metadata": {"config": cfg.to_dict()}}, path)
    return str(path)


#: The tiny study of :func:`tiny_study`: one seed (the ``tiny`` preset of experiments/study/preset.py).
TINY_STUDY_SEEDS = 1


@pytest.fixture(scope="session")
def tiny_study(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, dict[str, Any]]:
    """``reproduce("tiny", 1, DIR, workers=2)``, run once per pytest session: (DIR, the result dict).

    Shared by the end-to-end, CLI, file-permission and fault tests (about 80 s on two idle cores, so once, not once
    per module). Tests only read it; a test that changes a study works on :func:`tiny_study_copy`.
    """
    from guapo_robosuite.experiments.study import reproduce

    out = tmp_path_factory.mktemp("tiny-study") / "study"
    return out, reproduce("tiny", TINY_STUDY_SEEDS, out, workers=2, progress=False)


@pytest.fixture
def tiny_study_copy(tiny_study: tuple[Path, dict[str, Any]], tmp_path: Path) -> Path:
    """A private copy of the finished :func:`tiny_study` folder (``tmp_path/study``), for a test to change."""
    dst = tmp_path / "study"
    shutil.copytree(tiny_study[0], dst)
    return dst
