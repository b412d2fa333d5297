"""Shared fixtures. Env construction costs about a second, so one env serves a module where it can."""

from __future__ import annotations

import os

os.environ.setdefault("MUJOCO_GL", "egl")

from collections.abc import Iterator  # noqa: E402

import numpy as np  # noqa: E402
import pytest  # noqa: E402
import robosuite  # noqa: E402

import guapo_robosuite  # noqa: E402,F401  (registers PegInHole)
from guapo_robosuite.environments import PegInHole  # noqa: E402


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
    e = robosuite.make("PegInHole", robots="Panda", seed=0)
    yield e
    e.close_renderers()
    e.close()


@pytest.fixture(scope="module")
def env_no_camera() -> Iterator[PegInHole]:
    e = robosuite.make("PegInHole", robots="Panda", seed=0, use_wrist_camera=False)
    yield e
    e.close()


@pytest.fixture(scope="module")
def vae_file(tmp_path_factory: pytest.TempPathFactory) -> str:
    """A β-VAE checkpoint with random weights in train_vae's file format; enough to exercise training."""
    import torch

    from guapo_robosuite.vae.beta_vae import CHECKPOINT_FORMAT, CHECKPOINT_VERSION, BetaVAE, VAETrainingConfig

    torch.manual_seed(0)
    cfg = VAETrainingConfig.preset("cpu")
    model = BetaVAE.from_config(cfg)
    path = tmp_path_factory.mktemp("vae") / "vae.pt"
    torch.save({"format": CHECKPOINT_FORMAT, "format_version": CHECKPOINT_VERSION, "state_dict": model.state_dict(),
                "metadata": {"config": cfg.to_dict()}}, path)
    return str(path)
