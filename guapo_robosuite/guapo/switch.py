"""GUAPO's switch (eq. 2): π_MB outside Ŝ_u, π_RL inside, the local observation o^l, and the belief Ŝ_u that the
loop closure of Algorithm 1 updates; the SAC and Residual baselines of §V-A are modes of the same controller.

The gymnasium env SAC trains on, which runs this switch every step, is :class:`~guapo_robosuite.guapo.wrapper.GuapoEnv`.

**The switch (eq. 2, §III-A, §III-C).** With α(s) = 1[peg tip ∈ Ŝ_u] evaluated on the state *before* the
action,

    a_t = (1 − α(s_t)) · π_MB(s_t) + α(s_t) · π_RL(o^l_t),

where π_MB is the :class:`~guapo_robosuite.controllers.attractor.Attractor` aimed at the centroid of Ŝ_u
(it approaches from above, §IV-B) and π_RL is the agent's (SAC's) proposal, the action passed to
:meth:`~guapo_robosuite.guapo.wrapper.GuapoEnv.step`. The switch goes both ways: an exploratory RL step that leaves Ŝ_u hands control back
to π_MB at the next step. Actions are normalised OSC_POSITION deltas in [-1, 1]^3 (1.0 = ``action_scale_m``,
5 cm per 20 Hz step on the Panda).

**Local observations (§III-C, §IV-C).** The agent sees o^l = [β-VAE latent μ of the 64×64 wrist image and the
joint velocities (64), joint velocities rad/s (7)], a (71,) float32 vector encoded once per step, and nothing
global. The baselines (``mode="sac"`` / ``"residual"``) also get the peg tip relative to the perceived hole,
p_tip − μ̂_hole (3, metres), i.e. (74,) float32: without it a policy acting everywhere has no way to find a hole
30 cm away from a local camera, so this is their fair chance (the paper does not say what they observed).

**Loop closure (Algorithm 1, §III-D).** At reset, :class:`~guapo_robosuite.guapo.wrapper.GuapoEnv` runs perception
(``EnvPerception.estimate``) unless the goal is localised (:class:`Localization`). On the first success the hole opening is estimated from the robot's own kinematics as
ĥ = p_tip + [0, 0, goal_depth_m] (the tip has just passed goal_depth_m below the opening; error ≤ one step in z,
≤ the clearance in x, y) and Ŝ_u ← S_u(ĥ), the user's S_u template centred there, with
``goal_localized = True``. Localisation is kept across episodes as long as the box does not move; when a reset
places the box elsewhere (``box_placement="random"``, or a reseed), it is forgotten and perception runs again.
The "box moved" signal is the env's placement event (the experimenter knows when the box is moved); the true
pose is never used for control. Loop closure is GUAPO's (``mode="guapo"``); the baselines perceive every episode.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any, Protocol

import numpy as np
from numpy.typing import ArrayLike, NDArray

from guapo_robosuite.config import Config, setting
from guapo_robosuite.controllers.attractor import Attractor
from guapo_robosuite.controllers.scripted import MBPolicy
from guapo_robosuite.environments.peg_in_hole import PegInHole
from guapo_robosuite.environments.perception import EnvPerception
from guapo_robosuite.errors import ConfigError, EnvStateError
from guapo_robosuite.geometry.regions import BoxRegion
from guapo_robosuite.keys import JOINT_VEL_DIM, JOINT_VEL_KEY, PEG_TIP_KEY, WRIST_IMAGE_KEY
from guapo_robosuite.methods import LEARNED_METHODS, TIP_TO_HOLE_OBS, LearnedName, MethodSpec, method_spec
from guapo_robosuite.perception.estimate import PoseEstimate

FloatArray = NDArray[np.float64]
Mode = LearnedName
#: The switch's modes: the learned methods of the registry (:data:`~guapo_robosuite.methods.LEARNED_METHODS`).
MODES: tuple[str, ...] = LEARNED_METHODS


class LatentEncoder(Protocol):
    """The frozen β-VAE encoder (``vae.FrozenEncoder``): (image (64,64,3) uint8, joint vel (7,)) → μ (d,)."""

    latent_dim: int

    def __call__(self, image: ArrayLike, joint_vel: ArrayLike) -> NDArray[np.float32]: ...


def mode_spec(mode: str) -> MethodSpec:
    """The registry entry of the learned method ``mode``; :class:`ConfigError` names the modes otherwise."""
    if mode not in MODES:
        raise ConfigError(f"mode must be one of {MODES}, got {mode!r}")
    return method_spec(mode)


def observation_dim(mode: str, latent_dim: int) -> int:
    """latent_dim + 7 joint velocities + the method's extra observations (``MethodSpec.extra_observation_dim``):
    71 for GUAPO, 74 for the baselines (+ p_tip − μ̂_hole) with the paper's 64-d latent."""
    return latent_dim + JOINT_VEL_DIM + mode_spec(mode).extra_observation_dim


