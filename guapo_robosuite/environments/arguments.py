"""PegInHole's constructor arguments, settled before robosuite's constructor runs.

The task config is ``task_config`` (a :class:`PegInHoleConfig`, a mapping of its fields, or None for the defaults)
with every keyword argument that names a config field applied over it (and robosuite's ``reward_shaping``, mapped to
``reward_mode``). robosuite's flags must be bools; its camera and renderer arguments are settled by
:mod:`~guapo_robosuite.environments.cameras`; ``gripper_types`` and ``control_freq`` are PegInHole's own
(the peg replaces the gripper; the control rate is ``control_freq_hz``); any other keyword must be a robosuite
``ManipulationEnv`` argument (:data:`MANIPULATION_ENV_ARGS`), else a :class:`ConfigError` lists them all.
"""

from __future__ import annotations

import inspect
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray
from robosuite.controllers import load_composite_controller_config, load_part_controller_config
from robosuite.environments.manipulation.manipulation_env import ManipulationEnv

from guapo_robosuite.environments.cameras import CameraSetup, check_renderer_flags, resolve_cameras
from guapo_robosuite.environments.config import PegInHoleConfig, check_field_names, reward_shaping_overrides
from guapo_robosuite.environments.robots import ArmSpec, check_robots, resolve_init_qpos
from guapo_robosuite.errors import ConfigError
from guapo_robosuite.verbosity import quiet_robosuite

#: The keyword arguments PegInHole passes on to robosuite's ManipulationEnv (the rest it sets itself).
MANIPULATION_ENV_ARGS = frozenset(inspect.signature(ManipulationEnv.__init__).parameters) - {
    "self", "robots", "controller_configs", "gripper_types", "initialization_noise", "use_camera_obs",
    "control_freq", "horizon", "ignore_done", "hard_reset", "seed"}
#: robosuite arguments that PegInHole sets itself (horizon is a config field, taken with the others).
SET_BY_PEG_IN_HOLE = ("gripper_types", "control_freq")


def default_controller_config(action_scale_m: float, robot: str = "Panda") -> dict[str, Any]:
    """robosuite's BASIC composite config for ``robot`` with OSC_POSITION on the arm (±action_scale_m per step)."""
    with quiet_robosuite():  # robosuite's INFO line names basic.json, whose arm part is replaced here
        cfg = load_composite_controller_config(controller="BASIC", robot=robot)
        arm = load_part_controller_config(default_controller="OSC_POSITION")
    arm["output_max"] = [action_scale_m] * 3
    arm["output_min"] = [-action_scale_m] * 3
    arm["gripper"] = {"type": "GRIP"}
    cfg["body_parts"] = {"right": arm}  # the supported arms have no legs, torso, head or base to control
    return dict(cfg)


@dataclass(frozen=True)
class EnvArguments:
    """What the constructor settled: the task config, the arm and its start joints, the cameras, whether frames can
    be rendered, and robosuite's controller config."""

    config: PegInHoleConfig
    arm: ArmSpec
    arm_init_qpos: NDArray[np.float64]
    cameras: CameraSetup
    has_offscreen: bool
    controller_configs: dict[str, Any]


def check_flags(flags: Mapping[str, Any]) -> None:
    """robosuite's flags (``use_object_obs``, ``ignore_done``, ``use_camera_obs``) must be bools."""
    for name, flag in flags.items():
        if not isinstance(flag, (bool, np.bool_)):
            raise ConfigError(f"{name} must be a bool, got {flag!r}")


def task_config_of(task_config: PegInHoleConfig | Mapping[str, Any] | None, kwargs: dict[str, Any]) -> PegInHoleConfig:
    """``task_config`` with the config fields among ``kwargs`` applied (taken out of ``kwargs``)."""
    overrides = {k: kwargs.pop(k) for k in list(kwargs) if k in PegInHoleConfig.__dataclass_fields__}
    if task_config is None:
        config = PegInHoleConfig()
    elif isinstance(task_config, PegInHoleConfig):
        config = task_config
    elif isinstance(task_config, Mapping):
        config = PegInHoleConfig.from_dict(task_config)
    else:
        raise ConfigError(f"task_config must be a PegInHoleConfig or a mapping, got {type(task_config).__name__}")
    overrides.update(reward_shaping_overrides(kwargs.pop("reward_shaping", None), config, overrides))
    return config.replace(**check_field_names(overrides)) if overrides else config


def check_robosuite_arguments(kwargs: Mapping[str, Any]) -> None:
    """The keywords left after the config fields must be ``ManipulationEnv`` arguments PegInHole does not set."""
    for name in SET_BY_PEG_IN_HOLE:
        if name in kwargs:
            raise ConfigError(f"{name!r} is set by PegInHole itself; use the task config fields instead")
    unknown = sorted(set(kwargs) - MANIPULATION_ENV_ARGS)
    if unknown:  # robosuite would raise a bare TypeError for the first one only
        raise ConfigError(f"unknown PegInHole argument(s) {unknown}: neither PegInHoleConfig fields nor robosuite "
                          f"ManipulationEnv arguments (those are {sorted(MANIPULATION_ENV_ARGS)})")


def settle_arguments(
    robots: Any,
    task_config: PegInHoleConfig | Mapping[str, Any] | None,
    controller_configs: dict[str, Any] | None,
    use_camera_obs: bool | None,
    kwargs: dict[str, Any],
) -> EnvArguments:
    """Settle the constructor's arguments; ``kwargs`` keeps only what goes on to robosuite's ``ManipulationEnv``
    (the config fields and the camera arguments are taken out of it)."""
    config = task_config_of(task_config, kwargs)
    arm = check_robots(robots)
    arm_init_qpos = resolve_init_qpos(arm, config.init_qpos)  # init_qpos, or the arm's own at its default
    check_robosuite_arguments(kwargs)
    cameras = resolve_cameras(kwargs, config, use_camera_obs)  # (takes robosuite's camera arguments)
    config = cameras.config
    has_offscreen = check_renderer_flags(kwargs, cameras.use_camera_obs)
    if config.S_u_hat_source == "simulated_perception" and not has_offscreen:
        raise ConfigError("S_u_hat_source='simulated_perception' renders the workspace camera at every reset, which "
                          "has_offscreen_renderer=False rules out: pass has_offscreen_renderer=True, or "
                          "S_u_hat_source='true' or 'manual'")
    if controller_configs is None:
        controller_configs = default_controller_config(config.action_scale_m, arm.name)
    return EnvArguments(config, arm, arm_init_qpos, cameras, has_offscreen, controller_configs)
