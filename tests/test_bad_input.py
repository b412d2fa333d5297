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
        robosuite.make("PegInHole", robots="Baxter")
    with pytest.raises(ConfigError, match="horizon"):
        robosuite.make("PegInHole", robots="Panda", task_config={"horizon": -1})
    # robosuite itself would raise a bare TypeError naming only the first; the package names every one
    with pytest.raises(ConfigError, match=r"\['hole_size', 'use_object_ob'\]"):
        robosuite.make("PegInHole", robots="Panda", use_object_ob=True, hole_size=0.03)
    with pytest.raises(ConfigError, match="control_freq=10 and control_freq_hz=20 name the same rate"):
        robosuite.make("PegInHole", robots="Panda", control_freq=10, control_freq_hz=20)
    with pytest.raises(ConfigError, match="reward_scale must be a positive number or None"):
        robosuite.make("PegInHole", robots="Panda", reward_scale=-1.0)
    with pytest.raises(ConfigError, match="'gripper_types' is set by PegInHole itself"):
        robosuite.make("PegInHole", robots="Panda", gripper_types="PandaGripper")
    for bad, match in (({"camera_heights": 84}, "square"),
                       ({"camera_widths": [64, 84]}, "camera_widths must be one value or a list of 1"),
                       ({"camera_names": "no_such_camera"}, "agentview")):  # the error lists the cameras there are
        with pytest.raises(ConfigError, match=match):
            robosuite.make("PegInHole", robots="Panda", **bad)
    for flag in ("use_camera_obs", "use_object_obs", "ignore_done"):
        with pytest.raises(ConfigError, match=f"{flag} must be a bool, got 'yes'"):
            robosuite.make("PegInHole", robots="Panda", **{flag: "yes"})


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


@pytest.mark.parametrize(
    "pos, yaw, name",
    [
        (np.array([0.0, -0.1, 0.84]), None, "box_yaw_rad"),  # once a TypeError
        (np.array([0.0, -0.1, 0.84]), "0.1", "box_yaw_rad"),
        (np.array([0.0, -0.1, 0.84]), np.nan, "box_yaw_rad"),
        (np.array([0.0, -0.1, 0.84]), 10**309, "box_yaw_rad"),
        (np.array([0.0, -0.1, 0.84]), True, "box_yaw_rad"),
        (None, 0.0, "box_pos_world"),
        ([0.0, 10**309, 0.84], 0.0, "box_pos_world"),
        (np.zeros((1, 3)), 0.0, "box_pos_world"),
    ],
)
def test_set_box_pose_refuses_a_bad_pose_naming_it(env_no_camera: PegInHole, pos: object, yaw: object,
                                                    name: str) -> None:
    env_no_camera.reset()
    before = (env_no_camera.box_pos_world.copy(), env_no_camera.box_yaw_rad)
    with pytest.raises(ConfigError, match=name):
        env_no_camera.set_box_pose(pos, yaw)  # type: ignore[arg-type]
    np.testing.assert_array_equal(env_no_camera.box_pos_world, before[0])
    assert env_no_camera.box_yaw_rad == before[1]
    env_no_camera.set_box_pose(before[0], np.float64(before[1]))  # a NumPy scalar yaw is fine


@pytest.mark.parametrize("name", ["box_x_range_m", "box_y_range_m", "box_yaw_range_rad"])
@pytest.mark.parametrize("value", [0.1, None, (0.1,), (0.0, 0.1, 0.2), ("a", "b"), (0.2, 0.1), (0.0, float("nan")),
                                   (0.0, float("inf")), (0.0, 10**309)],
                         ids=["scalar", "None", "one", "three", "text", "reversed", "nan", "inf", "huge-int"])
def test_calibration_scene_refuses_a_range_that_is_not_a_low_high_pair(name: str, value: object) -> None:
    from guapo_robosuite.perception.detectors import CalibrationScene

    with pytest.raises(ConfigError, match=name):  # once a TypeError or ValueError for the malformed ones
        CalibrationScene(**{name: value})  # type: ignore[arg-type]
    assert getattr(CalibrationScene(**{name: (-0.1, 0.1)}), name) == (-0.1, 0.1)
