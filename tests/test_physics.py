"""Contact physics of the peg and the hole on the ``loose`` tier, the committed studies' task, with robosuite's OSC
(the lean OSC path against robosuite's controller, per arm: test_robots.py; the physics of every tier, with the
impedance law: test_tasks.py)."""

from __future__ import annotations

from collections.abc import Iterator

import numpy as np
import pytest

from guapo_robosuite.environments import PegInHole, make_peg_in_hole
from tests.conftest import drive_tip_to


@pytest.fixture(scope="module")
def env_no_camera() -> Iterator[PegInHole]:
    """The ``loose`` tier's env, seed 0, without the wrist camera (conftest's fixture of the same name, on loose)."""
    e = make_peg_in_hole(task="loose", seed=0, use_wrist_camera=False)
    yield e
    e.close()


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


def _box_offset(env: PegInHole, x: float, y: float, z: float) -> np.ndarray:
    """A point at (x, y, z) from the hole opening in the box frame, world frame."""
    return env.hole_pos_world + env.T_world_box[:3, :3] @ np.array([x, y, z])


def _peg_geom_contacts(env: PegInHole) -> list:
    m, d = env.sim.model._model, env.sim.data._data
    return [d.contact[i] for i in range(d.ncon)
            if env.peg_body_id in (int(m.geom_bodyid[d.contact[i].geom1]), int(m.geom_bodyid[d.contact[i].geom2]))]


def test_contact_friction_reaches_every_peg_and_box_contact_geom() -> None:
    env = make_peg_in_hole(task="loose", seed=0, use_wrist_camera=False, box_placement="fixed",
                         contact_friction=0.45)
    env.reset()
    m = env.sim.model._model
    collision = [g for g in range(m.ngeom) if int(m.geom_bodyid[g]) in (env.box_body_id, env.peg_body_id)
                 and (int(m.geom_contype[g]) or int(m.geom_conaffinity[g]))]
    assert len(collision) >= 6  # the peg, the floor and four walls at least
    np.testing.assert_allclose(m.geom_friction[collision, 0], 0.45)
    # and in a real contact: the peg pressed on the box top touches box geoms with that friction
    drive_tip_to(env, _box_offset(env, 0.04, 0.0, 0.05), steps=80)
    drive_tip_to(env, _box_offset(env, 0.04, 0.0, -0.005), steps=20)
    contacts = _peg_geom_contacts(env)
    assert contacts, "the pressed peg touches the box"
    np.testing.assert_allclose([c.friction[0] for c in contacts], 0.45)
    env.close()


def test_pressed_peg_slides_sideways_under_a_small_command(env_no_camera: PegInHole) -> None:
    env = env_no_camera
    assert env.config.contact_friction <= 0.5
    scale = env.config.action_scale_m
    moved = []
    for sign in (1.0, -1.0):
        env.reset()
        drive_tip_to(env, _box_offset(env, 0.04, -0.02, 0.05), steps=80)
        drive_tip_to(env, _box_offset(env, 0.04, -0.02, 0.003), steps=30)
        for _ in range(10):  # press 5 mm into the top
            env.step(np.array([0.0, 0.0, -0.005 / scale]))
        # resting on the top (MuJoCo's 1 mm contact margin holds the tip just above it)
        assert abs(env.peg_tip_pos_world[2] - env.hole_pos_world[2]) < 0.002, "the peg is pressed on the box top"
        side = env.T_world_box[:3, :3] @ np.array([0.0, 1.0, 0.0])
        start = env.peg_tip_pos_world.copy()
        for _ in range(20):  # keep pressing 5 mm, and command 3 mm per step sideways
            env.step((np.array([0.0, 0.0, -0.005]) + sign * 0.003 * side) / scale)
        assert env.peg_tip_pos_world[2] < env.hole_pos_world[2] + 0.003, "still on the box top"
        moved.append(float((env.peg_tip_pos_world - start) @ side))
    # the arm's pressing also pushes sideways, so compare the two command directions
    assert moved[0] - moved[1] > 0.01, f"sideways displacement {moved[0]:+.4f} m under +3 mm, {moved[1]:+.4f} m under -3 mm: the peg sticks"


def _press_down_at(env: PegInHole, x: float, y: float) -> dict:
    env.reset()
    drive_tip_to(env, _box_offset(env, x, y, 0.05), steps=80)
    drive_tip_to(env, _box_offset(env, x, y, 0.01), steps=30)
    info: dict = {}
    for _ in range(40):  # straight down, 1 cm per step, no sideways correction
        _, _, done, info = env.step(np.array([0.0, 0.0, -0.01 / env.config.action_scale_m]))
        if done:
            break
    return info


def test_chamfer_guides_a_peg_pressed_off_axis_into_the_hole() -> None:
    kwargs = {"task": "loose", "robots": "Panda", "seed": 0, "use_wrist_camera": False, "box_placement": "fixed"}
    env = make_peg_in_hole(**kwargs, chamfer_m=0.0025)
    # 3.5 mm off the axis: the peg's rim lands on the bevel, beyond the 3 mm radial clearance
    assert _press_down_at(env, 0.0035, 0.0).get("is_success")
    assert _press_down_at(env, 0.0, -0.0035).get("is_success")
    env.close()
    sharp = make_peg_in_hole(**kwargs, chamfer_m=0.0)
    assert not _press_down_at(sharp, 0.0035, 0.0).get("is_success"), "a sharp rim holds the same peg up"
    sharp.close()


def test_bad_contact_friction_or_chamfer_is_refused() -> None:
    import pytest

    from guapo_robosuite.environments import PegInHoleConfig
    from guapo_robosuite.errors import ConfigError

    for bad in (-0.1, float("nan"), float("inf"), True, "0.3"):
        with pytest.raises(ConfigError, match="contact_friction"):
            PegInHoleConfig(contact_friction=bad)
    for bad in (-0.001, float("nan"), 0.03, True):
        with pytest.raises(ConfigError, match="chamfer_m"):
            PegInHoleConfig(chamfer_m=bad)
    assert PegInHoleConfig(contact_friction=1.0, chamfer_m=0.0).chamfer_m == 0.0
