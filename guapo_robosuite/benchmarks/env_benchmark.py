"""Speed benchmarks. Each reports ratios against a baseline measured in the same run (the machine is shared).

``bench_env``: PegInHole steps/s with the 64×64 wrist camera on, against stock robosuite ``Lift``
with a 64×64 ``robot0_eye_in_hand`` camera (robosuite's default controller path and renderer). PegInHole is
measured as configured by default and with the named speed options of :data:`FAST_OPTIONS` (the wrist camera's task
view and the controller's dynamics once per policy step), each against the same stock Lift run, with the ms per step
of the parts its clock times (:data:`CLOCKED_PARTS`; the rest is robosuite's observables, the reward and the checks).
"""

from __future__ import annotations

import platform
import time
from collections.abc import Callable
from typing import Any

import numpy as np

from guapo_robosuite.controllers.step_clock import StepClock
from guapo_robosuite.errors import ConfigError

#: The PegInHoleConfig options that trade exactness for speed (each documented on its field), as the benchmark's
#: second PegInHole row sets them.
FAST_OPTIONS: dict[str, Any] = {"wrist_view_geoms": "task", "controller_dynamics": "control_step"}
#: The parts of PegInHole's step that its own clock (``env.step_clock``) times, reported in ms per step.
CLOCKED_PARTS: tuple[str, ...] = ("render", "control", "physics")


def cpu_model() -> str:
    """The CPU's model name (``/proc/cpuinfo``, as ``lscpu`` shows it), else the platform's processor or machine."""
    try:
        with open("/proc/cpuinfo") as f:
            for line in f:
                if line.lower().startswith("model name"):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def _steps_per_second(step: Callable[[np.ndarray], bool], reset: Callable[[], None], steps: int, seed: int,
                      clock: StepClock | None = None) -> tuple[float, dict[str, float]]:
    """Time ``steps`` env steps with uniform random actions (resets excluded): (steps/s, ms per step of each part the
    env's ``clock`` times over those steps: render, control, physics; empty without a clock)."""
    rng = np.random.default_rng(seed)
    actions = rng.uniform(-1.0, 1.0, size=(steps, 3))
    reset()
    before = {p: getattr(clock, p) for p in CLOCKED_PARTS} if clock is not None else {}
    elapsed = 0.0
    for i in range(steps):
        start = time.perf_counter()
        done = step(actions[i])
        elapsed += time.perf_counter() - start
        if done:
            reset()
    parts = {p: 1e3 * (getattr(clock, p) - t0) / steps for p, t0 in before.items()}
    return steps / elapsed, parts


def _stepper(env: Any) -> Callable[[np.ndarray], bool]:
    """One step of ``env`` with an action; whether the episode ended."""
    return lambda a: bool(env.step(a)[2])


def bench_env(steps: int = 300, seed: int = 0, include_stock_path: bool = True) -> dict[str, Any]:
    """Steps/s of PegInHole (wrist camera on) and of stock Lift with a 64×64 wrist camera, and their ratio."""
    if not isinstance(steps, int) or isinstance(steps, bool) or steps < 1:
        raise ConfigError(f"steps must be a positive integer, got {steps!r}")
    import robosuite

    from guapo_robosuite.environments.make import make_peg_in_hole

    results: dict[str, Any] = {"steps": steps, "seed": seed, "machine": cpu_model(), "fast_options": FAST_OPTIONS}

    for key, options in (("peg_in_hole_steps_per_s", {}), ("peg_in_hole_fast_options_steps_per_s", FAST_OPTIONS)):
        env = make_peg_in_hole(seed=seed, **options)
        results[key], parts = _steps_per_second(_stepper(env), env.reset, steps, seed, env.step_clock)
        results[key.replace("steps_per_s", "part_ms_per_step")] = parts
        env.close_renderers()
        env.close()

    if include_stock_path:
        slow = make_peg_in_hole(seed=seed, lean_control=False, lean_wrist_render=False)
        results["peg_in_hole_stock_paths_steps_per_s"], _ = _steps_per_second(
            lambda a: bool(slow.step(a)[2]), slow.reset, steps, seed
        )
        slow.close_renderers()
        slow.close()

    from robosuite.controllers import load_composite_controller_config, load_part_controller_config

    cfg = load_composite_controller_config(controller="BASIC", robot="Panda")
    cfg["body_parts"]["right"] = {**load_part_controller_config(default_controller="OSC_POSITION"), "gripper": {"type": "GRIP"}}
    lift = robosuite.make(
        "Lift",
        robots="Panda",
        controller_configs=cfg,
        has_renderer=False,
        has_offscreen_renderer=True,
        use_camera_obs=True,
        camera_names="robot0_eye_in_hand",
        camera_heights=64,
        camera_widths=64,
        hard_reset=False,
        ignore_done=True,
        seed=seed,
    )
    low, high = lift.action_spec

    def lift_step(a: np.ndarray) -> bool:
        full = np.zeros_like(low)
        full[:3] = a
        lift.step(full)
        return False

    results["stock_lift_wrist_camera_steps_per_s"], _ = _steps_per_second(lift_step, lift.reset, steps, seed)
    lift.close()
    lift_rate = results["stock_lift_wrist_camera_steps_per_s"]
    results["ratio_vs_stock_lift"] = results["peg_in_hole_steps_per_s"] / lift_rate
    results["fast_options_ratio_vs_stock_lift"] = results["peg_in_hole_fast_options_steps_per_s"] / lift_rate
    return results


def _parts(ms: dict[str, float]) -> str:
    """``render 3.10, control 1.20, physics 0.80 ms/step``."""
    return ", ".join(f"{p} {v:.2f}" for p, v in ms.items()) + " ms/step"


def format_env_bench(results: dict[str, Any]) -> str:
    """Human-readable lines of :func:`bench_env` results."""
    lines = [f"CPU: {results['machine']}",
             f"PegInHole, 64x64 wrist camera       : {results['peg_in_hole_steps_per_s']:8.1f} steps/s  "
             f"({_parts(results['peg_in_hole_part_ms_per_step'])})",
             f"PegInHole, with {', '.join(f'{k}={v}' for k, v in results['fast_options'].items())}",
             f"                                      {results['peg_in_hole_fast_options_steps_per_s']:8.1f} steps/s  "
             f"({_parts(results['peg_in_hole_fast_options_part_ms_per_step'])})"]
    if "peg_in_hole_stock_paths_steps_per_s" in results:
        lines.append(f"PegInHole, robosuite control/render : {results['peg_in_hole_stock_paths_steps_per_s']:8.1f} steps/s")
    lines.append(f"stock Lift, 64x64 eye-in-hand camera: {results['stock_lift_wrist_camera_steps_per_s']:8.1f} steps/s")
    lines.append(f"ratio PegInHole / stock Lift        : {results['ratio_vs_stock_lift']:8.2f}x")
    lines.append(f"ratio, with the options / stock Lift: {results['fast_options_ratio_vs_stock_lift']:8.2f}x")
    return "\n".join(lines)
