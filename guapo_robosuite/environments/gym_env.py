"""Gymnasium interface to PegInHole, with gymnasium's and SB3's observation conventions.

``gymnasium.make("guapo_robosuite/PegInHole-v0", **kwargs)`` (after ``import guapo_robosuite``) builds a
:class:`PegInHoleGymEnv`; every keyword argument of ``robosuite.make("PegInHole", ...)`` passes on unchanged,
``robots`` (default ``"Panda"``) included.

robosuite's own ``robosuite.wrappers.GymWrapper(robosuite.make("PegInHole", robots="Panda"))`` works too, with
robosuite's conventions: it reports the horizon as ``terminated`` (which makes SAC stop bootstrapping at a
time-out), returns float64 vectors and no success flag. :class:`PegInHoleGymEnv` instead returns a ``Dict``
observation of float32 vectors and uint8 images, reports success as ``terminated`` and the time limit as
``truncated`` (so that SAC bootstraps through time-outs), and puts the task info (success, regions, true hole) in
``info``.

**Time limit.** The env ends its own episodes at ``horizon`` (a config field: pass ``horizon=``), reported as
``truncated``. The registration has no ``max_episode_steps``, so ``gymnasium.make`` adds no ``TimeLimit`` of its
own that could double or contradict it, and the made env's ``spec.max_episode_steps`` is the env's horizon. A
``max_episode_steps=`` given to ``gymnasium.make`` adds gymnasium's ``TimeLimit``, which can only end episodes
earlier than the horizon: pass ``horizon=`` to make them longer.

**Rendering.** ``render_mode="rgb_array"`` returns the workspace camera frame; ``"rgb_array_list"`` collects them
(gymnasium's ``RenderCollection``); with ``render_mode=None``, ``render()`` returns None, as gymnasium's envs do. The
default follows robosuite's renderer flags: ``"rgb_array"``, or None with ``has_offscreen_renderer=False``. There is no on-screen ``"human"`` mode: it is refused, as it is
on a headless machine, where PegInHole is meant to run.

**Vector envs.** The constructor learns the observation spaces from a reset with black camera frames, so making the
env makes no GL context, and ``gymnasium.vector.AsyncVectorEnv`` works under its default ``fork`` context (its
parent makes one env for the spaces). In a process that has already rendered with EGL, forked workers cannot
render: their first frame raises an error naming ``context="spawn"``
(:mod:`~guapo_robosuite.environments.gl_backend`).
"""

from __future__ import annotations

import copy
from collections.abc import Sequence
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from gymnasium.envs.registration import EnvSpec
from numpy.typing import NDArray

from guapo_robosuite.environments.estimates import HOLE_POS_ESTIMATE_KEY, HOLE_POS_STD_KEY
from guapo_robosuite.environments.make import make_peg_in_hole
from guapo_robosuite.environments.peg_in_hole import PegInHole
from guapo_robosuite.errors import ConfigError
from guapo_robosuite.keys import EEF_POS_KEY, JOINT_POS_KEY, JOINT_VEL_KEY, PEG_TIP_KEY, WRIST_IMAGE_KEY

#: The gymnasium id of :class:`PegInHoleGymEnv`, registered by ``import guapo_robosuite``.
GYM_ENV_ID = "guapo_robosuite/PegInHole-v0"
#: The entry point ``gymnasium.make(GYM_ENV_ID)`` calls (:func:`make_gym_env`).
GYM_ENTRY_POINT = "guapo_robosuite.environments.gym_env:make_gym_env"
#: Vector observation keys of the gymnasium env by default: proprioception and the peg tip.
VECTOR_OBS_KEYS: tuple[str, ...] = (JOINT_POS_KEY, JOINT_VEL_KEY, EEF_POS_KEY, PEG_TIP_KEY)
#: Observation keys of the gymnasium env with the default settings: proprioception, the peg tip and the wrist image.
DEFAULT_OBS_KEYS: tuple[str, ...] = (*VECTOR_OBS_KEYS, WRIST_IMAGE_KEY)
HUMAN_RENDER_ERROR = (
    "render_mode='human' (an on-screen window) is not supported: PegInHole renders off-screen. Use "
    "render_mode='rgb_array' and show the frames yourself, or, on a machine with a display and pygame, "
    f"gymnasium.wrappers.HumanRendering(gymnasium.make({GYM_ENV_ID!r}, render_mode='rgb_array'))"
)


def default_obs_keys(env: PegInHole) -> tuple[str, ...]:
    """The gymnasium env's observation keys for ``env``: :data:`VECTOR_OBS_KEYS` (without the peg tip where
    ``use_object_obs=False``), every observed camera's ``<camera>_image`` and ``<camera>_depth``, and the estimate
    keys where ``estimate_observation`` is on. With the default settings this is :data:`DEFAULT_OBS_KEYS`."""
    keys = [k for k in VECTOR_OBS_KEYS if k != PEG_TIP_KEY or env.use_object_obs]
    for cam in env.observed_cameras:
        keys += [cam.image_key, cam.depth_key] if cam.depth else [cam.image_key]
    if env.config.estimate_observation:
        keys += [HOLE_POS_ESTIMATE_KEY, HOLE_POS_STD_KEY]
    return tuple(keys)


