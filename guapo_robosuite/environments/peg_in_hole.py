"""The PegInHole task of the GUAPO paper (§IV–V), as a robosuite ``ManipulationEnv``.

A Panda (or another arm of ``environments/robots.py``) with a peg welded to its hand must insert the peg
into a square hole in a box that sits somewhere on the table. Actions are 3-D end-effector displacements
through robosuite's OSC_POSITION controller (the stand-in for the paper's RMPs) at 20 Hz; the controller runs at every
500 Hz physics substep. After ``import guapo_robosuite``::

    env = robosuite.make("PegInHole", robots="Panda")

gives the paper's setting. Task settings are the fields of :class:`PegInHoleConfig`; pass them as
keyword arguments (``robosuite.make("PegInHole", robots="Panda", reward_mode="shaped")``) or as
``task_config=PegInHoleConfig(...)``. robosuite's own arguments keep their robosuite meaning: the camera ones
(``camera_names``, ``camera_heights``, ``camera_widths``, ``camera_depths``; ``environments/cameras.py``), the
renderer flags, ``use_camera_obs``, ``use_object_obs``, ``ignore_done``, and ``reward_scale``, which robosuite's
``GymWrapper`` reads. ``robosuite.wrappers.GymWrapper(env)`` works unpatched, and, as for every robosuite env,
reports the horizon as ``terminated``; ``gymnasium.make("guapo_robosuite/PegInHole-v0")`` (``gym_env.py``) reports
it as ``truncated``, as gymnasium's time limits are.
"""

from __future__ import annotations

import inspect
from collections import OrderedDict
from collections.abc import Mapping
from typing import TYPE_CHECKING, Any

import mujoco
import numpy as np
from numpy.typing import NDArray
from robosuite.controllers import load_composite_controller_config, load_part_controller_config
from robosuite.environments.manipulation.manipulation_env import ManipulationEnv
from robosuite.models.arenas import TableArena
from robosuite.models.tasks import ManipulationTask
from robosuite.utils.mjcf_utils import array_to_string, find_elements
from robosuite.utils.observables import Observable, sensor

from guapo_robosuite.controllers.lean_osc import LeanOSCPosition
from guapo_robosuite.environments import estimates
from guapo_robosuite.environments.cameras import (
    WRIST_CAMERA,
    CameraObs,
    camera_observables,
    check_camera_names,
    check_renderer_flags,
    resolve_cameras,
)
from guapo_robosuite.environments.config import PegInHoleConfig, check_field_names, reward_shaping_overrides
from guapo_robosuite.environments.objects import HoleBoxObject, make_peg
from guapo_robosuite.environments.rendering import (
    ROBOT_VISUAL_GROUP,
    CameraRenderer,
    RendererCache,
    look_at_quat_wxyz,
    wrist_camera_quat_wxyz,
)
from guapo_robosuite.environments.robots import adapt_robot_model, check_robots, resolve_init_qpos
from guapo_robosuite.errors import ActionError, ConfigError, EnvStateError
from guapo_robosuite.geometry.regions import BoxRegion
from guapo_robosuite.geometry.validation import finite_scalar, finite_vector
from guapo_robosuite.keys import PEG_TIP_KEY

if TYPE_CHECKING:
    from guapo_robosuite.environments.perception import EnvPerception
    from guapo_robosuite.perception.camera import GlobalCameraView
    from guapo_robosuite.perception.cuboid import Cuboid
    from guapo_robosuite.perception.estimate import PoseEstimate

FloatArray = NDArray[np.float64]

GLOBAL_CAMERA = "workspace"
TABLE_FULL_SIZE_M = (0.8, 0.8, 0.05)
TABLE_OFFSET_M = (0.0, 0.0, 0.8)
#: Extra margin of the fallback prior region beyond every allowed S_u, metres.
PRIOR_MARGIN_M = 0.005
#: MuJoCo warnings that mean the simulation diverged (MuJoCo resets the state when they fire).
UNSTABLE_WARNINGS = (mujoco.mjtWarning.mjWARN_BADQACC, mujoco.mjtWarning.mjWARN_BADQPOS, mujoco.mjtWarning.mjWARN_BADQVEL)
#: How far the peg tip may sink into the table top or the hole's floor before it counts as penetration, metres.
PENETRATION_TOLERANCE_M = 0.01
#: How many times a reset re-samples the box before giving up on ``min_start_distance_m``.
MAX_PLACEMENT_TRIES = 100


