"""PegInHole's constructor arguments, settled before robosuite's constructor runs.

The task config is ``task_config`` (a :class:`PegInHoleConfig`, a mapping of its fields, or None for the defaults)
with every keyword argument that names a config field applied over it (and robosuite's ``reward_shaping``, mapped to
``reward_mode``). robosuite's flags must be bools; its camera and renderer arguments are settled by
:mod:`~guapo_robosuite.environments.cameras`; ``control_freq`` (Hz) is the config's ``control_freq_hz``;
``reward_scale`` multiplies the task's reward (None: 1, robosuite's "unnormalised"; PegInHole's rewards already
have magnitude at most 1 per step, so robosuite's normalised reward is the reward itself); ``gripper_types`` is
PegInHole's own (the peg replaces the gripper); any other keyword must be a robosuite ``ManipulationEnv`` argument
(:data:`MANIPULATION_ENV_ARGS`), else a :class:`ConfigError` lists them all.

``controller_configs`` is robosuite's composite config (``load_composite_controller_config``) or, as robosuite
itself accepts, a part config of the arm (``load_part_controller_config``), which robosuite's
``refactor_composite_controller_config`` puts on the arm. With ``lean_control`` (the default) the arm's part must be
OSC_POSITION (the lean path reproduces only that); any other, BASIC's OSC_POSE included, runs through robosuite's
own controller with ``lean_control=False``.
"""

from __future__ import annotations

import inspect
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray
from robosuite.controllers import load_composite_controller_config, load_part_controller_config
from robosuite.controllers.composite.composite_controller_factory import (
    is_part_controller_config,
    refactor_composite_controller_config,
)
from robosuite.environments.manipulation.manipulation_env import ManipulationEnv

from guapo_robosuite.environments.cameras import CameraSetup, check_renderer_flags, resolve_cameras
from guapo_robosuite.environments.config import PegInHoleConfig, check_field_names, reward_shaping_overrides
from guapo_robosuite.environments.robots import ArmSpec, check_robots, resolve_init_qpos
from guapo_robosuite.environments.tasks import task_config as task_config_named
from guapo_robosuite.errors import ConfigError
from guapo_robosuite.verbosity import quiet_robosuite

#: The keyword arguments PegInHole passes on to robosuite's ManipulationEnv (the rest it sets itself).
MANIPULATION_ENV_ARGS = frozenset(inspect.signature(ManipulationEnv.__init__).parameters) - {
    "self", "robots", "controller_configs", "gripper_types", "initialization_noise", "use_camera_obs",
    "control_freq", "horizon", "ignore_done", "hard_reset", "seed"}
#: robosuite arguments that PegInHole sets itself (horizon is a config field, taken with the others).
SET_BY_PEG_IN_HOLE = ("gripper_types",)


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
    be rendered, robosuite's controller config and the factor on the reward (robosuite's ``reward_scale``)."""

    config: PegInHoleConfig
    arm: ArmSpec
    arm_init_qpos: NDArray[np.float64]
    cameras: CameraSetup
    has_offscreen: bool
    controller_configs: dict[str, Any]
    reward_scale: float = 1.0


def check_flags(flags: Mapping[str, Any]) -> None:
    """robosuite's flags (``use_object_obs``, ``ignore_done``, ``use_camera_obs``) must be bools."""
    for name, flag in flags.items():
        if not isinstance(flag, (bool, np.bool_)):
            raise ConfigError(f"{name} must be a bool, got {flag!r}")


def task_config_of(task_config: PegInHoleConfig | Mapping[str, Any] | None, kwargs: dict[str, Any]) -> PegInHoleConfig:
    """``task_config`` (or the tier named by the keyword ``task``, :mod:`~guapo_robosuite.environments.tasks`) with
    the config fields among ``kwargs`` applied (taken out of ``kwargs``)."""
    overrides = {k: kwargs.pop(k) for k in list(kwargs) if k in PegInHoleConfig.__dataclass_fields__}
    if "control_freq" in kwargs:  # robosuite's name for the control rate
        control_freq = kwargs.pop("control_freq")
        if "control_freq_hz" in overrides and overrides["control_freq_hz"] != control_freq:
            raise ConfigError(f"control_freq={control_freq!r} and control_freq_hz={overrides['control_freq_hz']!r} "
                              "name the same rate: pass one of them")
        overrides["control_freq_hz"] = control_freq
    task = kwargs.pop("task", None)
    if task is not None and task_config is not None:
        raise ConfigError(f"task={task!r} and task_config both give the task: pass one of them (a tier's fields can be "
                          "changed by keyword, e.g. task='tight', contact_friction=0.5)")
    if task is not None:
        config = task_config_named(task)
    elif task_config is None:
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
    if config.start_hand_pos_world is not None:  # the hand's start position, solved by inverse kinematics
        from guapo_robosuite.environments.start_pose import start_qpos_for_hand  # it builds an env of the arm

        arm_init_qpos = np.array(start_qpos_for_hand(arm.name, tuple(config.start_hand_pos_world)))
    else:
        arm_init_qpos = resolve_init_qpos(arm, config.init_qpos)  # init_qpos, or the arm's own at its default
    reward_scale = kwargs.pop("reward_scale", None)
    if reward_scale is not None and not (isinstance(reward_scale, (int, float)) and 0 < float(reward_scale) < np.inf):
        raise ConfigError(f"reward_scale must be a positive number or None (unscaled), got {reward_scale!r}")
    check_robosuite_arguments(kwargs)
    cameras = resolve_cameras(kwargs, config, use_camera_obs)  # (takes robosuite's camera arguments)
    config = cameras.config
    has_offscreen = check_renderer_flags(kwargs, cameras.use_camera_obs)
    if config.S_u_hat_source == "simulated_perception" and not has_offscreen:
        raise ConfigError("S_u_hat_source='simulated_perception' renders the workspace camera at every reset, which "
                          "has_offscreen_renderer=False rules out: pass has_offscreen_renderer=True, or "
                          "S_u_hat_source='true' or 'manual'")
    return EnvArguments(config, arm, arm_init_qpos, cameras, has_offscreen,
                        controller_config_of(controller_configs, config, arm.name),
                        1.0 if reward_scale is None else float(reward_scale))


def controller_config_of(controller_configs: dict[str, Any] | None, config: PegInHoleConfig, robot: str) -> dict[str, Any]:
    """robosuite's composite config for the env (see the module docstring): the default, or the one given, a part
    config put on the arm; with ``lean_control`` its arm part must be OSC_POSITION."""
    if controller_configs is None:
        return default_controller_config(config.action_scale_m, robot)
    if is_part_controller_config(controller_configs):
        with quiet_robosuite():
            controller_configs = refactor_composite_controller_config(dict(controller_configs), robot, ["right"])
    arm_type = controller_configs.get("body_parts", {}).get("right", {}).get("type")
    if config.lean_control and arm_type != "OSC_POSITION":
        raise ConfigError(f"lean_control=True (the default) runs OSC_POSITION only, and this controller config's arm "
                          f"is {arm_type!r}: pass lean_control=False to run it through robosuite's own controller")
    return dict(controller_configs)
