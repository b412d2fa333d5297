"""Contact physics of the peg and the hole, and the lean OSC path against robosuite's controller."""

from __future__ import annotations

import mujoco
import numpy as np
import robosuite

from guapo_robosuite.environments import PegInHole
from tests.conftest import drive_tip_to


def _hover_then(env: PegInHole, offset_xy: np.ndarray) -> None:
    hole = env.hole_pos_world
    drive_tip_to(env, hole + np.array([offset_xy[0], offset_xy[1], 0.06]), steps=80)
    drive_tip_to(env, hole + np.array([offset_xy[0], offset_xy[1], 0.01]), steps=30)


def test_peg_pressed_down_beside_the_hole_stays_on_the_rim(env_no_camera: PegInHole) -> None:
    env = env_no_camera
    env.reset()
    top_z = env.hole_pos_world[2]
    _hover_then(env, np.array([0.035, 0.0]))
    # command the tip 1 cm below the top surface, beside the hole, and hold it there
    target = env.hole_pos_world + np.array([0.035, 0.0, -0.01])
    for _ in range(40):
        drive_tip_to(env, target, steps=1)
        assert env.peg_tip_pos_world[2] >= top_z - 0.002
    assert not env._check_success()


def test_peg_off_by_more_than_the_clearance_jams_on_the_rim(env_no_camera: PegInHole) -> None:
    env = env_no_camera
    env.reset()
    top_z = env.hole_pos_world[2]
    off = env.config.hole_width_m / 2 + 0.004  # tip centre just outside the opening: the peg overlaps the rim
    _hover_then(env, np.array([0.0, off]))
    info = drive_tip_to(env, env.hole_pos_world + np.array([0.0, off, -0.03]), steps=40, gain=0.5)
    assert not info.get("is_success", False)
    assert env.peg_tip_pos_world[2] >= top_z - 0.004


def test_aligned_peg_inserts_to_the_goal_depth(env_no_camera: PegInHole) -> None:
    env = env_no_camera
    env.reset()
    _hover_then(env, np.zeros(2))
    info = drive_tip_to(env, env.hole_pos_world - np.array([0.0, 0.0, 0.05]), steps=80)
    assert info["is_success"]
    depth = env.hole_pos_world[2] - env.peg_tip_pos_world[2]
    assert depth >= env.config.goal_depth_m
    assert env.done, "the episode ends on success"


def test_lean_osc_matches_robosuite_controller_over_random_states() -> None:
    env = robosuite.make("PegInHole", robots="Panda", seed=0, use_wrist_camera=False)
    env.reset()
    robot = env.robots[0]
    lean = env._lean_osc
    assert lean is not None
    model, data = env.sim.model._model, env.sim.data._data
    idx = np.asarray(robot._ref_actuators_indexes_dict["right"])
    rng = np.random.default_rng(0)
    q0 = np.array(env.config.init_qpos)
    worst = 0.0
    # robosuite refreshes its cached state lazily (after each run_controller); one call puts it in step
    robot.control(np.zeros(3), policy_step=True)
    for trial in range(40):
        data.qpos[:7] = q0 + rng.normal(0, 0.15, 7)
        data.qvel[:7] = rng.normal(0, 0.3, 7)
        mujoco.mj_forward(model, data)
        action = rng.uniform(-1.2, 1.2, 3)  # beyond [-1, 1] too: both clip
        policy_step = trial % 2 == 0
        robot.control(action, policy_step=policy_step)
        reference = np.array(data.ctrl[idx])
        if policy_step:
            lean.set_goal(action)
        else:
            # an inner substep keeps the goal: align both goals, then move the state
            arm = robot.part_controllers["right"]  # its goal is in the base frame
            lean.goal_pos_world = arm.origin_pos + arm.origin_ori @ arm.goal_pos
            lean.goal_ori_world = arm.origin_ori @ arm.goal_ori
        ours = lean.compute_torques()
        scale = max(1.0, float(np.abs(reference).max()))
        worst = max(worst, float(np.abs(ours - reference).max()) / scale)
    assert worst < 1e-6, f"lean OSC torques differ from robosuite's by {worst:.2e} (relative)"
    env.close()