def default_controller_config(action_scale_m: float, robot: str = "Panda") -> dict[str, Any]:
    """robosuite's BASIC composite config for ``robot`` with OSC_POSITION on the arm (±action_scale_m per step)."""
    cfg = load_composite_controller_config(controller="BASIC", robot=robot)
    arm = load_part_controller_config(default_controller="OSC_POSITION")
    arm["output_max"] = [action_scale_m] * 3
    arm["output_min"] = [-action_scale_m] * 3
    arm["gripper"] = {"type": "GRIP"}
    cfg["body_parts"] = {"right": arm}  # the supported arms have no legs, torso, head or base to control
    return dict(cfg)


#: The keyword arguments PegInHole passes on to robosuite's ManipulationEnv (the rest it sets itself).
_MANIPULATION_ENV_ARGS = frozenset(inspect.signature(ManipulationEnv.__init__).parameters) - {
    "self", "robots", "controller_configs", "gripper_types", "initialization_noise", "use_camera_obs",
    "control_freq", "horizon", "ignore_done", "hard_reset", "seed"}


def _start_noise_rng(seed: int | None) -> np.random.Generator:
    """The stream of ``init_qpos_noise_rad``: derived from the env seed, apart from the box placement's."""
    return np.random.default_rng(None if seed is None else np.random.SeedSequence([int(seed), 0x71706F73]))


