"""GUAPO's hybrid policy as one gymnasium env: the uncertainty switch (eq. 2), π_MB outside Ŝ_u, π_RL inside,
and the loop closure of Algorithm 1; the SAC and Residual baselines of §V-A are modes of the same wrapper.

**The switch (eq. 2, §III-A, §III-C).** With α(s) = 1[peg tip ∈ Ŝ_u] evaluated on the state *before* the
action,

    a_t = (1 − α(s_t)) · π_MB(s_t) + α(s_t) · π_RL(o^l_t),

where π_MB is the :class:`~guapo_robosuite.controllers.attractor.Attractor` aimed at the centroid of Ŝ_u
(it approaches from above, §IV-B) and π_RL is the agent's (SAC's) proposal, the action passed to
:meth:`GuapoEnv.step`. The switch goes both ways: an exploratory RL step that leaves Ŝ_u hands control back
to π_MB at the next step. Actions are normalised OSC_POSITION deltas in [-1, 1]^3 (1.0 = ``action_scale_m``,
5 cm per 20 Hz step on the Panda).

**Local observations (§III-C, §IV-C).** The agent sees o^l = [β-VAE latent μ of the 64×64 wrist image and the
joint velocities (64), joint velocities rad/s (7)], a (71,) float32 vector encoded once per step, and nothing
global. The baselines (``mode="sac"`` / ``"residual"``) also get the peg tip relative to the perceived hole,
p_tip − μ̂_hole (3, metres), i.e. (74,) float32: without it a policy acting everywhere has no way to find a hole
30 cm away from a local camera, so this is their fair chance (the paper does not say what they observed).

**Replay (§III-C, last sentence).** Every step reports the action that was *executed*: ``info["executed_action"]``
is the command sent to the robot, ``info["policy_action"]`` the agent's proposal and ``info[REPLAY_ACTION_KEY]``
the executed action in the agent's own parametrisation (executed / rl_action_scale, not clipped): the executed
action for GUAPO and SAC; for Residual the *effective residual* (clip(a_MB + k a_RL, −1, 1) − a_MB) / k (the base
action is a function of the state, so the critic is learnt over residuals as in Johannink et al. 2019).
``info["rl_active"]`` is α(s_t) and ``info["rl_active_next"]`` is α(s_{t+1}), from which the trainer folds each
π_MB stretch into the π_RL step before it (:class:`~guapo_robosuite.sac.replay.DecisionTransitions`), so that
SAC's critic bootstraps only where π_RL acts.

**Loop closure (Algorithm 1, §III-D).** At reset, perception runs (``EnvPerception.estimate``) unless the goal is
localised. On the first success the hole opening is estimated from the robot's own kinematics as
ĥ = p_tip + [0, 0, goal_depth_m] (the tip has just passed goal_depth_m below the opening; error ≤ one step in z,
≤ the clearance in x, y) and Ŝ_u ← S_u(ĥ), the user's S_u template centred there, with
``goal_localized = True``. Localisation is kept across episodes as long as the box does not move; when a reset
places the box elsewhere (``box_placement="random"``, or a reseed), it is forgotten and perception runs again.
The "box moved" signal is the env's placement event (the experimenter knows when the box is moved); the true
pose is never used for control. Loop closure is GUAPO's (``mode="guapo"``); the baselines perceive every episode.

**Rewards (§IV-E).** GUAPO uses the env's sparse reward (−1 per step, 0 on success); the baselines its shaped one
(−‖p_tip − μ̂_hole‖, 0 inside Ŝ_u, 1 on success), both computed by the env with ``env.S_u_hat`` set here.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any, Literal, Protocol

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from numpy.typing import ArrayLike, NDArray

from guapo_robosuite.config import Config, setting
from guapo_robosuite.controllers.attractor import Attractor
from guapo_robosuite.controllers.scripted import MBPolicy
from guapo_robosuite.environments.peg_in_hole import PegInHole
from guapo_robosuite.environments.perception import EnvPerception
from guapo_robosuite.errors import ActionError, ConfigError, EnvStateError
from guapo_robosuite.geometry.regions import BoxRegion
from guapo_robosuite.geometry.validation import finite_vector
from guapo_robosuite.keys import JOINT_VEL_KEY, PEG_TIP_KEY, WRIST_IMAGE_KEY
from guapo_robosuite.perception.estimate import PoseEstimate

FloatArray = NDArray[np.float64]
Mode = Literal["guapo", "sac", "residual"]
MODES: tuple[str, ...] = ("guapo", "sac", "residual")

#: The info key holding the action the replay buffer stores (agent parametrisation, normalised [-1, 1]).
REPLAY_ACTION_KEY = "replay_action"
#: Dimension of the joint-velocity part of the local observation.
JOINT_VEL_DIM = 7
#: Dimension of the baselines' extra observation p_tip − μ̂_hole, metres.
RELATIVE_TIP_DIM = 3
#: Dimension of the optional ``"estimate"`` observation: μ̂_hole (3), σ (3), Ŝ_u centre (3), Ŝ_u half-extents (3).
ESTIMATE_DIM = 12


class LatentEncoder(Protocol):
    """The frozen β-VAE encoder (``vae.FrozenEncoder``): (image (64,64,3) uint8, joint vel (7,)) → μ (d,)."""

    latent_dim: int

    def __call__(self, image: ArrayLike, joint_vel: ArrayLike) -> NDArray[np.float32]: ...


def _check_mode(mode: str) -> None:
    if mode not in MODES:
        raise ConfigError(f"mode must be one of {MODES}, got {mode!r}")


def observation_dim(mode: str, latent_dim: int) -> int:
    """71 (= 64 + 7) for GUAPO, 74 for the baselines (+ p_tip − μ̂_hole) with the paper's 64-d latent."""
    _check_mode(mode)
    return latent_dim + JOINT_VEL_DIM + (0 if mode == "guapo" else RELATIVE_TIP_DIM)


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
        """``config``: the mode, π_RL's action range and the Residual insertion depth (:class:`HybridEnvConfig`,
        whose defaults apply if None); ``attractor``: π_MB, a default :class:`Attractor` if None."""
        config = HybridEnvConfig() if config is None else config
        if not isinstance(config, HybridEnvConfig):
            raise ConfigError(f"config must be a HybridEnvConfig, got {type(config).__name__}")
        self.mode = config.mode
        self.rl_action_scale = config.rl_action_scale
        self.attractor = attractor if attractor is not None else Attractor()
        self._mb = MBPolicy(np.zeros(3), attractor=self.attractor, insertion_depth_m=config.residual_insertion_depth_m)
        self.localization = Localization()

    def set_localization(self, loc: Localization) -> None:
        """Use ``loc`` (Ŝ_u, μ̂_hole) from now on."""
        if loc.S_u_hat is None:
            raise ConfigError("localisation has no S_u_hat")
        self.localization = loc
        self._mb.set_target(loc.mu_hole_world)

    def rl_active(self, tip_world: FloatArray) -> bool:
        """α(s) of eq. 2 for GUAPO; the agent acts everywhere in the baselines."""
        if self.mode != "guapo":
            return True
        region = self.localization.S_u_hat
        if region is None:
            raise EnvStateError("no Ŝ_u yet: reset the env (perception) before stepping")
        return bool(region.contains(tip_world))

    def act(self, tip_world: FloatArray, agent_action: FloatArray) -> tuple[FloatArray, FloatArray, bool]:
        """(executed action (3,), replay action (3,), α) for the agent's proposal ``agent_action`` (3,) in [-1, 1]."""
        a_rl = np.clip(np.asarray(agent_action, dtype=np.float64), -1.0, 1.0)
        k = self.rl_action_scale  # executed = k · a_rl; the replay action is executed / k, exactly (not clipped)
        if self.mode == "sac":
            return k * a_rl, a_rl, True
        if self.mode == "residual":
            a_mb = self._mb.predict({PEG_TIP_KEY: tip_world})
            executed = np.clip(a_mb + k * a_rl, -1.0, 1.0)
            return executed, (executed - a_mb) / k, True
        if self.rl_active(tip_world):
            return k * a_rl, a_rl, True
        region = self.localization.S_u_hat
        assert region is not None
        a_mb = self.attractor.action(tip_world, region.center_world)
        return a_mb, a_mb / k, False

    def observation(self, encoder: LatentEncoder, obs: Mapping[str, Any], tip_world: FloatArray) -> NDArray[np.float32]:
        """o^l = [μ_VAE (d), joint vel (7)] (+ p_tip − μ̂_hole (3) for the baselines), float32, encoded once."""
        jv = np.asarray(obs[JOINT_VEL_KEY], dtype=np.float32)  # (7,)
        latent = encoder(obs[WRIST_IMAGE_KEY], jv)  # (d,)
        parts = [np.asarray(latent, dtype=np.float32), jv]
        if self.mode != "guapo":
            parts.append((tip_world - self.localization.mu_hole_world).astype(np.float32))  # (3,)
        return np.concatenate(parts)


