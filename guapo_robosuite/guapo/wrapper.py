"""The gymnasium env SAC trains on (Algorithm 1, one episode): perception at reset, the switch of eq. 2 every step
(:class:`~guapo_robosuite.guapo.switch.HybridController`), the loop closure Ŝ_u ← S_u(ĥ) after a success.

**Replay (§III-C, last sentence).** Every step reports the action that was *executed*: ``info["executed_action"]``
is the command sent to the robot, ``info["policy_action"]`` the agent's proposal and ``info[REPLAY_ACTION_KEY]``
the executed action in the agent's own parametrisation (executed / rl_action_scale, not clipped): the executed
action for GUAPO and SAC; for Residual the *effective residual* (clip(a_MB + k a_RL, −1, 1) − a_MB) / k (the base
action is a function of the state, so the critic is learnt over residuals as in Johannink et al. 2019).
``info["rl_active"]`` is α(s_t) and ``info["rl_active_next"]`` is α(s_{t+1}), from which the trainer folds each
π_MB stretch into the π_RL step before it (:class:`~guapo_robosuite.sac.replay.DecisionTransitions`), so that
SAC's critic bootstraps only where π_RL acts.

**Rewards (§IV-E).** GUAPO uses the env's sparse reward (−1 per step, 0 on success); the baselines its shaped one
(−‖p_tip − μ̂_hole‖, 0 inside Ŝ_u, 1 on success), both computed by the env with ``env.S_u_hat`` set here.
"""

from __future__ import annotations

import time
from collections.abc import Mapping
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from numpy.typing import NDArray

from guapo_robosuite.controllers.attractor import Attractor
from guapo_robosuite.environments.peg_in_hole import PegInHole
from guapo_robosuite.environments.perception import EnvPerception
from guapo_robosuite.errors import ActionError, ConfigError, EnvStateError
from guapo_robosuite.geometry.validation import finite_vector
from guapo_robosuite.guapo.switch import (
    FloatArray,
    HybridController,
    HybridEnvConfig,
    LatentEncoder,
    Localization,
    box_pose_of,
    localization_from_success,
    mode_spec,
    observation_dim,
    start_episode,
)
from guapo_robosuite.keys import JOINT_VEL_DIM, REPLAY_ACTION_KEY, WRIST_IMAGE_KEY
from guapo_robosuite.perception.estimate import PoseEstimate

#: Dimension of the optional ``"estimate"`` observation: μ̂_hole (3), σ (3), Ŝ_u centre (3), Ŝ_u half-extents (3).
ESTIMATE_DIM = 12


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
        want = mode_spec(self.config.mode).reward_mode  # §IV-E: sparse for GUAPO, shaped for the baselines
        if env.config.reward_mode != want:
            raise ConfigError(f"reward_mode must be {want!r} for mode {self.config.mode!r} (§IV-E), got {env.config.reward_mode!r}")
        self.config = self.config.for_env(env.config)  # π_RL's action range: the task's where the config names none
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
        loc, self.last_estimate = start_episode(self.env, self.controller.localization, self.perception)
        perceived = self.last_estimate is not None
        self.controller.set_localization(loc)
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
        if success and self.controller.spec.loop_closure and self.config.loop_closure and not self.goal_localized:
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
        start = time.perf_counter()
        local = self.controller.observation(self.encoder, obs, tip)
        self.env.step_clock.encode += time.perf_counter() - start  # the β-VAE's encoding (and the concatenation)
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
