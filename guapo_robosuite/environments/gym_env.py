"""Gymnasium interface to PegInHole, with gymnasium's and SB3's observation conventions.

robosuite's own ``GymWrapper`` reports the horizon as ``terminated``, returns float64 vectors and no
success flag. :class:`PegInHoleGymEnv` instead returns a ``Dict`` observation of float32 vectors and
uint8 images, reports success as ``terminated`` and the time limit as ``truncated`` (so that SAC
bootstraps through time-outs), and puts the task info (success, regions, true hole) in ``info``.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import gymnasium as gym
import numpy as np
import robosuite
from gymnasium import spaces
from numpy.typing import NDArray

from guapo_robosuite.environments.peg_in_hole import WRIST_CAMERA, PegInHole
from guapo_robosuite.errors import ConfigError

WRIST_IMAGE_KEY = f"{WRIST_CAMERA}_image"
#: The gymnasium id of :class:`PegInHoleGymEnv`, registered by ``import guapo_robosuite``.
GYM_ENV_ID = "guapo_robosuite/PegInHole-v0"
#: Observation keys of the gymnasium env: proprioception, the peg tip and the wrist image.
DEFAULT_OBS_KEYS: tuple[str, ...] = (
    "robot0_joint_pos",
    "robot0_joint_vel",
    "robot0_eef_pos",
    "peg_tip_pos",
    WRIST_IMAGE_KEY,
)


class PegInHoleGymEnv(gym.Env[dict[str, NDArray[Any]], NDArray[np.float32]]):
    """``gymnasium.Env`` around a :class:`PegInHole`.

    Args:
        env: an existing PegInHole env; if None, one is made with ``robosuite.make("PegInHole", **make_kwargs)``.
        obs_keys: robosuite observation keys to expose (vectors become float32 Boxes, images uint8 Boxes).
        render_mode: ``"rgb_array"`` (the workspace camera; the only mode) or None.
        **make_kwargs: passed to ``robosuite.make`` (config fields such as ``reward_mode``, ``seed``...).

    After ``import guapo_robosuite`` it is also ``gymnasium.make(GYM_ENV_ID, **make_kwargs)``.
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 20}

    def __init__(self, env: PegInHole | None = None, obs_keys: Sequence[str] = DEFAULT_OBS_KEYS,
                 render_mode: str | None = "rgb_array", **make_kwargs: Any):
        super().__init__()
        if render_mode not in (None, *self.metadata["render_modes"]):
            raise ConfigError(f"render_mode must be 'rgb_array' or None, got {render_mode!r}")
        self.env: PegInHole = env if env is not None else robosuite.make("PegInHole", robots="Panda", **make_kwargs)
        if not isinstance(self.env, PegInHole):
            raise ConfigError(f"env must be a PegInHole, got {type(self.env).__name__}")
        if self.env.ignore_done:
            raise ConfigError("env has ignore_done=True: a gymnasium env's episodes must end (success or horizon)")
        self.render_mode = render_mode
        obs = self.env.reset()
        missing = [k for k in obs_keys if k not in obs]
        if missing:
            raise ConfigError(f"obs_keys {missing} are not observations of PegInHole; available: {sorted(obs)}")
        self.obs_keys = tuple(obs_keys)
        space: dict[str, spaces.Space[Any]] = {}
        for key in self.obs_keys:
            value = np.asarray(obs[key])
            if value.dtype == np.uint8:
                space[key] = spaces.Box(0, 255, shape=value.shape, dtype=np.uint8)
            else:
                space[key] = spaces.Box(-np.inf, np.inf, shape=value.shape, dtype=np.float32)
        self.observation_space = spaces.Dict(space)  # type: ignore[assignment]
        low, high = self.env.action_spec
        self.action_space = spaces.Box(np.float32(low), np.float32(high), dtype=np.float32)
        self._last_obs: dict[str, Any] = dict(obs)

    def _convert(self, obs: dict[str, Any]) -> dict[str, NDArray[Any]]:
        out: dict[str, NDArray[Any]] = {}
        for key in self.obs_keys:
            value = np.asarray(obs[key])
            out[key] = value if value.dtype == np.uint8 else value.astype(np.float32)
        return out

    @property
    def raw_obs(self) -> dict[str, Any]:
        """The last full robosuite observation dict (all keys, native dtypes)."""
        return self._last_obs

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[dict[str, NDArray[Any]], dict[str, Any]]:
        """Reset; a ``seed`` re-seeds the box placement RNG, so the same seed gives the same box pose."""
        super().reset(seed=seed)
        if seed is not None:
            self.env.reseed(seed)
        obs = self.env.reset()
        self._last_obs = dict(obs)
        return self._convert(obs), self.env.task_info()

    def step(self, action: Any) -> tuple[dict[str, NDArray[Any]], float, bool, bool, dict[str, Any]]:
        """Step; success is ``terminated``, the horizon is ``truncated`` (never ``terminated``)."""
        obs, reward, done, info = self.env.step(action)
        self._last_obs = dict(obs)
        terminated = bool(info["is_success"])
        truncated = bool(done and not terminated)
        return self._convert(obs), float(reward), terminated, truncated, info

    def render(self) -> NDArray[np.uint8]:  # type: ignore[override]
        """The workspace camera frame (rgb_array)."""
        return self.env.render_global()

    def close(self) -> None:
        self.env.close_renderers()
        self.env.close()
