"""The robosuite arms PegInHole runs, and what differs between them.

Every arm is built the same way (:class:`~guapo_robosuite.environments.peg_in_hole.PegInHole`):

* **No gripper.** robosuite gives each arm a default gripper (:attr:`ArmSpec.default_gripper`); PegInHole
  passes ``gripper_types=None`` instead, so robosuite mounts its empty ``NullGripper`` and the peg takes the
  gripper's place: the peg body is appended to the arm's hand body ``robot0_right_hand``
  (``robot_model.eef_name["right"]``), its axis along hand +z, its top face at the hand origin. robosuite
  mounts every gripper at that frame (the flange, +z pointing out of it), so the same attachment holds for
  every arm, with no fingers that could touch the box or the peg. The peg has no joint: MuJoCo treats it, the
  hand and the last link as one rigid body and never collides them with each other (or with the link
  before). The OSC reference site (the NullGripper's ``grip_site``) is at the hand origin too.
* **Same start pose of the hand.** Each arm's :attr:`ArmSpec.init_qpos` puts the hand at
  :data:`START_HAND_POS_WORLD` with the orientation :data:`START_HAND_ROT_WORLD` (hand +z straight down,
  hand +x along world +x): the peg tip starts at the same point for every arm, the box placement (and its
  ``min_start_distance_m`` check) draws the same poses from a seed, and the wrist camera, which PegInHole
  places in the hand frame (``wrist_camera_pos_hand_m``, ``wrist_camera_tilt_deg``), starts at the same
  world pose, looking the same way. robosuite's own ``eye_in_hand`` mount is (0.05, 0, 0) with the same
  orientation in the hand frame on all five arms, so ``PegInHoleConfig.STOCK_WRIST_CAMERA`` is each arm's
  stock camera. The Panda keeps the paper setting's ``DEFAULT_INIT_QPOS``, whose hand is vertical (within 1e-5
  degrees) and turned 0.03 degrees about the vertical from :data:`START_HAND_ROT_WORLD`; the start
  position is that hand's.
* **Where the start joints come from.** :func:`~guapo_robosuite.environments.start_pose.solve_init_qpos` computes them by inverse kinematics on the
  arm's MuJoCo model as PegInHole builds it (damped least squares on the hand's 6-D pose error, with a
  null-space pull towards robosuite's own ``init_qpos`` of the arm, which picks the elbow-up, wrist-down
  branch robosuite's tasks start from). It was run once, and :data:`ARMS` stores its output;
  ``python -m guapo_robosuite.environments.start_pose`` runs it again and prints the constants.
  ``tests/test_robots.py`` checks that each stored vector puts the hand at the start pose.
* **Two fixes of robosuite's arm models** (:func:`adapt_robot_model`, applied to every arm, a no-op where not
  needed). On the Sawyer the first link rests on the base (a contact MuJoCo does not filter) and the contact's
  friction locks joint j0 (:attr:`ArmSpec.contact_excludes`). On the IIWA the controller's base-frame site sits on
  the first moving link, so OSC goals and the held orientation turned with joint 1
  (:func:`pin_controller_base_site`). With both, robosuite's OSC and the lean path
  (``controllers/lean_osc.py``) give the same torques on every arm.

The UR5e has six joints, the other arms seven.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import mujoco
import numpy as np
from numpy.typing import NDArray

from guapo_robosuite.environments.config import DEFAULT_INIT_QPOS
from guapo_robosuite.errors import ConfigError

FloatArray = NDArray[np.float64]

#: The hand body's name without robosuite's ``robot0_`` prefix (``robot_model.eef_name["right"]`` on every arm).
HAND_BODY_SUFFIX = "right_hand"
#: Where the hand (the flange, the top of the peg) starts, world frame, metres: the Panda's hand at
#: ``DEFAULT_INIT_QPOS``, 44 cm in front of the robot base's axis, 27 cm to its left and 26 cm above its mount.
START_HAND_POS_WORLD: tuple[float, float, float] = (-0.1220000456, 0.2685400555, 1.1675997832)
#: The hand's start orientation (columns: hand x, y, z in the world): hand +z (the peg) straight down.
START_HAND_ROT_WORLD: tuple[tuple[float, float, float], ...] = ((1.0, 0.0, 0.0), (0.0, -1.0, 0.0), (0.0, 0.0, -1.0))


@dataclass(frozen=True)
class ArmSpec:
    """One supported arm.

    Attributes:
        name: robosuite's robot name (``robosuite.make(..., robots=name)``).
        init_qpos: start joint angles, radians (one per arm joint), hand at the start pose.
        default_gripper: the gripper robosuite would mount; PegInHole mounts the peg instead.
        robosuite_init_qpos: robosuite's own start joints of the arm, the seed and null-space target of
            :func:`~guapo_robosuite.environments.start_pose.solve_init_qpos`.
        contact_excludes: pairs of the arm's body names (without the ``robot0_`` prefix) whose contacts
            PegInHole turns off (a MuJoCo ``<exclude>``), see :func:`add_contact_excludes`.
        far_start_qpos: start joint angles, radians, with the hand at ``FAR_START_HAND_POS_WORLD`` (the default
            ``PegInHoleConfig.start_hand_pos_world``) and ``START_HAND_ROT_WORLD``:
            :func:`~guapo_robosuite.environments.start_pose.solve_init_qpos`'s output, stored to the last bit
            (``repr``), so that a process that builds the default task need not build a second env of the arm to
            solve them. ``()``: solved at first use.
    """

    name: str
    init_qpos: tuple[float, ...]
    default_gripper: str
    robosuite_init_qpos: tuple[float, ...]
    contact_excludes: tuple[tuple[str, str], ...] = ()
    far_start_qpos: tuple[float, ...] = ()

    @property
    def n_joints(self) -> int:
        return len(self.init_qpos)


#: The arms PegInHole supports, by robosuite name. The non-Panda ``init_qpos`` and every ``far_start_qpos`` are
#: :func:`solve_init_qpos`'s output (``python -m guapo_robosuite.environments.start_pose`` prints them again).
ARMS: dict[str, ArmSpec] = {
    "Panda": ArmSpec(
        "Panda", DEFAULT_INIT_QPOS, "PandaGripper",
        (0.0, np.pi / 16.0, 0.0, -np.pi / 2.0 - np.pi / 3.0, 0.0, np.pi - 0.2, np.pi / 4),
        far_start_qpos=(0.6412481105138518, 0.32077700548745497, 0.27644288050462856, -1.6877149576090387,
                        -0.09458520411290369, 1.9954045742344373, 1.7292002804515152),
    ),
    "Sawyer": ArmSpec(
        "Sawyer", (0.255621384, -1.1944468503, -0.0315047248, 2.0478956196, 0.0176074337, 0.7175866466, -1.1832160736),
        "RethinkGripper", (0.0, -1.18, 0.0, 2.18, 0.0, 0.57, -1.57),
        # the first link's collision sphere rests on the base's collision cylinder at every j0 angle (distance 0);
        # MuJoCo does not filter that parent-child pair (the base is welded to the world), and the contact's
        # friction holds joint j0 still against 50 N m of OSC torque
        contact_excludes=(("right_arm_base_link", "right_l0"),),
        far_start_qpos=(0.5364924856330398, -1.1857996258694006, 0.15006342583937796, 1.5113830472470748,
                        -0.05920490381873191, 1.2496490813292467, -0.7018448048021475),
    ),
    "UR5e": ArmSpec(
        "UR5e", (0.2861305336, -1.3893314217, 2.0082538959, -2.189718801, -1.5707963268, -1.2846657932),
        "Robotiq85Gripper", (-0.470, -1.735, 2.480, -2.275, -1.590, -1.991),
        far_start_qpos=(0.6752301395934441, -1.2266148156308345, 1.3469935490041562, -1.691175060169901,
                        -1.5707963267947402, -0.8955661872015492),
    ),
    "IIWA": ArmSpec(
        "IIWA", (0.5297637339, 0.6212886217, 0.0263769684, -1.7416067665, -0.0218531529, 0.7789813159, 0.5667658705),
        "Robotiq140Gripper", (0.0, 0.650, 0.0, -1.890, 0.0, 0.600, 0.0),
        far_start_qpos=(0.8413201694846211, 0.7074666716342418, 0.07664937234588012, -1.1203797241488849,
                        -0.05145591157942128, 1.3155221089218474, 0.9126266359880987),
    ),
    "Kinova3": ArmSpec(
        "Kinova3", (-0.6075633927, 0.6750759727, 0.0149815093, 1.5463095518, -0.0117470398, 0.9202992504, -2.1595456358),
        "Robotiq85Gripper", (0.0, 0.650, 0.0, 1.890, 0.0, 0.600, -np.pi / 2),
        far_start_qpos=(-0.9325320579994707, 0.9220240934829036, 0.043229532378280505, 0.5024373287771751,
                        -0.0348034850274553, 1.7174993597795603, -2.4822834531527027),
    ),
}
#: The names ``robots=`` accepts.
SUPPORTED_ROBOTS: tuple[str, ...] = tuple(ARMS)


def check_robots(robots: Any) -> ArmSpec:
    """The arm of PegInHole's ``robots`` argument (one supported name, or a one-element list of it).

    Raises :class:`ConfigError` naming the supported arms otherwise.
    """
    names = [robots] if isinstance(robots, str) else list(robots) if isinstance(robots, (list, tuple)) else None
    if names is None or len(names) != 1 or not isinstance(names[0], str) or names[0] not in ARMS:
        raise ConfigError(f"robots must be one of the supported arms {list(SUPPORTED_ROBOTS)} "
                          f"(one robot, by robosuite name), got {robots!r}")
    return ARMS[names[0]]


def resolve_init_qpos(arm: ArmSpec, config_init_qpos: Sequence[float] | None) -> FloatArray:
    """The start joints of ``arm``: the config's ``init_qpos`` if it was set (one angle per joint of the arm), else
    (None) the arm's own :attr:`ArmSpec.init_qpos`."""
    if config_init_qpos is None:
        return np.array(arm.init_qpos, dtype=np.float64)
    q = tuple(float(v) for v in config_init_qpos)
    if len(q) != arm.n_joints:
        raise ConfigError(f"init_qpos must hold {arm.n_joints} joint angles for the {arm.name}, got {len(q)}")
    return np.array(q, dtype=np.float64)


