"""The uncertainty switch of eq. 2 (§III-A, §III-C): π_MB outside Ŝ_u, π_RL inside, handed over exactly at the
boundary of Ŝ_u in both directions; and the baselines' action composition (§V-A)."""

from __future__ import annotations

from collections.abc import Iterator

import numpy as np
import pytest
import torch

import guapo_robosuite  # noqa: F401  (registers PegInHole)
from guapo_robosuite.controllers.attractor import Attractor, AttractorConfig
from guapo_robosuite.controllers.scripted import MBPolicy
from guapo_robosuite.environments import make_peg_in_hole
from guapo_robosuite.environments.perception import EnvPerception
from guapo_robosuite.errors import ActionError, ConfigError, EnvStateError
from guapo_robosuite.geometry.regions import BoxRegion
from guapo_robosuite.guapo.switch import HybridController, HybridEnvConfig, Localization, box_pose_of
from guapo_robosuite.guapo.wrapper import GuapoEnv
from guapo_robosuite.methods import method_spec
from guapo_robosuite.vae import BetaVAE, FrozenEncoder

torch.set_num_threads(1)


def make_genv(mode: str, **env_kw: object) -> GuapoEnv:
    torch.manual_seed(0)
    encoder = FrozenEncoder(BetaVAE())  # random weights: the switch does not depend on what the latent means
    reward_mode = method_spec(mode).reward_mode
    env = make_peg_in_hole(seed=0, box_placement="fixed", reward_mode=reward_mode, **env_kw)
    # π_RL's whole range (not the task's): an RL step executes the proposal itself
    return GuapoEnv(env, encoder, EnvPerception(env, "simulated", seed=0), HybridEnvConfig(mode=mode, rl_action_scale=1.0))


def hand_set(genv: GuapoEnv, region: BoxRegion) -> None:
    loc = Localization(region, region.center_world.copy(), np.zeros(3), False, "test", box_pose_of(genv.env))
    genv.controller.set_localization(loc)
    genv.env.set_S_u_hat(region)


@pytest.fixture(scope="module")
def guapo_env() -> Iterator[GuapoEnv]:
    genv = make_genv("guapo", horizon=200)
    yield genv
    genv.close()


def test_observation_is_71_float32_local_vector(guapo_env: GuapoEnv) -> None:
    obs, info = guapo_env.reset(seed=3)
    assert obs.shape == (71,) and obs.dtype == np.float32
    assert guapo_env.observation_space.shape == (71,)
    assert info["perception_ran"] and info["S_u_hat"] is not None
    assert info["pose_samples_world"].shape[1:] == (4, 4)
    assert np.allclose(obs[64:], guapo_env.env._get_observations()["robot0_joint_vel"], atol=1e-6)


def test_switch_hands_over_exactly_at_the_boundary_both_ways(guapo_env: GuapoEnv) -> None:
    guapo_env.reset(seed=4)
    tip0 = guapo_env.env.peg_tip_pos_world
    region = BoxRegion(tip0 + np.array([0.10, 0.0, 0.0]), np.array([0.03, 0.03, 0.03]), 0.0, "S_u_hat")
    hand_set(guapo_env, region)
    attractor = Attractor()
    proposal = np.array([1.0, 0.0, 0.0])  # π_RL keeps pushing +x: it enters Ŝ_u (via π_MB) and leaves it again
    history = []
    for _ in range(40):
        tip = guapo_env.env.peg_tip_pos_world
        inside = bool(region.contains(tip))
        _, _, term, trunc, info = guapo_env.step(proposal)
        assert info["rl_active"] == inside  # α(s_t) = 1[tip ∈ Ŝ_u], evaluated before the action
        if inside:
            np.testing.assert_array_equal(info["executed_action"], proposal.astype(np.float32))
        else:
            expected = attractor.action(tip, region.center_world)
            np.testing.assert_allclose(info["executed_action"], expected.astype(np.float32))
        np.testing.assert_array_equal(info["policy_action"], proposal.astype(np.float32))
        history.append(inside)
        assert not (term or trunc)
    flips = [(a, b) for a, b in zip(history, history[1:]) if a != b]
    assert (False, True) in flips and (True, False) in flips  # MB → RL and RL → MB both happened


