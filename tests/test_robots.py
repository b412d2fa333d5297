"""PegInHole on every supported robosuite arm: start pose, peg mount, wrist camera, lean OSC, mb-perfect."""

from __future__ import annotations

import json
from collections.abc import Callable, Iterator
from pathlib import Path

import mujoco
import numpy as np
import pytest

from guapo_robosuite.environments import PegInHole, make_peg_in_hole
from guapo_robosuite.environments.config import DEFAULT_INIT_QPOS, FAR_START_HAND_POS_WORLD, PegInHoleConfig
from guapo_robosuite.environments.robots import (
    ARMS,
    START_HAND_POS_WORLD,
    START_HAND_ROT_WORLD,
    SUPPORTED_ROBOTS,
)
from guapo_robosuite.environments.start_pose import hand_pose, solve_init_qpos, solve_init_qpos_at, start_qpos_for_hand
from guapo_robosuite.errors import ConfigError
from guapo_robosuite.experiments.evaluation import episode_seed, evaluate, make_method

ARM_NAMES = list(SUPPORTED_ROBOTS)
WRIST_CAMERA = "robot0_eye_in_hand"


def _make(name: str, **kwargs: object) -> PegInHole:
    """The arm ``name`` on the ``loose`` tier: the arms' own start poses and robosuite's OSC, as every arm was checked
    (the lean OSC path, the start, the 30-trial MB-Perfect)."""
    return make_peg_in_hole(robots=name, use_wrist_camera=False, **{"task": "loose", **kwargs})


@pytest.fixture(scope="module")
def nominal() -> Iterator[Callable[[str], PegInHole]]:
    """One env per arm (seed 0, no start noise), built on first use and shared by the module; reset it before use."""
    envs: dict[str, PegInHole] = {}

    def get(name: str) -> PegInHole:
        if name not in envs:
            envs[name] = _make(name, seed=0, init_qpos_noise_rad=0.0)
        envs[name].reset()
        return envs[name]

    yield get
    for env in envs.values():
        env.close()


def _robot_body_ids(env: PegInHole) -> set[int]:
    m = env.sim.model
    return {m.body_name2id(b) for b in env.robots[0].robot_model.bodies}


def _contacts(env: PegInHole) -> list[tuple[int, int]]:
    """(body1, body2) of every active contact."""
    m, d = env.sim.model._model, env.sim.data._data
    return [(int(m.geom_bodyid[d.contact[i].geom1]), int(m.geom_bodyid[d.contact[i].geom2])) for i in range(d.ncon)]


def test_the_five_robosuite_arms_are_supported() -> None:
    assert {"Panda", "Sawyer", "UR5e", "IIWA", "Kinova3"} <= set(SUPPORTED_ROBOTS)
    assert ARMS["Panda"].init_qpos == DEFAULT_INIT_QPOS, "the paper's Panda start is unchanged"
    assert ARMS["UR5e"].n_joints == 6
    assert all(ARMS[n].n_joints == 7 for n in ARM_NAMES if n != "UR5e")


@pytest.mark.parametrize("robots", ["Baxter", "GR1", "panda", ["Panda", "Sawyer"], [], 5, None])
def test_an_unsupported_robot_is_refused_naming_the_supported_ones(robots: object) -> None:
    with pytest.raises(ConfigError, match="supported arms") as err:
        make_peg_in_hole(robots=robots, use_wrist_camera=False)
    assert all(name in str(err.value) for name in SUPPORTED_ROBOTS)


