"""Bad input gets a clear error that names what was wrong, without crashing MuJoCo."""

from __future__ import annotations

import numpy as np
import pytest
import robosuite

from guapo_robosuite.environments import PegInHole, PegInHoleConfig
from guapo_robosuite.errors import ActionError, ConfigError, EnvStateError


@pytest.mark.parametrize(
    "action, message",
    [
        (np.zeros(2), r"shape \(3,\)"),
        (np.zeros((3, 1)), r"shape \(3,\)"),
        (np.array([0.0, np.nan, 0.0]), "finite"),
        (np.array([np.inf, 0.0, 0.0]), "finite"),
        ("left", "numeric"),
    ],
)
def test_bad_actions_raise_action_error(env_no_camera: PegInHole, action: object, message: str) -> None:
    env_no_camera.reset()
    with pytest.raises(ActionError, match=message):
        env_no_camera.step(action)
    # MuJoCo is untouched: a good action still works afterwards
    obs, _, _, _ = env_no_camera.step(np.zeros(3))
    assert np.all(np.isfinite(obs["robot0_joint_pos"]))


@pytest.mark.parametrize(
    "settings, name",
    [
        ({"hole_width_m": 0.024}, "hole_width_m"),  # not wider than the 2.4 cm peg
        ({"hole_width_m": 0.02}, "hole_width_m"),
        ({"peg_radius_m": -0.01}, "peg_radius_m"),
        ({"box_size_xy_m": 0.0}, "box_size_xy_m"),
        ({"reward_mode": "dense"}, "reward_mode"),
        ({"box_placement": "sometimes"}, "box_placement"),
        ({"horizon": 0}, "horizon"),
        ({"horizon": 10.5}, "horizon"),
        ({"box_x_range_m": (0.2, 0.1)}, "box_x_range_m"),
        ({"goal_depth_m": 0.2}, "goal_depth_m"),
        ({"hole_depth_m": 0.5}, "hole_depth_m"),
        ({"init_qpos": (0.0, 1.0)}, "init_qpos"),
        ({"S_u_half_extents_m": (0.03, -0.03, 0.05)}, "S_u_half_extents_m"),
    ],
)
def test_invalid_env_settings_name_the_parameter(settings: dict, name: str) -> None:
    with pytest.raises(ConfigError, match=name):
        robosuite.make("PegInHole", robots="Panda", **settings)
    with pytest.raises(ConfigError, match=name):
        PegInHoleConfig(**settings)


def test_unknown_setting_and_wrong_robot() -> None:
    with pytest.raises(ConfigError, match="unknown PegInHole setting"):
        PegInHoleConfig().replace(hole_size=0.03)
    with pytest.raises(ConfigError, match="robots"):
        robosuite.make("PegInHole", robots="Sawyer")
    with pytest.raises(ConfigError, match="horizon"):
        robosuite.make("PegInHole", robots="Panda", task_config={"horizon": -1})


def test_shaped_reward_without_estimate_is_a_clear_error() -> None:
    env = robosuite.make("PegInHole", robots="Panda", reward_mode="shaped", use_wrist_camera=False)
    env.reset()
    with pytest.raises(EnvStateError, match="set_S_u_hat"):
        env.step(np.zeros(3))
    env.close()


def test_step_after_the_episode_ended_is_refused() -> None:
    env = robosuite.make("PegInHole", robots="Panda", horizon=2, use_wrist_camera=False)
    env.reset()
    env.step(np.zeros(3))
    _, _, done, info = env.step(np.zeros(3))
    assert done and info["time_limit_reached"]
    with pytest.raises(EnvStateError, match="reset"):
        env.step(np.zeros(3))
    env.close()
