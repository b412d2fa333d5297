"""The two documented scale options: π_RL's action scale and the keypoint covariance scale (eq. 1's ε)."""

from __future__ import annotations

import numpy as np
import pytest

from guapo_robosuite.errors import ConfigError
from guapo_robosuite.geometry.regions import BoxRegion
from guapo_robosuite.guapo.switch import HybridController, HybridEnvConfig, Localization
from guapo_robosuite.perception.cuboid import Cuboid
from guapo_robosuite.perception.detectors import KeypointPoseEstimator, SimulatedDetector
from guapo_robosuite.perception.estimate import EstimatorConfig
from guapo_robosuite.training import TrainConfig


def _controller(mode: str, scale: float) -> HybridController:
    c = HybridController(HybridEnvConfig(mode=mode, rl_action_scale=scale))
    region = BoxRegion(np.zeros(3), np.full(3, 0.1), name="S_u_hat")
    c.set_localization(Localization(S_u_hat=region, mu_hole_world=np.zeros(3), source="perception"))
    return c


def test_rl_actions_are_executed_scaled_and_stored_unscaled() -> None:
    inside, outside = np.zeros(3), np.array([0.5, 0.0, 0.5])
    c = _controller("guapo", 0.25)
    executed, replay, rl = c.act(inside, np.array([1.0, -0.4, 0.2]))
    assert rl
    np.testing.assert_allclose(executed, [0.25, -0.1, 0.05])
    np.testing.assert_allclose(replay, [1.0, -0.4, 0.2])
    executed, replay, rl = c.act(outside, np.zeros(3))  # the attractor acts; replay = executed / scale, exactly
    assert not rl
    np.testing.assert_allclose(replay * 0.25, executed)
    assert np.abs(replay).max() > 1.0  # a π_MB step longer than π_RL's range keeps its length and direction
    executed, replay, _ = _controller("sac", 0.5).act(outside, np.array([0.8, 0.0, -1.0]))
    np.testing.assert_allclose(executed, [0.4, 0.0, -0.5])
    np.testing.assert_allclose(replay, [0.8, 0.0, -1.0])


@pytest.mark.parametrize("value", [0.0, 1.5, -0.1, True])
def test_bad_scales_name_the_field(value: object) -> None:
    with pytest.raises(ConfigError, match="rl_action_scale"):
        HybridEnvConfig(rl_action_scale=value)  # type: ignore[arg-type]
    with pytest.raises(ConfigError, match="rl_action_scale"):
        TrainConfig(vae_path="x").replace(rl_action_scale=value)
    with pytest.raises(ConfigError, match="covariance_scale"):
        EstimatorConfig(covariance_scale=-abs(float(value)) if value else 0.0)


def test_covariance_scale_multiplies_the_fitted_covariances() -> None:
    cuboid = Cuboid(np.array([0.14, 0.14, 0.08]), np.array([0.0, 0.0, 0.04]))
    beliefs = np.zeros((9, 60, 80), dtype=np.float32)
    yy, xx = np.mgrid[0:60, 0:80]
    for k in range(9):
        beliefs[k] = np.exp(-((xx - 10 - 5 * k) ** 2 + (yy - 30) ** 2) / (2 * 1.5**2))
    one = KeypointPoseEstimator(SimulatedDetector(cuboid), cuboid, EstimatorConfig()).keypoint_gaussians(beliefs, 4)
    tenth = KeypointPoseEstimator(SimulatedDetector(cuboid), cuboid, EstimatorConfig(covariance_scale=0.1))
    g = tenth.keypoint_gaussians(beliefs, 4)
    np.testing.assert_allclose(g.covs_px, 0.1 * one.covs_px)
    np.testing.assert_allclose(g.means_px, one.means_px)


def test_guapo_pi_mb_uses_the_configured_funnel_slope_and_the_baselines_keep_mb_dope_s() -> None:
    from guapo_robosuite.controllers.attractor import AttractorConfig
    from guapo_robosuite.environments import PegInHoleConfig
    from guapo_robosuite.environments.tasks import task_attractor_config, task_config
    from guapo_robosuite.training import attractor_for

    task = task_config("loose")
    guapo = attractor_for(TrainConfig(vae_path="x", method="guapo").replace(attractor_funnel_slope=0.7), task)
    assert guapo.config.funnel_slope == 0.7
    residual = attractor_for(TrainConfig(vae_path="x", method="residual").replace(attractor_funnel_slope=0.7), task)
    assert residual.config == AttractorConfig(), "the baselines keep MB-DOPE's default attractor on the loose task"
    paper = PegInHoleConfig()  # the default task: the baselines' π_MB takes its tolerances
    residual = attractor_for(TrainConfig(vae_path="x", method="residual"), paper)
    assert residual.config == task_attractor_config(paper) != AttractorConfig()
    with pytest.raises(ConfigError, match="funnel_slope"):
        TrainConfig(vae_path="x").replace(attractor_funnel_slope=0.0)


def test_the_task_decides_pi_rls_range_where_the_run_names_none(vae_file: str, tmp_path) -> None:  # type: ignore[no-untyped-def]
    """``rl_action_scale`` None is the task's (loose's OSC: the whole range; the impedance tiers: 0.3), written into
    the run's record; a number the run names is kept on every task."""
    import json

    from guapo_robosuite.environments.tasks import task_config
    from guapo_robosuite.training import train

    def scale(task: str, **changes: object) -> float | None:
        return TrainConfig(vae_path="x", task=task).replace(**changes).with_task_defaults().switch.rl_action_scale

    assert TrainConfig().switch.rl_action_scale is None
    assert scale(task="loose") == 1.0 and scale(task="paper") == 0.3 and scale(task="tight") == 0.3
    assert scale("loose", rl_action_scale=0.5) == 0.5 == scale("paper", rl_action_scale=0.5)
    assert HybridEnvConfig().for_env(task_config("paper")).rl_action_scale == 0.3
    with pytest.raises(ConfigError, match=r"rl_action_scale is None.*for_env"):  # no task known: no silent range
        HybridController(HybridEnvConfig())
    out = tmp_path / "run"
    train(TrainConfig(method="sac", vae_path=vae_file, iterations=1, episodes_per_iteration=1, horizon=4), out,
          progress=False)
    meta = json.loads(next((out / "checkpoints").iterdir()).joinpath("meta.json").read_text())
    assert meta["config"]["switch"]["rl_action_scale"] == 0.3 and meta["config"]["task"] == "paper"
    train(TrainConfig(method="sac", vae_path=vae_file, iterations=2, episodes_per_iteration=1, horizon=4), out,
          resume=True, progress=False)  # a resume with the same (unresolved) settings is the same run