@pytest.mark.parametrize("action, message", [
    (np.zeros((1, 3)), r"shape \(3,\), got shape \(1, 3\)"),  # once reshaped to (3,) silently
    (np.zeros((3, 1)), r"shape \(3,\), got shape \(3, 1\)"),
    (np.zeros(4), r"shape \(3,\)"),
    ([10**309, 0.0, 0.0], "numeric"),  # once an OverflowError
    ([0.0, -(10**400), 0.0], "numeric"),
    (np.array([0.0, np.nan, 0.0]), "finite"),
    ("up", "numeric"),
], ids=["1x3", "3x1", "4", "huge-int", "huge-negative-int", "nan", "text"])
def test_guapo_env_refuses_a_bad_action_as_peg_in_hole_does(guapo_env: GuapoEnv, action: object, message: str) -> None:
    guapo_env.reset(seed=5)
    with pytest.raises(ActionError, match=message) as info:
        guapo_env.step(action)
    assert str(info.value).startswith("action ") and "\n" not in str(info.value)
    with pytest.raises(ActionError, match=message):
        guapo_env.env.step(action)  # the same refusal from the robosuite env itself
    # SB3's VecEnv (and model.predict on one observation) hand over a (3,) row: accepted, float32 included
    _, _, _, _, info_ok = guapo_env.step(np.zeros(3, dtype=np.float32))
    assert info_ok["policy_action"].shape == (3,)


def test_step_before_reset_refused() -> None:
    genv = make_genv("guapo", horizon=5)
    try:
        genv._needs_reset = True
        with pytest.raises(EnvStateError):
            genv.step(np.zeros(3))
    finally:
        genv.close()


def test_wrong_reward_mode_refused() -> None:
    env = make_peg_in_hole(seed=0, reward_mode="shaped", horizon=5)
    try:
        with pytest.raises(ConfigError, match="reward_mode"):
            GuapoEnv(env, FrozenEncoder(BetaVAE()), EnvPerception(env, "simulated"), HybridEnvConfig(mode="guapo"))
    finally:
        env.close_renderers()
        env.close()


def test_baseline_controllers() -> None:
    region = BoxRegion(np.array([0.0, -0.1, 0.9]), np.array([0.04, 0.04, 0.08]), 0.0, "S_u_hat")
    loc = Localization(region, region.center_world.copy(), np.full(3, 0.01), False, "test", None)
    tip = np.array([0.3, 0.2, 1.1])
    a = np.array([0.9, -0.5, 0.8])
    sac = HybridController(HybridEnvConfig(mode="sac", rl_action_scale=1.0))
    sac.set_localization(loc)
    executed, replay, rl = sac.act(tip, a)
    assert rl and np.array_equal(executed, a) and np.array_equal(replay, a)
    res = HybridController(HybridEnvConfig(mode="residual", rl_action_scale=1.0))
    res.set_localization(loc)
    a_mb = MBPolicy(region.center_world).predict({"peg_tip_pos": tip})
    executed, replay, rl = res.act(tip, a)
    np.testing.assert_allclose(executed, np.clip(a_mb + a, -1, 1))
    np.testing.assert_allclose(replay, executed - a_mb)  # the effective residual
    assert np.all(np.abs(replay) <= np.abs(a) + 1e-12)


def test_baseline_observation_is_74_with_relative_tip() -> None:
    genv = make_genv("sac", horizon=5)
    try:
        obs, _ = genv.reset(seed=1)
        assert obs.shape == (74,) and obs.dtype == np.float32
        rel = genv.env.peg_tip_pos_world - genv.localization.mu_hole_world
        np.testing.assert_allclose(obs[71:], rel.astype(np.float32), atol=1e-6)
        _, reward, _, _, info = genv.step(np.zeros(3))
        assert info["rl_active"] and reward < 0.0  # shaped: −‖tip − μ̂_hole‖ far from Ŝ_u
    finally:
        genv.close()


def test_expose_estimate_obs_dict() -> None:
    torch.manual_seed(0)
    env = make_peg_in_hole(seed=0, horizon=5)
    genv = GuapoEnv(env, FrozenEncoder(BetaVAE()), EnvPerception(env, "simulated", seed=0),
                    HybridEnvConfig(expose_estimate_obs=True))
    try:
        obs, info = genv.reset(seed=2)
        assert obs["local"].shape == (71,) and obs["estimate"].shape == (12,)
        np.testing.assert_allclose(obs["estimate"][:3], info["mu_hole_world"].astype(np.float32))
    finally:
        genv.close()


