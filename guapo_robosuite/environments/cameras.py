"""robosuite's camera and renderer arguments on PegInHole, with their robosuite meaning.

``camera_names``, ``camera_heights``, ``camera_widths`` and ``camera_depths`` mean what they mean for any robosuite
env (``robosuite.environments.robot_env.RobotEnv``): each named camera adds the observation ``<camera>_image``,
uint8 (height, width, 3), and, where its depth flag is set, ``<camera>_depth``, float32 (height, width, 1),
robosuite's normalised depth buffer in [0, 1] (``robosuite.utils.camera_utils.get_real_depth_map`` turns it into
metres). Any camera of the model can be named: the arena's ``frontview``, ``birdview``, ``agentview`` and
``sideview``, PegInHole's ``workspace`` (the perception camera), and the robot's ``robot0_robotview`` and wrist
camera ``robot0_eye_in_hand``; robomimic's image datasets use ``agentview_image`` next to
``robot0_eye_in_hand_image``. Heights, widths and depth flags are one value for every camera or a list with one
per camera.

Where PegInHole differs from robosuite, and why:

* Without ``camera_names`` the wrist camera alone is observed, as π_RL needs (``use_wrist_camera``, default True,
  or ``use_camera_obs``); with ``camera_names`` exactly the named cameras are (``use_wrist_camera`` then says
  whether the wrist camera is among them).
* A camera given no size is rendered at robosuite's default :data:`ROBOSUITE_CAMERA_SIZE_PX` square, except the
  wrist camera, which keeps ``wrist_camera_size_px``. A size given for the wrist camera sets
  ``wrist_camera_size_px`` (robomimic passes ``camera_heights`` over a file's ``env_kwargs``); it must be square.
* Images and depth maps are top row first (OpenCV's convention) whatever ``robosuite.macros.IMAGE_CONVENTION``
  says: PegInHole renders its cameras itself, and leaves that process-wide setting alone.
* The wrist camera is rendered by the lean renderer (``lean_wrist_render``: a few ms per 64×64 frame); every
  other camera by a full-scene renderer of its own, made the first time it renders, so a camera costs only
  when it is named.
* ``camera_segmentations`` and robosuite's ``"all-<name>"`` camera groups are refused with a ConfigError.

Camera observations need an off-screen renderer, as in robosuite: ``has_offscreen_renderer=False`` with camera
observations on is a ConfigError, and such an env renders no frame at all. ``has_renderer=True`` (robosuite's
on-screen viewer window) needs a display: on a Linux machine without one it is a ConfigError.
"""

from __future__ import annotations

import os
import sys
from collections import OrderedDict
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np
from robosuite.utils.observables import Observable, sensor

from guapo_robosuite.environments.config import PegInHoleConfig
from guapo_robosuite.errors import ConfigError

if TYPE_CHECKING:
    from guapo_robosuite.environments.peg_in_hole import PegInHole

WRIST_CAMERA = "robot0_eye_in_hand"
#: robosuite's default camera height and width (``RobotEnv``), pixels: the size of a named camera given none.
ROBOSUITE_CAMERA_SIZE_PX = 256
#: robosuite's camera arguments, which :func:`resolve_cameras` takes out of the env's keyword arguments.
CAMERA_ARGS = ("camera_names", "camera_heights", "camera_widths", "camera_depths", "camera_segmentations")


@dataclass(frozen=True)
class CameraObs:
    """One observed camera: its name, image size in pixels and whether it also gives a depth map."""

    name: str
    height_px: int
    width_px: int
    depth: bool

    @property
    def image_key(self) -> str:
        return f"{self.name}_image"

    @property
    def depth_key(self) -> str:
        return f"{self.name}_depth"


@dataclass(frozen=True)
class CameraSetup:
    """robosuite's camera arguments, settled: the config (``use_wrist_camera``, ``wrist_camera_size_px``), the
    camera-observation flag and one entry per camera (robosuite's ``camera_names``, ``camera_heights``, ...)."""

    config: PegInHoleConfig
    use_camera_obs: bool
    names: tuple[str, ...]
    heights: tuple[int, ...]
    widths: tuple[int, ...]
    depths: tuple[bool, ...]

    @property
    def observed(self) -> tuple[CameraObs, ...]:
        """The cameras that add observations (none when ``use_camera_obs`` is False)."""
        if not self.use_camera_obs:
            return ()
        return tuple(CameraObs(*cam) for cam in zip(self.names, self.heights, self.widths, self.depths, strict=True))

    def robosuite_kwargs(self) -> dict[str, Any]:
        """The arguments for robosuite's ``RobotEnv``, which keeps them as the env attributes of the same names."""
        return {"camera_names": list(self.names), "camera_heights": list(self.heights),
                "camera_widths": list(self.widths), "camera_depths": list(self.depths), "camera_segmentations": None}


