"""Domain-randomised synthetic training renders for the learned keypoint detector (paper §IV-A).

The paper trains DOPE "with synthetic data and domain randomization using NDDS" (§IV-A, Fig. "dope_dr"). This
module is the simulated counterpart: :class:`PerceptionScene` is the PegInHole scene (same table, box, robot and
workspace camera) with a handful of fixed distractor objects added, and :meth:`PerceptionScene.randomize` redraws,
per image,

* the box pose (the task's placement ranges, widened by ``box_xy_widen_m`` / ``box_yaw_widen_rad``);
* textures and colours: each of the box, table, floor/walls and distractor geoms gets a material drawn from the
  model's textured materials (or none, i.e. a flat colour), with a random ``mat_rgba`` / ``geom_rgba`` tint;
* lighting: position, direction, diffuse/ambient/specular of the scene light and of the headlight;
* camera jitter: a small perturbation of the workspace camera's position (std ``camera_jitter_pos_m``) and
  orientation (a rotation of at most ``camera_jitter_rot_deg``); the ground truth uses the perturbed pose;
* the robot arm's joint angles (mostly near the start pose, sometimes anywhere in 70 % of the joint range), which
  partially occludes the box;
* the distractors' positions on the table (at least ``distractor_clearance_m`` from the box) or hidden.

Ground truth per image: the 9 keypoints (8 corners + centroid, order of ``cuboid.py``) of
``env.box_cuboid().keypoints_box()`` mapped by ``T_cam_box = T_cam_world @ T_world_box`` and projected with the
view's intrinsics, ``(u, v) = (fx x/z + cx, fy y/z + cy)`` in image pixels (the integer-centred convention of
``camera.py``). A keypoint is marked *visible* when it projects inside the image and the ray from the camera
centre to it is not blocked by another object (the robot or a distractor). The box itself is excluded from that
ray test, so self-occluded corners stay visible, as in DOPE's training data (the network must infer them).

MuJoCo notes: geom materials (``geom_matid``), colours (``geom_rgba``, ``mat_rgba``) and light parameters are
copied into the scene at every ``update_scene``, so changing them in the ``MjModel`` takes effect at the next
render without touching the GL context (texture *images* would need ``mjr_uploadTexture``; we only reassign
existing textured materials). Body and camera poses need ``sim.forward()``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import mujoco
import numpy as np
from numpy.typing import NDArray
from robosuite.models.objects import BallObject, BoxObject, CylinderObject, MujocoObject
from robosuite.utils.mjcf_utils import CustomMaterial

from guapo_robosuite.compat import mj_data, mj_model
from guapo_robosuite.config import Config, setting
from guapo_robosuite.environments.peg_in_hole import PegInHole
from guapo_robosuite.environments.scene import GLOBAL_CAMERA, TABLE_FULL_SIZE_M
from guapo_robosuite.errors import ConfigError
from guapo_robosuite.perception.camera import transform_points
from guapo_robosuite.perception.cuboid import NUM_KEYPOINTS
from guapo_robosuite.perception.learned import PerceptionTrainingConfig

FloatArray = NDArray[np.float64]

#: (kind, robosuite texture) of each distractor; each gets its own textured material, which the randomiser
#: also reuses for the box, table and floor.
DISTRACTOR_SPECS: tuple[tuple[str, str], ...] = (
    ("box", "WoodRed"),
    ("box", "PlasterGray"),
    ("cylinder", "Metal"),
    ("cylinder", "WoodBlue"),
    ("ball", "Ceramic"),
    ("ball", "Brass"),
    ("box", "BricksWhite"),
    ("cylinder", "WoodDark"),
)
#: Where hidden distractors are parked (below the floor, out of view), world frame, metres.
HIDDEN_POS_WORLD = (0.0, 0.0, -5.0)


@dataclass(frozen=True)
class RandomizationConfig(Config):
    """Ranges of the per-image domain randomisation of :class:`PerceptionScene`."""

    box_xy_widen_m: float = setting(PerceptionTrainingConfig.box_xy_widen_m, low=0.0)
    """The box centre is drawn from the task's x/y placement ranges widened by this on each side, metres."""
    box_yaw_widen_rad: float = setting(PerceptionTrainingConfig.box_yaw_widen_rad, low=0.0)
    """The box yaw range is widened by this on each side, radians (keep the total well inside ±pi/4: the box is
    4-fold symmetric, so corner identities are only defined up to the yaw range)."""
    camera_jitter_pos_m: float = setting(0.004, low=0.0)
    """Std of the camera position jitter per axis, metres."""
    camera_jitter_rot_deg: float = setting(0.5, low=0.0)
    """Maximum angle of the camera orientation jitter (uniform axis, uniform angle), degrees."""
    distractor_on_table_prob: float = setting(0.6, low=0.0, high=1.0)
    """Probability that a given distractor is placed on the table (else hidden), per distractor and image."""
    distractor_clearance_m: float = setting(0.05, low=0.0)
    """Minimum gap between a distractor's bounding circle and the box's, metres."""
    arm_wide_prob: float = setting(0.3, low=0.0, high=1.0)
    """Probability of an arm pose drawn from 70 % of the full joint range (else start pose ± arm_near_rad)."""
    arm_near_rad: float = setting(0.4, low=0.0)
    """Half-width of the uniform perturbation of each joint around the start pose, radians."""
    plain_color_prob: float = setting(0.25, low=0.0, high=1.0)
    """Probability that a surface gets no material (a flat random colour), per surface and image."""
    keep_box_material_prob: float = setting(0.35, low=0.0, high=1.0)
    """Probability that the box keeps its own wood material (the test-time look), per image."""
    min_visible_keypoints: int = setting(6, low=0, high=NUM_KEYPOINTS)
    """Occlusion configurations (arm and distractors) are redrawn until at least this many keypoints are
    visible (up to 10 tries)."""


