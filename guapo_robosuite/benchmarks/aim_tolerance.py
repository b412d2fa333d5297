"""How far from the hole may π_MB aim and still insert? (``guapo dev aim``)

MB-Perfect (§V-A) aims the attractor at the true opening o; MB-DOPE at perception's μ̂_hole, centimetres off. This
diagnostic measures what lies between, on a task tier's real contact and torque law: the scripted π_MB (the
task's alignment tolerance, no random actions) aims at

    o + e · R_world_box · [cos θ_k, sin θ_k, 0],   θ_k = 2πk / directions + θ_0,

a horizontal error of e metres in direction θ_k of the box frame, and each trial counts as an insertion if the
env reports success within the horizon. The share of insertions against e is the tier's *aim tolerance*: how close
to the hole's axis anything that steers the peg (π_MB on an estimate, or π_RL on the β-VAE latent, whose lateral
resolution ``guapo probe-latent`` measures) must bring the tip before compliance and contact finish the insertion.
Each trial starts from the tier's start pose with the box at a new pose (the seed's), and records where it ended:
inserted, *wedged* (the tip below the opening, not at the goal) or *on top* (the tip at or above the opening), and
how far a missed trial's tip ended, horizontally, from the aim point (how closely the arm tracked its target under
contact) and from the hole's axis (where the peg stood against the play). ``env_changes`` measures the same on a
changed tier (for example a stiffer lateral impedance, ``{"impedance": {"stiffness_n_per_m": (6000, 6000, 3000)}}``:
is compliance what limits the insertion?).

No camera is rendered. Use training-side seeds (the default is not one that ``guapo evaluate`` uses).
"""

from __future__ import annotations

import math
import time
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from guapo_robosuite.config import MAX_SEED, Config, setting
from guapo_robosuite.environments.config import PegInHoleConfig
from guapo_robosuite.environments.tasks import DEFAULT_TASK, TASK_NAMES, task_config, task_name_of
from guapo_robosuite.errors import ConfigError
from guapo_robosuite.geometry.frames import yaw_matrix

#: The tip counts as below the opening (wedged, if not inserted) this far under it, metres.
BELOW_OPENING_M = 0.002

#: The PegInHoleConfig fields the diagnostic sets itself, which ``AimConfig.env_changes`` may not name.
AIM_ENV_FIELDS: tuple[str, ...] = ("horizon", "box_placement", "use_wrist_camera")


@dataclass(frozen=True)
class AimConfig(Config):
    """Settings of :func:`aim_tolerance`."""

    errors_mm: tuple[float, ...] = setting((0.0, 0.25, 0.5, 1.0, 1.5, 2.0, 3.0, 5.0), low=0.0)
    """Horizontal aim errors e to measure, millimetres, each ≥ 0."""
    directions: int = setting(8, low=1, high=360)
    """Directions θ_k per error, evenly spaced around the hole's axis (one trial each)."""
    horizon: int = setting(400, low=1, high=1_000_000)
    """Steps per trial (20 Hz); a trial ends at success."""
    seed: int = setting(100, low=0, high=MAX_SEED)
    """Seed of the box poses and of θ_0 (a training-side seed)."""
    task: str = setting(DEFAULT_TASK, choices=TASK_NAMES)
    """The task tier (:mod:`guapo_robosuite.environments.tasks`)."""
    env_changes: Mapping[str, Any] = field(default_factory=dict)
    """:class:`PegInHoleConfig` fields changed on top of the tier, field name → value (a nested config as a mapping
    of its own fields, applied to the tier's); empty: the tier as it is. Unlike a training run's, these may be the
    tier's own task fields (the point of the diagnostic); the fields it sets itself (:data:`AIM_ENV_FIELDS`) are
    refused."""

    def __post_init__(self) -> None:
        super().__post_init__()
        if not isinstance(self.env_changes, Mapping):
            raise ConfigError(f"AimConfig.env_changes must be a mapping of PegInHoleConfig fields, got "
                              f"{self.env_changes!r}")
        for name in self.env_changes:
            if name in AIM_ENV_FIELDS:
                raise ConfigError(f"AimConfig.env_changes may not set {name!r}: the diagnostic sets it itself")
        self.env_config()  # every name and value checked by PegInHoleConfig, named in its error

    def env_config(self) -> PegInHoleConfig:
        """The tier ``task`` with ``env_changes`` on top."""
        return task_config(self.task, **self.env_changes)