def _is_pos_int(value: Any) -> bool:
    return bool(isinstance(value, (int, np.integer)) and not isinstance(value, (bool, np.bool_)) and value > 0)


def _per_camera(name: str, value: Any, names: Sequence[str], valid: Any, what: str) -> list[Any]:
    values = list(value) if isinstance(value, (list, tuple)) else [value] * len(names)
    if len(values) != len(names):
        raise ConfigError(f"{name} must be one value or a list of {len(names)} (one per camera of camera_names "
                          f"{list(names)}), got {value!r}")
    if not all(valid(v) for v in values):
        raise ConfigError(f"{name} must be {what} (or a list of those, one per camera), got {value!r}")
    return values


def resolve_cameras(kwargs: dict[str, Any], config: PegInHoleConfig, use_camera_obs: bool | None) -> CameraSetup:
    """Take robosuite's camera arguments out of ``kwargs`` and settle them with ``config`` (see the module docstring).

    ``use_camera_obs`` is robosuite's flag, None where the caller did not pass it. Raises :class:`ConfigError`
    naming the argument for a bad value, a list of the wrong length, a non-square wrist size, segmentation, an
    ``"all-"`` group, or ``use_wrist_camera=False`` next to ``camera_names`` that list the wrist camera.
    """
    names_given = "camera_names" in kwargs
    raw = kwargs.pop("camera_names", WRIST_CAMERA)
    names = list(raw) if isinstance(raw, (list, tuple)) else [raw]
    if not all(isinstance(n, str) and n for n in names):
        raise ConfigError(f"camera_names must be a camera name or a list of them (strings), got {raw!r}")
    groups = [n for n in names if n.startswith("all-")]
    if groups:
        raise ConfigError(f"camera_names {groups}: robosuite's 'all-<name>' camera groups are not supported by "
                          f"PegInHole (one robot); name the cameras, e.g. {WRIST_CAMERA!r} or 'robot0_robotview'")
    if len(set(names)) != len(names):
        raise ConfigError(f"camera_names must not repeat a camera, got {raw!r}")
    segmentations = kwargs.pop("camera_segmentations", None)
    seg_list = list(segmentations) if isinstance(segmentations, (list, tuple)) else [segmentations]
    if any(s is not None for s in seg_list):
        raise ConfigError(f"camera_segmentations must be None: PegInHole's cameras give RGB and depth only, got "
                          f"{segmentations!r}")

    if use_camera_obs is not None:
        on = bool(use_camera_obs)
    elif names_given:
        on = bool(names)
        if WRIST_CAMERA in names and not config.use_wrist_camera:
            raise ConfigError(f"use_wrist_camera=False contradicts camera_names {names!r}, which observes the wrist "
                              f"camera {WRIST_CAMERA!r}: drop one of the two (or pass use_camera_obs)")
    else:
        on = config.use_wrist_camera
    if on and not names:
        raise ConfigError("camera_names is empty but camera observations are on: name a camera, or pass "
                          "use_camera_obs=False for none")

    def default_size(name: str) -> int:
        return config.wrist_camera_size_px if name == WRIST_CAMERA else ROBOSUITE_CAMERA_SIZE_PX

    sizes: dict[str, list[int]] = {}
    for arg in ("camera_heights", "camera_widths"):
        if arg in kwargs:
            sizes[arg] = [int(v) for v in _per_camera(arg, kwargs.pop(arg), names, _is_pos_int, "a positive integer")]
        else:
            sizes[arg] = [default_size(n) for n in names]
    depth_arg = kwargs.pop("camera_depths", False)
    depths = [bool(v) for v in _per_camera("camera_depths", depth_arg, names,
                                           lambda v: v is None or isinstance(v, (bool, np.bool_)), "a bool")]
    heights, widths = sizes["camera_heights"], sizes["camera_widths"]
    wrist_on = on and WRIST_CAMERA in names
    changes: dict[str, Any] = {"use_wrist_camera": wrist_on}
    if wrist_on:
        i = names.index(WRIST_CAMERA)
        if heights[i] != widths[i]:
            raise ConfigError(f"the wrist camera {WRIST_CAMERA!r} is square (wrist_camera_size_px): give it equal "
                              f"camera_heights and camera_widths, got {heights[i]} x {widths[i]}")
        changes["wrist_camera_size_px"] = heights[i]
    return CameraSetup(config.replace(**changes), on, tuple(names), tuple(heights), tuple(widths), tuple(depths))


