"""Registration, spaces, dtypes, the gymnasium interface and seeding of PegInHole."""

from __future__ import annotations

import numpy as np
import pytest
import robosuite
from gymnasium.utils.env_checker import check_env as gym_check_env
from stable_baselines3.common.env_checker import check_env as sb3_check_env

from guapo_robosuite.environments import DEFAULT_OBS_KEYS, WRIST_IMAGE_KEY, PegInHole, PegInHoleGymEnv, make_peg_in_hole
from guapo_robosuite.environments.task import goal_region, uncertain_region


def test_registered_with_robosuite_and_defaults_to_paper_setting(env: PegInHole) -> None:
    assert "PegInHole" in robosuite.ALL_ENVIRONMENTS
    assert isinstance(env, PegInHole)
    assert env.action_dim == 3
    assert env.horizon == 1000
    assert env.control_freq == 20
    arm = env.robots[0].part_controllers["right"]
    assert arm.name == "CARTESIAN_IMPEDANCE"  # the default task is the paper tier
    assert env.config.clearance_m == pytest.approx(0.004)
    assert env.config.hole_depth_m >= 0.04


def test_reset_and_step_shapes_and_dtypes(env: PegInHole) -> None:
    obs = env.reset()
    assert obs["robot0_joint_pos"].shape == (7,)
    assert obs["robot0_joint_vel"].shape == (7,)
    assert obs["robot0_eef_pos"].shape == (3,)
    assert obs["peg_tip_pos"].shape == (3,)
    img = obs[WRIST_IMAGE_KEY]
    assert img.shape == (64, 64, 3) and img.dtype == np.uint8
    assert img.std() > 5.0, "the wrist image must show something, not a blank frame"
    obs, reward, done, info = env.step(np.zeros(3))
    assert reward == -1.0 and not done
    for key in ("is_success", "in_S_u", "in_S_u_hat", "hole_pos_world"):
        assert key in info
    assert info["in_S_u_hat"] is None
    np.testing.assert_allclose(info["hole_pos_world"], env.hole_pos_world)


def test_global_camera_image_and_pose(env: PegInHole) -> None:
    env.reset()
    img = env.render_global()
    assert img.shape == (240, 320, 3) and img.dtype == np.uint8
    pos, xmat, fovy = env.global_camera_pose()
    assert pos.shape == (3,) and xmat.shape == (3, 3) and fovy == pytest.approx(45.0)
    # the camera looks along its -z axis; the table centre lies in front of it
    forward = -xmat[:, 2]
    to_table = np.array([0.0, -0.1, 0.8]) - pos
    assert forward @ to_table / np.linalg.norm(to_table) > 0.99


def test_start_is_far_from_the_hole(env: PegInHole) -> None:
    for _ in range(5):
        env.reset()
        assert np.linalg.norm(env.peg_tip_pos_world - env.hole_pos_world) >= 0.30


def test_same_seed_same_box_and_trajectory() -> None:
    actions = np.random.default_rng(3).uniform(-1, 1, size=(15, 3))
    runs = []
    for _ in range(2):
        e = make_peg_in_hole(seed=11, use_wrist_camera=False)
        e.reset()
        box = (e.box_pos_world.copy(), e.box_yaw_rad)
        tips = [e.step(a)[0]["peg_tip_pos"].copy() for a in actions]
        runs.append((box, np.array(tips)))
        e.close()
    (b0, t0), (b1, t1) = runs
    np.testing.assert_array_equal(b0[0], b1[0])
    assert b0[1] == b1[1]
    np.testing.assert_array_equal(t0, t1)


def test_random_placement_moves_the_box_and_fixed_keeps_it() -> None:
    e = make_peg_in_hole(seed=5, use_wrist_camera=False)
    poses = []
    for _ in range(3):
        e.reset()
        poses.append(e.box_pos_world.copy())
    assert not np.allclose(poses[0], poses[1])
    c = e.config
    for p in poses:
        assert c.box_x_range_m[0] <= p[0] <= c.box_x_range_m[1]
        assert c.box_y_range_m[0] <= p[1] <= c.box_y_range_m[1]
    e.close()
    f = make_peg_in_hole(seed=5, use_wrist_camera=False, box_placement="fixed")
    fixed = []
    for _ in range(3):
        f.reset()
        fixed.append(f.box_pos_world.copy())
    np.testing.assert_array_equal(fixed[0], fixed[1])
    np.testing.assert_array_equal(fixed[0], fixed[2])
    f.close()


def test_gym_env_passes_both_checkers_and_reports_truncation() -> None:
    g = PegInHoleGymEnv(horizon=5, seed=0)
    gym_check_env(g, skip_render_check=True)
    sb3_check_env(g, warn=False)
    obs, info = g.reset(seed=1)
    assert set(obs) == set(DEFAULT_OBS_KEYS)
    assert obs["robot0_joint_pos"].dtype == np.float32
    assert obs[WRIST_IMAGE_KEY].dtype == np.uint8
    flags = []
    for _ in range(5):
        _, reward, terminated, truncated, info = g.step(np.zeros(3, dtype=np.float32))
        flags.append((terminated, truncated))
    assert flags[-1] == (False, True), "the horizon is a truncation, never a termination"
    assert all(f == (False, False) for f in flags[:-1])
    g.close()


