"""A robosuite or gymnasium user's own tools on PegInHole (issue 17), each through the call that user would make.

robosuite's ``GymWrapper``, ``gymnasium.make`` with the shaped reward and SB3, ``robots``, the time limit, the
renderer flags and render modes, robosuite's image convention, robosuite's camera arguments and the opt-in
estimate observation. Real MuJoCo and real rendering throughout; horizons of a few steps.
"""

from __future__ import annotations

import os
import subprocess
import sys

import gymnasium
import mujoco
import numpy as np
import pytest
import robosuite
import robosuite.macros as macros
from gymnasium.wrappers import RenderCollection, TimeLimit
from robosuite.controllers import load_composite_controller_config, load_part_controller_config
from robosuite.utils.camera_utils import get_real_depth_map
from robosuite.wrappers import GymWrapper

from guapo_robosuite.environments import GYM_ENV_ID, HOLE_POS_ESTIMATE_KEY, HOLE_POS_STD_KEY, PegInHoleConfig
from guapo_robosuite.environments.cameras import WRIST_CAMERA
from guapo_robosuite.errors import ConfigError, EnvStateError
from guapo_robosuite.geometry.regions import BoxRegion
from guapo_robosuite.sac.logger import silent_logger

ZERO = np.zeros(3, dtype=np.float32)


def _wrappers(env: gymnasium.Env) -> list[gymnasium.Env]:
    out = [env]
    while isinstance(out[-1], gymnasium.Wrapper):
        out.append(out[-1].env)
    return out


def _camera_depth_m(env, camera: str, row: int, col: int, height: int, width: int) -> float:
    """The z-depth (metres, along the optical axis) of pixel (row, col), top row first, by ray casting in MuJoCo."""
    model, data = env.sim.model._model, env.sim.data._data
    cid = env.sim.model.camera_name2id(camera)
    R = data.cam_xmat[cid].reshape(3, 3)  # camera axes: x right, y up, looking along -z
    f = (height / 2) / np.tan(np.radians(model.cam_fovy[cid]) / 2)
    direction_cam = np.array([(col - (width - 1) / 2) / f, -(row - (height - 1) / 2) / f, -1.0])
    geom = np.zeros(1, dtype=np.int32)
    visual_groups = np.array([0, 1, 1, 1, 0, 0], dtype=np.uint8)  # what the full-scene renderer draws
    return float(mujoco.mj_ray(model, data, data.cam_xpos[cid], R @ direction_cam, visual_groups, 1, -1, geom))


# ------------------------------------------------------------------------------------------------
# 1. robosuite's GymWrapper
# ------------------------------------------------------------------------------------------------
def test_robosuite_gym_wrapper_works_unpatched_and_reports_the_horizon_as_terminated() -> None:
    env = robosuite.make("PegInHole", robots="Panda", horizon=3, use_wrist_camera=False, seed=0)
    try:
        assert env.reward_scale == 1.0  # robosuite's meaning: PegInHole's rewards are unscaled
        g = GymWrapper(env)
        assert g.keys == ["object-state", "robot0_proprio-state"] and g.reward_range == (0, 1.0)
        obs, _ = g.reset()
        assert obs.shape == g.observation_space.shape
        np.testing.assert_allclose(obs[:3], env.peg_tip_pos_world)  # object-state (the peg tip) comes first
        flags = [g.step(np.zeros(3))[2:4] for _ in range(3)]
        assert flags == [(False, False), (False, False), (True, False)]  # robosuite's convention: terminated
    finally:
        env.close()
    env = robosuite.make("PegInHole", robots="Panda", horizon=2, seed=0)  # the wrist camera: use_camera_obs
    try:
        assert env.use_camera_obs is True and env.camera_names == [WRIST_CAMERA]
        g = GymWrapper(env, flatten_obs=False)
        assert set(g.observation_space.spaces) == {"object-state", f"{WRIST_CAMERA}_image", "robot0_proprio-state"}
        obs, _ = g.reset()
        assert obs[f"{WRIST_CAMERA}_image"].shape == (64, 64, 3) and obs[f"{WRIST_CAMERA}_image"].dtype == np.uint8
    finally:
        env.close_renderers()
        env.close()


