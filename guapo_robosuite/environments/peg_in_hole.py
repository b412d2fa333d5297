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

The class wires robosuite's hooks to the task's parts, a module each: the constructor's arguments
(``arguments.py``), the scene (``scene.py``), the reset's start pose and box placement (``reset.py``), the task's
sets and reward (``task.py``), the stability check (``stability.py``), the camera frames (``views.py``) and the
estimate Ŝ_u (``estimates.py``).
"""

from __future__ import annotations

import time
from collections import OrderedDict
from collections.abc import Mapping
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray
from robosuite.environments.manipulation.manipulation_env import ManipulationEnv
from robosuite.utils.observables import Observable, sensor

from guapo_robosuite.compat import (
    arm_indexes,
    mj_data,
    mj_model,
    offscreen_render_context,
    set_offscreen_render_context,
)
from guapo_robosuite.controllers.lean_osc import LeanOSCPosition
from guapo_robosuite.controllers.step_clock import StepClock
from guapo_robosuite.environments import estimates
from guapo_robosuite.environments.arguments import check_flags, settle_arguments
from guapo_robosuite.environments.arm_control import install_arm_controller, lean_controller
from guapo_robosuite.environments.cameras import CameraObs, camera_observables, check_camera_names
from guapo_robosuite.environments.config import PegInHoleConfig
from guapo_robosuite.environments.rendering import DeferredRenderContext
from guapo_robosuite.environments.reset import (
    pin_orientation_goal,
    place_box_away_from_start,
    start_noise_rng,
    yaw_of_quat_wxyz,
)
from guapo_robosuite.environments.scene import TABLE_OFFSET_M, build_scene, hide_robot_visuals_from_lean_views
from guapo_robosuite.environments.stability import instability, unstable_warning_count
from guapo_robosuite.environments.task import TaskRegions, prior_region, task_reward
from guapo_robosuite.environments.views import CameraViews
from guapo_robosuite.errors import ActionError, ConfigError, EnvStateError
from guapo_robosuite.geometry.regions import BoxRegion
from guapo_robosuite.geometry.validation import finite_scalar, finite_vector
from guapo_robosuite.keys import PEG_TIP_KEY

if TYPE_CHECKING:
    from guapo_robosuite.environments.perception import EnvPerception
    from guapo_robosuite.perception.estimate import PoseEstimate

FloatArray = NDArray[np.float64]


class PegInHole(CameraViews, ManipulationEnv):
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
        check_flags(flags if use_camera_obs is None else {**flags, "use_camera_obs": use_camera_obs})
        self.use_object_obs = bool(use_object_obs)
        settled = settle_arguments(robots, task_config, controller_configs, use_camera_obs, kwargs)
        self.config = settled.config
        self._task_regions = TaskRegions(self.config)
        self.arm_spec = settled.arm
        #: The arm's start joints (``init_qpos``, or the arm's own where it is left at its default).
        self.arm_init_qpos = settled.arm_init_qpos
        self.camera_setup = settled.cameras
        self._reward_scale = settled.reward_scale
        self.init_views(settled.has_offscreen)

        self.S_u_hat: BoxRegion | None = None
        self.box_pos_world = np.zeros(3)
        self.box_yaw_rad = 0.0
        self._fixed_box_pose: tuple[FloatArray, float] | None = None
        self._lean_osc: LeanOSCPosition | None = None
        #: μ̂_hole and σ of the current estimate (``S_u_hat_source``, ``set_S_u_hat``); None where none is set.
        self.hole_estimate: estimates.HoleEstimate | None = None
        #: The last reset's perception result (``S_u_hat_source='simulated_perception'``), else None.
        self.pose_estimate: PoseEstimate | None = None
        self._perception: EnvPerception | None = None
        self._perception_env_seed = seed
        self._step_success: bool | None = None
        self._warning_count = 0
        self._start_rng = start_noise_rng(seed)
        #: When True the wrist observation is a black frame and the camera is not rendered in ``step``; a caller
        #: that needs the frame renders it with :meth:`render_wrist` (GuapoEnv, on the steps π_RL observes).
        self.defer_wrist_render = False
        #: When True every camera observation is a black frame and nothing renders (no GL context is made).
        self.blank_camera_frames = False
        #: Seconds per part of the steps (:class:`~guapo_robosuite.controllers.step_clock.StepClock`), summed.
        self.step_clock = StepClock()

        super().__init__(
            robots=[self.arm_spec.name],
            controller_configs=settled.controller_configs,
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
        """robosuite's ``reward_scale``: the factor on the task's reward (1.0 unless given; the paper's rewards:
        sparse -1 per step, 0 on success; shaped at most 1, on success). robosuite's ``GymWrapper`` reads it for its
        ``reward_range`` (0, reward_scale), which does not bound the sparse reward from below."""
        return self._reward_scale

    @property
    def observed_cameras(self) -> tuple[CameraObs, ...]:
        """The cameras whose ``<camera>_image`` (and ``<camera>_depth``) are observations (empty with
        ``use_camera_obs=False``)."""
        return self.camera_setup.observed

    # ----- model ------
    def _load_model(self) -> None:
        super()._load_model()
        scene = build_scene(self.config, self.robots[0], self.arm_spec, self.arm_init_qpos)
        self.model, self.box, self.peg = scene.model, scene.box, scene.peg

    def _setup_references(self) -> None:
        super()._setup_references()
        m = self.sim.model
        self.box_body_id = m.body_name2id(self.box.root_body)
        self.peg_body_id = m.body_name2id(self.peg.root_body)
        self.table_top_z = TABLE_OFFSET_M[2]
        hide_robot_visuals_from_lean_views(mj_model(self.sim), {m.body_name2id(b) for b in self.robots[0].robot_model.bodies})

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

    @property
    def prior_region(self) -> BoxRegion:
        """The wide prior Ŝ_u used when perception fails: every hole position the placement ranges allow, widened by
        S_u's half-extents (the fallback of §III-A; :func:`~guapo_robosuite.environments.task.prior_region`)."""
        return prior_region(self.config, self.table_top_z)

    # ----- reset and placement ------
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
        if self.has_offscreen_renderer and offscreen_render_context(self.sim) is None:
            set_offscreen_render_context(self.sim, DeferredRenderContext(self.sim, self.render_gpu_device_id))
        super()._reset_internal()
        c = self.config
        self.sim.forward()
        robot = self.robots[0]
        arm = install_arm_controller(robot, c)  # OSC_POSITION, or the impedance law (config.controller)
        nominal_ori_world = np.array(self.sim.data.site_xmat[self.sim.model.site_name2id(arm.ref_name)]).reshape(3, 3)
        if c.init_qpos_noise_rad > 0 and not self.deterministic_reset:
            noise = self._start_rng.uniform(-c.init_qpos_noise_rad, c.init_qpos_noise_rad, len(self.arm_init_qpos))
            self.sim.data.qpos[arm_indexes(robot).joint_pos] = self.arm_init_qpos + noise
            self.sim.forward()
        if self.deterministic_reset:  # reset_from_xml_string (robomimic's reset_to): the XML holds the box pose
            yaw = yaw_of_quat_wxyz(self.sim.model.body_quat[self.box_body_id])  # the box only ever turns about z
            self.set_box_pose(np.array(self.sim.model.body_pos[self.box_body_id]), yaw)
        elif c.box_placement == "fixed" and self._fixed_box_pose is not None:
            self.set_box_pose(*self._fixed_box_pose)
        else:
            place_box_away_from_start(self)
            if c.box_placement == "fixed":
                self._fixed_box_pose = (self.box_pos_world.copy(), self.box_yaw_rad)
        self._warning_count = unstable_warning_count(mj_data(self.sim))
        held_ori_world = None
        if c.hold_orientation:
            held_ori_world = nominal_ori_world  # the hand of init_qpos, without the start noise
            pin_orientation_goal(arm, held_ori_world)
        self._lean_osc = None
        if c.lean_control:
            self._lean_osc = lean_controller(
                c, mj_model(self.sim), mj_data(self.sim), arm, np.asarray(arm_indexes(robot).actuators), held_ori_world)
            self._lean_osc.clock = self.step_clock
        estimates.fill_at_reset(self)  # Ŝ_u of the new episode (S_u_hat_source)

    def reseed(self, seed: int | None) -> None:
        """Reset the env's RNGs (box placement, start noise, simulated perception); a fixed box is re-sampled at the
        next reset."""
        self.rng = np.random.default_rng(seed)
        self._start_rng = start_noise_rng(seed)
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
        self._start_rng = start_noise_rng(seed)

    # ----- geometry and regions ------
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
        return self._task_regions.of(self.hole_pos_world, self.box_yaw_rad)[0]

    @property
    def S_g(self) -> BoxRegion:
        """The goal set: tip at least goal_depth_m below the opening and inside the hole's footprint."""
        return self._task_regions.of(self.hole_pos_world, self.box_yaw_rad)[1]

    def set_S_u_hat(self, region: BoxRegion | None) -> None:
        """Fill the Ŝ_u slot (perception's estimate, §III-A); None clears it. μ̂_hole and σ (:attr:`hole_estimate`)
        become the region's centre and its widening beyond S_u (see ``estimate_observation``)."""
        if region is not None and not isinstance(region, BoxRegion):
            raise ConfigError(f"S_u_hat must be a BoxRegion or None, got {type(region).__name__}")
        self.S_u_hat = region
        self.hole_estimate = None if region is None else estimates.estimate_of_region(region, self.config.S_u_half_extents_m)
        self.pose_estimate = None

    # ----- stepping ------
    def _validate_action(self, action: Any) -> FloatArray:
        """``action`` as a finite float64 (action_dim,) array, else :class:`ActionError` naming it (another shape,
        NaN, inf, an int beyond the float range, a non-numeric entry)."""
        return finite_vector("action", action, ActionError, size=self.action_dim)

    def step(self, action: Any) -> tuple[OrderedDict[str, Any], float, bool, dict[str, Any]]:
        """One 20 Hz step: validate the action, run OSC at every substep, return (obs, reward, done, info)."""
        a = self._validate_action(action)
        if self.done:
            raise EnvStateError("step() called on a finished episode; call reset() first")
        if self._lean_osc is None:  # robosuite's step: physics and controller, but for its camera frames
            clock, start, rendered = self.step_clock, time.perf_counter(), self.step_clock.render
            try:
                return super().step(a)  # type: ignore[no-any-return]
            finally:
                clock.physics += time.perf_counter() - start - (clock.render - rendered)
        self.timestep += 1
        self._lean_osc.control_step(a, int(round(self.control_timestep / self.model_timestep)))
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
        """Why the simulation can no longer be trusted, or None: non-finite state, a new MuJoCo warning, or contact
        penetration (:func:`~guapo_robosuite.environments.stability.instability`). The episode is ended and
        ``info["sim_unstable"]`` says why."""
        floor_z = self.hole_pos_world[2] - self.config.hole_depth_m
        reason, self._warning_count = instability(
            mj_data(self.sim), self._warning_count, self.peg_tip_pos_world, self.table_top_z, floor_z, self.S_g)
        return reason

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
        """Sparse (§IV-E, GUAPO): -1 per step, 0 on success. Shaped (baselines): -‖tip − μ̂_hole‖, 0 in Ŝ_u, 1 on success.
        Both times ``reward_scale``."""
        success = self._check_success() if self._step_success is None else self._step_success
        return self._reward_scale * task_reward(self.config, success, self.peg_tip_pos_world, self.S_u_hat)
