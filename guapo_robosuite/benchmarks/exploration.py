"""How often does π_RL's random exploration inside S_u insert the peg? (``guapo dev explore``)

GUAPO's sparse reward (−1 per step, 0 on success, §IV-E) gives SAC no signal before the first insertion, so that
first insertion has to come from exploration: SAC's warm-up actions (uniform in [−1, 1]³) and its initial
near-uniform policy, switched with π_MB by eq. 2 whenever a step leaves Ŝ_u. This diagnostic measures exactly
that phase, with the best Ŝ_u GUAPO can have, the one loop closure reaches (Ŝ_u = S_u at the true hole, §III-D):

    for each episode: reset (the box at a new pose), Ŝ_u ← S_u(hole), then for t < horizon:
        a_RL ~ U([−1, 1]³);  a = rl_action_scale · a_RL if p_tip ∈ Ŝ_u else π_MB(p_tip → centre of Ŝ_u)

π_MB is GUAPO's training one on the task (:func:`~guapo_robosuite.training.build.attractor_for`: the switch's gains
with the task's alignment tolerances). ``S_u_hat`` picks the region: ``"found"``, the one above; ``"perceived"``,
the one GUAPO starts from before its first insertion, Algorithm 1's "run perception" at each reset
(:func:`~guapo_robosuite.guapo.switch.start_episode`, the simulated detector with the paper's error, training's
estimator settings), with π_MB aiming at μ̂_hole, centimetres from the hole.

``noise`` picks how a_RL is drawn: ``"uniform"`` as above (SAC's warm-up actions); ``"white"``, tanh(ε_t) with
ε_t ~ N(0, I) i.i.d. (an untrained SAC actor, μ ≈ 0 and σ ≈ 1, sampling as the paper's SAC); ``"pink"``,
tanh(ε_t) with ε a unit-variance 1/f sequence per episode and axis (the same actor exploring as GUAPO's default,
``SACConfig.exploration_noise``). Training moves μ and σ from there; this measures where SAC starts.

and it counts insertions and the steps the tip spent *over the opening*: less than ``OVER_OPENING_HEIGHT_M``
above it and within the peg's lateral play of the hole axis (|x|, |y| ≤ (hole_width − 2 r_peg) / 2 in the box
frame), the only states from which a downward step enters the hole.

No wrist camera is rendered (π_RL's actions here do not depend on observations), so it runs at ~700 steps/s.
The settings it compares (S_u's size, π_RL's action range, the slope of π_MB's approach cone) are the ones the
paper leaves open; use training seeds only (the default seed is not one that ``guapo evaluate`` uses).
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any, Literal

import numpy as np

from guapo_robosuite.config import MAX_SEED, Config, setting, setting_like
from guapo_robosuite.controllers.attractor import Attractor, AttractorConfig
from guapo_robosuite.environments.config import PegInHoleConfig
from guapo_robosuite.environments.tasks import DEFAULT_TASK, TASK_NAMES
from guapo_robosuite.geometry.frames import yaw_matrix
from guapo_robosuite.geometry.regions import BoxRegion
from guapo_robosuite.guapo.switch import HybridEnvConfig

#: The tip counts as over the opening below this height above it, metres (one 20 Hz step of a 0.1 action).
OVER_OPENING_HEIGHT_M = 0.005


def _defaults(task: str) -> tuple[float, float]:
    """GUAPO's training defaults on ``task``: π_RL's action range (the task's where ``TrainConfig`` names none) and
    π_MB's cone slope."""
    from guapo_robosuite.training import TrainConfig

    train = TrainConfig(vae_path="", task=task).with_task_defaults()
    assert train.switch.rl_action_scale is not None
    return train.switch.rl_action_scale, train.attractor.funnel_slope


@dataclass(frozen=True)
class ExplorationConfig(Config):
    """Settings of :func:`explore`; ``None`` fields take GUAPO's training defaults (``TrainConfig``, ``PegInHoleConfig``)."""

    episodes: int = setting(24, low=1, high=1_000_000)
    """Episodes, each with a new box pose."""
    horizon: int = setting(PegInHoleConfig.horizon, low=1, high=1_000_000)
    """Steps per episode (20 Hz); an episode ends at success."""
    seed: int = setting(100, low=0, high=MAX_SEED)
    """Seed of the box poses and the random actions (a training-side seed)."""
    task: str = setting(DEFAULT_TASK, choices=TASK_NAMES)
    """The task tier the episodes run on (:mod:`guapo_robosuite.environments.tasks`)."""
    rl_action_scale: float | None = setting_like(None, HybridEnvConfig, "rl_action_scale")
    """π_RL's action range (``TrainConfig.switch.rl_action_scale``; None: the task's), dimensionless, in (0, 1]."""
    funnel_slope: float | None = setting_like(None, AttractorConfig, "funnel_slope")
    """Slope of π_MB's approach cone (``TrainConfig.attractor.funnel_slope``), dimensionless, > 0."""
    S_u_half_extents_m: tuple[float, float, float] | None = setting_like(None, PegInHoleConfig, "S_u_half_extents_m")
    """S_u's half-size (``PegInHoleConfig.S_u_half_extents_m``), metres."""
    S_u_hat: Literal["found", "perceived"] = "found"
    """Ŝ_u of every episode (module docstring): S_u at the true hole (after loop closure), or perception's."""
    noise: Literal["uniform", "white", "pink"] = "uniform"
    """How π_RL's random actions are drawn (module docstring): uniform in [−1, 1]³, or tanh of white or pink unit
    Gaussian noise."""
    resolved: dict[str, Any] = field(init=False, repr=False, compare=False)
    """The settings with GUAPO's training defaults in place of the ``None`` fields (JSON-ready)."""

    def check(self) -> None:
        scale, slope = _defaults(self.task)
        scale = scale if self.rl_action_scale is None else self.rl_action_scale
        slope = slope if self.funnel_slope is None else self.funnel_slope
        half = PegInHoleConfig().S_u_half_extents_m if self.S_u_half_extents_m is None else self.S_u_half_extents_m
        object.__setattr__(
            self,
            "resolved",
            {"rl_action_scale": float(scale), "funnel_slope": float(slope), "S_u_half_extents_m": [float(v) for v in half]},
        )


def _random_actions(noise: str, rng: np.random.Generator, horizon: int) -> Callable[[int], np.ndarray]:
    """An episode's a_RL: t ↦ the (3,) action in [−1, 1] of step t under ``noise``
    (:attr:`ExplorationConfig.noise`); the i.i.d. kinds draw from ``rng`` step by step, as the steps come."""
    if noise == "uniform":
        return lambda t: rng.uniform(-1.0, 1.0, 3)
    if noise == "white":
        return lambda t: np.tanh(rng.standard_normal(3))
    from guapo_robosuite.training.episode import pink_noise

    actions = np.tanh(pink_noise(int(rng.integers(2**31)), horizon))  # (horizon, 3)
    return lambda t: actions[t]


def exploration_attractor(config: ExplorationConfig, env_config: PegInHoleConfig) -> AttractorConfig:
    """π_MB's gains in :func:`explore`: GUAPO's training ones on the task (``TrainConfig.attractor`` with the task's
    alignment tolerances, as :func:`~guapo_robosuite.training.build.attractor_for`), with ``config``'s cone slope."""
    from guapo_robosuite.environments.tasks import task_attractor_config
    from guapo_robosuite.training import TrainConfig

    train = TrainConfig(vae_path="", task=config.task).attractor
    return task_attractor_config(env_config, train.replace(funnel_slope=config.resolved["funnel_slope"]))


def explore(config: ExplorationConfig | None = None) -> dict[str, Any]:
    """Run the random-exploration episodes of the module docstring; returns a JSON-ready summary.

    Keys: ``settings`` (the resolved settings), ``successes``, ``episodes``, ``success_rate``, ``steps_to_success``
    (one entry per success), ``over_opening_steps`` (summed over episodes), ``rl_fraction`` (mean fraction of
    steps with p_tip ∈ Ŝ_u), ``S_u_hat_offset_m`` (mean horizontal distance of Ŝ_u's centre from the hole: 0 for
    ``"found"``), ``min_depth_below_opening_m`` (deepest tip position reached, > 0 means inside the
    hole), ``wall_time_s``.
    """

    from guapo_robosuite.environments.make import make_peg_in_hole
    from guapo_robosuite.environments.perception import EnvPerception
    from guapo_robosuite.guapo.switch import HybridController, HybridEnvConfig, Localization, start_episode
    from guapo_robosuite.training import TrainConfig

    cfg = config if config is not None else ExplorationConfig()
    s = cfg.resolved
    half = np.array(s["S_u_half_extents_m"])  # (3,)
    env = make_peg_in_hole(
        task=cfg.task, seed=cfg.seed, horizon=cfg.horizon, use_wrist_camera=False,
        box_placement="random", S_u_half_extents_m=tuple(half),
    )
    play_m = env.config.clearance_m / 2  # the peg's lateral play per side, metres
    attractor = exploration_attractor(cfg, env.config)
    perception = None  # "found": Ŝ_u is set from the true hole at each reset
    if cfg.S_u_hat == "perceived":  # the simulated detector with training's estimator settings
        estimator = TrainConfig(vae_path="", task=cfg.task).estimator
        perception = EnvPerception(env, "simulated", seed=cfg.seed, config=estimator)
    rng = np.random.default_rng(cfg.seed)
    successes, steps_to_success, rl_fracs, region_offsets = 0, [], [], []
    over, deepest = 0, math.inf
    start = time.perf_counter()
    try:
        for _ in range(cfg.episodes):
            env.reset()
            hole = env.hole_pos_world  # (3,) world metres
            R_box_world = yaw_matrix(env.box_yaw_rad).T
            controller = HybridController(HybridEnvConfig(mode="guapo", rl_action_scale=s["rl_action_scale"]),
                                          Attractor(attractor))
            if perception is None:
                belief = Localization(BoxRegion(hole, half, 0.0, name="S_u_hat"), hole, np.zeros(3), True, "success",
                                      None)
                env.set_S_u_hat(belief.S_u_hat)
            else:
                belief = start_episode(env, Localization(), perception)[0]  # sets env.S_u_hat
            controller.set_localization(belief)
            assert belief.S_u_hat is not None  # (perception always gives a region, a wide one if it failed)
            region_offsets.append(float(np.linalg.norm(belief.S_u_hat.center_world[:2] - hole[:2])))
            rl_steps = 0
            action = _random_actions(cfg.noise, rng, cfg.horizon)
            for t in range(cfg.horizon):
                executed, _, rl = controller.act(env.peg_tip_pos_world, action(t))
                rl_steps += int(rl)
                _, _, done, info = env.step(executed)
                rel_box = R_box_world @ (env.peg_tip_pos_world - hole)  # (3,) box frame
                deepest = min(deepest, float(rel_box[2]))
                over += int(rel_box[2] < OVER_OPENING_HEIGHT_M and bool(np.all(np.abs(rel_box[:2]) <= play_m)))
                if info["is_success"]:
                    successes += 1
                    steps_to_success.append(t + 1)
                    break
                if done:
                    break
            rl_fracs.append(rl_steps / (t + 1))
    finally:
        env.close()
    return {
        "settings": {"episodes": cfg.episodes, "horizon": cfg.horizon, "seed": cfg.seed, "task": cfg.task,
                     "S_u_hat": cfg.S_u_hat, "noise": cfg.noise, **s},
        "episodes": cfg.episodes,
        "successes": successes,
        "success_rate": successes / cfg.episodes,
        "steps_to_success": steps_to_success,
        "over_opening_steps": over,
        "rl_fraction": float(np.mean(rl_fracs)),
        "S_u_hat_offset_m": float(np.mean(region_offsets)),
        "min_depth_below_opening_m": -deepest,
        "wall_time_s": time.perf_counter() - start,
    }


def format_exploration(result: dict[str, Any]) -> str:
    """One line per figure, for the terminal."""
    s = result["settings"]
    return "\n".join(
        [
            f"settings: {s.get('S_u_hat', 'found')} S_u_hat, {s.get('noise', 'uniform')} actions, "
            f"rl_action_scale {s['rl_action_scale']}, funnel_slope {s['funnel_slope']}, "
            f"S_u half-extents {s['S_u_half_extents_m']} m, {result['episodes']} episodes x {s['horizon']} steps, seed {s['seed']}",
            f"insertions by random exploration: {result['successes']}/{result['episodes']} "
            f"(steps {result['steps_to_success']})",
            f"steps over the opening: {result['over_opening_steps']}; fraction of steps under pi_RL: {result['rl_fraction']:.2f}",
            f"S_u_hat's centre {100 * result['S_u_hat_offset_m']:.2f} cm from the hole (mean, horizontal)",
            f"deepest tip position: {100 * result['min_depth_below_opening_m']:.2f} cm below the opening; "
            f"{result['wall_time_s']:.0f} s",
        ]
    )