# ------------------------------------------------------------------------------------------------
# localisation state (Algorithm 1)
# ------------------------------------------------------------------------------------------------
@dataclass
class Localization:
    """What GUAPO currently believes about the goal: Ŝ_u and where it came from (Algorithm 1).

    Attributes:
        S_u_hat: the uncertain region handed to π_RL (world frame); None before the first reset.
        mu_hole_world: the hole-opening estimate μ̂_hole (perception) or ĥ (success), world, metres, (3,).
        sigma_hole_m: perception's per-axis std, metres, (3,); zeros once localised by a success.
        goal_localized: True after a success, until the box moves.
        source: ``"perception"``, ``"perception-failed"`` (wide prior region) or ``"success"``.
        box_pose: (x, y, z, yaw) of the box when this belief was formed (to detect a moved box), or None.
    """

    S_u_hat: BoxRegion | None = None
    mu_hole_world: FloatArray = field(default_factory=lambda: np.zeros(3))
    sigma_hole_m: FloatArray = field(default_factory=lambda: np.zeros(3))
    goal_localized: bool = False
    source: str = "none"
    box_pose: tuple[float, float, float, float] | None = None

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready state (for checkpoints)."""
        return {
            "S_u_hat": None if self.S_u_hat is None else self.S_u_hat.to_dict(),
            "mu_hole_world": [float(v) for v in self.mu_hole_world],
            "sigma_hole_m": [float(v) for v in self.sigma_hole_m],
            "goal_localized": self.goal_localized,
            "source": self.source,
            "box_pose": None if self.box_pose is None else [float(v) for v in self.box_pose],
        }

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> Localization:
        """Inverse of :meth:`to_dict` (:class:`ConfigError` on malformed input)."""
        try:
            r = d["S_u_hat"]
            region = (
                None
                if r is None
                else BoxRegion(np.array(r["center_world"]), np.array(r["half_extents_m"]), float(r["yaw_rad"]), str(r["name"]))
            )
            pose = d["box_pose"]
            return cls(
                S_u_hat=region,
                mu_hole_world=np.array(d["mu_hole_world"], dtype=np.float64).reshape(3),
                sigma_hole_m=np.array(d["sigma_hole_m"], dtype=np.float64).reshape(3),
                goal_localized=bool(d["goal_localized"]),
                source=str(d["source"]),
                box_pose=None if pose is None else (float(pose[0]), float(pose[1]), float(pose[2]), float(pose[3])),
            )
        except (KeyError, TypeError, ValueError) as exc:
            raise ConfigError(f"malformed localisation state: {exc}") from exc


def box_pose_of(env: PegInHole) -> tuple[float, float, float, float]:
    """(x, y, z, yaw) of the env's box: the placement event that tells GUAPO the box moved (not used for control)."""
    p = env.box_pos_world
    return (float(p[0]), float(p[1]), float(p[2]), float(env.box_yaw_rad))


def localization_from_estimate(estimate: PoseEstimate, box_pose: tuple[float, float, float, float]) -> Localization:
    """Ŝ_u, μ̂_hole and σ from one perception result ("Run perception" of Algorithm 1)."""
    return Localization(
        S_u_hat=estimate.S_u_hat,
        mu_hole_world=np.array(estimate.mu_hole_world, dtype=np.float64),
        sigma_hole_m=np.array(estimate.sigma_hole_m, dtype=np.float64),
        goal_localized=False,
        source="perception-failed" if estimate.failed else "perception",
        box_pose=box_pose,
    )


def localization_from_success(env: PegInHole, box_pose: tuple[float, float, float, float]) -> Localization:
    """Ŝ_u ← S_u(ĥ) with ĥ = p_tip + [0, 0, goal_depth_m] at the first success (Algorithm 1, §III-D)."""
    hole = env.peg_tip_pos_world + np.array([0.0, 0.0, env.config.goal_depth_m])  # (3,) world metres
    region = BoxRegion(hole, np.array(env.config.S_u_half_extents_m), 0.0, name="S_u_hat")
    return Localization(region, hole, np.zeros(3), True, "success", box_pose)


