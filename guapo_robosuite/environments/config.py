"""Typed configuration of the PegInHole task.

Every default here reproduces the paper's setting (§IV, §V of Lee, Florensa et al., ICRA 2020) as
closely as simulation allows. The workspace's defaults (box, placement ranges, S_u, workspace camera) are
read from :data:`~guapo_robosuite.geometry.workspace.WORKSPACE` and π_MB's Δx scale from
:class:`~guapo_robosuite.controllers.attractor.AttractorConfig`, where each is declared once; the others live here.
Each field's docstring gives its unit.
"""

from __future__ import annotations

import math
import typing
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any, ClassVar, Literal

from guapo_robosuite.config import Config, field_specs, sequences_as_tuples, setting
from guapo_robosuite.controllers.attractor import AttractorConfig
from guapo_robosuite.controllers.impedance import ImpedanceConfig
from guapo_robosuite.errors import ConfigError
from guapo_robosuite.geometry.workspace import WORKSPACE

RewardMode = Literal["sparse", "shaped"]
BoxPlacement = Literal["random", "fixed"]
SUHatSource = Literal["manual", "true", "simulated_perception"]
ArmController = Literal["osc", "impedance"]
ControllerDynamics = Literal["substep", "control_step"]
WristViewGeoms = Literal["scene", "task"]
REWARD_MODES: tuple[str, ...] = typing.get_args(RewardMode)
BOX_PLACEMENTS: tuple[str, ...] = typing.get_args(BoxPlacement)
S_U_HAT_SOURCES: tuple[str, ...] = typing.get_args(SUHatSource)
ARM_CONTROLLERS: tuple[str, ...] = typing.get_args(ArmController)

#: Panda joints (rad) that put the hand vertical, pointing down, about 45 cm to the robot's left of
#: the box area, so that the peg tip starts at least 30 cm from any hole position.
DEFAULT_INIT_QPOS: tuple[float, ...] = (0.55, 0.18, 0.0, -2.35, 0.0, 2.53, math.pi / 4 + 0.55)
#: Where the default task (the ``paper`` tier) starts the hand: farther from the box area than the arm's own start, so
#: that the peg tip starts 69-82 cm from the hole (76 cm on average), where the paper starts about 75 cm away (§IV),
#: world frame, metres.
FAR_START_HAND_POS_WORLD: tuple[float, float, float] = (-0.15, 0.50, 1.33)
#: The clip of the impedance controller's reference error on the default task, metres (x, y, z): at its stiffness it
#: presses with at most 15 N sideways and 24 N down.
DEFAULT_TASK_ERROR_CLIP_M: tuple[float, float, float] = (0.005, 0.005, 0.008)


