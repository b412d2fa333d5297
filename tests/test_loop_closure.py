"""Closing the MB-RL loop (Algorithm 1, §III-D): after the first success Ŝ_u ← S_u(ĥ) around the achieved hole
and perception is skipped while the box stays put; moving the box forgets the localisation."""

from __future__ import annotations

import numpy as np
import torch

import guapo_robosuite  # noqa: F401  (registers PegInHole)
from guapo_robosuite.controllers.scripted import mb_perfect
from guapo_robosuite.environments import make_peg_in_hole
from guapo_robosuite.environments.perception import EnvPerception
from guapo_robosuite.guapo.switch import HybridEnvConfig, Localization, box_pose_of
from guapo_robosuite.guapo.wrapper import GuapoEnv
from guapo_robosuite.vae import BetaVAE, FrozenEncoder

torch.set_num_threads(1)


def make_genv(placement: str, loop_closure: bool = True) -> GuapoEnv:
    torch.manual_seed(0)
    env = make_peg_in_hole(seed=0, box_placement=placement, horizon=300)
    return GuapoEnv(env, FrozenEncoder(BetaVAE()), EnvPerception(env, "simulated", seed=0),
                    HybridEnvConfig(loop_closure=loop_closure))


def insert(genv: GuapoEnv) -> dict:
    """Hand-set Ŝ_u around the true S_u, then let π_MB bring the tip in and MB-Perfect act as 'π_RL' inside."""
    env = genv.env
    region = env.S_u.widened(0.01, name="S_u_hat")
    genv.controller.set_localization(Localization(region, env.hole_pos_world, np.zeros(3), False, "test", box_pose_of(env)))
    env.set_S_u_hat(region)
    oracle = mb_perfect(env.hole_pos_world)
    info: dict = {}
    for _ in range(300):
        _, _, term, trunc, info = genv.step(oracle.predict({"peg_tip_pos": env.peg_tip_pos_world}))
        if term or trunc:
            break
    assert term, "the scripted insertion did not succeed"
    return info


def test_success_localizes_the_goal_and_skips_perception() -> None:
    genv = make_genv("fixed")
    try:
        _, info0 = genv.reset(seed=5)
        assert info0["perception_ran"] and not info0["goal_localized"]
        env = genv.env
        info = insert(genv)
        assert info["loop_closed"] and info["goal_localized"]
        loc = genv.localization
        assert loc.goal_localized and loc.source == "success"
        assert loc.S_u_hat is not None
        np.testing.assert_allclose(loc.S_u_hat.half_extents_m, env.config.S_u_half_extents_m)
        err = loc.S_u_hat.center_world - env.hole_pos_world  # ĥ = tip + goal_depth in z
        assert np.linalg.norm(err[:2]) <= env.config.clearance_m / 2 + 1e-3
        assert abs(err[2]) <= 0.02
        region = loc.S_u_hat
        for seed in (6, 7):  # localisation carries over while the box is not moved
            _, info1 = genv.reset(seed=seed)
            assert not info1["perception_ran"] and info1["goal_localized"]
            assert info1["S_u_hat"] == region and env.S_u_hat == region
        env.reseed(123)  # the box is moved: a new fixed pose
        _, info2 = genv.reset(seed=8)
        assert info2["perception_ran"] and not info2["goal_localized"]
        assert genv.localization.source.startswith("perception")
    finally:
        genv.close()


def test_random_box_forgets_localization_every_episode() -> None:
    genv = make_genv("random")
    try:
        genv.reset(seed=11)
        insert(genv)
        assert genv.goal_localized
        _, info = genv.reset(seed=12)
        assert info["perception_ran"] and not info["goal_localized"]
    finally:
        genv.close()


def test_no_loop_closure_when_disabled() -> None:
    genv = make_genv("fixed", loop_closure=False)
    try:
        genv.reset(seed=5)
        info = insert(genv)
        assert not info["loop_closed"] and not genv.goal_localized
        _, info1 = genv.reset(seed=6)
        assert info1["perception_ran"]
    finally:
        genv.close()
