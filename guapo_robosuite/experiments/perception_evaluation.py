"""``guapo evaluate-perception``: calibration of a detector on the real env's renders.

Each trial re-seeds the env (a new random box pose), renders the workspace camera and runs the
pipeline; the metrics are those of :mod:`guapo_robosuite.perception.metrics` (hole error, coverage
of S_u by Ŝ_u, volume ratio, failures).
"""

from __future__ import annotations

from typing import Any

from tqdm import tqdm

from guapo_robosuite.environments.peg_in_hole import PegInHole
from guapo_robosuite.environments.perception import EnvPerception
from guapo_robosuite.errors import ConfigError
from guapo_robosuite.perception.drawing import draw_estimate, write_png
from guapo_robosuite.perception.estimate import EstimatorConfig
from guapo_robosuite.perception.metrics import summarize_trials, trial_record
from guapo_robosuite.seeding import episode_seed


def evaluate_perception(
    detector: str = "simulated",
    trials: int = 200,
    seed: int = 0,
    env: PegInHole | None = None,
    figure: str | None = None,
    progress: bool = True,
    covariance_scale: float = 1.0,
) -> dict[str, Any]:
    """Run ``trials`` estimates on fresh box poses; optionally draw the first as a Fig. 2a-like PNG."""
    if not isinstance(trials, int) or isinstance(trials, bool) or trials < 1:
        raise ConfigError(f"trials must be a positive integer, got {trials!r}")
    own_env = env is None
    if env is None:
        from guapo_robosuite.environments.make import make_peg_in_hole

        env = make_peg_in_hole(use_wrist_camera=False)
    records = []
    try:
        perception = EnvPerception(env, detector, config=EstimatorConfig(covariance_scale=covariance_scale))
        for trial in tqdm(range(trials), desc=f"perception {detector}", unit="trial", disable=not progress):
            s = episode_seed(seed, trial)
            env.reseed(s)
            env.reset()
            perception.reseed(s)
            view = env.global_view()
            estimate = perception.estimate(env, view)
            records.append({"trial": trial, **trial_record(estimate, env.hole_pos_world, env.S_u)})
            if figure is not None and trial == 0:
                write_png(figure, draw_estimate(view, estimate, perception.cuboid, S_u_true=env.S_u))
    finally:
        if own_env:
            env.close_renderers()
            env.close()
    summary = summarize_trials(records)
    return {
        "detector": detector,
        "trials": trials,
        "seed": seed,
        "covariance_scale": covariance_scale,
        **summary,
        "records": records,
    }