def start_episode(
    env: PegInHole, belief: Localization, perception: EnvPerception, perception_seed: int | None = None
) -> tuple[Localization, PoseEstimate | None]:
    """Algorithm 1's start of an episode, after ``env.reset()``: forget ``belief`` if the box moved since it was
    formed (its ``box_pose`` is not the env's), keep it if the goal is still localised, and otherwise run perception
    (reseeded with ``perception_seed`` when given) for a new Ŝ_u. Sets ``env.S_u_hat`` and returns (the episode's
    belief, perception's estimate or None when it did not run). Training (``GuapoEnv.reset``) and evaluation
    (``experiments.learned_methods``) both start their episodes here."""
    pose = box_pose_of(env)
    if belief.box_pose is not None and belief.box_pose != pose:
        belief = Localization()  # the box moved: forget (Algorithm 1 assumes a fixed goal)
    estimate = None
    if not belief.goal_localized:
        if perception_seed is not None:
            perception.reseed(perception_seed)
        estimate = perception.estimate(env)
        belief = localization_from_estimate(estimate, pose)
    env.set_S_u_hat(belief.S_u_hat)
    return belief, estimate


# ------------------------------------------------------------------------------------------------
# the switch's settings
# ------------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class HybridEnvConfig(Config):
    """Settings of :class:`GuapoEnv` and of its switch (:class:`HybridController`, eq. 2)."""

    mode: Mode = "guapo"
    """``"guapo"`` (switch + loop closure, sparse reward), ``"sac"`` or ``"residual"`` (shaped reward)."""
    loop_closure: bool = True
    """Algorithm 1's Ŝ_u ← S_u(ĥ) after a success (GUAPO only; ignored by the baselines)."""
    expose_estimate_obs: bool = False
    """If True the observation is a Dict ``{"local": o^l, "estimate": (12,)}`` holding [μ̂_hole, σ, Ŝ_u centre, Ŝ_u
    half-extents] (metres); for inspection, not for training π_RL (§III-C)."""
    residual_insertion_depth_m: float = setting(0.04, low=0.0)
    """How far below μ̂_hole the Residual baseline's π_MB drives the tip, metres."""
    rl_action_scale: float | None = setting(None, low=0.0, low_open=True, high=1.0)
    """π_RL's action a ∈ [-1, 1]³ is executed as rl_action_scale · a (1.0 = 5 cm per step, the controller's whole
    range), dimensionless. None: the task's (``PegInHoleConfig.rl_action_scale``: 1.0 on ``loose``, 0.3 on the
    impedance-controlled tiers), resolved against the env (:meth:`for_env`; a :class:`HybridController` refuses an
    unresolved None). The replay action is executed / rl_action_scale, exactly: a π_MB step larger than π_RL's range is stored
    with its true length and direction, outside [-1, 1]. The paper gives no range for π_RL's Δx; a smaller range
    makes π_RL's steps finer but its search of Ŝ_u slower (docs/results/learning_fixes.md, docs/tasks.md)."""
    observe_mb_steps: bool = True
    """If False, a step after which π_MB acts (α(s_{t+1}) = 0, episode not over) returns a zero observation and
    neither renders nor encodes the wrist camera: nothing observes it, since π_MB acts on the tip position and the
    trainer stores no transition from it (its decision transitions start and end where π_RL acts). True observes
    every step, as a gymnasium env is expected to."""

    def for_env(self, env_config: Any) -> HybridEnvConfig:
        """This config with π_RL's action range of the task ``env_config`` (a :class:`PegInHoleConfig`) where
        ``rl_action_scale`` is None; else unchanged."""
        if self.rl_action_scale is not None:
            return self
        return self.replace(rl_action_scale=float(env_config.rl_action_scale))