@pytest.mark.parametrize("name", ARM_NAMES)
def test_init_qpos_puts_the_hand_vertical_at_the_common_start(name: str, nominal: Callable[[str], PegInHole]) -> None:
    env = nominal(name)
    m, d = env.sim.model._model, env.sim.data._data
    robot = env.robots[0]
    q = d.qpos[robot._ref_joint_pos_indexes]
    np.testing.assert_allclose(q, ARMS[name].init_qpos, atol=1e-12)
    pos, rot = hand_pose(m, d, robot.robot_model.eef_name["right"])
    np.testing.assert_allclose(pos, START_HAND_POS_WORLD, atol=1e-6)
    # hand +z (the peg) straight down; the Panda's (paper) start is turned 0.03 degrees about the vertical
    assert rot[:, 2] @ np.array([0.0, 0.0, -1.0]) > np.cos(np.radians(0.01))
    yaw_tol = np.radians(0.05) if name == "Panda" else 1e-6
    np.testing.assert_allclose(rot, START_HAND_ROT_WORLD, atol=yaw_tol)
    # the peg hangs from the hand: its tip peg_length_m below the flange
    np.testing.assert_allclose(env.peg_tip_pos_world, pos - np.array([0.0, 0.0, env.config.peg_length_m]), atol=1e-5)
    # every joint inside its range, and nothing touches anything at the start
    joints = robot._ref_joint_indexes
    limited = m.jnt_limited[joints].astype(bool)
    assert np.all(q[limited] > m.jnt_range[joints, 0][limited] + 0.1)
    assert np.all(q[limited] < m.jnt_range[joints, 1][limited] - 0.1)
    assert _contacts(env) == []
    # the OSC reference site (robosuite's empty NullGripper) is at the flange, where the peg is mounted
    site = m.site(robot.part_controllers["right"].ref_name).id
    np.testing.assert_allclose(d.site_xpos[site], pos, atol=1e-9)
    assert m.body_parentid[env.peg_body_id] == m.body(robot.robot_model.eef_name["right"]).id


@pytest.mark.parametrize("name", ARM_NAMES)
def test_stored_start_joints_are_what_inverse_kinematics_gives(name: str) -> None:
    """The arm table's ``init_qpos`` (but the Panda's, the paper setting's) and ``far_start_qpos``, which a process
    uses instead of solving them, are :func:`solve_init_qpos`'s answers."""
    init, far = solve_init_qpos_at(name, [START_HAND_POS_WORLD, FAR_START_HAND_POS_WORLD])
    if name != "Panda":
        np.testing.assert_allclose(init, ARMS[name].init_qpos, atol=1e-6)  # stored to 10 decimals
    np.testing.assert_allclose(far, ARMS[name].far_start_qpos, rtol=0.0, atol=1e-12)  # stored to the last bit


def test_the_default_start_uses_the_stored_joints_and_any_other_is_solved(monkeypatch: pytest.MonkeyPatch) -> None:
    import guapo_robosuite.environments.start_pose as start_pose

    assert PegInHoleConfig().start_hand_pos_world == FAR_START_HAND_POS_WORLD  # the default task starts there
    solved: list[tuple[str, tuple[float, ...]]] = []
    monkeypatch.setattr(start_pose, "solve_init_qpos", lambda name, pos: solved.append((name, pos)) or np.zeros(7))
    uncached = start_qpos_for_hand.__wrapped__  # the function under the per-process cache
    for name in ARM_NAMES:
        assert uncached(name, FAR_START_HAND_POS_WORLD) == ARMS[name].far_start_qpos
    assert solved == [], "the default start was solved"
    shifted = (FAR_START_HAND_POS_WORLD[0] + 0.02, *FAR_START_HAND_POS_WORLD[1:])
    assert uncached("Sawyer", shifted) == (0.0,) * 7
    assert solved[-1] == ("Sawyer", shifted)


def test_one_env_solves_the_start_joints_as_separate_calls_do() -> None:
    shifted = (FAR_START_HAND_POS_WORLD[0] + 0.02, *FAR_START_HAND_POS_WORLD[1:])
    both = solve_init_qpos_at("Panda", [FAR_START_HAND_POS_WORLD, shifted])
    np.testing.assert_array_equal(both[1], solve_init_qpos("Panda", shifted))
    np.testing.assert_allclose(both[0], ARMS["Panda"].far_start_qpos, rtol=0.0, atol=1e-12)


