"""The compliant Cartesian impedance controller (controllers/impedance.py, environments/arm_control.py): its law on
the lean path equals robosuite's side, it is decoupled where robosuite's OSC is not, and it runs on every arm."""

from __future__ import annotations

from collections.abc import Iterator

import mujoco
import numpy as np
import pytest

from guapo_robosuite.controllers.impedance import ImpedanceConfig
from guapo_robosuite.controllers.lean_impedance import LeanCartesianImpedance
from guapo_robosuite.environments import PegInHole, make_peg_in_hole
from guapo_robosuite.environments.arm_control import CartesianImpedanceController
from guapo_robosuite.errors import ConfigError
from tests.conftest import drive_tip_to

ARM_NAMES = ("Panda", "Sawyer", "UR5e", "IIWA", "Kinova3")


def _env(**kwargs: object) -> PegInHole:
    """On the ``loose`` tier (its hole, the arm's own start and the stock ImpedanceConfig) with ``kwargs`` on top: the
    presses docs/tasks.md reports."""
    return make_peg_in_hole(task="loose", seed=0, use_wrist_camera=False, has_offscreen_renderer=False,
                            init_qpos_noise_rad=0.0, **kwargs)


@pytest.fixture(scope="module")
def impedance_env() -> Iterator[PegInHole]:
    e = _env(controller="impedance")
    yield e
    e.close()


def _lateral_drift_when_pressed(env: PegInHole, offset_xy: tuple[float, float]) -> float:
    """Tip moved sideways (metres) while pressed down on the box top for 60 steps with a pure −z command."""
    env.reset()
    hole = env.hole_pos_world
    drive_tip_to(env, hole + np.array([offset_xy[0], offset_xy[1], 0.01]), steps=100, gain=0.5)
    for _ in range(20):
        env.step(np.zeros(3))
    start = env.peg_tip_pos_world.copy()
    for _ in range(60):
        env.step(np.array([0.0, 0.0, -0.4]))
    return float(np.linalg.norm(env.peg_tip_pos_world[:2] - start[:2]))


def test_pressing_on_the_box_top_moves_the_tip_sideways_a_tenth_of_what_osc_does(impedance_env: PegInHole) -> None:
    """OSC's stiffness Λ_p kp couples z to x and y: pressed down 4.5 cm beside the hole, the tip slides across (and
    off) the top. The impedance law's diagonal K keeps it within a few millimetres."""
    osc = _env(controller="osc")
    try:
        for offset in ((0.045, 0.0), (0.0, 0.045)):
            drift_osc = _lateral_drift_when_pressed(osc, offset)
            drift_imp = _lateral_drift_when_pressed(impedance_env, offset)
            assert drift_osc > 0.02, f"OSC drift {drift_osc * 1e3:.1f} mm: the comparison needs OSC's coupling"
            assert drift_imp < 0.1 * drift_osc, (offset, drift_imp, drift_osc)
            assert impedance_env.peg_tip_pos_world[2] > impedance_env.hole_pos_world[2] - 0.002, "still on the top"
    finally:
        osc.close()


def test_pressing_force_is_bounded_by_the_clipped_reference_error(impedance_env: PegInHole) -> None:
    """A full-scale −z command on the box top presses with at most K_z c_z (plus the peg's own weight)."""
    env = impedance_env
    env.reset()
    hole = env.hole_pos_world
    drive_tip_to(env, hole + np.array([0.045, 0.0, 0.01]), steps=100, gain=0.5)
    m, d = env.sim.model._model, env.sim.data._data
    bound = float(env.config.impedance.max_force_n[2])
    forces = []
    for _ in range(40):
        env.step(np.array([0.0, 0.0, -1.0]))
        total = np.zeros(3)
        for i in range(d.ncon):
            c = d.contact[i]
            if env.peg_body_id in (int(m.geom_bodyid[c.geom1]), int(m.geom_bodyid[c.geom2])):
                f = np.zeros(6)
                mujoco.mj_contactForce(m, d, i, f)
                total += np.abs(f[0]) * c.frame[:3]
        forces.append(abs(total[2]))
    settled = float(np.mean(forces[-10:]))
    assert 0.5 * bound < settled < 1.3 * bound, (settled, bound)