def test_robosuites_argument_names_and_controller_configs_keep_robosuites_meaning() -> None:
    env = robosuite.make("PegInHole", robots="Panda", control_freq=10, reward_scale=2.5, use_camera_obs=False,
                         horizon=3, seed=0)
    try:
        assert env.control_freq == 10 and env.config.control_freq_hz == 10
        env.reset()
        assert env.step(np.zeros(3))[1] == -2.5 and env.reward_scale == 2.5  # sparse -1 per step, scaled
        assert GymWrapper(env).reward_range == (0, 2.5)
    finally:
        env.close()
    basic = load_composite_controller_config(controller="BASIC", robot="Panda")
    with pytest.raises(ConfigError, match="arm is 'OSC_POSE': pass lean_control=False"):
        robosuite.make("PegInHole", robots="Panda", controller_configs=basic, use_camera_obs=False)
    configs = ((basic, False, 6), (load_part_controller_config(default_controller="OSC_POSE"), False, 6),
               (load_part_controller_config(default_controller="OSC_POSITION"), True, 3))
    for config, lean, dim in configs:  # robosuite's composite and part configs, the latter put on the arm
        env = robosuite.make("PegInHole", robots="Panda", controller_configs=config, lean_control=lean,
                             use_camera_obs=False, horizon=20, seed=0)
        try:
            env.reset()
            assert env.action_spec[0].shape == (dim,)
            start = env.peg_tip_pos_world.copy()
            for _ in range(10):
                env.step(np.r_[0.0, 0.0, 1.0, np.zeros(dim - 3)])  # up
            assert env.peg_tip_pos_world[2] > start[2] + 0.02, (config.get("type"), lean)
        finally:
            env.close()


# ------------------------------------------------------------------------------------------------
# 2. the shaped reward through gymnasium.make and SB3
# ------------------------------------------------------------------------------------------------
def test_shaped_reward_works_with_gymnasium_make_and_sb3() -> None:
    from stable_baselines3 import SAC
    from stable_baselines3.common.env_checker import check_env

    g = gymnasium.make(GYM_ENV_ID, reward_mode="shaped", S_u_hat_source="true", horizon=3, use_wrist_camera=False,
                       seed=0)
    try:
        env = g.unwrapped.env
        g.reset(seed=1)
        first_hole = env.hole_pos_world.copy()
        np.testing.assert_allclose(env.S_u_hat.center_world, first_hole)  # the true S_u, filled at reset
        np.testing.assert_allclose(env.S_u_hat.half_extents_m, env.config.S_u_half_extents_m)
        _, reward, *_ = g.step(ZERO)
        assert reward == pytest.approx(-np.linalg.norm(env.peg_tip_pos_world - first_hole))  # the tip starts 30 cm off
        g.reset(seed=2)  # a new box: a new Ŝ_u
        assert np.linalg.norm(env.hole_pos_world - first_hole) > 1e-3
        np.testing.assert_allclose(env.S_u_hat.center_world, env.hole_pos_world)
        check_env(g.unwrapped, warn=False)
        model = SAC("MultiInputPolicy", g, learning_starts=2, batch_size=4, buffer_size=16, seed=0, device="cpu")
        model.set_logger(silent_logger())  # SB3's own logger would leave an empty folder in the temp dir
        model.learn(total_timesteps=7)  # three episodes, two resets by SB3 itself, gradient steps included
        assert model.num_timesteps == 7
    finally:
        g.close()

    g = gymnasium.make(GYM_ENV_ID, reward_mode="shaped", S_u_hat_source="simulated_perception", horizon=2,
                       use_wrist_camera=False, seed=0)
    try:
        env = g.unwrapped.env
        g.reset(seed=3)
        assert env.pose_estimate is not None and env.S_u_hat is env.pose_estimate.S_u_hat
        _, reward, *_ = g.step(ZERO)
        tip = env.peg_tip_pos_world
        expected = 0.0 if env.S_u_hat.contains(tip) else -np.linalg.norm(tip - env.pose_estimate.mu_hole_world)
        assert reward == pytest.approx(expected)
    finally:
        g.close()

    g = gymnasium.make(GYM_ENV_ID, reward_mode="shaped", horizon=2, use_wrist_camera=False)  # 'manual': no Ŝ_u
    try:
        g.reset()
        with pytest.raises(EnvStateError, match="S_u_hat_source='true' or 'simulated_perception'"):
            g.step(ZERO)
    finally:
        g.close()
    with pytest.raises(ConfigError, match="S_u_hat_source must be one of"):
        PegInHoleConfig(S_u_hat_source="perfect")
    with pytest.raises(ConfigError, match="S_u_hat_source='simulated_perception'.*has_offscreen_renderer=False"):
        robosuite.make("PegInHole", robots="Panda", use_camera_obs=False, has_offscreen_renderer=False,
                       S_u_hat_source="simulated_perception")