@dataclass(frozen=True)
class PegInHoleConfig(Config):
    """Geometry, randomisation, reward and rendering settings of :class:`PegInHole`.

    The task fields' defaults (play, chamfer, friction, contact margin, start, π_MB's tolerances, controller and the
    random actions' σ) are the ``paper`` tier's (:mod:`~guapo_robosuite.environments.tasks`), calibrated against the
    paper's scripted rows of Table I; the ``loose`` tier, the committed studies' task, sets each of them."""

    # ----- peg and hole -------------------------------------------------------------------------
    peg_radius_m: float = setting(0.012, low=0.0, low_open=True)
    """Radius of the cylindrical peg, metres (2.4 cm diameter)."""
    peg_length_m: float = setting(0.10, low=0.0, low_open=True)
    """Length of the peg below the hand flange, metres."""
    peg_contact_margin_m: float = setting(0.0005, low=0.0)
    """MuJoCo contact margin of the peg's collision geom, metres, >= 0: contacts are made (and pushed apart) from
    this distance on. robosuite's cylinder object sets 1 mm (the ``loose`` tier's); the default is 0.5 mm. A margin
    near the clearance per side (``clearance_m / 2``) makes a well-aligned peg touch the walls before it should, so
    the tight tasks set it far below the play."""
    hole_width_m: float = setting(0.028, low=0.0, low_open=True, high="box_size_xy_m", high_open=True)
    """Side of the square hole, metres. Clearance = hole_width_m - 2 * peg_radius_m (4 mm by default: 2 mm of play per
    side)."""
    hole_depth_m: float = setting(0.06, low=0.0, low_open=True, high="box_height_m", high_open=True)
    """Depth of the (blind) hole below the box's top face, metres."""
    box_size_xy_m: float = setting(WORKSPACE.box_size_xy_m, low=0.0, low_open=True)
    """Outer side of the square box, metres."""
    box_height_m: float = setting(WORKSPACE.box_height_m, low=0.0, low_open=True)
    """Height of the box above the table, metres; must exceed hole_depth_m (the rest is the floor)."""
    goal_depth_m: float = setting(0.03, low=0.0, low_open=True, high="hole_depth_m")
    """S_g: the peg tip must be at least this far below the hole opening, metres."""
    contact_friction: float = setting(0.5, low=0.0)
    """Sliding (Coulomb) friction coefficient μ of the peg and of every box geom, dimensionless, >= 0.

    MuJoCo takes the larger of two touching geoms' coefficients, so both carry it. The default is 0.5. 0.3 (the
    ``loose`` tier's) is typical of a metal or plastic peg on a plastic box: a peg pressed on the box top with normal
    force N slides once the tangential force exceeds μ N, so it can search the top by pressing and sliding under a
    few-millimetre sideways command.
    OSC_POSITION's Cartesian stiffness is Λ_p kp (Λ_p the operational-space inertia), not diagonal: pressing
    down also pushes the tip sideways, by 0.7 to 0.95 of the normal force over the box area, so with μ below
    that a pressed peg also creeps along that push. 1.0 (the torsional and rolling coefficients stay at
    MuJoCo's 0.005 and 0.0001) reproduces the earlier, sticky contact."""
    chamfer_m: float = setting(0.001, low=0.0)
    """Size of the 45-degree chamfer (bevel) on the hole's rim, metres, >= 0; 0 means a sharp rim.

    The top chamfer_m of each wall is cut back by chamfer_m, so the opening is hole_width_m + 2 chamfer_m wide at
    the top face and narrows to hole_width_m at chamfer_m below it; the bevel is real collision geometry (four
    45-degree box geoms along the rim edges), so a peg pressed down up to about chamfer_m beyond the clearance
    off the hole axis is pushed sideways into the hole. The box's outer cuboid (perception) is unchanged."""
    S_u_half_extents_m: tuple[float, float, float] = setting(WORKSPACE.S_u_half_extents_m, low=0.0, low_open=True)
    """Half-size of the user-given uncertain region S_u, centred on the hole opening, metres (x, y, z).

    The paper gives only "a rectangle centred at the opening of the hole" (§IV-A). 3 × 3 × 8 cm holds every tip
    position from which the peg can be inside the hole (within the 3 mm lateral play of the axis, for any box yaw
    in range) down to 1 cm past the goal depth, where success is registered, and the loop-closure error (at most
    the play). It does not hold the whole hole footprint or the hole's bottom 2 cm, which the tip cannot reach or
    only reaches after success. It is small enough for π_RL's random exploration to find the opening: with
    Ŝ_u = S_u and uniform random actions the tip was over the opening in 476 of 24,000 steps, against 8 with
    6 × 6 × 14 cm and a steep π_MB funnel (``guapo dev explore``, docs/results.md)."""

    # ----- box placement ------------------------------------------------------------------------
    box_placement: BoxPlacement = "random"
    """'random': a new box pose every episode; 'fixed': sampled once from the seed, kept across episodes."""
    box_x_range_m: tuple[float, float] = WORKSPACE.box_x_range_m
    """Range of the box centre's x on the table (table-centred world frame), metres."""
    box_y_range_m: tuple[float, float] = WORKSPACE.box_y_range_m
    """Range of the box centre's y, metres."""
    box_yaw_range_rad: tuple[float, float] = WORKSPACE.box_yaw_range_rad
    """Range of the box yaw about world z, radians."""

    # ----- robot, control and time --------------------------------------------------------------
    init_qpos: tuple[float, ...] | None = setting(None, lengths=(6, 7))
    """Start joint positions of the arm, radians, one per joint (6 for the UR5e, 7 for the others); None: the arm's
    own start, hand vertical above the workspace (:data:`~guapo_robosuite.environments.robots.ARMS`; the Panda's
    is ``DEFAULT_INIT_QPOS``)."""
    init_qpos_noise_rad: float = setting(0.03, low=0.0, high=0.5)
    """Half-width of the uniform noise added to each of ``init_qpos``'s joints at every reset, radians, >= 0
    (0: every episode starts from the same pose). It moves the start of the peg tip by about 1-3 cm, so that
    evaluation trials differ even when the box, the estimate and the policy are fixed. It is drawn from its own
    stream of the env's seed (the box placement is unchanged), and the held hand orientation is the nominal one
    of ``init_qpos`` (hand vertical), which the controller restores."""
    horizon: int = setting(1000, low=1, high=1_000_000)
    """Episode length in policy steps (20 Hz); reaching it is reported as truncation, not termination."""
    control_freq_hz: float = setting(20.0, low=0.0, low_open=True)
    """Policy rate, Hz. The OSC controller runs at every physics substep (500 Hz)."""
    action_scale_m: float = setting(AttractorConfig.action_scale_m, low=0.0, low_open=True)
    """End-effector displacement commanded by an action of 1.0, metres per policy step (OSC output_max)."""
    hold_orientation: bool = True
    """Pin the OSC orientation goal to the hand's orientation at reset. robosuite's OSC_POSITION re-bases
    its orientation goal on the current orientation at every step, so contacts and random actions tilt
    the peg without any restoring torque (up to 75 degrees seen with MB-Rand-Perfect); the paper's RMP
    controller holds the orientation, so this is the default."""
    lean_control: bool = True
    """Run the arm controller's torques through the lean path (same maths as robosuite's controller, fewer Python
    calls)."""
    controller: ArmController = "impedance"
    """The arm's torque law: ``'osc'`` is robosuite's OSC_POSITION (operational-space control; its Cartesian stiffness
    Λ_p kp couples the axes, so pressing down also pushes the tip sideways); ``'impedance'`` is the decoupled
    Cartesian impedance law with a clipped reference error of
    :mod:`~guapo_robosuite.controllers.impedance` (the paper's "impedance end-effector control", §IV-B), with the
    gains of ``impedance``. Both take the same 3-D Δx action. The default is ``'impedance'``."""
    impedance: ImpedanceConfig = ImpedanceConfig(error_clip_m=DEFAULT_TASK_ERROR_CLIP_M)
    """Gains and limits of ``controller='impedance'`` (:class:`ImpedanceConfig`); unused with ``'osc'``. The default
    is :class:`ImpedanceConfig`'s with the reference error clipped at :data:`DEFAULT_TASK_ERROR_CLIP_M`."""
    controller_dynamics: ControllerDynamics = "substep"
    """How often the lean controller (``lean_control``) recomputes the arm's dynamics (the Jacobian, the mass matrix,
    the operational-space and nullspace matrices). ``'substep'``: at every 500 Hz physics substep, as robosuite does
    (the same torques). ``'control_step'``: once per policy step, at its first substep, with the errors, velocities and
    gravity and Coriolis torques still read at every substep: a named approximation, about 1 ms less per step
    (``tests/test_physics.py`` bounds how far the tip drifts from robosuite's controller)."""
    attractor_xy_align_tol_m: float = setting(0.02, low=0.0, low_open=True)
    """The task's alignment tolerance for the model-based controller (π_MB of the scripted baselines and of SAC and
    Residual): once the peg tip is within this horizontal distance of its target it heads for the insertion goal below
    the opening, metres. Below the play that lets the peg in (clearance per side, plus the chamfer), π_MB descends only
    when aligned; above it, π_MB presses the peg down onto the box top near its target and slides it in, as a target
    attractor does (the default, 2 cm; the ``loose`` tier's is 4 mm)."""
    attractor_xy_release_tol_m: float | None = setting(0.004, low=0.0, low_open=True)
    """The scripted π_MB's release tolerance on this task (``AttractorConfig.xy_release_tol_m``): below the opening
    it keeps descending while within this horizontal distance of the axis, metres (4 mm by default); None: the
    alignment tolerance."""
    scripted_noise_std_m: float = setting(0.03, low=0.0)
    """σ of the random actions that MB-Rand-Perfect and MB-Rand-DOPE inject on this task, metres of displacement per
    axis and step: "a standard deviation defined by the perception uncertainty from DOPE (which is around 2.5cm to
    3 cm)" (§V-A): 3 cm by default, 2.5 cm (``DOPE_NOISE_STD_M``) on the ``loose`` tier."""
    rl_action_scale: float = setting(0.3, low=0.0, low_open=True, high=1.0)
    """π_RL's action range on this task, where a run names none (``HybridEnvConfig.rl_action_scale`` None): its action
    a ∈ [-1, 1]³ is executed as rl_action_scale · a, as a fraction of the 5 cm displacement per step. The controller
    sets it: the impedance law of the tighter tiers saturates at a few millimetres of error, so that 0.3 (1.5 cm)
    already pushes with most of its force and finer steps find the opening, while the stiffer OSC of ``loose`` searches
    better with the whole range, 1.0 (both chosen on training seeds: docs/tasks.md). Dimensionless, in (0, 1]."""
    start_hand_pos_world: tuple[float, float, float] | None = FAR_START_HAND_POS_WORLD
    """Where the hand (flange) starts, world frame, metres, hand vertical; the start joints are solved by inverse
    kinematics on the arm's model. None: the arm's own start (``init_qpos``). The peg tip starts ``peg_length_m``
    below it. The default is :data:`FAR_START_HAND_POS_WORLD`."""

    # ----- reward -------------------------------------------------------------------------------
    reward_mode: RewardMode = "sparse"
    """'sparse' (GUAPO, §IV-E): -1 per step, 0 on success. 'shaped' (baselines): -L2 to μ̂_hole, 0 in Ŝ_u, 1 on success.

    The shaped reward needs the estimate Ŝ_u in every episode: set ``S_u_hat_source`` (a gymnasium or SB3 user, who
    cannot act between reset and step), or call ``set_S_u_hat`` after each reset."""
    S_u_hat_source: SUHatSource = "manual"
    """Where the env's estimate Ŝ_u of the uncertain region (with μ̂_hole, its centre, and σ, its per-axis std; world
    frame, metres) comes from at every reset. It is what the shaped reward, ``info["in_S_u_hat"]`` and the
    ``estimate_observation`` keys use.

    * ``'manual'``: the caller fills it with ``set_S_u_hat(region)`` after reset (GUAPO's trainer and evaluation do,
      from their own perception); a random box placement clears it at every reset, a fixed one keeps it.
    * ``'true'``: the true S_u (perfect perception): μ̂_hole is the true hole opening and σ = 0.
    * ``'simulated_perception'``: the package's simulated DOPE-style detector (``perception.EnvPerception`` with the
      ``'simulated'`` detector, seeded from the env seed) on the workspace camera, run once per reset (a few tenths
      of a second; it needs ``has_offscreen_renderer=True``). Ŝ_u, μ̂_hole and σ are its estimate, and the wide
      prior region (:attr:`PegInHole.prior_region`) where it fails; ``env.pose_estimate`` holds the whole result."""

    # ----- cameras ------------------------------------------------------------------------------
    use_wrist_camera: bool = True
    """Render the 64x64 wrist camera (robot0_eye_in_hand) into the observation every step. robosuite's own camera
    arguments (``camera_names``, ``camera_heights``, ``camera_widths``, ``camera_depths``, ``use_camera_obs``) keep
    their robosuite meaning and settle this field and ``wrist_camera_size_px`` (see ``environments/cameras.py``)."""
    wrist_camera_size_px: int = setting(64, low=1, high=4096)
    """Side of the square wrist image, pixels."""
    lean_wrist_render: bool = True
    """Wrist view without shadows, reflections, skybox and robot link meshes (it sees the peg, box and table)."""
    wrist_view_geoms: WristViewGeoms = "scene"
    """What the lean wrist view draws: ``'scene'``, every geom but the robot's links (the frames the shipped β-VAE
    was trained on); ``'task'``, only the peg, the box, the table top and the floor, and no site (no robot mount, table
    legs, arena walls or target markers): a named option that changes a few pixels of some frames (the mount's
    pedestal is in about one frame in ten) for a frame several times cheaper (its 33k-face mesh is most of the cost).
    Only with ``lean_wrist_render``."""
    wrist_camera_pos_hand_m: tuple[float, float, float] = (0.05, 0.0, 0.0)
    """Position of the wrist camera (robot0_eye_in_hand) in the hand frame (robot0_right_hand: origin at the flange,
    +z along the peg axis, the peg tip at z = peg_length_m), metres.

    The default is robosuite's stock Panda mount: 5 cm off the peg axis along hand +x, at the flange, looking
    parallel to the peg (tilt 0, fovy 75). It sees the whole box, whose outline locates the hole (the hole is at the
    box's centre), but the peg hides the opening when the tip is less than about 1 cm off its axis.
    :attr:`TILTED_WRIST_CAMERA` holds a mount 10 cm off the axis and 6 cm below the flange, tilted 60 degrees
    towards the tip, that sees the tip and the opening together (``config.replace(**PegInHoleConfig.TILTED_WRIST_CAMERA)``)."""
    wrist_camera_tilt_deg: float = setting(0.0, low=0.0, high=90.0, high_open=True)
    """Angle between the wrist camera's optical axis and the peg axis (hand +z), degrees, in [0, 90).

    The axis is turned towards the peg axis, in the plane through the peg axis and the camera position (which must then
    be off the peg axis). 0 looks parallel to the peg (robosuite's stock camera); at (0.10, 0, 0.06) m, 60 aims at
    the peg axis 1.8 cm beyond the tip. Image up is the hand +z direction's projection away from the peg, so the peg
    comes in from the bottom edge and the scene beyond its tip is in the upper half."""
    wrist_camera_fovy_deg: float = setting(75.0, low=0.0, low_open=True, high=180.0, high_open=True)
    """Vertical (= horizontal, the image is square) field of view of the wrist camera, degrees, in (0, 180);
    robosuite's stock camera has 75."""
    STOCK_WRIST_CAMERA: ClassVar[dict[str, Any]] = {
        "wrist_camera_pos_hand_m": (0.05, 0.0, 0.0),
        "wrist_camera_tilt_deg": 0.0,
        "wrist_camera_fovy_deg": 75.0,
    }
    """robosuite 1.5's own Panda eye_in_hand mount (the defaults): pass to :meth:`replace` to reproduce it."""
    TILTED_WRIST_CAMERA: ClassVar[dict[str, Any]] = {
        "wrist_camera_pos_hand_m": (0.10, 0.0, 0.06),
        "wrist_camera_tilt_deg": 60.0,
        "wrist_camera_fovy_deg": 60.0,
    }
    """A mount that sees the peg tip and the hole opening together at the hand-over poses (tip 0-3 cm above the
    opening, up to 3 cm off its axis); with the tip at goal depth the camera is still 1 cm above the box top."""
    global_camera_width_px: int = setting(WORKSPACE.camera_width_px, low=1, high=4096)
    """Width of the workspace camera image rendered at reset for perception, pixels."""
    global_camera_height_px: int = setting(WORKSPACE.camera_height_px, low=1, high=4096)
    """Height of the workspace camera image, pixels."""
    global_camera_fovy_deg: float = setting(WORKSPACE.camera_fovy_deg, low=0.0, low_open=True, high=180.0, high_open=True)
    """Vertical field of view of the workspace camera, degrees."""
    global_camera_pos_world: tuple[float, float, float] = WORKSPACE.camera_pos_world
    """Position of the workspace camera in the world frame, metres."""
    global_camera_target_world: tuple[float, float, float] = WORKSPACE.camera_target_world
    """Point the workspace camera looks at, world frame, metres."""

    # ----- observations -------------------------------------------------------------------------
    estimate_observation: bool = False
    """Add the observations ``hole_pos_estimate``, μ̂_hole (the estimated centre of the hole opening, world frame,
    metres, shape (3,)), and ``hole_pos_std``, σ (its per-world-axis standard deviation, metres, shape (3,)), of the
    env's current estimate (``S_u_hat_source``); robosuite also concatenates them, in that order, into
    ``estimate-state``. Until an estimate is set (``'manual'``, before ``set_S_u_hat``) they hold the wide prior
    region's centre and half extents, as a failed perception estimate does. A region given to ``set_S_u_hat``
    yields its centre and its widening beyond S_u (``half_extents - S_u_half_extents_m``, the σ of perception's Ŝ_u)."""

    # ----- safety -------------------------------------------------------------------------------
    min_start_distance_m: float = setting(0.30, low=0.0)
    """A reset whose peg tip starts closer than this to the hole opening is re-sampled, metres."""

    def __post_init__(self) -> None:
        sequences_as_tuples(self)  # robosuite keyword arguments and JSON give lists or arrays for tuples
        super().__post_init__()

    def check(self) -> None:
        """The rules between fields that are not a bound: the peg fits the hole, the chamfer fits the walls, each
        range is a (low, high) pair with low <= high, the workspace camera looks somewhere, a tilted wrist camera
        is off the peg axis, one start pose."""
        if self.init_qpos is not None and self.start_hand_pos_world is not None:
            raise ConfigError(f"init_qpos {self.init_qpos!r} and start_hand_pos_world {self.start_hand_pos_world!r} "
                              "both set the start pose: pass one of them (start_hand_pos_world=None to start from "
                              "init_qpos)")
        if self.hole_width_m <= 2 * self.peg_radius_m:
            raise ConfigError(
                f"hole_width_m ({self.hole_width_m}) must be wider than the peg (2 * peg_radius_m = "
                f"{2 * self.peg_radius_m})"
            )
        limit = min(self.hole_depth_m, (self.box_size_xy_m - self.hole_width_m) / 2) / 2
        if self.chamfer_m > 0 and self.chamfer_m >= limit:
            raise ConfigError(
                f"chamfer_m ({self.chamfer_m}) must be less than half the hole depth and half the wall width "
                f"(min(hole_depth_m, (box_size_xy_m - hole_width_m) / 2) / 2 = {limit})"
            )
        for name in ("box_x_range_m", "box_y_range_m", "box_yaw_range_rad"):
            low, high = getattr(self, name)
            if low > high:
                raise ConfigError(f"{name} must be a finite (low, high) pair with low <= high, got {(low, high)!r}")
        if self.global_camera_pos_world == self.global_camera_target_world:
            raise ConfigError(
                f"global_camera_pos_world {self.global_camera_pos_world!r} must differ from global_camera_target_world "
                f"{self.global_camera_target_world!r} (the camera would have no viewing direction)"
            )
        if self.wrist_camera_tilt_deg > 0 and math.hypot(*self.wrist_camera_pos_hand_m[:2]) < 1e-6:
            raise ConfigError(
                f"wrist_camera_tilt_deg={self.wrist_camera_tilt_deg!r} needs wrist_camera_pos_hand_m off the peg axis "
                f"(x or y nonzero) to say which way to tilt, got {self.wrist_camera_pos_hand_m!r}"
            )

    @property
    def clearance_m(self) -> float:
        """Total diametral clearance between peg and hole, metres: hole_width_m − 2 peg_radius_m."""
        return self.hole_width_m - 2 * self.peg_radius_m

    def replace(self, **changes: Any) -> PegInHoleConfig:
        """A copy with ``changes`` applied; unknown field names raise :class:`ConfigError` naming them."""
        return super().replace(**check_field_names(changes))

    @classmethod
    def from_dict(cls, values: Mapping[str, Any]) -> PegInHoleConfig:
        """Build from a mapping of field names (as written by :meth:`to_dict`, tuples as lists); unknown keys raise
        :class:`ConfigError` naming them."""
        if isinstance(values, Mapping):
            check_field_names(values)
        return super().from_dict(values)