def test_lean_impedance_matches_the_robosuite_part_controller() -> None:
    """The lean law (MuJoCo's M, J and bias directly) and robosuite's side (its Jacobians, mass matrix and
    nullspace_torques) give the same torques over random states and actions."""
    env = _env(controller="impedance", lean_control=False)
    try:
        env.reset()
        robot = env.robots[0]
        arm = robot.part_controllers["right"]
        assert isinstance(arm, CartesianImpedanceController)
        model, data = env.sim.model._model, env.sim.data._data
        idx = np.asarray(robot._ref_actuators_indexes_dict["right"])
        lean = LeanCartesianImpedance(model, data, arm, idx, impedance=env.config.impedance)
        q0 = np.array(data.qpos[:model.nv])
        rng = np.random.default_rng(0)
        robot.control(np.zeros(3), policy_step=True)
        worst = 0.0
        for _ in range(16):
            data.qpos[:model.nv] = q0 + rng.normal(0, 0.15, model.nv)
            data.qvel[:model.nv] = rng.normal(0, 0.3, model.nv)
            mujoco.mj_forward(model, data)
            action = rng.uniform(-1.2, 1.2, 3)
            robot.control(action, policy_step=True)
            reference = np.array(data.ctrl[idx])
            lean.goal_pos_world = arm.origin_pos + arm.origin_ori @ arm.goal_pos
            lean.goal_ori_world = arm.origin_ori @ arm.goal_ori
            ours = lean.compute_torques()
            worst = max(worst, float(np.abs(ours - reference).max()) / max(1.0, float(np.abs(reference).max())))
        assert worst < 1e-6, f"lean impedance torques differ from robosuite's side by {worst:.2e} (relative)"
    finally:
        env.close()


def test_the_lean_and_robosuite_paths_insert_alike() -> None:
    """The same aligned insertion on both paths ends at the same tip position (to 0.5 mm)."""
    tips = []
    for lean in (True, False):
        env = _env(controller="impedance", lean_control=lean)
        try:
            env.reset()
            hole = env.hole_pos_world
            drive_tip_to(env, hole + np.array([0.0, 0.0, 0.03]), steps=100, gain=0.5)
            drive_tip_to(env, hole - np.array([0.0, 0.0, 0.05]), steps=60, gain=0.5)
            tips.append(env.peg_tip_pos_world.copy())
        finally:
            env.close()
    np.testing.assert_allclose(tips[0], tips[1], atol=5e-4)


@pytest.mark.parametrize("name", ARM_NAMES)
def test_impedance_control_reaches_a_free_space_target_on_every_arm(name: str) -> None:
    env = make_peg_in_hole(robots=name, seed=0, use_wrist_camera=False, has_offscreen_renderer=False,
                           controller="impedance")
    try:
        env.reset()
        target = env.peg_tip_pos_world + np.array([0.05, -0.05, -0.05])
        drive_tip_to(env, target, steps=60, gain=0.5)
        assert np.linalg.norm(env.peg_tip_pos_world - target) < 0.002
    finally:
        env.close()


def test_impedance_gains_are_checked_and_compose() -> None:
    with pytest.raises(ConfigError, match="stiffness_n_per_m"):
        ImpedanceConfig(stiffness_n_per_m=(1.0, -1.0, 1.0))
    with pytest.raises(ConfigError, match="error_clip_m"):
        ImpedanceConfig(error_clip_m=(0.0, 0.01, 0.01))
    env = _env(controller="impedance", impedance={"stiffness_n_per_m": [2000, 2000, 1000]})  # JSON lists, nested
    try:
        assert env.config.impedance.stiffness_n_per_m == (2000.0, 2000.0, 1000.0)
        assert env.config.impedance.error_clip_m == ImpedanceConfig().error_clip_m
    finally:
        env.close()