# ------------------------------------------------------------------------------------------------
# 3. robots through gymnasium.make
# ------------------------------------------------------------------------------------------------
def test_gymnasium_make_passes_robots_on() -> None:
    for robots in ("Panda", ["Panda"]):
        g = gymnasium.make(GYM_ENV_ID, robots=robots, horizon=2, use_wrist_camera=False)
        try:
            assert [type(r.robot_model).__name__ for r in g.unwrapped.env.robots] == ["Panda"]
        finally:
            g.close()
    with pytest.raises(ConfigError, match="robots"):  # reaches PegInHole's own check, not a TypeError
        gymnasium.make(GYM_ENV_ID, robots="NoSuchArm", use_wrist_camera=False)


# ------------------------------------------------------------------------------------------------
# 4. the time limit
# ------------------------------------------------------------------------------------------------
def test_gymnasium_spec_carries_the_horizon_and_time_limits_agree() -> None:
    g = gymnasium.make(GYM_ENV_ID, use_wrist_camera=False)
    try:
        assert g.spec.max_episode_steps == g.unwrapped.env.horizon == PegInHoleConfig().horizon
    finally:
        g.close()
    g = gymnasium.make(GYM_ENV_ID, horizon=4, use_wrist_camera=False)
    try:
        assert g.spec.max_episode_steps == 4 and g.unwrapped.env.horizon == 4
        assert not any(isinstance(w, TimeLimit) for w in _wrappers(g))  # the env's own truncation, no second one
        for _ in range(2):  # two episodes: truncated exactly at the horizon, never terminated
            g.reset()
            flags = [g.step(ZERO)[2:4] for _ in range(4)]
            assert flags == [(False, False)] * 3 + [(False, True)]
    finally:
        g.close()
    g = gymnasium.make(GYM_ENV_ID, horizon=4, max_episode_steps=2, use_wrist_camera=False)  # gymnasium's own, shorter
    try:
        assert g.spec.max_episode_steps == 2
        g.reset()
        assert [g.step(ZERO)[2:4] for _ in range(2)] == [(False, False), (False, True)]
        g.reset()  # the TimeLimit's time-out leaves the env ready for the next episode
        assert g.step(ZERO)[2:4] == (False, False)
    finally:
        g.close()


