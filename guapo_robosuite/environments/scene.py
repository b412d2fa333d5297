"""The MuJoCo scene of the PegInHole task (§IV): the table with the workspace camera, the box with the hole, the peg
welded to the arm's hand, and the wrist camera's mount.

The table's top is at ``TABLE_OFFSET_M[2]`` (world z, metres); the arm stands at its edge where robosuite puts it
(``base_xpos_offset["table"]``). The peg is a child of the hand body, its centre ``peg_length_m / 2`` along the
hand's z axis, so its free end (the tip) lies ``peg_length_m`` from the hand's origin. The workspace camera
:data:`GLOBAL_CAMERA` looks from ``global_camera_pos_world`` at ``global_camera_target_world``; the wrist camera
sits at ``wrist_camera_pos_hand_m`` in the hand frame, tilted by ``wrist_camera_tilt_deg`` towards the tip.
"""

from __future__ import annotations

from typing import Any, NamedTuple

import numpy as np
from numpy.typing import NDArray
from robosuite.models.arenas import TableArena
from robosuite.models.objects import CylinderObject
from robosuite.models.tasks import ManipulationTask
from robosuite.utils.mjcf_utils import array_to_string, find_elements

from guapo_robosuite.environments.cameras import WRIST_CAMERA
from guapo_robosuite.environments.config import PegInHoleConfig
from guapo_robosuite.environments.objects import HoleBoxObject, make_peg
from guapo_robosuite.environments.rendering import ROBOT_VISUAL_GROUP, look_at_quat_wxyz, wrist_camera_quat_wxyz
from guapo_robosuite.environments.robots import ArmSpec, adapt_robot_model
from guapo_robosuite.errors import ConfigError
from guapo_robosuite.geometry.workspace import WORKSPACE

#: The workspace camera: the one perception sees the box through (§III-A, Algorithm 1's "Run perception").
GLOBAL_CAMERA = "workspace"
#: The table's full size (x, y, z), metres.
TABLE_FULL_SIZE_M = (0.8, 0.8, 0.05)
#: The table top's centre, world frame, metres: the box stands on it at z = TABLE_OFFSET_M[2].
TABLE_OFFSET_M = (0.0, 0.0, WORKSPACE.table_top_z_m)


class Scene(NamedTuple):
    """The merged task model and the two objects the env looks up by body name."""

    model: ManipulationTask
    box: HoleBoxObject
    peg: CylinderObject


def workspace_arena(config: PegInHoleConfig) -> TableArena:
    """The table arena with the workspace camera :data:`GLOBAL_CAMERA` (position, look-at target and fovy from
    ``config``)."""
    arena = TableArena(table_full_size=TABLE_FULL_SIZE_M, table_offset=TABLE_OFFSET_M)
    arena.set_origin([0, 0, 0])
    eye = np.array(config.global_camera_pos_world)
    arena.set_camera(
        camera_name=GLOBAL_CAMERA,
        pos=eye,
        quat=look_at_quat_wxyz(eye, np.array(config.global_camera_target_world)),
        camera_attribs={"fovy": str(config.global_camera_fovy_deg)},
    )
    return arena


def mount_peg(robot_model: Any, peg: CylinderObject, config: PegInHoleConfig) -> None:
    """Weld ``peg`` to the hand: append its body to the hand body, centred ``peg_length_m / 2`` along hand z."""
    peg_xml = peg.get_obj()
    peg_xml.set("pos", array_to_string([0.0, 0.0, config.peg_length_m / 2]))
    hand = find_elements(
        root=robot_model.worldbody, tags="body", attribs={"name": robot_model.eef_name["right"]}, return_first=True
    )
    hand.append(peg_xml)


def mount_wrist_camera(robot_model: Any, config: PegInHoleConfig) -> None:
    """Move the robot's wrist camera :data:`WRIST_CAMERA` to ``wrist_camera_pos_hand_m``, tilted by
    ``wrist_camera_tilt_deg`` (:func:`~guapo_robosuite.environments.rendering.wrist_camera_quat_wxyz`), with
    ``wrist_camera_fovy_deg``."""
    wrist_cam = find_elements(
        root=robot_model.worldbody, tags="camera", attribs={"name": WRIST_CAMERA}, return_first=True
    )
    if wrist_cam is None:
        raise ConfigError(f"the robot model has no camera {WRIST_CAMERA!r} to mount")
    wrist_pos = np.array(config.wrist_camera_pos_hand_m, dtype=np.float64)
    wrist_cam.set("pos", array_to_string(wrist_pos))
    wrist_cam.set("quat", array_to_string(wrist_camera_quat_wxyz(wrist_pos, config.wrist_camera_tilt_deg)))
    wrist_cam.set("fovy", str(float(config.wrist_camera_fovy_deg)))


def build_scene(config: PegInHoleConfig, robot: Any, arm: ArmSpec, arm_init_qpos: NDArray[np.float64]) -> Scene:
    """The task model of one episode's build (robosuite's ``_load_model``): the robot at the table with its start
    joints, adapted to the task (:func:`~guapo_robosuite.environments.robots.adapt_robot_model`), the peg in its hand,
    the wrist camera moved, the arena and the box."""
    robot_model = robot.robot_model
    robot_model.set_base_xpos(robot_model.base_xpos_offset["table"](TABLE_FULL_SIZE_M[0]))
    robot.init_qpos = arm_init_qpos.copy()
    adapt_robot_model(robot_model, arm)
    arena = workspace_arena(config)
    box = HoleBoxObject("box", config)
    peg = make_peg(config)
    mount_peg(robot_model, peg, config)
    mount_wrist_camera(robot_model, config)
    model = ManipulationTask(mujoco_arena=arena, mujoco_robots=[robot_model], mujoco_objects=[box])
    model.merge_assets(peg)
    return Scene(model, box, peg)


def hide_robot_visuals_from_lean_views(mj_model: Any, body_ids: set[int]) -> None:
    """Move the visual geoms (group 1) of the bodies ``body_ids`` to
    :data:`~guapo_robosuite.environments.rendering.ROBOT_VISUAL_GROUP`, which the lean wrist renderer leaves out."""
    for gid in range(mj_model.ngeom):
        if int(mj_model.geom_bodyid[gid]) in body_ids and int(mj_model.geom_group[gid]) == 1:
            mj_model.geom_group[gid] = ROBOT_VISUAL_GROUP


#: The world body's geoms the wrist camera's task view (``wrist_view_geoms='task'``) draws besides the box and peg.
TASK_VIEW_WORLD_GEOMS: tuple[str, ...] = ("table_visual", "floor")


def task_view_geoms(mj_model: Any, body_ids: set[int]) -> tuple[int, ...]:
    """The geoms of the task view: those of the bodies ``body_ids`` and of their descendants (the box and the peg),
    and the table top and floor (:data:`TASK_VIEW_WORLD_GEOMS`); not the robot's mount, the table legs, the arena's
    walls or robosuite's target markers."""
    def under(body: int) -> bool:
        while body > 0:
            if body in body_ids:
                return True
            body = int(mj_model.body_parentid[body])
        return False

    names = {mj_model.geom(g).name for g in range(mj_model.ngeom)}
    world = {mj_model.geom(n).id for n in TASK_VIEW_WORLD_GEOMS if n in names}
    return tuple(g for g in range(mj_model.ngeom) if g in world or under(int(mj_model.geom_bodyid[g])))