# ------------------------------------------------------------------------------------------------
# the switch, shared by training (GuapoEnv) and evaluation (HybridPolicy)
# ------------------------------------------------------------------------------------------------
class HybridController:
    """Maps (peg tip, agent action) to the executed action for one of the three modes.

    * ``guapo`` (eq. 2): α = 1[p_tip ∈ Ŝ_u]; executed = agent action if α else Attractor(p_tip → centre of Ŝ_u).
    * ``sac``: executed = agent action everywhere (no switch).
    * ``residual``: executed = clip(a_MB + a_RL, −1, 1) with a_MB = MB-DOPE's π_MB toward μ̂_hole (the attractor
      to the opening, then down through it; :class:`~guapo_robosuite.controllers.scripted.MBPolicy`).
    """

    def __init__(self, config: HybridEnvConfig | None = None, attractor: Attractor | None = None) -> None:
        """``config``: the mode, π_RL's action range and the Residual insertion depth (:class:`HybridEnvConfig`),
        with π_RL's range named or resolved against the env (:meth:`HybridEnvConfig.for_env`): the defaults
        (``config=None``) leave it unresolved and are refused; ``attractor``: π_MB, a default :class:`Attractor` if
        None."""
        config = HybridEnvConfig() if config is None else config
        if not isinstance(config, HybridEnvConfig):
            raise ConfigError(f"config must be a HybridEnvConfig, got {type(config).__name__}")
        self.mode = config.mode
        self.spec = mode_spec(config.mode)
        if config.rl_action_scale is None:
            raise ConfigError("HybridEnvConfig.rl_action_scale is None (the task's range): resolve it against the env "
                              "first, config.for_env(env.config), or name a range in (0, 1]")
        self.rl_action_scale = config.rl_action_scale
        self.attractor = attractor if attractor is not None else Attractor()
        self._mb = MBPolicy(np.zeros(3), attractor=self.attractor, insertion_depth_m=config.residual_insertion_depth_m)
        self.localization = Localization()
        self.approaching = True  # π_MB approaches until the tip first enters this Ŝ_u (AttractorConfig)

    def set_localization(self, loc: Localization) -> None:
        """Use ``loc`` (Ŝ_u, μ̂_hole) from now on; π_MB approaches it until the tip first enters it."""
        if loc.S_u_hat is None:
            raise ConfigError("localisation has no S_u_hat")
        self.localization = loc
        self.approaching = True
        self._mb.set_target(loc.mu_hole_world)

    def rl_active(self, tip_world: FloatArray) -> bool:
        """α(s) of eq. 2 for the switch (GUAPO); the agent acts everywhere in the other modes."""
        if self.spec.acts != "switch":
            return True
        region = self.localization.S_u_hat
        if region is None:
            raise EnvStateError("no Ŝ_u yet: reset the env (perception) before stepping")
        return bool(region.contains(tip_world))

    def act(self, tip_world: FloatArray, agent_action: FloatArray) -> tuple[FloatArray, FloatArray, bool]:
        """(executed action (3,), replay action (3,), α) for the agent's proposal ``agent_action`` (3,) in [-1, 1]."""
        a_rl = np.clip(np.asarray(agent_action, dtype=np.float64), -1.0, 1.0)
        k = self.rl_action_scale  # executed = k · a_rl; the replay action is executed / k, exactly (not clipped)
        if self.spec.acts == "everywhere":
            return k * a_rl, a_rl, True
        if self.spec.acts == "mb-plus-rl":
            a_mb = self._mb.predict({PEG_TIP_KEY: tip_world})
            executed = np.clip(a_mb + k * a_rl, -1.0, 1.0)
            return executed, (executed - a_mb) / k, True
        if self.rl_active(tip_world):
            self.approaching = False
            return k * a_rl, a_rl, True
        region = self.localization.S_u_hat
        assert region is not None
        a_mb = self.attractor.action(tip_world, region.center_world, approaching=self.approaching)
        return a_mb, a_mb / k, False

    def observation(self, encoder: LatentEncoder, obs: Mapping[str, Any], tip_world: FloatArray) -> NDArray[np.float32]:
        """o^l = [μ_VAE (d), joint vel (7)] (+ the mode's extra observations: p_tip − μ̂_hole (3) for the baselines),
        float32, encoded once."""
        jv = np.asarray(obs[JOINT_VEL_KEY], dtype=np.float32)  # (7,)
        latent = encoder(obs[WRIST_IMAGE_KEY], jv)  # (d,)
        parts = [np.asarray(latent, dtype=np.float32), jv]
        if TIP_TO_HOLE_OBS in self.spec.extra_observations:
            parts.append((tip_world - self.localization.mu_hole_world).astype(np.float32))  # (3,)
        return np.concatenate(parts)