@dataclass(frozen=True)
class SyntheticSample:
    """One randomised render and its ground truth.

    Attributes:
        image: RGB, uint8, (H, W, 3), top row first (the full workspace frame).
        keypoints_px: the 9 projected keypoints, image pixels ``(x, y)``, (9, 2).
        visible: (9,) bool, inside the image and not occluded by another object.
        T_world_cam: the (jittered) camera pose used for the render, OpenCV axes, (4, 4).
        T_world_box: the box pose, (4, 4).
    """

    image: NDArray[np.uint8]
    keypoints_px: FloatArray
    visible: NDArray[np.bool_]
    T_world_cam: FloatArray
    T_world_box: FloatArray


def _make_distractors() -> list[MujocoObject]:
    objs: list[MujocoObject] = []
    for i, (kind, texture) in enumerate(DISTRACTOR_SPECS):
        mat = CustomMaterial(
            texture=texture,
            tex_name=f"dr_tex{i}",
            mat_name=f"dr_mat{i}",
            tex_attrib={"type": "cube"},
            mat_attrib={"texrepeat": "1 1", "specular": "0.3", "shininess": "0.2"},
        )
        name = f"distractor{i}"
        obj: MujocoObject
        if kind == "box":
            size = [0.025 + 0.01 * (i % 3), 0.035, 0.02 + 0.015 * (i % 2)]  # half extents, m
            obj = BoxObject(name=name, size=size, material=mat, joints=None, obj_type="visual")
        elif kind == "cylinder":
            obj = CylinderObject(name=name, size=[0.02 + 0.005 * (i % 3), 0.04], material=mat, joints=None,
                                 obj_type="visual")
        else:
            obj = BallObject(name=name, size=[0.025 + 0.005 * (i % 2)], material=mat, joints=None, obj_type="visual")
        objs.append(obj)
    return objs


