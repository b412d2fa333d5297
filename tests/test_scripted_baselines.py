"""The scripted baselines in the real env (§V-A): MB-Perfect succeeds, MB-Rand-Perfect is slower on the same trials."""

from __future__ import annotations

import numpy as np
import pytest

from guapo_robosuite.environments import PegInHole, make_peg_in_hole
from guapo_robosuite.experiments.evaluation import evaluate


@pytest.fixture(scope="module")
def short_env() -> PegInHole:
    return make_peg_in_hole(use_wrist_camera=False, horizon=300)


@pytest.fixture(scope="module")
def mb_perfect(short_env: PegInHole) -> dict:
    return evaluate("mb-perfect", trials=10, seed=123, env=short_env, progress=False)


def test_mb_perfect_succeeds_in_at_least_95_percent_of_10_trials(mb_perfect: dict) -> None:
    result = mb_perfect
    print("MB-Perfect success rate", result["success_rate"], "steps", result["avg_steps_to_success"])
    assert result["success_rate"] >= 0.95
    assert result["entered_S_u"] == 1.0
    assert result["entered_S_u_hat"] is None
    assert len(result["episodes"]) == 10
    assert all(1 <= e["steps"] <= 300 for e in result["episodes"])


def test_mb_rand_perfect_runs_and_is_noisier(short_env: PegInHole, mb_perfect: dict) -> None:
    """On the same trials (box pose and start pose), MB-Rand-Perfect's random actions make every trial longer than
    MB-Perfect's, and it still reaches S_u."""
    result = evaluate("mb-rand-perfect", trials=3, seed=123, env=short_env, progress=False)
    assert set(result) >= {"method", "trials", "seed", "success_rate", "avg_steps_to_success", "entered_S_u", "episodes"}
    assert result["method"] == "mb-rand-perfect" and result["trials"] == 3
    for rand, perfect in zip(result["episodes"], mb_perfect["episodes"]):
        assert rand["box_pos_world"] == perfect["box_pos_world"] and rand["start_tip_pos_world"] == perfect["start_tip_pos_world"]
        assert perfect["success"] and rand["steps"] > perfect["steps"]
    assert result["entered_S_u"] == 1.0


def test_scripted_evaluation_is_deterministic(short_env: PegInHole) -> None:
    a = evaluate("mb-rand-perfect", trials=2, seed=9, env=short_env, progress=False)
    b = evaluate("mb-rand-perfect", trials=2, seed=9, env=short_env, progress=False)
    assert a == b
    c = evaluate("mb-rand-perfect", trials=2, seed=10, env=short_env, progress=False)
    assert [e["box_pos_world"] for e in a["episodes"]] != [e["box_pos_world"] for e in c["episodes"]]
    assert np.isfinite(a["episodes"][0]["final_tip_to_hole_m"])


@pytest.mark.parametrize("noise, distinct", [(0.0, 1), (None, 3)])
def test_trials_on_one_fixed_box_start_from_different_poses(noise: float | None, distinct: int) -> None:
    """A fixed box and a deterministic policy repeat one episode unless the start pose varies (init_qpos_noise_rad)."""
    from guapo_robosuite.controllers.scripted import MBPolicy
    from guapo_robosuite.experiments.evaluation import run_episode, summarize
    from guapo_robosuite.experiments.method import Method

    kw = {} if noise is None else {"init_qpos_noise_rad": noise}
    env = make_peg_in_hole(use_wrist_camera=False, horizon=60, **kw)
    policy = MBPolicy(np.zeros(3))

    def setup(env: PegInHole, seed: int) -> None:  # the box pinned at one pose, as a learned method's "fixed" setting
        env.set_box_pose(np.array([0.02, -0.15, env.table_top_z + env.config.box_height_m / 2]), 0.1)
        policy.set_target(env.hole_pos_world)

    try:
        episodes = [run_episode(env, Method("pinned", policy, setup), seed) for seed in (1, 2, 3)]
    finally:
        env.close()
    assert summarize("pinned", 3, 0, episodes)["distinct_trials"] == distinct
    starts = {tuple(np.round(e["start_tip_pos_world"], 4)) for e in episodes}
    assert len(starts) == distinct


@pytest.mark.parametrize(("task", "sigma"), [("paper", 0.03), ("loose", 0.025)])
def test_the_random_rows_inject_the_tasks_sigma(task: str, sigma: float) -> None:
    from guapo_robosuite.experiments.evaluation import make_method

    env = make_peg_in_hole(task=task, use_wrist_camera=False, has_offscreen_renderer=False, horizon=5)
    try:
        assert make_method("mb-rand-perfect", env).policy.noise_std_m == pytest.approx(sigma)  # type: ignore[attr-defined]
        assert make_method("mb-perfect", env).policy.noise_std_m == 0.0  # type: ignore[attr-defined]
    finally:
        env.close()