def test_the_peg_replaces_the_gripper_on_every_arm(nominal: Callable[[str], PegInHole]) -> None:
    for name in ARM_NAMES:
        env = nominal(name)
        m = env.sim.model._model
        gripper = env.robots[0].gripper["right"]
        assert type(gripper).__name__ == "NullGripper", f"{name}: {type(gripper).__name__} mounted"
        gripper_bodies = {m.body(b).id for b in gripper.bodies}
        assert not any(int(m.geom_bodyid[g]) in gripper_bodies for g in range(m.ngeom)), f"{name}: gripper geoms"
        assert m.nu == ARMS[name].n_joints and m.nv == ARMS[name].n_joints, "no finger joints or actuators"


def test_the_controller_base_frame_is_fixed_on_every_arm(nominal: Callable[[str], PegInHole]) -> None:
    """robosuite's IIWA has its controller base site on link_1 (it turns with joint 1); PegInHole pins it to the base."""
    for name in ARM_NAMES:
        env = nominal(name)
        m, d = env.sim.model._model, env.sim.data._data
        site = m.site("robot0_right_center")
        assert m.body_weldid[site.bodyid] == 0, f"{name}: the base site moves with {m.body(site.bodyid).name}"
        start = (d.site_xpos[site.id].copy(), d.site_xmat[site.id].copy())
        d.qpos[: m.nv] += 0.3
        mujoco.mj_forward(m, d)
        np.testing.assert_allclose(d.site_xpos[site.id], start[0], atol=1e-12)
        np.testing.assert_allclose(d.site_xmat[site.id], start[1], atol=1e-12)
        np.testing.assert_allclose(d.site_xmat[site.id], np.eye(3).ravel(), atol=1e-9)  # the base frame is the world's


def test_the_wrist_camera_starts_at_the_same_world_pose_on_every_arm(nominal: Callable[[str], PegInHole]) -> None:
    poses = {}
    for name in ARM_NAMES:
        env = nominal(name)
        cid = env.sim.model.camera_name2id(WRIST_CAMERA)
        poses[name] = (np.array(env.sim.data.cam_xpos[cid]), np.array(env.sim.data.cam_xmat[cid]))
    for name in ARM_NAMES:
        np.testing.assert_allclose(poses[name][0], poses["Panda"][0], atol=1e-4, err_msg=name)  # the Panda: 0.03 deg yaw
        np.testing.assert_allclose(poses[name][1], poses["Panda"][1], atol=1e-3, err_msg=name)


def test_a_set_init_qpos_is_used_and_must_fit_the_arm() -> None:
    custom = tuple(np.array(ARMS["Sawyer"].init_qpos) + 0.05)
    env = _make("Sawyer", seed=0, init_qpos_noise_rad=0.0, init_qpos=custom, min_start_distance_m=0.0)
    env.reset()
    np.testing.assert_allclose(env.sim.data.qpos[:7], custom, atol=1e-12)
    env.close()
    with pytest.raises(ConfigError, match="6 joint angles for the UR5e"):
        _make("UR5e", init_qpos=tuple(np.array(DEFAULT_INIT_QPOS) + 0.1))


@pytest.mark.parametrize("name", ARM_NAMES)
def test_lean_osc_matches_robosuite_controller_on_every_arm(name: str, nominal: Callable[[str], PegInHole]) -> None:
    """tests/test_physics.py's Panda check, on each arm: the same torques over random states and actions."""
    env = nominal(name)
    robot = env.robots[0]
    lean = env._lean_osc
    assert lean is not None
    model, data = env.sim.model._model, env.sim.data._data
    idx = np.asarray(robot._ref_actuators_indexes_dict["right"])
    q0 = np.array(ARMS[name].init_qpos)
    n = len(q0)
    assert len(idx) == n and model.nv == n
    rng = np.random.default_rng(0)
    worst = 0.0
    robot.control(np.zeros(3), policy_step=True)  # robosuite refreshes its cached state lazily
    for trial in range(16):
        data.qpos[:n] = q0 + rng.normal(0, 0.15, n)
        data.qvel[:n] = rng.normal(0, 0.3, n)
        mujoco.mj_forward(model, data)
        action = rng.uniform(-1.2, 1.2, 3)  # beyond [-1, 1] too: both clip
        policy_step = trial % 2 == 0
        robot.control(action, policy_step=policy_step)
        reference = np.array(data.ctrl[idx])
        if policy_step:
            lean.set_goal(action)
        else:  # an inner substep keeps the goal: align both goals (robosuite's is in the base frame)
            arm = robot.part_controllers["right"]
            lean.goal_pos_world = arm.origin_pos + arm.origin_ori @ arm.goal_pos
            lean.goal_ori_world = arm.origin_ori @ arm.goal_ori
        ours = lean.compute_torques()
        scale = max(1.0, float(np.abs(reference).max()))
        worst = max(worst, float(np.abs(ours - reference).max()) / scale)
    assert worst < 1e-6, f"{name}: lean OSC torques differ from robosuite's by {worst:.2e} (relative)"


