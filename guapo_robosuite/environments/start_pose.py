"""Start joints by inverse kinematics: the hand at a world pose, solved on PegInHole's own model of an arm.

:func:`solve_init_qpos` builds the env of the arm (so this module sits above the arm table,
:mod:`~guapo_robosuite.environments.robots`, which builds nothing) and solves :func:`solve_hand_ik` from robosuite's
start joints. :func:`start_qpos_for_hand` gives the joints for ``PegInHoleConfig.start_hand_pos_world``: the arm
table's stored ``far_start_qpos`` at the default ``FAR_START_HAND_POS_WORLD`` (solving costs a second env of the
arm, more than a second per process), else solved once per process.
``python -m guapo_robosuite.environments.start_pose`` prints the stored start joints of every arm.
"""

from __future__ import annotations

import functools
from collections.abc import Sequence

import mujoco
import numpy as np
from numpy.typing import NDArray

from guapo_robosuite.compat import arm_indexes, mj_data, mj_model
from guapo_robosuite.environments.config import FAR_START_HAND_POS_WORLD
from guapo_robosuite.environments.robots import (
    START_HAND_POS_WORLD,
    START_HAND_ROT_WORLD,
    SUPPORTED_ROBOTS,
    check_robots,
)
from guapo_robosuite.errors import ConfigError

FloatArray = NDArray[np.float64]


def hand_pose(model: mujoco.MjModel, data: mujoco.MjData, hand_body: str) -> tuple[FloatArray, FloatArray]:
    """(position (3,), rotation (3, 3)) of the body ``hand_body`` in the world, after a forward pass."""
    bid = int(mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, hand_body))
    if bid < 0:
        raise ConfigError(f"the model has no body {hand_body!r}")
    return np.array(data.xpos[bid]), np.array(data.xmat[bid]).reshape(3, 3)


def solve_hand_ik(
    model: mujoco.MjModel,
    data: mujoco.MjData,
    hand_body: str,
    qpos_ids: Sequence[int],
    dof_ids: Sequence[int],
    q_seed: Sequence[float],
    target_pos: Sequence[float],
    target_rot: Sequence[Sequence[float]],
    nullspace_gain: float = 0.05,
    damping: float = 1e-4,
    iterations: int = 2000,
    tol: float = 1e-11,
) -> FloatArray:
    """Joint angles that put ``hand_body`` at (``target_pos``, ``target_rot``), from ``q_seed``.

    Damped least squares, Δq = Jᵀ (J Jᵀ + λ I)⁻¹ e + (I − J⁺ J) k (q_seed − q), with e the 6-D pose error
    (position, then ½ Σ cᵢ × dᵢ of the rotation columns) and J the body's 6 × n Jacobian over ``dof_ids``;
    joints are clipped to their ranges where limited. Raises :class:`ConfigError` if it does not converge.
    Only ``data.qpos`` at ``qpos_ids`` is changed (and the forward pass).
    """
    bid = int(mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, hand_body))
    qpos_idx = np.asarray(qpos_ids, dtype=np.int64)
    dof_idx = np.asarray(dof_ids, dtype=np.int64)
    seed = np.array(q_seed, dtype=np.float64)
    goal_p = np.array(target_pos, dtype=np.float64)
    goal_r = np.array(target_rot, dtype=np.float64)
    jnt_ids = model.dof_jntid[dof_idx]
    limited = model.jnt_limited[jnt_ids].astype(bool)
    lo, hi = model.jnt_range[jnt_ids, 0], model.jnt_range[jnt_ids, 1]
    q = seed.copy()
    jp, jr = np.zeros((3, model.nv)), np.zeros((3, model.nv))
    n = len(dof_idx)
    err_norm = np.inf
    for _ in range(iterations):
        data.qpos[qpos_idx] = q
        mujoco.mj_kinematics(model, data)
        mujoco.mj_comPos(model, data)
        pos, rot = data.xpos[bid], data.xmat[bid].reshape(3, 3)
        w = goal_r @ rot.T
        err = np.concatenate([goal_p - pos, 0.5 * np.array([w[2, 1] - w[1, 2], w[0, 2] - w[2, 0], w[1, 0] - w[0, 1]])])
        err_norm = float(np.linalg.norm(err))
        if err_norm < tol:
            break
        mujoco.mj_jacBody(model, data, jp, jr, bid)
        jac = np.vstack([jp[:, dof_idx], jr[:, dof_idx]])
        jjt = jac @ jac.T
        dq = jac.T @ np.linalg.solve(jjt + damping * np.eye(6), err)
        null = np.eye(n) - np.linalg.pinv(jac) @ jac
        dq += null @ (nullspace_gain * (seed - q))
        q = q + dq
        q[limited] = np.clip(q[limited], lo[limited], hi[limited])
    mujoco.mj_forward(model, data)
    if err_norm > 1e-8:
        raise ConfigError(f"inverse kinematics of {hand_body!r} did not converge (pose error {err_norm:.2e})")
    return q