def aim_tolerance(config: AimConfig | None = None) -> dict[str, Any]:
    """Run the trials of the module docstring; returns a JSON-ready summary.

    Keys: ``settings``, ``task_name`` (the tier, or ``"custom"`` where ``env_changes`` changed a task field),
    ``play_per_side_mm`` (the env's (hole width − peg diameter) / 2), ``chamfer_mm``, ``rows`` (one per error:
    ``error_mm``, ``trials``, ``successes``, ``success_rate``, ``steps_to_success`` (mean over the successes, or
    None), ``ends`` (``inserted``, ``wedged``, ``on_top``), and over the trials that did not insert (None if all
    did) the median horizontal distance of the tip's end from the aim point, ``miss_tip_to_aim_mm``, and from the
    hole's axis, ``miss_tip_to_axis_mm``), ``wall_time_s``.
    """
    from guapo_robosuite.controllers.attractor import Attractor
    from guapo_robosuite.controllers.scripted import MBPolicy
    from guapo_robosuite.environments.make import make_peg_in_hole
    from guapo_robosuite.environments.tasks import task_attractor_config

    cfg = config if config is not None else AimConfig()
    env = make_peg_in_hole(cfg.env_config(), seed=cfg.seed, horizon=cfg.horizon, use_wrist_camera=False,
                           box_placement="random")
    econf: PegInHoleConfig = env.config
    policy = MBPolicy(np.zeros(3), attractor=Attractor(task_attractor_config(econf)))
    theta0 = float(np.random.default_rng(cfg.seed).uniform(0.0, 2.0 * math.pi / cfg.directions))
    rows = []
    start = time.perf_counter()
    try:
        for error_mm in cfg.errors_mm:
            ends = {"inserted": 0, "wedged": 0, "on_top": 0}
            steps: list[int] = []
            to_aim_mm: list[float] = []
            to_axis_mm: list[float] = []
            for k in range(cfg.directions):
                obs = env.reset()
                hole = env.hole_pos_world  # (3,) world metres
                theta = theta0 + 2.0 * math.pi * k / cfg.directions
                offset_box = 1e-3 * error_mm * np.array([math.cos(theta), math.sin(theta), 0.0])
                aim = hole + yaw_matrix(env.box_yaw_rad) @ offset_box  # (3,) world metres
                policy.set_target(aim)
                for t in range(cfg.horizon):
                    obs, _, done, info = env.step(policy.predict(obs))
                    if info["is_success"]:
                        steps.append(t + 1)
                        break
                    if done:
                        break
                depth = float(hole[2] - env.peg_tip_pos_world[2])  # > 0: below the opening
                end = "inserted" if info["is_success"] else "wedged" if depth > BELOW_OPENING_M else "on_top"
                ends[end] += 1
                if end != "inserted":
                    tip = env.peg_tip_pos_world
                    to_aim_mm.append(1e3 * float(np.linalg.norm(tip[:2] - aim[:2])))
                    to_axis_mm.append(1e3 * float(np.linalg.norm(tip[:2] - hole[:2])))
            rows.append({"error_mm": float(error_mm), "trials": cfg.directions, "successes": ends["inserted"],
                         "success_rate": ends["inserted"] / cfg.directions,
                         "steps_to_success": float(np.mean(steps)) if steps else None, "ends": ends,
                         "miss_tip_to_aim_mm": float(np.median(to_aim_mm)) if to_aim_mm else None,
                         "miss_tip_to_axis_mm": float(np.median(to_axis_mm)) if to_axis_mm else None})
    finally:
        env.close()
    return {
        "settings": cfg.to_dict(),
        "task_name": task_name_of(econf),
        "play_per_side_mm": 1e3 * econf.clearance_m / 2,
        "chamfer_mm": 1e3 * econf.chamfer_m,
        "rows": rows,
        "wall_time_s": time.perf_counter() - start,
    }


def format_aim_tolerance(result: dict[str, Any]) -> str:
    """A table, one row per aim error, for the terminal."""
    s = result["settings"]
    changed = f" with {s['env_changes']}" if s.get("env_changes") else ""
    lines = [f"task {s['task']}{changed}: {result['play_per_side_mm']:.2f} mm of play per side, chamfer "
             f"{result['chamfer_mm']:.1f} mm; {s['directions']} directions x {s['horizon']} steps, seed {s['seed']}",
             "aim error (mm)  inserted  steps  wedged  on top  misses: tip to aim, to axis (mm, median)"]

    def mm(value: float | None) -> str:
        return "-" if value is None else f"{value:.2f}"

    for r in result["rows"]:
        steps = "-" if r["steps_to_success"] is None else f"{r['steps_to_success']:.0f}"
        lines.append(f"{r['error_mm']:>14.2f}  {r['successes']:>3}/{r['trials']:<4}  {steps:>5}  "
                     f"{r['ends']['wedged']:>6}  {r['ends']['on_top']:>6}  "
                     f"{mm(r.get('miss_tip_to_aim_mm')):>5}, {mm(r.get('miss_tip_to_axis_mm'))}")
    lines.append(f"{result['wall_time_s']:.0f} s")
    return "\n".join(lines)


__all__ = ["BELOW_OPENING_M", "AimConfig", "aim_tolerance", "format_aim_tolerance"]