def test_gym_reset_seed_reproduces_box_pose() -> None:
    g = PegInHoleGymEnv(seed=0, use_wrist_camera=False, obs_keys=("robot0_joint_pos", "peg_tip_pos"))
    g.reset(seed=42)
    first = g.env.box_pos_world.copy()
    g.reset(seed=7)
    g.reset(seed=42)
    np.testing.assert_array_equal(first, g.env.box_pos_world)
    g.close()


def test_gymnasium_make_builds_the_gym_env_from_robosuite_kwargs() -> None:
    import gymnasium

    from guapo_robosuite.environments import GYM_ENV_ID
    from guapo_robosuite.errors import ConfigError

    g = gymnasium.make(GYM_ENV_ID, horizon=3, use_wrist_camera=False, obs_keys=("robot0_joint_pos", "peg_tip_pos"))
    try:
        assert isinstance(g.unwrapped, PegInHoleGymEnv) and g.unwrapped.env.horizon == 3
        g.reset(seed=5)
        for _ in range(3):
            _, _, terminated, truncated, _ = g.step(np.zeros(3, dtype=np.float32))
        assert (terminated, truncated) == (False, True)
        assert g.render().shape == (240, 320, 3)
    finally:
        g.close()
    with pytest.raises(ConfigError, match="render_mode must be 'rgb_array' or None, got 'ansi'"):
        PegInHoleGymEnv(render_mode="ansi", use_wrist_camera=False)
    with pytest.raises(ConfigError, match="ignore_done=True"):
        PegInHoleGymEnv(ignore_done=True, use_wrist_camera=False)


def test_robosuite_task_flags_keep_their_robosuite_meaning() -> None:
    """use_camera_obs / use_object_obs / ignore_done, which robomimic's EnvRobosuite always passes."""
    env = make_peg_in_hole(horizon=5, use_camera_obs=False, use_object_obs=False, ignore_done=True)
    try:
        assert env.config.use_wrist_camera is False  # use_camera_obs sets the config field
        obs = env.reset()
        assert WRIST_IMAGE_KEY not in obs and "object-state" not in obs and "peg_tip_pos" not in obs
        for _ in range(8):  # past the horizon: ignore_done never ends the episode and reports no time-out
            obs, _, done, info = env.step(np.zeros(3))
            assert done is False and info["time_limit_reached"] is False
        assert env.timestep == 8
    finally:
        env.close()
    env = make_peg_in_hole(horizon=5, use_wrist_camera=False)
    try:
        obs = env.reset()
        np.testing.assert_array_equal(obs["object-state"], env.peg_tip_pos_world)  # the default keeps object obs
        for _ in range(5):
            obs, _, done, info = env.step(np.zeros(3))
        assert done is True and info["time_limit_reached"] is True
    finally:
        env.close()


def test_make_peg_in_hole_is_robosuite_make_with_the_packages_choices() -> None:
    """``make_peg_in_hole(config, **kw)`` builds the env ``robosuite.make("PegInHole", robots="Panda", ...)`` does
    (users keep the latter): same class, arm, config and seeded box pose; a config given as task_config= is refused."""
    from guapo_robosuite.environments import PegInHoleConfig
    from guapo_robosuite.errors import ConfigError

    config = PegInHoleConfig(horizon=7, use_wrist_camera=False)
    ours = make_peg_in_hole(config, seed=13, box_placement="fixed")
    theirs = robosuite.make("PegInHole", robots="Panda", task_config=config, seed=13, box_placement="fixed")
    try:
        assert type(ours) is type(theirs) and ours.robots[0].name == theirs.robots[0].name == "Panda"
        assert ours.config == theirs.config and ours.config.horizon == 7 and ours.config.box_placement == "fixed"
        ours.reset()
        theirs.reset()
        np.testing.assert_array_equal(ours.box_pos_world, theirs.box_pos_world)
        assert ours.box_yaw_rad == theirs.box_yaw_rad
    finally:
        for e in (ours, theirs):
            e.close()
    with pytest.raises(ConfigError, match="task_config"):
        make_peg_in_hole(task_config=config)


def test_the_task_regions_follow_the_box_and_cannot_be_changed(env_no_camera: PegInHole) -> None:
    """S_u and S_g are made once per box pose (read at every step), are those of the pose the box has, and are
    read-only, so a caller cannot change the shared regions."""
    env = env_no_camera
    env.reset()
    s_u, s_g = env.S_u, env.S_g
    assert env.S_u is s_u and env.S_g is s_g
    assert s_u == uncertain_region(env.config, env.hole_pos_world)
    assert s_g == goal_region(env.config, env.hole_pos_world, env.box_yaw_rad)
    for array in (s_u.center_world, s_g.half_extents_m):
        with pytest.raises(ValueError, match="read-only"):
            array[0] = 0.0
    env.set_box_pose(env.box_pos_world + np.array([0.01, -0.02, 0.0]), env.box_yaw_rad + 0.3)
    assert env.S_g != s_g and env.S_g == goal_region(env.config, env.hole_pos_world, env.box_yaw_rad)
    assert env.S_u != s_u and env.S_u == uncertain_region(env.config, env.hole_pos_world)
    env.reset()  # the next episode's pose
    assert env.S_g == goal_region(env.config, env.hole_pos_world, env.box_yaw_rad)