@pytest.mark.parametrize("name", ARM_NAMES)
def test_mb_perfect_inserts_on_every_arm_touching_the_box_with_the_peg_only(name: str) -> None:
    env = _make(name)
    method = make_method("mb-perfect", env)
    robot_bodies = _robot_body_ids(env) - {env.peg_body_id}
    for trial in range(2):
        seed = episode_seed(0, trial)
        env.reseed(seed)
        obs = env.reset()
        method.policy.reset()
        method.setup(env, seed)
        obs = env._get_observations(force_update=True)
        done, info = False, {}
        while not done:
            obs, _, done, info = env.step(method.policy.predict(obs))
            for b1, b2 in _contacts(env):
                assert not ({b1, b2} & robot_bodies and env.box_body_id in (b1, b2)), f"{name}: an arm link hit the box"
        assert info["is_success"] and info["sim_unstable"] is None, f"{name}, trial {trial}: {info}"
    env.close()


@pytest.mark.slow
@pytest.mark.parametrize("name", ARM_NAMES)
def test_mb_perfect_succeeds_in_at_least_90_percent_of_30_trials(name: str) -> None:
    env = _make(name)
    result = evaluate("mb-perfect", trials=30, seed=0, env=env, progress=False)
    env.close()
    assert result["success_rate"] >= 0.9, f"{name}: {result['success_rate']:.0%}"


def test_guapo_evaluate_takes_the_arm_by_name(tmp_path: Path) -> None:
    """``guapo evaluate --method mb-perfect --robot NAME``: the CLI builds the env on that arm."""
    from guapo_robosuite.cli import main

    out = tmp_path / "sawyer.json"
    argv = ["evaluate", "--method", "mb-perfect", "--robot", "Sawyer", "--trials", "2", "--horizon", "300",
            "--no-progress", "--json", str(out), "--task", "loose"]
    assert main(argv) == 0
    result = json.loads(out.read_text())
    assert result["success_rate"] == 1.0 and result["trials"] == 2
    with pytest.raises(SystemExit) as refused:  # argparse refuses an arm it does not list
        main([*argv[:4], "Baxter", *argv[5:]])
    assert refused.value.code == 2


def test_demos_record_the_arm_they_were_collected_with(tmp_path: Path) -> None:
    import h5py

    from guapo_robosuite.demos.collection import collect

    path = tmp_path / "ur5e.hdf5"
    collect(episodes=1, out=path, seed=0, env_kwargs={"horizon": 10, "robots": "UR5e"}, progress=False)
    with h5py.File(path, "r") as f:
        env_args = json.loads(f["data"].attrs["env_args"])
    assert env_args["env_kwargs"]["robots"] == "UR5e"


def test_the_learned_methods_refuse_an_arm_without_seven_joints() -> None:
    from guapo_robosuite.environments.perception import EnvPerception
    from guapo_robosuite.guapo.wrapper import GuapoEnv
    from guapo_robosuite.models import default_vae_path
    from guapo_robosuite.vae import FrozenEncoder

    env = make_peg_in_hole(robots="UR5e", horizon=10)
    with pytest.raises(ConfigError, match="7 joint velocities.*UR5e has 6 joints"):
        GuapoEnv(env, FrozenEncoder.load(default_vae_path()), EnvPerception(env, "simulated"))
    env.close()