class PegInHole(ManipulationEnv):
    """Peg insertion into a box with a hole (Lee, Florensa et al., ICRA 2020, §IV–V).

    Args:
        robots: one of :data:`~guapo_robosuite.environments.robots.SUPPORTED_ROBOTS` (``"Panda"``, the paper's robot,
            by default); the peg replaces the arm's gripper (see :mod:`guapo_robosuite.environments.robots`).
        task_config: a :class:`PegInHoleConfig`, or a mapping of its fields; keyword arguments
            that name config fields override it.
        controller_configs: robosuite composite controller config; default OSC_POSITION on the arm.
        seed: seeds the env's RNG (box placement).
        hard_reset: rebuild the MuJoCo model at each reset (robosuite's default, ~1.5 s); default False.
        use_camera_obs: robosuite's flag; when given it turns the camera observations of ``camera_names`` (default
            the wrist camera) on or off and sets ``use_wrist_camera`` (winning over it), so robomimic's
            ``EnvRobosuite``, which always passes it, gets the image observations it asks for.
        use_object_obs: robosuite's flag: False drops the ``object-state`` observation (the peg tip).
        ignore_done: robosuite's flag: True lets an episode run past its horizon and past a success (the
            step never reports done, except for a diverged simulation). robomimic's env adapter sets it.
        **kwargs: config field overrides, plus robosuite ``ManipulationEnv`` arguments (``camera_names``,
            ``camera_heights``, ``camera_widths``, ``camera_depths``: see ``environments/cameras.py``;
            ``has_renderer``, which needs a display; ``has_offscreen_renderer``, without which the env renders
            nothing; ``renderer``, ``render_camera``, ...).

    With these three flags, ``robosuite.make("PegInHole", **env_kwargs)`` accepts exactly the call that
    robomimic's ``EnvRobosuite`` makes from a demo file's ``env_args``, and a reset from a model XML
    (``reset_from_xml_string``, robomimic's ``reset_to``) keeps the box where that XML put it.
    """

    def __init__(
        self,
        robots: str | list[str] = "Panda",
        task_config: PegInHoleConfig | Mapping[str, Any] | None = None,
        controller_configs: dict[str, Any] | None = None,
        seed: int | None = None,
        hard_reset: bool = False,
        initialization_noise: dict[str, Any] | str | None = None,
        use_camera_obs: bool | None = None,
        use_object_obs: bool = True,
        ignore_done: bool = False,
        **kwargs: Any,
    ):
        flags = {"use_object_obs": use_object_obs, "ignore_done": ignore_done}
        if use_camera_obs is not None:
            flags["use_camera_obs"] = use_camera_obs
        for name, flag in flags.items():
            if not isinstance(flag, (bool, np.bool_)):
                raise ConfigError(f"{name} must be a bool, got {flag!r}")
        self.use_object_obs = bool(use_object_obs)
        config_overrides = {k: kwargs.pop(k) for k in list(kwargs) if k in PegInHoleConfig.__dataclass_fields__}
        if task_config is None:
            config = PegInHoleConfig()
        elif isinstance(task_config, PegInHoleConfig):
            config = task_config
        elif isinstance(task_config, Mapping):
            config = PegInHoleConfig.from_dict(task_config)
        else:
            raise ConfigError(f"task_config must be a PegInHoleConfig or a mapping, got {type(task_config).__name__}")
        config_overrides.update(reward_shaping_overrides(kwargs.pop("reward_shaping", None), config, config_overrides))
        self.config = config.replace(**check_field_names(config_overrides)) if config_overrides else config
        self.arm_spec = check_robots(robots)
        #: The arm's start joints (``init_qpos``, or the arm's own where it is left at its default).
        self.arm_init_qpos = resolve_init_qpos(self.arm_spec, self.config.init_qpos)
        for name in ("gripper_types", "control_freq"):  # (horizon is a config field, taken above)
            if name in kwargs:
                raise ConfigError(f"{name!r} is set by PegInHole itself; use the task config fields instead")
        unknown = sorted(set(kwargs) - _MANIPULATION_ENV_ARGS)
        if unknown:  # robosuite would raise a bare TypeError for the first one only
            raise ConfigError(f"unknown PegInHole argument(s) {unknown}: neither PegInHoleConfig fields nor robosuite "
                              f"ManipulationEnv arguments (those are {sorted(_MANIPULATION_ENV_ARGS)})")
        self.camera_setup = resolve_cameras(kwargs, self.config, use_camera_obs)  # (takes robosuite's camera arguments)
        self.config = self.camera_setup.config
        self._has_offscreen = check_renderer_flags(kwargs, self.camera_setup.use_camera_obs)
        if self.config.S_u_hat_source == "simulated_perception" and not self._has_offscreen:
            raise ConfigError("S_u_hat_source='simulated_perception' renders the workspace camera at every reset, which "
                              "has_offscreen_renderer=False rules out: pass has_offscreen_renderer=True, or "
                              "S_u_hat_source='true' or 'manual'")
        if controller_configs is None:
            controller_configs = default_controller_config(self.config.action_scale_m, self.arm_spec.name)

        self.S_u_hat: BoxRegion | None = None
        self.box_pos_world = np.zeros(3)
        self.box_yaw_rad = 0.0
        self._fixed_box_pose: tuple[FloatArray, float] | None = None
        self._lean_osc: LeanOSCPosition | None = None
        self._renderers = RendererCache()
        self._wrist_renderer: CameraRenderer | None = None
        self._global_renderer: CameraRenderer | None = None
        #: μ̂_hole and σ of the current estimate (``S_u_hat_source``, ``set_S_u_hat``); None where none is set.
        self.hole_estimate: estimates.HoleEstimate | None = None
        #: The last reset's perception result (``S_u_hat_source='simulated_perception'``), else None.
        self.pose_estimate: PoseEstimate | None = None
        self._perception: EnvPerception | None = None
        self._perception_env_seed = seed
        self._step_success: bool | None = None
        self._warning_count = 0
        self._start_rng = _start_noise_rng(seed)
        #: When True the wrist observation is a black frame and the camera is not rendered in ``step``; a caller
        #: that needs the frame renders it with :meth:`render_wrist` (GuapoEnv, on the steps π_RL observes).
        self.defer_wrist_render = False

        super().__init__(
            robots=[self.arm_spec.name],
            controller_configs=controller_configs,
            gripper_types=None,
            initialization_noise=initialization_noise,
            use_camera_obs=False,  # robosuite's own camera sensors stay off: PegInHole renders its cameras itself
            control_freq=self.config.control_freq_hz,
            horizon=self.config.horizon,
            ignore_done=bool(ignore_done),
            hard_reset=hard_reset,
            seed=seed,
            **self.camera_setup.robosuite_kwargs(),
            **kwargs,
        )
        #: robosuite's flag, with its meaning: whether ``camera_names`` add image observations (GymWrapper reads it).
        self.use_camera_obs = self.camera_setup.use_camera_obs

    @property
    def reward_scale(self) -> float:
        """robosuite's ``reward_scale``: the factor on the task's reward. PegInHole's rewards are the paper's, unscaled
        (sparse: -1 per step, 0 on success; shaped: at most 1, on success), so it is 1.0. robosuite's ``GymWrapper``
        reads it for its ``reward_range`` (0, reward_scale), which does not bound the sparse reward from below."""
        return 1.0

    @property
    def observed_cameras(self) -> tuple[CameraObs, ...]:
        """The cameras whose ``<camera>_image`` (and ``<camera>_depth``) are observations (empty with
        ``use_camera_obs=False``)."""
        return self.camera_setup.observed

    # ------------------------------------------------------------------------------------------
    # model
    # ------------------------------------------------------------------------------------------
    def _load_model(self) -> None:
        super()._load_model()
        c = self.config
        robot_model = self.robots[0].robot_model
        robot_model.set_base_xpos(robot_model.base_xpos_offset["table"](TABLE_FULL_SIZE_M[0]))
        self.robots[0].init_qpos = self.arm_init_qpos.copy()
        adapt_robot_model(robot_model, self.arm_spec)

        arena = TableArena(table_full_size=TABLE_FULL_SIZE_M, table_offset=TABLE_OFFSET_M)
        arena.set_origin([0, 0, 0])
        eye = np.array(c.global_camera_pos_world)
        arena.set_camera(
            camera_name=GLOBAL_CAMERA,
            pos=eye,
            quat=look_at_quat_wxyz(eye, np.array(c.global_camera_target_world)),
            camera_attribs={"fovy": str(c.global_camera_fovy_deg)},
        )

        self.box = HoleBoxObject("box", c)
        self.peg = make_peg(c)
        peg_xml = self.peg.get_obj()
        peg_xml.set("pos", array_to_string([0.0, 0.0, c.peg_length_m / 2]))
        hand = find_elements(
            root=robot_model.worldbody, tags="body", attribs={"name": robot_model.eef_name["right"]}, return_first=True
        )
        hand.append(peg_xml)
        wrist_cam = find_elements(
            root=robot_model.worldbody, tags="camera", attribs={"name": WRIST_CAMERA}, return_first=True
        )
        if wrist_cam is None:
            raise ConfigError(f"the robot model has no camera {WRIST_CAMERA!r} to mount")
        wrist_pos = np.array(c.wrist_camera_pos_hand_m, dtype=np.float64)
        wrist_cam.set("pos", array_to_string(wrist_pos))
        wrist_cam.set("quat", array_to_string(wrist_camera_quat_wxyz(wrist_pos, c.wrist_camera_tilt_deg)))
        wrist_cam.set("fovy", str(float(c.wrist_camera_fovy_deg)))

        self.model = ManipulationTask(mujoco_arena=arena, mujoco_robots=[robot_model], mujoco_objects=[self.box])
        self.model.merge_assets(self.peg)

    def _setup_references(self) -> None:
        super()._setup_references()
        m = self.sim.model
        self.box_body_id = m.body_name2id(self.box.root_body)
        self.peg_body_id = m.body_name2id(self.peg.root_body)
        self.table_top_z = TABLE_OFFSET_M[2]
        raw = self.sim.model._model
        robot_bodies = {m.body_name2id(b) for b in self.robots[0].robot_model.bodies}
        for gid in range(raw.ngeom):
            if int(raw.geom_bodyid[gid]) in robot_bodies and int(raw.geom_group[gid]) == 1:
                raw.geom_group[gid] = ROBOT_VISUAL_GROUP

    def _setup_observables(self) -> OrderedDict[str, Observable]:
        camera_obs, self.use_camera_obs = self.use_camera_obs, False  # robosuite's camera sensors stay off
        try:
            observables: OrderedDict[str, Observable] = super()._setup_observables()
        finally:
            self.use_camera_obs = camera_obs

        @sensor(modality="object")
        def peg_tip_pos(obs_cache: dict[str, Any]) -> FloatArray:
            return self.peg_tip_pos_world

        observables[PEG_TIP_KEY] = Observable(
            name=PEG_TIP_KEY, sensor=peg_tip_pos, sampling_rate=self.control_freq, active=self.use_object_obs)
        check_camera_names(self.camera_setup.names, self.sim.model.camera_names)
        observables.update(camera_observables(self, self.camera_setup.observed))
        if self.config.estimate_observation:
            observables.update(estimates.estimate_observables(self))
        return observables

    # ------------------------------------------------------------------------------------------
    # rendering
    # ------------------------------------------------------------------------------------------
    def _renderer(self, camera_name: str, width: int, height: int) -> CameraRenderer:
        """The renderer of one camera at one size: lean for the wrist camera (``lean_wrist_render``), else full."""
        if not self._has_offscreen:
            raise EnvStateError("this PegInHole was made with has_offscreen_renderer=False, so it renders no camera "
                                "frame: make it with has_offscreen_renderer=True (robosuite's default)")
        lean = camera_name == WRIST_CAMERA and self.config.lean_wrist_render
        return self._renderers.get(self.sim.model._model, camera_name, width, height, lean)

    def close_renderers(self) -> None:
        self._renderers.close()
        self._wrist_renderer = self._global_renderer = None

    def render_camera_frame(
        self, camera_name: str, width: int, height: int, depth: bool = False
    ) -> tuple[NDArray[np.uint8], NDArray[np.float32] | None]:
        """One camera's frame, uint8 (height, width, 3), top row first, and, with ``depth``, its depth map in
        robosuite's convention (float32 (height, width, 1), normalised buffer in [0, 1]), else None. The wrist camera
        is rendered lean (``lean_wrist_render``), the others with the full scene."""
        renderer = self._renderer(camera_name, width, height)
        data = self.sim.data._data
        return renderer.render(data), (renderer.render_depth(data) if depth else None)

    def render_wrist(self) -> NDArray[np.uint8]:
        """The wrist camera frame, uint8 (size, size, 3), OpenCV orientation."""
        size = self.config.wrist_camera_size_px
        self._wrist_renderer = self._renderer(WRIST_CAMERA, size, size)
        return self._wrist_renderer.render(self.sim.data._data)

    def render_global(self) -> NDArray[np.uint8]:
        """The workspace camera frame, uint8 (height, width, 3), rendered on request (perception at reset)."""
        c = self.config
        self._global_renderer = self._renderer(GLOBAL_CAMERA, c.global_camera_width_px, c.global_camera_height_px)
        return self._global_renderer.render(self.sim.data._data)

    def global_camera_pose(self) -> tuple[FloatArray, FloatArray, float]:
        """(cam_xpos (3,), cam_xmat (3, 3), fovy_deg) of the workspace camera, MuJoCo convention."""
        cid = self.sim.model.camera_name2id(GLOBAL_CAMERA)
        return (
            np.array(self.sim.data.cam_xpos[cid]),
            np.array(self.sim.data.cam_xmat[cid]).reshape(3, 3),
            float(self.sim.model.cam_fovy[cid]),
        )

    def global_view(self) -> GlobalCameraView:
        """The workspace camera frame with its intrinsics (from MuJoCo's fovy) and pose (OpenCV convention)."""
        from guapo_robosuite.perception.camera import CameraIntrinsics, GlobalCameraView, mujoco_cam_to_opencv

        pos, xmat, fovy = self.global_camera_pose()
        c = self.config
        intrinsics = CameraIntrinsics.from_fovy(fovy, c.global_camera_width_px, c.global_camera_height_px)
        return GlobalCameraView(self.render_global(), intrinsics, mujoco_cam_to_opencv(pos, xmat))

    def box_cuboid(self) -> Cuboid:
        """The box's cuboid model for pose estimation: its real size, and the hole opening in the box frame."""
        from guapo_robosuite.perception.cuboid import Cuboid

        c = self.config
        return Cuboid(
            size_m=np.array([c.box_size_xy_m, c.box_size_xy_m, c.box_height_m]),
            hole_offset_box_m=np.array([0.0, 0.0, c.box_height_m / 2]),
        )

    @property
    def prior_region(self) -> BoxRegion:
        """The wide prior Ŝ_u used when perception fails: every hole position the placement ranges allow,
        widened by S_u's half-extents (documented fallback of §III-A's estimate)."""
        c = self.config
        z = self.table_top_z + c.box_height_m
        half_xy = np.array([(c.box_x_range_m[1] - c.box_x_range_m[0]) / 2, (c.box_y_range_m[1] - c.box_y_range_m[0]) / 2])
        # a yawed box keeps its hole at the box centre, so yaw does not widen the region
        center = np.array([(c.box_x_range_m[0] + c.box_x_range_m[1]) / 2, (c.box_y_range_m[0] + c.box_y_range_m[1]) / 2, z])
        half = np.array([half_xy[0], half_xy[1], 0.0]) + np.array(c.S_u_half_extents_m) + PRIOR_MARGIN_M
        return BoxRegion(center, half, 0.0, name="prior")

    # ------------------------------------------------------------------------------------------
    # reset and placement
    # ------------------------------------------------------------------------------------------
    def _sample_box_pose(self) -> tuple[FloatArray, float]:
        c = self.config
        x = self.rng.uniform(*c.box_x_range_m)
        y = self.rng.uniform(*c.box_y_range_m)
        yaw = float(self.rng.uniform(*c.box_yaw_range_rad))
        return np.array([x, y, self.table_top_z + c.box_height_m / 2]), yaw

    def set_box_pose(self, box_pos_world: FloatArray, box_yaw_rad: float) -> None:
        """Move the (fixed) box body; the hole opening follows. Forgets any S_u_hat that was set."""
        pos = finite_vector("box_pos_world", box_pos_world, ConfigError)
        yaw = finite_scalar("box_yaw_rad", box_yaw_rad, ConfigError)
        self.box_pos_world = pos
        self.box_yaw_rad = yaw
        self.sim.model.body_pos[self.box_body_id] = pos
        self.sim.model.body_quat[self.box_body_id] = [np.cos(yaw / 2), 0.0, 0.0, np.sin(yaw / 2)]
        self.sim.forward()

    def _reset_internal(self) -> None:
        super()._reset_internal()
        c = self.config
        self.sim.forward()
        robot = self.robots[0]
        arm = robot.part_controllers["right"]
        nominal_ori_world = np.array(self.sim.data.site_xmat[self.sim.model.site_name2id(arm.ref_name)]).reshape(3, 3)
        if c.init_qpos_noise_rad > 0 and not self.deterministic_reset:
            noise = self._start_rng.uniform(-c.init_qpos_noise_rad, c.init_qpos_noise_rad, len(self.arm_init_qpos))
            self.sim.data.qpos[robot._ref_joint_pos_indexes] = self.arm_init_qpos + noise
            self.sim.forward()
        if self.deterministic_reset:  # reset_from_xml_string (robomimic's reset_to): the XML holds the box pose
            q_wxyz = np.array(self.sim.model.body_quat[self.box_body_id])
            yaw = 2.0 * float(np.arctan2(q_wxyz[3], q_wxyz[0]))  # the box only ever turns about world z
            self.set_box_pose(np.array(self.sim.model.body_pos[self.box_body_id]), yaw)
        elif c.box_placement == "fixed" and self._fixed_box_pose is not None:
            self.set_box_pose(*self._fixed_box_pose)
        else:
            for _ in range(MAX_PLACEMENT_TRIES):
                self.set_box_pose(*self._sample_box_pose())
                if np.linalg.norm(self.peg_tip_pos_world - self.hole_pos_world) >= c.min_start_distance_m:
                    break
            else:
                raise ConfigError(
                    f"no box pose in box_x_range_m={c.box_x_range_m}, box_y_range_m={c.box_y_range_m} is "
                    f"min_start_distance_m={c.min_start_distance_m} from the start after {MAX_PLACEMENT_TRIES} tries"
                )
            if c.box_placement == "fixed":
                self._fixed_box_pose = (self.box_pos_world.copy(), self.box_yaw_rad)
        data = self.sim.data._data
        self._warning_count = sum(int(data.warning[int(w)].number) for w in UNSTABLE_WARNINGS)
        held_ori_world = None
        if c.hold_orientation:
            held_ori_world = nominal_ori_world  # the hand of init_qpos, without the start noise
            self._pin_orientation_goal(arm, held_ori_world)
        self._lean_osc = None
        if c.lean_control:
            self._lean_osc = LeanOSCPosition(
                self.sim.model._model,
                self.sim.data._data,
                arm,
                np.asarray(robot._ref_actuators_indexes_dict["right"]),
                held_ori_world=held_ori_world,
            )
        estimates.fill_at_reset(self)  # Ŝ_u of the new episode (S_u_hat_source)

    @staticmethod
    def _pin_orientation_goal(arm: Any, held_ori_world: FloatArray) -> None:
        """Make robosuite's own controller keep ``held_ori_world`` as its orientation goal (hold_orientation).

        robosuite builds a new controller at every reset, so this wraps that instance's ``set_goal``:
        after robosuite computes its goal, the orientation goal (in the controller's base frame) is
        replaced by the held one.
        """
        original = arm.set_goal
        base_ori = np.array(arm.origin_ori) if arm.origin_ori is not None else np.eye(3)
        goal_ori_base = base_ori.T @ held_ori_world if arm.input_ref_frame == "base" else held_ori_world

        def set_goal(action: Any) -> None:
            original(action)
            arm.goal_ori = np.array(goal_ori_base)

        arm.set_goal = set_goal

    def reseed(self, seed: int | None) -> None:
        """Reset the env's RNGs (box placement, start noise, simulated perception); a fixed box is re-sampled at the
        next reset."""
        self.rng = np.random.default_rng(seed)
        self._start_rng = _start_noise_rng(seed)
        self._fixed_box_pose = None
        self._perception_env_seed = seed
        self._perception = None  # remade from the new seed when it is next needed

    def perception(self) -> EnvPerception:
        """The simulated-detector perception that ``S_u_hat_source='simulated_perception'`` runs at every reset."""
        if self._perception is None:
            self._perception = estimates.make_perception(self, self._perception_env_seed)
        return self._perception

    def reseed_start_noise(self, seed: int | None) -> None:
        """Reset only the stream of ``init_qpos_noise_rad`` (a fixed box keeps its pose): the next reset's start pose
        is then a function of ``seed`` alone, as a trainer that resumes mid-run needs."""
        self._start_rng = _start_noise_rng(seed)

    # ------------------------------------------------------------------------------------------
    # geometry and regions
    # ------------------------------------------------------------------------------------------
    @property
    def peg_tip_pos_world(self) -> FloatArray:
        """The centre of the peg's free end, world frame, metres, shape (3,)."""
        pos = self.sim.data.body_xpos[self.peg_body_id]
        axis = self.sim.data.body_xmat[self.peg_body_id].reshape(3, 3)[:, 2]
        return np.array(pos + axis * (self.config.peg_length_m / 2))

    @property
    def hole_pos_world(self) -> FloatArray:
        """The centre of the hole opening (top face of the box), world frame, metres, shape (3,)."""
        return self.box_pos_world + np.array([0.0, 0.0, self.config.box_height_m / 2])

    @property
    def T_world_box(self) -> FloatArray:
        """Pose of the box frame (at the cuboid centroid) in the world, (4, 4)."""
        c, s = np.cos(self.box_yaw_rad), np.sin(self.box_yaw_rad)
        out = np.eye(4)
        out[:3, :3] = [[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]]
        out[:3, 3] = self.box_pos_world
        return out

    @property
    def S_u(self) -> BoxRegion:
        """The true uncertain region: the user-sized box centred on the hole opening (§II, §IV-A)."""
        return BoxRegion(self.hole_pos_world, np.array(self.config.S_u_half_extents_m), 0.0, name="S_u")

    @property
    def S_g(self) -> BoxRegion:
        """The goal set: tip at least goal_depth_m below the opening and inside the hole's footprint."""
        c = self.config
        depth_span = c.hole_depth_m - c.goal_depth_m
        center = self.hole_pos_world - np.array([0.0, 0.0, c.goal_depth_m + depth_span / 2])
        half = np.array([c.hole_width_m / 2, c.hole_width_m / 2, max(depth_span / 2, 1e-4)])
        return BoxRegion(center, half, self.box_yaw_rad, name="S_g")

    def set_S_u_hat(self, region: BoxRegion | None) -> None:
        """Fill the Ŝ_u slot (perception's estimate, §III-A); None clears it. μ̂_hole and σ (:attr:`hole_estimate`)
        become the region's centre and its widening beyond S_u (see ``estimate_observation``)."""
        if region is not None and not isinstance(region, BoxRegion):
            raise ConfigError(f"S_u_hat must be a BoxRegion or None, got {type(region).__name__}")
        self.S_u_hat = region
        self.hole_estimate = None if region is None else estimates.estimate_of_region(region, self.config.S_u_half_extents_m)
        self.pose_estimate = None

    # ------------------------------------------------------------------------------------------
    # stepping
    # ------------------------------------------------------------------------------------------
    def _validate_action(self, action: Any) -> FloatArray:
        """``action`` as a finite float64 (action_dim,) array, else :class:`ActionError` naming it (another shape,
        NaN, inf, an int beyond the float range, a non-numeric entry)."""
        return finite_vector("action", action, ActionError, size=self.action_dim)

    def step(self, action: Any) -> tuple[OrderedDict[str, Any], float, bool, dict[str, Any]]:
        """One 20 Hz step: validate the action, run OSC at every substep, return (obs, reward, done, info)."""
        a = self._validate_action(action)
        if self.done:
            raise EnvStateError("step() called on a finished episode; call reset() first")
        if self._lean_osc is None:
            return super().step(a)  # type: ignore[no-any-return]
        self.timestep += 1
        model, data = self.sim.model._model, self.sim.data._data
        n_substeps = int(round(self.control_timestep / self.model_timestep))
        mujoco.mj_step1(model, data)
        self._lean_osc.set_goal(a)
        for i in range(n_substeps):
            if i > 0:
                mujoco.mj_step1(model, data)
            self._lean_osc.apply()
            mujoco.mj_step2(model, data)
        self.cur_time += self.control_timestep
        reward, done, info = self._post_action(a)
        for observable in self._observables.values():
            observable.update(timestep=self.control_timestep, obs_cache=self._obs_cache, force=True)
        viewer: Any = self.viewer
        if viewer is not None and self.renderer != "mujoco":  # has_renderer: as robosuite's own step does
            viewer.update()
        elif self.has_renderer and self.renderer == "mjviewer" and viewer is None:
            self.initialize_renderer()
            started: Any = self.viewer
            started.update()
        return self._get_observations(), reward, done, info

    def _post_action(self, action: FloatArray) -> tuple[float, bool, dict[str, Any]]:
        self._step_success = self._check_success()  # computed once per step, used by reward() and task_info()
        try:
            reward, _, info = super()._post_action(action)
            unstable = self.instability()
            ends = self._step_success or self.timestep >= self.horizon
            self.done = bool((ends and not self.ignore_done) or unstable is not None)
            info.update(self.task_info())
            info["sim_unstable"] = unstable
        finally:
            self._step_success = None
        return reward, self.done, info

    def instability(self) -> str | None:
        """Why the simulation can no longer be trusted, or None: non-finite state, a new MuJoCo warning
        (bad qacc, qpos or qvel: MuJoCo then resets the state itself), or contact penetration (the peg tip
        below the table top, or through the floor of the hole). The episode is ended and ``info["sim_unstable"]``
        says why."""
        data = self.sim.data._data
        if not (np.all(np.isfinite(data.qpos)) and np.all(np.isfinite(data.qvel)) and np.all(np.isfinite(data.qacc))):
            return "non-finite qpos, qvel or qacc"
        warnings = sum(int(data.warning[int(w)].number) for w in UNSTABLE_WARNINGS)
        if warnings > self._warning_count:
            self._warning_count = warnings
            return "MuJoCo reported an unstable simulation (bad qacc, qpos or qvel)"
        tip = self.peg_tip_pos_world
        if tip[2] < self.table_top_z - PENETRATION_TOLERANCE_M:
            return f"contact penetration: peg tip {self.table_top_z - tip[2]:.3f} m below the table top"
        floor_z = self.hole_pos_world[2] - self.config.hole_depth_m
        local = self.S_g.to_local(tip)
        if np.all(np.abs(local[:2]) <= self.S_g.half_extents_m[:2]) and tip[2] < floor_z - PENETRATION_TOLERANCE_M:
            return f"contact penetration: peg tip {floor_z - tip[2]:.3f} m through the floor of the hole"
        return None

    def task_info(self) -> dict[str, Any]:
        """What every step reports: success, regions entered, the true hole (for evaluation only)."""
        tip = self.peg_tip_pos_world
        success = self._check_success() if self._step_success is None else self._step_success
        return {
            "is_success": success,
            "in_S_u": bool(self.S_u.contains(tip)),
            "in_S_u_hat": None if self.S_u_hat is None else bool(self.S_u_hat.contains(tip)),
            "hole_pos_world": self.hole_pos_world,
            "peg_tip_pos_world": tip,
            "time_limit_reached": bool(self.timestep >= self.horizon and not success and not self.ignore_done),
        }

    def _check_success(self) -> bool:
        return bool(self.S_g.contains(self.peg_tip_pos_world))

    def reward(self, action: Any = None) -> float:
        """Sparse (§IV-E, GUAPO): -1 per step, 0 on success. Shaped (baselines): -‖tip − μ̂_hole‖, 0 in Ŝ_u, 1 on success."""
        success = self._check_success() if self._step_success is None else self._step_success
        if self.config.reward_mode == "sparse":
            return 0.0 if success else -1.0
        if self.S_u_hat is None:
            raise EnvStateError("reward_mode='shaped' needs the estimate Ŝ_u: call set_S_u_hat(region) after each reset, "
                                "or make the env with S_u_hat_source='true' or 'simulated_perception' to fill it at "
                                "every reset (as a gymnasium or SB3 user must)")
        if success:
            return 1.0
        tip = self.peg_tip_pos_world
        if self.S_u_hat.contains(tip):
            return 0.0
        return -float(np.linalg.norm(tip - self.S_u_hat.center_world))