def test_pi_mb_approaches_with_its_approach_cone_until_the_tip_first_enters_s_u_hat() -> None:
    """``AttractorConfig.approach_funnel_slope``: the switch's π_MB takes the approach cone from each new Ŝ_u
    (``set_localization``) until the tip is first inside it, and the re-capture cone (``funnel_slope``) after."""
    region = BoxRegion(np.array([0.0, -0.1, 0.9]), np.array([0.02, 0.02, 0.04]), 0.0, "S_u_hat")
    loc = Localization(region, region.center_world.copy(), np.full(3, 0.01), False, "test", None)
    attractor = Attractor(AttractorConfig(funnel_slope=0.2, approach_funnel_slope=2.0))
    ctrl = HybridController(HybridEnvConfig(rl_action_scale=0.3), attractor)
    ctrl.set_localization(loc)
    far = np.array([0.0, 0.0, 0.95])  # 10 cm from the centre horizontally, outside Ŝ_u
    steep, _, _ = ctrl.act(far, np.zeros(3))
    np.testing.assert_allclose(steep, attractor.action(far, region.center_world, approaching=True))
    assert not np.allclose(steep, attractor.action(far, region.center_world))  # the cones differ here
    assert ctrl.act(region.center_world, np.zeros(3))[2] and not ctrl.approaching  # inside: π_RL acts
    shallow, _, _ = ctrl.act(far, np.zeros(3))  # left Ŝ_u again: re-captured by the shallow cone
    np.testing.assert_allclose(shallow, attractor.action(far, region.center_world))
    ctrl.set_localization(loc)  # a new episode's Ŝ_u: a new approach
    assert ctrl.approaching
    np.testing.assert_allclose(ctrl.act(far, np.zeros(3))[0], steep)
    assert Attractor(AttractorConfig(funnel_slope=0.2)).action(far, region.center_world, approaching=True) == \
        pytest.approx(Attractor(AttractorConfig(funnel_slope=0.2)).action(far, region.center_world))  # None: one cone


@pytest.mark.parametrize("approach_slope, enters", [(None, False), (2.0, True)])
def test_a_shallow_cone_to_a_target_estimated_low_on_the_approach_side_meets_the_box(
        approach_slope: float | None, enters: bool) -> None:
    """On the ``paper`` tier, with Ŝ_u estimated 3 cm toward the start and 2 cm low (within the detector's error),
    GUAPO's re-capture cone (slope 0.2) alone drives the peg into the box's side below its top edge and the tip never
    enters Ŝ_u (the failures that end outside Ŝ_u, docs/results.md); the steep approach cone comes over the top."""
    env = make_peg_in_hole(task="paper", use_wrist_camera=False, seed=3, box_placement="random")
    try:
        env.reset()
        hole = env.hole_pos_world.copy()
        start_side = np.sign(env.peg_tip_pos_world[1] - hole[1])
        centre = hole + np.array([0.0, 0.03 * start_side, -0.02])
        region = BoxRegion(centre, np.array(env.config.S_u_half_extents_m) + 0.01, 0.0, "S_u_hat")
        ctrl = HybridController(HybridEnvConfig(rl_action_scale=0.3),
                                Attractor(AttractorConfig(funnel_slope=0.2, approach_funnel_slope=approach_slope)))
        ctrl.set_localization(Localization(region, centre, np.full(3, 0.01), False, "test", None))
        entered = False
        for _ in range(200):  # the steep approach enters in about 130 steps
            tip = env.peg_tip_pos_world
            if region.contains(tip):
                entered = True
                break
            env.step(ctrl.act(tip, np.zeros(3))[0])
        assert entered is enters
        if not enters:  # pressed against the box's side face, below the top
            half_width = env.config.box_size_xy_m / 2
            lateral = abs(env.peg_tip_pos_world[1] - env.box_pos_world[1])
            assert half_width < lateral < half_width / np.cos(env.box_yaw_rad) + env.config.peg_radius_m + 0.005
            assert env.peg_tip_pos_world[2] < env.box_pos_world[2] + env.config.box_height_m / 2  # below the top
    finally:
        env.close()