def has_display() -> bool:
    """Whether an on-screen window can open: always on macOS and Windows, on Linux where DISPLAY or WAYLAND_DISPLAY is
    set."""
    if not sys.platform.startswith("linux"):
        return True
    return bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))


def check_renderer_flags(kwargs: Mapping[str, Any], camera_obs: bool) -> bool:
    """Validate robosuite's ``has_renderer`` / ``has_offscreen_renderer`` in ``kwargs``; return whether the env has an
    off-screen renderer (robosuite's rule: asked for, or implied by an on-screen ``renderer="mujoco"`` viewer)."""
    has_renderer = kwargs.get("has_renderer", False)
    offscreen = kwargs.get("has_offscreen_renderer", True)
    for name, flag in (("has_renderer", has_renderer), ("has_offscreen_renderer", offscreen)):
        if not isinstance(flag, (bool, np.bool_)):
            raise ConfigError(f"{name} must be a bool, got {flag!r}")
    if has_renderer and not has_display():
        raise ConfigError("has_renderer=True opens robosuite's on-screen viewer window, but this machine has no display "
                          "(DISPLAY and WAYLAND_DISPLAY are unset): pass has_renderer=False and take frames off-screen "
                          "(camera observations, env.render_global(), or the gymnasium env's render_mode='rgb_array')")
    offscreen = bool(offscreen or (has_renderer and kwargs.get("renderer", "mjviewer") != "mjviewer"))
    if camera_obs and not offscreen:
        raise ConfigError("has_offscreen_renderer=False leaves no renderer for the camera observations: pass "
                          "use_camera_obs=False (or use_wrist_camera=False) for none, or has_offscreen_renderer=True")
    return offscreen


def camera_observables(env: PegInHole, cameras: Sequence[CameraObs]) -> OrderedDict[str, Observable]:
    """``<camera>_image`` (and ``<camera>_depth``) observables of ``cameras``, rendered by ``env.render_camera_frame``.

    While ``env.defer_wrist_render`` is set the wrist camera's observations are black (zero) frames, and it is not
    rendered: a caller that needs the frame renders it with ``env.render_wrist()``. While ``env.blank_camera_frames``
    is set every camera's observations are black frames: robosuite calls each sensor once when its observable is
    made, to learn its shape, and that call is made so, so that constructing the env makes no GL context (a process
    that forks workers after making an env, as ``gymnasium.vector.AsyncVectorEnv`` does with its first env, leaves
    them able to render).
    """
    out: OrderedDict[str, Observable] = OrderedDict()
    blank, env.blank_camera_frames = env.blank_camera_frames, True
    try:
        for cam in cameras:
            for name, fn in _camera_sensors(env, cam):
                out[name] = Observable(name=name, sensor=fn, sampling_rate=env.control_freq)
    finally:
        env.blank_camera_frames = blank
    return out


def _camera_sensors(env: PegInHole, cam: CameraObs) -> list[tuple[str, Any]]:
    shape = (cam.height_px, cam.width_px)

    @sensor(modality="image")
    def camera_image(obs_cache: dict[str, Any]) -> Any:
        if env.blank_camera_frames or (cam.name == WRIST_CAMERA and env.defer_wrist_render):
            if cam.depth:
                obs_cache[cam.depth_key] = np.zeros((*shape, 1), dtype=np.float32)
            return np.zeros((*shape, 3), dtype=np.uint8)
        image, depth = env.render_camera_frame(cam.name, cam.width_px, cam.height_px, depth=cam.depth)
        if depth is not None:
            obs_cache[cam.depth_key] = depth  # read by the depth sensor, updated right after this one
        return image

    sensors: list[tuple[str, Any]] = [(cam.image_key, camera_image)]
    if cam.depth:

        @sensor(modality="image")
        def camera_depth(obs_cache: dict[str, Any]) -> Any:
            return obs_cache.get(cam.depth_key, np.zeros((*shape, 1), dtype=np.float32))

        sensors.append((cam.depth_key, camera_depth))
    return sensors


def check_camera_names(names: Sequence[str], model_cameras: Sequence[str]) -> None:
    """Each of ``names`` must be a camera of the model; the ConfigError lists those there are."""
    missing = [n for n in names if n not in model_cameras]
    if missing:
        raise ConfigError(f"camera_names {missing} are not cameras of PegInHole; its cameras are {sorted(model_cameras)}")