class PerceptionScene(PegInHole):
    """PegInHole with fixed distractor objects and per-image domain randomisation (:meth:`randomize`).

    Construct directly: ``PerceptionScene(robots="Panda", use_wrist_camera=False, seed=s)`` then ``reset()``.
    The scene is meant for rendering only (it is never stepped): :meth:`randomize` writes model and data arrays
    and calls ``sim.forward()``.
    """

    def __init__(self, *args: Any, randomization: RandomizationConfig | None = None, **kwargs: Any) -> None:
        self.randomization = randomization if randomization is not None else RandomizationConfig()
        self._nominal: dict[str, Any] | None = None
        super().__init__(*args, **kwargs)

    def _load_model(self) -> None:
        super()._load_model()
        self.distractors = _make_distractors()
        self.model.merge_objects(self.distractors)
        self.model.mujoco_objects.extend(self.distractors)

    def _setup_references(self) -> None:
        super()._setup_references()
        m = mj_model(self.sim)
        self.distractor_body_ids = [self.sim.model.body_name2id(o.root_body) for o in self.distractors]

        def visual_geoms(body_ids: set[int]) -> list[int]:
            return [g for g in range(m.ngeom) if int(m.geom_bodyid[g]) in body_ids and int(m.geom_group[g]) == 1]

        self.box_geom_ids = visual_geoms({self.box_body_id})
        table_body = self.sim.model.body_name2id("table")
        self.table_geom_ids = [g for g in visual_geoms({table_body})
                               if mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_GEOM, g) == "table_visual"]
        self.table_leg_geom_ids = [g for g in visual_geoms({table_body}) if g not in self.table_geom_ids]
        world_vis = visual_geoms({0})
        self.floor_geom_ids = [g for g in world_vis if mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_GEOM, g) == "floor"]
        self.wall_geom_ids = [g for g in world_vis if g not in self.floor_geom_ids]
        self.distractor_geom_ids = [visual_geoms({b}) for b in self.distractor_body_ids]
        self.camera_id = self.sim.model.camera_name2id(GLOBAL_CAMERA)
        # every textured material of the model except the robot's own
        self.texture_material_ids = [
            i for i in range(m.nmat)
            if int(m.mat_texid[i].max()) >= 0
            and not (mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_MATERIAL, i) or "").startswith("robot0_")
        ]
        self.box_material_id = int(m.geom_matid[self.box_geom_ids[0]])
        robot_model = self.robots[0].robot_model
        self.arm_qpos_ids = [int(m.jnt_qposadr[self.sim.model.joint_name2id(j)]) for j in robot_model.joints]
        self.arm_ranges = np.array([m.jnt_range[self.sim.model.joint_name2id(j)] for j in robot_model.joints])
        self._nominal = {
            "cam_pos": np.array(m.cam_pos[self.camera_id]),
            "cam_quat": np.array(m.cam_quat[self.camera_id]),
            "light_pos": np.array(m.light_pos),
            "light_dir": np.array(m.light_dir),
            "geom_rgba": np.array(m.geom_rgba),
            "geom_matid": np.array(m.geom_matid),
            "mat_rgba": np.array(m.mat_rgba),
        }

    # ------------------------------------------------------------------------------------------
    def restore_nominal(self) -> None:
        """Undo the randomisation of materials, colours, lights and the camera (arm and box poses stay)."""
        assert self._nominal is not None
        m = mj_model(self.sim)
        m.cam_pos[self.camera_id] = self._nominal["cam_pos"]
        m.cam_quat[self.camera_id] = self._nominal["cam_quat"]
        m.light_pos[:] = self._nominal["light_pos"]
        m.light_dir[:] = self._nominal["light_dir"]
        m.geom_rgba[:] = self._nominal["geom_rgba"]
        m.geom_matid[:] = self._nominal["geom_matid"]
        m.mat_rgba[:] = self._nominal["mat_rgba"]
        for b in self.distractor_body_ids:
            m.body_pos[b] = HIDDEN_POS_WORLD
        self.sim.forward()

    def _random_surface(self, geom_ids: list[int], rng: np.random.Generator, keep_matid: int | None = None) -> None:
        """Give ``geom_ids`` one random material (or a flat colour) and tint, see the module docstring."""
        m = mj_model(self.sim)
        r = self.randomization
        if keep_matid is not None:
            matid = keep_matid
        elif rng.random() < r.plain_color_prob:
            matid = -1
        else:
            matid = int(rng.choice(self.texture_material_ids))
        rgba = np.concatenate([rng.uniform(0.05, 1.0, 3), [1.0]])
        for g in geom_ids:
            m.geom_matid[g] = matid
            m.geom_rgba[g] = rgba

    def randomize(self, rng: np.random.Generator) -> None:
        """Redraw everything listed in the module docstring; ends with ``sim.forward()``."""
        if self._nominal is None:
            raise ConfigError("PerceptionScene.randomize() needs a reset() first")
        m = mj_model(self.sim)
        d = mj_data(self.sim)
        r = self.randomization
        c = self.config
        nom = self._nominal
        # ----- box pose
        x = rng.uniform(c.box_x_range_m[0] - r.box_xy_widen_m, c.box_x_range_m[1] + r.box_xy_widen_m)
        y = rng.uniform(c.box_y_range_m[0] - r.box_xy_widen_m, c.box_y_range_m[1] + r.box_xy_widen_m)
        yaw = rng.uniform(c.box_yaw_range_rad[0] - r.box_yaw_widen_rad, c.box_yaw_range_rad[1] + r.box_yaw_widen_rad)
        box_pos = np.array([x, y, self.table_top_z + c.box_height_m / 2])
        self.box_pos_world = box_pos
        self.box_yaw_rad = float(yaw)
        m.body_pos[self.box_body_id] = box_pos
        m.body_quat[self.box_body_id] = [math.cos(yaw / 2), 0.0, 0.0, math.sin(yaw / 2)]
        # ----- materials and colours: materials' tints first, then surfaces
        m.mat_rgba[:] = nom["mat_rgba"]
        for i in self.texture_material_ids:
            m.mat_rgba[i] = np.concatenate([rng.uniform(0.4, 1.0, 3), [1.0]])
        keep = self.box_material_id if rng.random() < r.keep_box_material_prob else None
        if keep is not None:
            m.mat_rgba[keep] = np.concatenate([rng.uniform(0.8, 1.0, 3), [1.0]])
        self._random_surface(self.box_geom_ids, rng, keep)
        self._random_surface(self.table_geom_ids, rng)
        self._random_surface(self.table_leg_geom_ids, rng)
        self._random_surface(self.floor_geom_ids, rng)
        self._random_surface(self.wall_geom_ids, rng)
        for geoms in self.distractor_geom_ids:
            self._random_surface(geoms, rng)
        # ----- lights (the scene light and the headlight)
        for li in range(m.nlight):
            m.light_pos[li] = nom["light_pos"][li] + rng.uniform([-1.0, -1.0, -0.3], [1.0, 1.0, 0.8])
            target = np.array([0.0, -0.1, self.table_top_z]) + rng.uniform(-0.3, 0.3, 3)
            direction = target - m.light_pos[li]
            m.light_dir[li] = direction / np.linalg.norm(direction)
            m.light_diffuse[li] = rng.uniform(0.3, 1.0) * rng.uniform(0.8, 1.0, 3)
            m.light_ambient[li] = rng.uniform(0.0, 0.3, 3)
            m.light_specular[li] = rng.uniform(0.0, 0.5, 3)
        m.vis.headlight.diffuse[:] = rng.uniform(0.0, 0.6) * np.ones(3)
        m.vis.headlight.ambient[:] = rng.uniform(0.0, 0.3) * np.ones(3)
        # ----- camera jitter
        m.cam_pos[self.camera_id] = nom["cam_pos"] + r.camera_jitter_pos_m * rng.standard_normal(3)
        axis = rng.standard_normal(3)
        axis /= np.linalg.norm(axis)
        dq = np.zeros(4)
        mujoco.mju_axisAngle2Quat(dq, axis, math.radians(rng.uniform(0.0, r.camera_jitter_rot_deg)))
        q = np.zeros(4)
        mujoco.mju_mulQuat(q, nom["cam_quat"], dq)
        m.cam_quat[self.camera_id] = q
        # ----- occluders: arm pose and distractors, redrawn while too many keypoints are hidden
        for _ in range(10):
            self._random_occluders(rng, box_pos)
            mujoco.mj_forward(m, d)
            if int(self.keypoint_truth()[1].sum()) >= r.min_visible_keypoints:
                break
        self.sim.forward()

    def _random_occluders(self, rng: np.random.Generator, box_pos: FloatArray) -> None:
        m = mj_model(self.sim)
        d = mj_data(self.sim)
        r = self.randomization
        init = np.array(self.arm_init_qpos)
        if rng.random() < r.arm_wide_prob:
            mid = self.arm_ranges.mean(axis=1)
            half = 0.35 * (self.arm_ranges[:, 1] - self.arm_ranges[:, 0])
            q = rng.uniform(mid - half, mid + half)
        else:
            q = np.clip(init + rng.uniform(-r.arm_near_rad, r.arm_near_rad, init.shape),
                        self.arm_ranges[:, 0], self.arm_ranges[:, 1])
        d.qpos[self.arm_qpos_ids] = q
        d.qvel[:] = 0.0
        box_radius = math.sqrt(2.0) * self.config.box_size_xy_m / 2
        half_table = np.array(TABLE_FULL_SIZE_M[:2]) / 2 - 0.04
        for b, geoms in zip(self.distractor_body_ids, self.distractor_geom_ids):
            m.body_pos[b] = HIDDEN_POS_WORLD
            if rng.random() >= r.distractor_on_table_prob:
                continue
            g = geoms[0]
            radius = float(m.geom_rbound[g])
            for _ in range(20):
                xy = rng.uniform(-half_table, half_table)
                if np.linalg.norm(xy - box_pos[:2]) >= box_radius + radius + r.distractor_clearance_m:
                    break
            else:
                continue
            # rest on the table: lowest point of the geom at the table top
            if int(m.geom_type[g]) == int(mujoco.mjtGeom.mjGEOM_SPHERE):
                z_half = float(m.geom_size[g][0])
            else:
                z_half = float(m.geom_size[g][2] if int(m.geom_type[g]) == int(mujoco.mjtGeom.mjGEOM_BOX)
                               else m.geom_size[g][1])
            m.body_pos[b] = [xy[0], xy[1], self.table_top_z + z_half - float(m.geom_pos[g][2])]
            yaw = rng.uniform(-math.pi, math.pi)
            m.body_quat[b] = [math.cos(yaw / 2), 0.0, 0.0, math.sin(yaw / 2)]

    def keypoint_truth(self) -> tuple[FloatArray, NDArray[np.bool_], FloatArray]:
        """Ground truth for the current state: keypoints (9, 2) image px, visible (9,), T_world_cam (4, 4).

        Call after ``forward()`` (camera and body poses are read from ``data``).
        """
        from guapo_robosuite.perception.camera import CameraIntrinsics, mujoco_cam_to_opencv

        m = mj_model(self.sim)
        d = mj_data(self.sim)
        c = self.config
        cam_pos = np.array(d.cam_xpos[self.camera_id])
        T_world_cam = mujoco_cam_to_opencv(cam_pos, d.cam_xmat[self.camera_id])
        intr = CameraIntrinsics.from_fovy(float(m.cam_fovy[self.camera_id]), c.global_camera_width_px,
                                          c.global_camera_height_px)
        kp_world = transform_points(self.T_world_box, self.box_cuboid().keypoints_box())  # (9, 3)
        kp_cam = transform_points(np.linalg.inv(T_world_cam), kp_world)  # (9, 3)
        px = intr.project(kp_cam)  # (9, 2)
        visible = intr.pixels_in_view(px)
        groups = np.array([0, 1, 0, 1, 0, 0], dtype=np.uint8)  # visual geoms (group 1) and robot visuals (3)
        geomid = np.zeros(1, dtype=np.int32)
        for k in range(NUM_KEYPOINTS):
            if not visible[k]:
                continue
            vec = kp_world[k] - cam_pos
            dist = float(np.linalg.norm(vec))
            hit = mujoco.mj_ray(m, d, cam_pos, vec / dist, groups, 1, self.box_body_id, geomid)
            # table/floor hits at the bottom corners are at ~dist; anything 1 cm nearer blocks the view
            if 0.0 <= hit < dist - 0.01:
                visible[k] = False
        return px, visible, T_world_cam

    def sample(self, rng: np.random.Generator) -> SyntheticSample:
        """Randomise, render the workspace camera and return the image with its ground truth."""
        self.randomize(rng)
        px, visible, T_world_cam = self.keypoint_truth()
        return SyntheticSample(self.render_global(), px, visible, T_world_cam, self.T_world_box)


__all__ = [
    "DISTRACTOR_SPECS",
    "PerceptionScene",
    "RandomizationConfig",
    "SyntheticSample",
]