# ------------------------------------------------------------------------------------------------
# 5. renderer flags and render modes
# ------------------------------------------------------------------------------------------------
def test_renderer_flags_and_render_modes_do_what_they_say_or_refuse(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    if sys.platform.startswith("linux"):
        with pytest.raises(ConfigError, match="has_renderer=True.*no display"):
            robosuite.make("PegInHole", robots="Panda", has_renderer=True, use_wrist_camera=False)
    with pytest.raises(ConfigError, match="has_offscreen_renderer=False leaves no renderer.*use_camera_obs=False"):
        robosuite.make("PegInHole", robots="Panda", has_offscreen_renderer=False)  # the wrist camera is on by default
    env = robosuite.make("PegInHole", robots="Panda", has_offscreen_renderer=False, use_camera_obs=False, horizon=2)
    try:
        obs = env.reset()
        assert not [k for k in obs if k.endswith("_image")]
        env.step(np.zeros(3))
        with pytest.raises(EnvStateError, match="has_offscreen_renderer=False"):
            env.render_global()
        with pytest.raises(ConfigError, match="render_mode='rgb_array'.*has_offscreen_renderer=False"):
            gymnasium.make(GYM_ENV_ID, render_mode="rgb_array", has_offscreen_renderer=False, use_camera_obs=False)
        for given in ({}, {"render_mode": None}):  # the default follows the renderer flags
            g = gymnasium.make(GYM_ENV_ID, **given, has_offscreen_renderer=False, use_camera_obs=False, horizon=2)
            assert g.render_mode is None and g.unwrapped.render_mode is None
            g.reset()
            assert g.render() is None  # gymnasium's convention for no render mode
            g.close()
    finally:
        env.close()
    with pytest.raises(ConfigError, match="render_mode='human'.*HumanRendering"):
        gymnasium.make(GYM_ENV_ID, render_mode="human", use_wrist_camera=False)
    g = gymnasium.make(GYM_ENV_ID, horizon=2, use_wrist_camera=False)
    try:
        assert g.render_mode == "rgb_array"
        g.reset()
        assert g.render().shape == (240, 320, 3)
    finally:
        g.close()
    g = gymnasium.make(GYM_ENV_ID, render_mode="rgb_array_list", horizon=2, use_wrist_camera=False)
    try:
        assert any(isinstance(w, RenderCollection) for w in _wrappers(g))
        g.reset()
        g.step(ZERO)
        frames = g.render()
        assert len(frames) == 2 and all(f.shape == (240, 320, 3) and f.dtype == np.uint8 for f in frames)
    finally:
        g.close()


# ------------------------------------------------------------------------------------------------
# 6. robosuite's image convention
# ------------------------------------------------------------------------------------------------
def test_import_leaves_robosuites_image_convention_alone() -> None:
    code = ("import robosuite.macros as m; before = m.IMAGE_CONVENTION; import guapo_robosuite; "
            "print('CONVENTION', before, m.IMAGE_CONVENTION)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300, check=True,
                         env={**os.environ, "MUJOCO_GL": os.environ.get("MUJOCO_GL", "egl")})
    line = [ln for ln in out.stdout.splitlines() if ln.startswith("CONVENTION")][-1]
    _, before, after = line.split()
    assert after == before
    assert macros.IMAGE_CONVENTION == before  # this process imported guapo_robosuite (conftest) and made PegInHoles


def test_peg_in_hole_images_are_top_row_first_whatever_the_convention(monkeypatch: pytest.MonkeyPatch) -> None:
    h, w = 33, 41
    env = robosuite.make("PegInHole", robots="Panda", horizon=2, seed=0, camera_names=["agentview", WRIST_CAMERA],
                         camera_heights=[h, 64], camera_widths=[w, 64], camera_depths=[True, False])
    try:
        env.reset()
        frames = {}
        for convention in ("opengl", "opencv"):
            monkeypatch.setattr(macros, "IMAGE_CONVENTION", convention)
            frames[convention] = env._get_observations(force_update=True)
        for key in ("agentview_image", "agentview_depth", f"{WRIST_CAMERA}_image"):
            np.testing.assert_array_equal(frames["opengl"][key], frames["opencv"][key])
        depth = get_real_depth_map(env.sim, frames["opencv"]["agentview_depth"])[..., 0]
        for row in (2, h - 3):  # the depth map's top row is the top of the view
            assert depth[row, w // 2] == pytest.approx(_camera_depth_m(env, "agentview", row, w // 2, h, w), abs=2e-3)
        assert depth[2, w // 2] > depth[h - 3, w // 2] + 0.1  # agentview looks down at the table: the top is farther
    finally:
        env.close_renderers()
        env.close()


# ------------------------------------------------------------------------------------------------
# 7. robosuite's camera arguments
# ------------------------------------------------------------------------------------------------
def test_robosuite_camera_arguments_keep_their_meaning() -> None:
    env = robosuite.make("PegInHole", robots="Panda", horizon=2, seed=0,
                         camera_names=["agentview", "frontview", WRIST_CAMERA], camera_heights=[49, 40, 32],
                         camera_widths=[65, 56, 32], camera_depths=[True, False, True])
    try:
        assert env.use_camera_obs and env.camera_names == ["agentview", "frontview", WRIST_CAMERA]
        assert env.camera_heights == [49, 40, 32] and env.camera_depths == [True, False, True]
        assert env.config.wrist_camera_size_px == 32 and env.config.use_wrist_camera
        for obs in (env.reset(), env.step(np.zeros(3))[0]):
            shapes = {k: (v.shape, v.dtype) for k, v in obs.items() if k.endswith(("_image", "_depth"))}
            assert shapes == {
                "agentview_image": ((49, 65, 3), np.uint8), "agentview_depth": ((49, 65, 1), np.float32),
                "frontview_image": ((40, 56, 3), np.uint8),
                f"{WRIST_CAMERA}_image": ((32, 32, 3), np.uint8), f"{WRIST_CAMERA}_depth": ((32, 32, 1), np.float32)}
            for key in ("agentview_depth", f"{WRIST_CAMERA}_depth"):
                assert 0.0 <= obs[key].min() and obs[key].max() <= 1.0  # robosuite's normalised depth buffer
        metres = get_real_depth_map(env.sim, obs["agentview_depth"])[24, 32, 0]  # the centre pixel, on the axis
        assert metres == pytest.approx(_camera_depth_m(env, "agentview", 24, 32, 49, 65), abs=2e-3)
        assert obs["frontview_image"].std() > 10  # a rendered scene, not a blank frame
        assert env._renderer(WRIST_CAMERA, 32, 32).lean and not env._renderer("agentview", 65, 49).lean
    finally:
        env.close_renderers()
        env.close()
    # robomimic's dataset_states_to_obs style: one size for every camera, use_camera_obs passed
    env = robosuite.make("PegInHole", robots="Panda", horizon=2, use_camera_obs=True, camera_depths=False,
                         camera_names=["agentview", WRIST_CAMERA], camera_heights=24, camera_widths=24)
    try:
        obs = env.reset()
        assert obs["agentview_image"].shape == obs[f"{WRIST_CAMERA}_image"].shape == (24, 24, 3)
        assert env.config.wrist_camera_size_px == 24 and env.render_wrist().shape == (24, 24, 3)
    finally:
        env.close_renderers()
        env.close()
    env = robosuite.make("PegInHole", robots="Panda", horizon=2)  # default: the wrist camera only, lean, 64 px
    try:
        obs = env.reset()
        assert [k for k in obs if k.endswith(("_image", "_depth"))] == [f"{WRIST_CAMERA}_image"]
        assert list(env._renderers._renderers) == [(WRIST_CAMERA, 64, 64, True, None)]  # no other camera drawn
        context = env.sim._render_context_offscreen
        assert not context.made  # robosuite's own render context: made only when something renders through it
    finally:
        env.close_renderers()
        env.close()
    bad = [({"camera_names": "all-robotview"}, "'all-<name>' camera groups are not supported"),
           ({"camera_names": ["agentview", "agentview"]}, "must not repeat"),
           ({"camera_heights": 48}, r"square.*48 x 64"),
           ({"camera_widths": [64, 84]}, r"camera_widths must be one value or a list of 1"),
           ({"camera_heights": 0}, "camera_heights must be a positive integer"),
           ({"camera_depths": "yes"}, "camera_depths must be a bool"),
           ({"camera_segmentations": "instance"}, "camera_segmentations must be None"),
           ({"camera_names": WRIST_CAMERA, "use_wrist_camera": False}, "use_wrist_camera=False contradicts"),
           ({"camera_names": "nocam"}, r"\['nocam'\] are not cameras of PegInHole.*'agentview'")]
    for kwargs, match in bad:
        with pytest.raises(ConfigError, match=match):
            robosuite.make("PegInHole", robots="Panda", **kwargs)


# ------------------------------------------------------------------------------------------------
# 8. the estimate observation
# ------------------------------------------------------------------------------------------------
def test_robosuites_sim_render_draws_the_scene_between_the_envs_own_frames() -> None:
    """``env.sim.render`` (robosuite's off-screen context, made on first use) draws the scene, also after the env's
    wrist renderer, with its own GL context, has drawn a frame; robosuite's geom groups (visual meshes, no collision
    meshes) hold, and the env's frames are unchanged by it."""
    env = robosuite.make("PegInHole", robots="Panda", horizon=4, seed=0)
    try:
        wrist = env.reset()[f"{WRIST_CAMERA}_image"]
        first = env.sim.render(64, 48, camera_name="frontview")
        assert env.sim._render_context_offscreen.made and first.shape == (48, 64, 3) and first.std() > 10
        assert env.sim._render_context_offscreen.vopt.geomgroup[0] == 0  # robosuite's render_collision_mesh=False
        assert np.array_equal(env.render_wrist(), wrist)  # the wrist frame is drawn in its own context as before
        assert np.array_equal(env.sim.render(64, 48, camera_name="frontview"), first)
    finally:
        env.close_renderers()
        env.close()


def test_estimate_observation_is_opt_in_and_holds_the_envs_estimate() -> None:
    env = robosuite.make("PegInHole", robots="Panda", horizon=3, use_wrist_camera=False, seed=0,
                         estimate_observation=True, S_u_hat_source="simulated_perception")
    try:
        obs = env.reset()
        est = env.pose_estimate
        assert est is not None and not est.failed
        np.testing.assert_allclose(obs[HOLE_POS_ESTIMATE_KEY], est.mu_hole_world)
        np.testing.assert_allclose(obs[HOLE_POS_STD_KEY], est.sigma_hole_m)
        np.testing.assert_allclose(obs["estimate-state"], np.concatenate([est.mu_hole_world, est.sigma_hole_m]))
        assert np.all(np.abs(est.mu_hole_world - env.hole_pos_world) < 3 * est.sigma_hole_m + 0.02)
        first = obs[HOLE_POS_ESTIMATE_KEY].copy()
        obs = env.reset()  # a new box and a new estimate
        assert np.linalg.norm(obs[HOLE_POS_ESTIMATE_KEY] - first) > 1e-3
    finally:
        env.close_renderers()
        env.close()
    env = robosuite.make("PegInHole", robots="Panda", horizon=3, use_wrist_camera=False, estimate_observation=True)
    try:  # 'manual': the prior until set_S_u_hat, then the region's centre and its widening beyond S_u
        obs = env.reset()
        np.testing.assert_allclose(obs[HOLE_POS_ESTIMATE_KEY], env.prior_region.center_world)
        np.testing.assert_allclose(obs[HOLE_POS_STD_KEY], env.prior_region.half_extents_m)
        widening = np.array([0.004, 0.005, 0.006])
        centre = env.hole_pos_world + np.array([0.01, -0.01, 0.0])
        env.set_S_u_hat(BoxRegion(centre, np.array(env.config.S_u_half_extents_m) + widening, 0.0, name="S_u_hat"))
        obs = env.step(np.zeros(3))[0]
        np.testing.assert_allclose(obs[HOLE_POS_ESTIMATE_KEY], centre)
        np.testing.assert_allclose(obs[HOLE_POS_STD_KEY], widening, atol=1e-12)
    finally:
        env.close()
    g = gymnasium.make(GYM_ENV_ID, horizon=2, use_wrist_camera=False, estimate_observation=True, S_u_hat_source="true")
    try:
        obs, _ = g.reset(seed=4)
        np.testing.assert_allclose(obs[HOLE_POS_ESTIMATE_KEY], g.unwrapped.env.hole_pos_world, atol=1e-6)
        np.testing.assert_array_equal(obs[HOLE_POS_STD_KEY], np.zeros(3, dtype=np.float32))
    finally:
        g.close()
    env = robosuite.make("PegInHole", robots="Panda", horizon=2, use_wrist_camera=False)  # off by default
    try:
        assert not {HOLE_POS_ESTIMATE_KEY, HOLE_POS_STD_KEY, "estimate-state"} & set(env.reset())
    finally:
        env.close()
    with pytest.raises(ConfigError, match="estimate_observation must be a bool"):
        PegInHoleConfig(estimate_observation="yes")


def test_robosuites_reward_shaping_argument_means_the_shaped_reward() -> None:
    """robomimic passes ``reward_shaping=`` (robosuite's dense-reward flag); it maps onto ``reward_mode``."""
    env = robosuite.make("PegInHole", robots="Panda", horizon=20, reward_shaping=True, use_wrist_camera=False)
    assert (env.config.reward_mode, env.config.S_u_hat_source) == ("shaped", "true")
    env.reset()
    _, reward, _, _ = env.step(np.zeros(3))
    tip_to_hole = float(np.linalg.norm(env.peg_tip_pos_world - env.hole_pos_world))
    assert reward < 0 and tip_to_hole > 0.05  # −distance to μ̂_hole outside Ŝ_u, the true hole with "true"
    env.close()
    sparse = robosuite.make("PegInHole", robots="Panda", horizon=20, reward_shaping=False, use_wrist_camera=False)
    assert sparse.config.reward_mode == "sparse"
    sparse.close()
    with pytest.raises(ConfigError, match="pass one of them"):
        robosuite.make("PegInHole", robots="Panda", reward_shaping=True, reward_mode="sparse")
    with pytest.raises(ConfigError, match="reward_shaping must be a bool"):
        robosuite.make("PegInHole", robots="Panda", reward_shaping="yes")
