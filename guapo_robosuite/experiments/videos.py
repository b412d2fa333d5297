"""Videos of evaluation episodes: the workspace camera with Ŝ_u drawn, the active controller and the wrist view.

Each frame (uint8 RGB, ``(H, W + PANEL, 3)`` with the workspace camera's H × W, 240 × 320 by default) shows

* left: the workspace camera (``env.render_global()``) with Ŝ_u as a blue wire box and the true S_u in white;
* right, a panel of width :data:`PANEL_PX`: the 64×64 wrist image upscaled ×2 (nearest neighbour), and below
  it the controller that acts from this state, **MB** (π_MB, α = 0) or **RL** (π_RL, α = 1), the switch of
  eq. 2 evaluated on the state shown, then the step number and, on the last frame, the outcome.

An episode of T steps is recorded as the states s_0, s_stride, s_2·stride, … and always the final state s_T,
so it has ``frame_count(T, stride)`` frames. The episode is run exactly as
:func:`guapo_robosuite.experiments.evaluation.run_episode` runs it (same reseed, reset and set-up order), so a
video of trial ``i`` with evaluation seed ``s`` is that evaluation's trial. Videos are written as GIF (Pillow;
MP4 would need ffmpeg, which is not a dependency).
"""

from __future__ import annotations

import os
from collections.abc import Mapping
from typing import Any

import cv2
import numpy as np
from numpy.typing import NDArray

from guapo_robosuite.compat import fresh_observations
from guapo_robosuite.environments.peg_in_hole import PegInHole
from guapo_robosuite.errors import ConfigError
from guapo_robosuite.experiments.evaluation import make_method
from guapo_robosuite.experiments.method import Method
from guapo_robosuite.keys import PEG_TIP_KEY, WRIST_IMAGE_KEY
from guapo_robosuite.perception.camera import GlobalCameraView
from guapo_robosuite.perception.drawing import BLUE, WHITE, draw_box, project_world
from guapo_robosuite.seeding import episode_seed

#: Width of the side panel holding the wrist inset and the labels, pixels.
PANEL_PX = 144
#: Upscaling of the 64×64 wrist image in the panel.
WRIST_SCALE = 2
MB_COLOR, RL_COLOR = (40, 200, 40), (230, 60, 30)
CONTROL_HZ = 20.0


def frame_count(steps: int, stride: int) -> int:
    """Frames of a ``steps``-step episode recorded every ``stride`` steps (the final state always included)."""
    return len(range(0, steps + 1, stride)) + (1 if steps % stride else 0)


def active_controller(method: Method, obs: Mapping[str, Any]) -> str:
    """``"RL"`` if the method's switch hands the state ``obs`` to π_RL (α = 1), else ``"MB"``.

    Learned methods (:class:`~guapo_robosuite.experiments.learned_methods.HybridPolicy`) expose their
    ``controller``; SAC and Residual are always "RL", the scripted methods always "MB".
    """
    controller = getattr(method.policy, "controller", None)
    if controller is None:
        return "MB"
    tip = np.asarray(obs[PEG_TIP_KEY], dtype=np.float64)
    return "RL" if controller.rl_active(tip) else "MB"