def solve_init_qpos(name: str, hand_pos_world: Sequence[float] = START_HAND_POS_WORLD) -> FloatArray:
    """The start joints of the arm ``name``: the hand at (``hand_pos_world``, START_HAND_ROT_WORLD; by default
    START_HAND_POS_WORLD), solved by :func:`solve_hand_ik` on PegInHole's model of that arm from robosuite's start
    joints."""
    return solve_init_qpos_at(name, [hand_pos_world])[0]


def solve_init_qpos_at(name: str, hand_pos_worlds: Sequence[Sequence[float]]) -> list[FloatArray]:
    """:func:`solve_init_qpos` for each of ``hand_pos_worlds``, on one env of the arm (each solve from robosuite's
    start joints, so the answers are those of separate calls)."""

    from guapo_robosuite.environments.make import make_peg_in_hole

    arm = check_robots(name)
    env = make_peg_in_hole(robots=name, use_wrist_camera=False, init_qpos_noise_rad=0.0, min_start_distance_m=0.0,
                           has_offscreen_renderer=False, start_hand_pos_world=None)  # robosuite's start: the IK seed
    try:
        robot = env.robots[0]
        model, data = mj_model(env.sim), mj_data(env.sim)
        solved = []
        for hand_pos_world in hand_pos_worlds:
            env.reset()
            solved.append(solve_hand_ik(
                model, data, robot.robot_model.eef_name["right"], arm_indexes(robot).joint_pos,
                arm_indexes(robot).joint_vel, arm.robosuite_init_qpos, hand_pos_world, START_HAND_ROT_WORLD,
            ))
        return solved
    finally:
        env.close()


@functools.lru_cache(maxsize=32)
def start_qpos_for_hand(name: str, hand_pos_world: tuple[float, float, float]) -> tuple[float, ...]:
    """The start joints for ``PegInHoleConfig.start_hand_pos_world``: the arm's stored ``ArmSpec.far_start_qpos``
    where it is ``FAR_START_HAND_POS_WORLD`` (``tests/test_robots.py`` checks that they are what
    :func:`solve_init_qpos` gives), else :func:`solve_init_qpos`, solved once per process and arm."""
    arm = check_robots(name)
    if arm.far_start_qpos and tuple(float(v) for v in hand_pos_world) == FAR_START_HAND_POS_WORLD:
        return arm.far_start_qpos
    return tuple(float(v) for v in solve_init_qpos(name, hand_pos_world))


if __name__ == "__main__":
    for arm_name in SUPPORTED_ROBOTS:
        init, far = solve_init_qpos_at(arm_name, [START_HAND_POS_WORLD, FAR_START_HAND_POS_WORLD])
        if arm_name != "Panda":  # the Panda's init_qpos is the paper setting's
            print(f"{arm_name} init_qpos: {tuple(round(float(v), 10) for v in init)}")
        print(f"{arm_name} far_start_qpos: {tuple(float(v) for v in far)}")