#: ``render_mode``'s default: ``"rgb_array"``, or None where the env has no off-screen renderer.
FOLLOW_RENDERER = "follow the renderer flags"


class PegInHoleGymEnv(gym.Env[dict[str, NDArray[Any]], NDArray[np.float32]]):
    """``gymnasium.Env`` around a :class:`PegInHole`.

    Args:
        env: an existing PegInHole env; if None, one is made with ``robosuite.make("PegInHole", **make_kwargs)``.
        obs_keys: robosuite observation keys to expose (vectors become float32 Boxes, images uint8 Boxes); None:
            :func:`default_obs_keys` (proprioception, peg tip, every observed camera, the estimate keys if on).
        render_mode: ``"rgb_array"`` (the workspace camera; the only mode) or None; by default ``"rgb_array"``,
            None where ``has_offscreen_renderer=False``.
        **make_kwargs: passed to ``robosuite.make`` (``robots``, default ``"Panda"``; config fields such as
            ``reward_mode``, ``horizon``, ``seed``; robosuite's camera arguments...). Refused when ``env`` is given.

    After ``import guapo_robosuite`` it is also ``gymnasium.make(GYM_ENV_ID, **make_kwargs)``, whose ``spec``
    carries ``max_episode_steps`` = the env's horizon. The shaped reward needs Ŝ_u at every reset, which a
    gymnasium user cannot set between reset and step: pass ``S_u_hat_source='true'`` or ``'simulated_perception'``.
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 20}
    _spec: EnvSpec | None = None

    def __init__(self, env: PegInHole | None = None, obs_keys: Sequence[str] | None = None,
                 render_mode: str | None = FOLLOW_RENDERER, **make_kwargs: Any):
        super().__init__()
        if render_mode == FOLLOW_RENDERER:
            offscreen = env.has_offscreen_renderer if env is not None else make_kwargs.get("has_offscreen_renderer", True)
            render_mode = "rgb_array" if offscreen else None
        if render_mode == "human":
            raise ConfigError(HUMAN_RENDER_ERROR)
        if render_mode not in (None, *self.metadata["render_modes"]):
            raise ConfigError(f"render_mode must be 'rgb_array' or None, got {render_mode!r}")
        if env is not None and make_kwargs:
            raise ConfigError(f"the arguments {sorted(make_kwargs)} make a new env, but env is given: pass them to "
                              f"robosuite.make for that env instead")
        self.env: PegInHole = env if env is not None else make_peg_in_hole(**make_kwargs)
        if not isinstance(self.env, PegInHole):
            raise ConfigError(f"env must be a PegInHole, got {type(self.env).__name__}")
        if self.env.ignore_done:
            raise ConfigError("env has ignore_done=True: a gymnasium env's episodes must end (success or horizon)")
        if render_mode is not None and not self.env.has_offscreen_renderer:
            raise ConfigError(f"render_mode={render_mode!r} renders the workspace camera, which "
                              f"has_offscreen_renderer=False rules out: pass render_mode=None")
        self.render_mode = render_mode
        self.env.blank_camera_frames = True  # the spaces need the shapes only: no GL context before the first reset
        try:
            obs = self.env.reset()
        finally:
            self.env.blank_camera_frames = False
        keys = default_obs_keys(self.env) if obs_keys is None else tuple(obs_keys)
        missing = [k for k in keys if k not in obs]
        if missing:
            raise ConfigError(f"obs_keys {missing} are not observations of PegInHole; available: {sorted(obs)}")
        self.obs_keys = keys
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

    @property  # type: ignore[override]
    def spec(self) -> EnvSpec | None:
        """gymnasium's spec (set by ``gymnasium.make``), its ``max_episode_steps`` the env's horizon where the
        registration gives none."""
        return self._spec

    @spec.setter
    def spec(self, value: EnvSpec | None) -> None:
        if value is not None and value.max_episode_steps is None:
            value = copy.copy(value)
            value.max_episode_steps = int(self.env.horizon)
        self._spec = value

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

    def render(self) -> NDArray[np.uint8] | None:  # type: ignore[override]
        """The workspace camera frame (rgb_array); None with ``render_mode=None``."""
        return None if self.render_mode is None else self.env.render_global()

    def close(self) -> None:
        self.env.close_renderers()
        self.env.close()


def make_gym_env(render_mode: str | None = FOLLOW_RENDERER, **kwargs: Any) -> gym.Env[Any, Any]:
    """``gymnasium.make(GYM_ENV_ID, **kwargs)``'s entry point: a :class:`PegInHoleGymEnv`.

    It is a function, not the class, so that gymnasium passes ``render_mode="human"`` on to be refused with the way
    out (for a class whose metadata lists ``"rgb_array"``, gymnasium would wrap ``HumanRendering``, which fails on a
    headless machine at the first step); ``"rgb_array_list"`` gets gymnasium's ``RenderCollection``, as it would.
    """
    if isinstance(render_mode, str) and render_mode.endswith("_list"):
        base = render_mode[: -len("_list")]
        if base in PegInHoleGymEnv.metadata["render_modes"]:
            return gym.wrappers.RenderCollection(PegInHoleGymEnv(render_mode=base, **kwargs))
    return PegInHoleGymEnv(render_mode=render_mode, **kwargs)