def check_field_names(values: Mapping[str, Any]) -> dict[str, Any]:
    """Return ``values`` as a dict, raising :class:`ConfigError` naming any key that is not a config field."""
    known = set(field_specs(PegInHoleConfig))
    unknown = sorted(set(values) - known)
    if unknown:
        raise ConfigError(f"unknown PegInHole setting(s) {unknown}; known settings are {sorted(known)}")
    return dict(values)


def reward_shaping_overrides(reward_shaping: Any, config: PegInHoleConfig,
                             overrides: Mapping[str, Any]) -> dict[str, Any]:
    """The config changes that robosuite's ``reward_shaping`` argument (robomimic passes it) stands for.

    ``True`` is ``reward_mode="shaped"``, and, where Ŝ_u would otherwise wait for ``set_S_u_hat``,
    ``S_u_hat_source="true"`` (robosuite's dense rewards use the true object state); ``False`` is
    ``reward_mode="sparse"``; None changes nothing. A ``reward_mode`` given beside it must agree.
    """
    if reward_shaping is None:
        return {}
    if not isinstance(reward_shaping, bool) and type(reward_shaping).__name__ != "bool_":  # Python or NumPy bool
        raise ConfigError(f"reward_shaping must be a bool, got {reward_shaping!r}")
    mode = "shaped" if reward_shaping else "sparse"
    given = overrides.get("reward_mode", config.reward_mode)
    if "reward_mode" in overrides and given != mode:
        raise ConfigError(f"reward_shaping={bool(reward_shaping)} means reward_mode={mode!r}, but reward_mode={given!r} "
                          "was given too: pass one of them")
    changes: dict[str, Any] = {"reward_mode": mode}
    if reward_shaping and overrides.get("S_u_hat_source", config.S_u_hat_source) == "manual":
        changes["S_u_hat_source"] = "true"
    return changes