def adapt_robot_model(robot_model: Any, arm: ArmSpec) -> None:
    """PegInHole's changes to the robosuite ``robot_model`` of ``arm``, before the task model is merged.

    * the arm's :attr:`ArmSpec.contact_excludes` go into its ``<contact>`` section;
    * the controller's base frame is made static (:func:`pin_controller_base_site`).
    """
    import xml.etree.ElementTree as ET

    prefix = robot_model.naming_prefix
    for body1, body2 in arm.contact_excludes:
        ET.SubElement(robot_model.contact, "exclude", {"body1": prefix + body1, "body2": prefix + body2})
    pin_controller_base_site(robot_model)


def _vector(element: Any, name: str, default: Sequence[float]) -> FloatArray:
    return np.array([float(v) for v in element.get(name).split()] if element.get(name) else default, dtype=np.float64)


def pin_controller_base_site(robot_model: Any) -> bool:
    """Move the site ``robot0_right_center`` onto the arm's fixed base if it sits on a moving link; True if moved.

    robosuite's composite controller takes that site's pose as the arm controller's base frame (``origin_pos``,
    ``origin_ori``): OSC's ``input_ref_frame="base"`` goals, and the held orientation of ``hold_orientation``, are
    kept in that frame, and its velocity is subtracted from the hand's. On the IIWA robosuite puts the site on
    ``link_1``, which turns with joint 1, so every goal (the position, and the orientation meant to stay vertical)
    would turn about the vertical with the first joint. The site is moved, with its pose at zero joint angles, to
    the first ancestor body without a joint (IIWA: ``fixed_base_link``, 15 cm below ``link_1``). On the other arms
    it already sits on the fixed base and nothing changes.
    """
    site_name = f"{robot_model.naming_prefix}right_center"
    parents = {child: parent for parent in robot_model.worldbody.iter() for child in parent}
    site = next((e for e in robot_model.worldbody.iter("site") if e.get("name") == site_name), None)
    if site is None:
        raise ConfigError(f"the robot model has no site {site_name!r} (robosuite's controller base frame)")
    body = parents[site]
    pos = _vector(site, "pos", (0.0, 0.0, 0.0))
    quat = _vector(site, "quat", (1.0, 0.0, 0.0, 0.0))
    moved = False
    while body.find("joint") is not None or body.find("freejoint") is not None:
        if any(body.get(a) is not None for a in ("axisangle", "euler", "xyaxes", "zaxis")):
            raise ConfigError(f"cannot move {site_name!r} past body {body.get('name')!r}: its orientation is not a quat")
        body_quat = _vector(body, "quat", (1.0, 0.0, 0.0, 0.0))
        body_quat = body_quat / np.linalg.norm(body_quat)
        rotated = np.zeros(3)
        mujoco.mju_rotVecQuat(rotated, pos, body_quat)
        pos = _vector(body, "pos", (0.0, 0.0, 0.0)) + rotated
        out = np.zeros(4)
        mujoco.mju_mulQuat(out, body_quat, quat)
        quat = out
        body = parents[body]
        moved = True
    if moved:
        parents[site].remove(site)
        site.set("pos", " ".join(repr(float(v)) for v in pos))
        site.set("quat", " ".join(repr(float(v)) for v in quat))
        body.insert(0, site)
    return moved