# ------------------------------------------------------------------------------------------------
# the gymnasium wrapper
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
    rl_action_scale: float = setting(1.0, low=0.0, low_open=True, high=1.0)
    """π_RL's action a ∈ [-1, 1]³ is executed as rl_action_scale · a (1.0 = 5 cm per step, the controller's whole
    range), dimensionless. The replay action is executed / rl_action_scale, exactly: a π_MB step larger than π_RL's
    range is stored with its true length and direction, outside [-1, 1]. The paper gives no range for π_RL's Δx; a
    smaller range makes π_RL's steps finer but its search of Ŝ_u slower (docs/results/learning_fixes.md)."""
    observe_mb_steps: bool = True
    """If False, a step after which π_MB acts (α(s_{t+1}) = 0, episode not over) returns a zero observation and
    neither renders nor encodes the wrist camera: nothing observes it, since π_MB acts on the tip position and the
    trainer stores no transition from it (its decision transitions start and end where π_RL acts). True observes
    every step, as a gymnasium env is expected to."""


class GuapoEnv(gym.Env[Any, NDArray[np.float32]]):
    """``robosuite.make("PegInHole")`` wrapped for SB3: perception at reset, the switch of eq. 2, loop closure.

    Args:
        env: the PegInHole env (wrist camera on); its ``reward_mode`` is set from the mode (sparse for GUAPO,
            shaped for the baselines) and must already match.
        encoder: the frozen β-VAE encoder (:class:`LatentEncoder`).
        perception: the pose estimator run at reset ("Run perception" of Algorithm 1).
        config: :class:`HybridEnvConfig`.
        attractor: π_MB; a default :class:`Attractor` if None.

    ``reset(seed=s)`` reseeds perception and the start-pose noise with ``s`` and, when the box is placed at random,
    the box placement;
    a fixed box keeps its pose (reseed it with ``env.reseed`` before reset to choose it).

    Spaces: observation Box (71,) float32 for GUAPO / (74,) for the baselines (or the Dict of
    ``expose_estimate_obs``); action Box [-1, 1]^3 float32. Success is ``terminated``, the horizon ``truncated``
    (also reported as ``info["TimeLimit.truncated"]`` for SB3's timeout handling).
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 20}

    def __init__(
        self,
        env: PegInHole,
        encoder: LatentEncoder,
        perception: EnvPerception,
        config: HybridEnvConfig | None = None,
        attractor: Attractor | None = None,
    ) -> None:
        super().__init__()
        if not isinstance(env, PegInHole):
            raise ConfigError(f"env must be a PegInHole, got {type(env).__name__}")
        self.config = config if config is not None else HybridEnvConfig()
        if not isinstance(self.config, HybridEnvConfig):
            raise ConfigError(f"config must be a HybridEnvConfig, got {type(self.config).__name__}")
        if not env.config.use_wrist_camera:
            raise ConfigError("env must render the wrist camera (use_wrist_camera=True): π_RL observes it (§IV-C)")
        if env.arm_spec.n_joints != JOINT_VEL_DIM:
            raise ConfigError(f"the β-VAE and π_RL observe {JOINT_VEL_DIM} joint velocities (§IV-C), and the "
                              f"{env.arm_spec.name} has {env.arm_spec.n_joints} joints: use a 7-joint arm (Panda, "
                              "Sawyer, IIWA, Kinova3) for the learned methods")
        want = "sparse" if self.config.mode == "guapo" else "shaped"
        if env.config.reward_mode != want:
            raise ConfigError(f"reward_mode must be {want!r} for mode {self.config.mode!r} (§IV-E), got {env.config.reward_mode!r}")
        self.env = env
        self.env.defer_wrist_render = not self.config.observe_mb_steps
        self.encoder = encoder
        self.perception = perception
        self.controller = HybridController(self.config, attractor)
        self.render_mode = "rgb_array"
        dim = observation_dim(self.config.mode, int(encoder.latent_dim))
        local = spaces.Box(-np.inf, np.inf, shape=(dim,), dtype=np.float32)
        if self.config.expose_estimate_obs:
            est = spaces.Box(-np.inf, np.inf, shape=(ESTIMATE_DIM,), dtype=np.float32)
            self.observation_space = spaces.Dict({"local": local, "estimate": est})
        else:
            self.observation_space = local
        self.action_space = spaces.Box(-1.0, 1.0, shape=(3,), dtype=np.float32)
        self.last_estimate: PoseEstimate | None = None
        self._needs_reset = True
        self.episode_steps = 0
        self.rl_steps = 0

    # ----- state -------------------------------------------------------------------------------
    @property
    def localization(self) -> Localization:
        """The current belief (Ŝ_u, μ̂_hole, goal_localized); see :class:`Localization`."""
        return self.controller.localization

    @property
    def goal_localized(self) -> bool:
        """Algorithm 1's ``goal_localized``."""
        return self.controller.localization.goal_localized

    def restore_localization(self, loc: Localization) -> None:
        """Put back a checkpointed belief (applied, or forgotten if the box moved, at the next reset)."""
        self.controller.localization = loc

    # ----- gymnasium API -----------------------------------------------------------------------
    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None) -> tuple[Any, dict[str, Any]]:
        """New episode: reset the robot, run perception unless the goal is localised (Algorithm 1)."""
        super().reset(seed=seed)
        if seed is not None:
            self.perception.reseed(seed)
            self.env.reseed_start_noise(seed)
            if self.env.config.box_placement == "random":
                self.env.reseed(seed)
        obs = self.env.reset()
        pose = box_pose_of(self.env)
        loc = self.controller.localization
        if loc.box_pose is not None and loc.box_pose != pose:
            loc = Localization()  # the box moved: forget (Algorithm 1 assumes a fixed goal)
        perceived = False
        self.last_estimate = None
        if not loc.goal_localized:
            estimate = self.perception.estimate(self.env)
            self.last_estimate = estimate
            loc = localization_from_estimate(estimate, pose)
            perceived = True
        self.controller.set_localization(loc)
        self.env.set_S_u_hat(loc.S_u_hat)
        self._needs_reset = False
        self.episode_steps = 0
        self.rl_steps = 0
        tip = self.env.peg_tip_pos_world
        info = self.env.task_info()
        info.update(self._estimate_info(perceived))
        return self._make_obs(obs, tip), info

    def step(self, action: Any) -> tuple[Any, float, bool, bool, dict[str, Any]]:
        """Apply eq. 2's switch to the agent's ``action`` (3,) in [-1, 1], step the robot, close the loop on success."""
        if self._needs_reset:
            raise EnvStateError("step() before reset() or after the episode ended; call reset() first")
        # exactly (3,), as PegInHole.step (SB3's VecEnv hands each env its (3,) row; (1, 3) and (3, 1) are refused)
        proposal = finite_vector("action", action, ActionError, size=3)
        tip = self.env.peg_tip_pos_world  # (3,) the state s_t on which α is evaluated
        executed, replay, rl = self.controller.act(tip, proposal)
        obs, reward, done, info = self.env.step(executed)
        self.episode_steps += 1
        self.rl_steps += int(rl)
        success = bool(info["is_success"])
        loop_closed = False
        if success and self.config.mode == "guapo" and self.config.loop_closure and not self.goal_localized:
            self.controller.set_localization(localization_from_success(self.env, box_pose_of(self.env)))
            loop_closed = True
        terminated = success
        truncated = bool(done and not success)
        self._needs_reset = bool(done)
        info.update(
            {
                "executed_action": executed.astype(np.float32),
                "policy_action": np.clip(proposal, -1.0, 1.0).astype(np.float32),
                REPLAY_ACTION_KEY: replay.astype(np.float32),
                "rl_active": rl,
                "rl_active_next": bool(done) or self.controller.rl_active(self.env.peg_tip_pos_world),
                "loop_closed": loop_closed,
                "goal_localized": self.goal_localized,
                "TimeLimit.truncated": truncated,
                "episode_rl_steps": self.rl_steps,
            }
        )
        if not self.config.observe_mb_steps and not info["rl_active_next"]:
            return self._blank_obs(), float(reward), terminated, truncated, info
        return self._make_obs(obs, self.env.peg_tip_pos_world), float(reward), terminated, truncated, info

    def render(self) -> NDArray[np.uint8]:  # type: ignore[override]
        """The workspace camera frame."""
        return self.env.render_global()

    def close(self) -> None:
        self.env.close_renderers()
        self.env.close()

    # ----- helpers -----------------------------------------------------------------------------
    def _blank_obs(self) -> Any:
        """The zero observation of a step that nothing observes (``observe_mb_steps=False``)."""
        space = self.observation_space
        if isinstance(space, spaces.Dict):
            return {k: np.zeros(sub.shape or (), dtype=np.float32) for k, sub in space.spaces.items()}
        return np.zeros(space.shape or (), dtype=np.float32)

    def _make_obs(self, obs: Mapping[str, Any], tip: FloatArray) -> Any:
        if self.env.defer_wrist_render:  # render the frame now, for this observation only
            obs = {**obs, WRIST_IMAGE_KEY: self.env.render_wrist()}
        local = self.controller.observation(self.encoder, obs, tip)
        if not self.config.expose_estimate_obs:
            return local
        loc = self.controller.localization
        assert loc.S_u_hat is not None
        est = np.concatenate([loc.mu_hole_world, loc.sigma_hole_m, loc.S_u_hat.center_world, loc.S_u_hat.half_extents_m])
        return {"local": local, "estimate": est.astype(np.float32)}

    def _estimate_info(self, perceived: bool) -> dict[str, Any]:
        loc = self.controller.localization
        est = self.last_estimate
        return {
            "perception_ran": perceived,
            "perception_failed": bool(est.failed) if est is not None else False,
            "goal_localized": loc.goal_localized,
            "localization_source": loc.source,
            "S_u_hat": loc.S_u_hat,
            "mu_hole_world": loc.mu_hole_world.copy(),
            "sigma_hole_m": loc.sigma_hole_m.copy(),
            "pose_samples_world": None if est is None else est.pose_samples_world,
            "hole_samples_world": None if est is None else est.hole_samples_world,
        }