def annotate(
    env: PegInHole,
    view: GlobalCameraView,
    image: NDArray[np.uint8],
    wrist: NDArray[np.uint8] | None,
    controller: str,
    step: int,
    outcome: str | None = None,
) -> NDArray[np.uint8]:
    """One video frame (see the module docstring) from the workspace image and the wrist image."""
    img = np.ascontiguousarray(image, dtype=np.uint8).copy()
    draw_box(img, project_world(view, env.S_u.corners_world(), 1.0), WHITE, 1)
    if env.S_u_hat is not None:
        draw_box(img, project_world(view, env.S_u_hat.corners_world(), 1.0), BLUE, 2)
    h = img.shape[0]
    panel = np.full((h, PANEL_PX, 3), 32, dtype=np.uint8)
    side = 64 * WRIST_SCALE
    x0 = (PANEL_PX - side) // 2
    if wrist is not None:
        up = cv2.resize(np.asarray(wrist, dtype=np.uint8), (side, side), interpolation=cv2.INTER_NEAREST)
        panel[8 : 8 + side, x0 : x0 + side] = up[..., :3]
    cv2.putText(panel, "wrist", (x0, 8 + side + 14), cv2.FONT_HERSHEY_SIMPLEX, 0.4, WHITE, 1, cv2.LINE_AA)
    color = RL_COLOR if controller == "RL" else MB_COLOR
    y = 8 + side + 24
    cv2.rectangle(panel, (x0, y), (x0 + side, y + 30), color, -1)
    cv2.putText(panel, controller, (x0 + side // 2 - 18, y + 23), cv2.FONT_HERSHEY_SIMPLEX, 0.8, WHITE, 2, cv2.LINE_AA)
    cv2.putText(panel, f"step {step}", (x0, y + 48), cv2.FONT_HERSHEY_SIMPLEX, 0.45, WHITE, 1, cv2.LINE_AA)
    if outcome is not None:
        cv2.putText(panel, outcome, (x0, y + 66), cv2.FONT_HERSHEY_SIMPLEX, 0.45, color, 1, cv2.LINE_AA)
    cv2.putText(img, "blue: S_u_hat  white: S_u", (6, h - 8), cv2.FONT_HERSHEY_SIMPLEX, 0.4, WHITE, 1, cv2.LINE_AA)
    return np.concatenate([img, panel], axis=1)


def record_episode(env: PegInHole, method: Method, seed: int, stride: int = 1) -> tuple[list[NDArray[np.uint8]], dict[str, Any]]:
    """Run one episode as ``run_episode`` does, keeping annotated frames; returns (frames, summary)."""
    if isinstance(stride, bool) or not isinstance(stride, int) or stride < 1:
        raise ConfigError(f"stride must be a positive integer, got {stride!r}")
    env.reseed(seed)
    env.reset()
    method.policy.reset()
    method.last_estimate = None
    method.setup(env, seed)
    obs = fresh_observations(env)  # setup may have moved the box
    view = env.global_view()  # fixed camera: its pose and intrinsics serve the whole episode

    def wrist_of(o: Mapping[str, Any]) -> NDArray[np.uint8]:
        return np.asarray(o[WRIST_IMAGE_KEY] if WRIST_IMAGE_KEY in o else env.render_wrist(), dtype=np.uint8)

    frames = [annotate(env, view, view.image, wrist_of(obs), active_controller(method, obs), 0)]
    rl_steps = steps = 0
    done = False
    info: dict[str, Any] = env.task_info()
    while not done:
        label = active_controller(method, obs)
        rl_steps += label == "RL"
        obs, _, done, info = env.step(method.policy.predict(obs))
        steps += 1
        if steps % stride == 0 or done:
            outcome = None
            if done:
                outcome = "success" if info["is_success"] else "time out"
            frames.append(annotate(env, view, env.render_global(), wrist_of(obs), active_controller(method, obs),
                                   steps, outcome))
    summary = {
        "episode_seed": seed,
        "steps": steps,
        "success": bool(info["is_success"]),
        "rl_steps": rl_steps,
        "frames": len(frames),
        "frame_shape": list(frames[0].shape),
        "stride": stride,
    }
    return frames, summary


def encode_gif(frames: list[NDArray[np.uint8]], fps: float) -> bytes:
    """GIF bytes of ``frames`` (RGB uint8, all the same shape), looping, ``fps`` frames per second."""
    if not frames:
        raise ConfigError("a video needs at least one frame")
    import imageio.v3 as iio

    data = iio.imwrite("<bytes>", np.stack(frames), extension=".gif", duration=1000.0 / fps, loop=0)
    return bytes(data)


def record_videos(
    method_name: str,
    checkpoint: str | None,
    eval_seed: int,
    episodes: int,
    horizon: int,
    stride: int = 1,
    detector: str | None = None,
    setting: str = "fixed",
    env_kwargs: Mapping[str, Any] | None = None,
) -> list[dict[str, Any]]:
    """GIFs of evaluation trials 0..episodes-1 of ``method_name`` (seed ``eval_seed``): list of dicts with the
    summary of :func:`record_episode` plus ``"gif"`` (bytes) and ``"trial"``.

    ``detector`` None: a learned method's own (the one its checkpoint was trained with), the simulated one for a
    scripted method (as :func:`~guapo_robosuite.experiments.evaluation.make_method`)."""

    from guapo_robosuite.environments.make import make_peg_in_hole

    if isinstance(episodes, bool) or not isinstance(episodes, int) or episodes < 1:
        raise ConfigError(f"episodes must be a positive integer, got {episodes!r}")
    env = make_peg_in_hole(**{"use_wrist_camera": True, "horizon": horizon, **(env_kwargs or {})})
    out = []
    try:
        method = make_method(method_name, env, detector, checkpoint, setting)
        for trial in range(episodes):
            frames, summary = record_episode(env, method, episode_seed(eval_seed, trial), stride)
            out.append({**summary, "trial": trial, "gif": encode_gif(frames, CONTROL_HZ / stride)})
    finally:
        env.close_renderers()
        env.close()
    return out


def write_video(
    out: str | os.PathLike[str],
    method_name: str | None = None,
    checkpoint: str | None = None,
    trials: int = 1,
    eval_seed: int = 0,
    stride: int = 1,
    detector: str | None = None,
    setting: str = "fixed",
    env_kwargs: Mapping[str, Any] | None = None,
    force: bool = False,
) -> dict[str, Any]:
    """One GIF at ``out`` of evaluation trials 0..trials-1 of a method (seed ``eval_seed``), one after the other,
    every frame annotated as :func:`annotate` draws it; returns ``{"out", "method", "trials": [summaries]}``.

    ``method_name`` None: the method a ``checkpoint`` trained. A learned method's env is the one its run records
    (its arm and task) unless ``env_kwargs`` names another, which loading then refuses. ``out`` must end in ``.gif``
    (MP4 would need ffmpeg, which is not a dependency); an existing ``out`` needs ``force``."""
    from guapo_robosuite.environments.make import make_peg_in_hole
    from guapo_robosuite.experiments.learned_methods import run_env_kwargs
    from guapo_robosuite.io.atomic import atomic_write_bytes, check_output_path
    from guapo_robosuite.sac.checkpoint import read_meta, resolve_checkpoint

    if not str(out).lower().endswith(".gif"):
        raise ConfigError(f"out {str(out)!r} must be a .gif file (MP4 would need ffmpeg, which is not a dependency)")
    if isinstance(trials, bool) or not isinstance(trials, int) or trials < 1:
        raise ConfigError(f"trials must be a positive integer, got {trials!r}")
    check_output_path(out, force)
    kwargs: dict[str, Any] = {"use_wrist_camera": True, **(env_kwargs or {})}
    if checkpoint is not None:
        meta = read_meta(resolve_checkpoint(checkpoint))
        method_name = method_name or str(meta["method"])
        kwargs = run_env_kwargs(meta, kwargs)  # the run's arm and task
    if method_name is None:
        raise ConfigError("name a method, or a checkpoint whose method is recorded")
    env = make_peg_in_hole(**kwargs)
    frames: list[NDArray[np.uint8]] = []
    summaries = []
    try:
        method = make_method(method_name, env, detector, checkpoint, setting)
        for trial in range(trials):
            episode, summary = record_episode(env, method, episode_seed(eval_seed, trial), stride)
            frames += episode
            summaries.append({**summary, "trial": trial})
    finally:
        env.close_renderers()
        env.close()
    atomic_write_bytes(out, encode_gif(frames, CONTROL_HZ / stride))
    return {"out": str(out), "method": method_name, "trials": summaries}
