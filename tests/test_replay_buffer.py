"""Every transition goes into the replay buffer with the action actually executed (§III-C, Algorithm 1):
π_MB's action for MB steps, SAC's for RL steps (SB3 would store SAC's unused proposal)."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from gymnasium import spaces

import guapo_robosuite  # noqa: F401  (registers PegInHole)
from guapo_robosuite.environments import make_peg_in_hole
from guapo_robosuite.environments.perception import EnvPerception
from guapo_robosuite.errors import EnvStateError
from guapo_robosuite.geometry.regions import BoxRegion
from guapo_robosuite.guapo.switch import HybridEnvConfig, Localization, box_pose_of
from guapo_robosuite.guapo.wrapper import GuapoEnv
from guapo_robosuite.keys import REPLAY_ACTION_KEY
from guapo_robosuite.sac.logger import silent_logger
from guapo_robosuite.sac.replay import ExecutedActionReplayBuffer
from guapo_robosuite.vae import BetaVAE, FrozenEncoder

torch.set_num_threads(1)


def make_buffer(obs_dim: int = 4, size: int = 100) -> ExecutedActionReplayBuffer:
    return ExecutedActionReplayBuffer(
        size, spaces.Box(-np.inf, np.inf, (obs_dim,), np.float32), spaces.Box(-1, 1, (3,), np.float32), device="cpu"
    )


def test_add_stores_the_info_action_not_the_proposal() -> None:
    buf = make_buffer()
    proposal = np.array([[0.5, 0.5, 0.5]], dtype=np.float32)
    executed = np.array([0.1, -0.2, 0.3], dtype=np.float32)
    obs = np.zeros((1, 4), np.float32)
    buf.add(obs, obs + 1, proposal, np.array([-1.0]), np.array([0.0]), [{REPLAY_ACTION_KEY: executed}])
    np.testing.assert_array_equal(buf.actions[0, 0], executed)
    np.testing.assert_array_equal(buf.next_observations[0, 0], np.ones(4))
    assert buf.pos == 1


def test_missing_executed_action_is_an_error() -> None:
    buf = make_buffer()
    obs = np.zeros((1, 4), np.float32)
    with pytest.raises(EnvStateError, match=REPLAY_ACTION_KEY):
        buf.add(obs, obs, np.zeros((1, 3)), np.array([0.0]), np.array([0.0]), [{}])


def test_state_arrays_round_trip() -> None:
    buf = make_buffer(size=5)
    for i in range(7):  # wraps around
        o = np.full((1, 4), i, np.float32)
        buf.add(o, o, np.zeros((1, 3)), np.array([i]), np.array([0.0]), [{REPLAY_ACTION_KEY: np.full(3, i / 10)}])
    other = make_buffer(size=5)
    other.load_state_arrays(buf.state_arrays())
    assert other.pos == buf.pos == 2 and other.full
    np.testing.assert_array_equal(other.actions, buf.actions)
    np.testing.assert_array_equal(other.observations, buf.observations)


def test_mb_and_rl_steps_through_the_wrapper() -> None:
    torch.manual_seed(0)
    env = make_peg_in_hole(seed=0, box_placement="fixed", horizon=100)
    genv = GuapoEnv(env, FrozenEncoder(BetaVAE()), EnvPerception(env, "simulated", seed=0),
                    HybridEnvConfig(rl_action_scale=1.0))  # executed == proposal on RL steps
    try:
        obs, _ = genv.reset(seed=0)
        tip0 = env.peg_tip_pos_world
        region = BoxRegion(tip0 + np.array([0.08, 0.0, 0.0]), np.array([0.03, 0.03, 0.03]), 0.0, "S_u_hat")
        genv.controller.set_localization(Localization(region, region.center_world, np.zeros(3), False, "t", box_pose_of(env)))
        buf = make_buffer(obs_dim=71)
        rng = np.random.default_rng(0)
        kinds = []
        for _ in range(30):
            proposal = rng.uniform(-1, 1, 3).astype(np.float32)
            new_obs, r, term, trunc, info = genv.step(proposal)
            buf.add(obs[None], new_obs[None], proposal[None], np.array([r]), np.array([term or trunc]), [info])
            stored = buf.actions[buf.pos - 1, 0]
            np.testing.assert_array_equal(stored, info["executed_action"])
            if info["rl_active"]:
                np.testing.assert_array_equal(stored, proposal)  # RL step: SAC's own action
            else:
                assert not np.allclose(stored, proposal)  # MB step: π_MB's action, not the unused proposal
            np.testing.assert_array_equal(buf.observations[buf.pos - 1, 0], obs)
            kinds.append(info["rl_active"])
            obs = new_obs
        assert any(kinds) and not all(kinds)
    finally:
        genv.close()


# ------------------------------------------------------------------------------------------------
# π_RL's decision transitions (the semi-MDP inside the switch)
# ------------------------------------------------------------------------------------------------
def _fold(gamma: float, steps: list[tuple[bool, float, bool]], end: str = "none"):
    """Feed DecisionTransitions with (rl_acted, reward, rl_next) steps; o_t = t; returns the transitions."""
    from guapo_robosuite.sac.replay import DecisionTransitions

    folder = DecisionTransitions(gamma)
    out = []
    for t, (rl, r, rl_next) in enumerate(steps):
        last = t == len(steps) - 1
        tr = folder.step(np.array([t], np.float32), np.full(3, t, np.float32), r, np.array([t + 1], np.float32),
                         rl_acted=rl, rl_next=rl_next, terminated=last and end == "success",
                         truncated=last and end == "timeout")
        if tr is not None:
            out.append(tr)
    return out


def test_an_mb_stretch_is_folded_into_the_rl_step_before_it_with_gamma_to_the_k() -> None:
    g = 0.9
    # t=0 MB approach, t=1 RL (leaves Ŝ_u), t=2..4 MB, t=5 RL (stays), t=6 RL
    steps = [(False, -1.0, True), (True, -1.0, False), (False, -1.0, False), (False, -1.0, False),
             (False, -1.0, True), (True, -1.0, True), (True, -1.0, True)]
    trs = _fold(g, steps)
    assert [float(t.obs[0]) for t in trs] == [1.0, 5.0, 6.0]  # stored states are exactly π_RL's decision states
    first = trs[0]
    assert first.steps == 4 and float(first.next_obs[0]) == 5.0  # bootstraps at the next π_RL state, not at s_2
    assert first.reward == pytest.approx(-(1 + g + g**2 + g**3))
    assert first.discount == pytest.approx(g**4)
    np.testing.assert_array_equal(first.action, np.full(3, 1.0))  # the action executed at the decision
    assert trs[1].steps == 1 and trs[1].discount == pytest.approx(g)


def test_a_stretch_that_ends_the_episode_terminates_or_truncates_the_decision() -> None:
    g = 0.99
    success = _fold(g, [(True, -1.0, False), (False, -1.0, False), (False, 0.0, False)], end="success")
    assert len(success) == 1 and success[0].terminated and not success[0].truncated
    assert success[0].reward == pytest.approx(-1 - g) and success[0].steps == 3
    timeout = _fold(g, [(True, -1.0, False), (False, -1.0, False)], end="timeout")
    assert len(timeout) == 1 and timeout[0].truncated and not timeout[0].terminated
    assert _fold(g, [(False, -1.0, False), (False, -1.0, False)], end="timeout") == []  # no π_RL decision, nothing


def test_the_buffer_samples_each_transitions_own_discount_into_sacs_target() -> None:
    """SB3's SAC.train and fast_train both bootstrap with γᵏ: a k-step transition's target is r + γᵏ V(s')."""
    from stable_baselines3 import SAC

    from guapo_robosuite.sac.fast_sac import fast_train
    from guapo_robosuite.sac.replay import DISCOUNT_KEY

    buf = make_buffer(size=10)
    obs = np.zeros((1, 4), np.float32)
    for k in (1, 3, 7):
        buf.add(obs, obs, np.zeros((1, 3)), np.array([-1.0]), np.array([0.0]),
                [{REPLAY_ACTION_KEY: np.zeros(3), DISCOUNT_KEY: 0.9**k}])
    np.random.seed(0)
    s = buf.sample(64)
    assert s.discounts is not None
    np.testing.assert_allclose(np.unique(s.discounts.numpy()), sorted(0.9**k for k in (1, 3, 7)), rtol=1e-6)

    def model() -> SAC:
        import gymnasium as gym

        class Dummy(gym.Env):  # type: ignore[type-arg]  # SAC only reads the spaces
            observation_space = spaces.Box(-np.inf, np.inf, (4,), np.float32)
            action_space = spaces.Box(-1, 1, (3,), np.float32)

        m = SAC("MlpPolicy", Dummy(), replay_buffer_class=ExecutedActionReplayBuffer, buffer_size=10,
                replay_buffer_kwargs={"gamma": 0.9}, gamma=0.9, seed=0, device="cpu", learning_starts=0)
        rng = np.random.default_rng(1)
        for k in range(8):
            o = rng.normal(size=(1, 4)).astype(np.float32)
            m.replay_buffer.add(o, o + 1, np.zeros((1, 3)), np.array([-1.0]), np.array([0.0]),
                                [{REPLAY_ACTION_KEY: rng.uniform(-2, 2, 3), DISCOUNT_KEY: 0.9 ** (k + 1)}])
        m.set_logger(silent_logger())
        return m

    a, b = model(), model()
    torch.manual_seed(0), np.random.seed(0)
    SAC.train(a, 3, 8)
    torch.manual_seed(0), np.random.seed(0)
    fast_train(b, 3, 8, fused_adam=False)
    for pa, pb in zip(a.policy.parameters(), b.policy.parameters(), strict=True):
        torch.testing.assert_close(pa, pb, rtol=0, atol=0)
    other = model()
    other.replay_buffer.discounts[:] = 0.9  # the same data read as one-step transitions trains differently
    torch.manual_seed(0), np.random.seed(0)
    SAC.train(other, 3, 8)
    assert any(not torch.equal(pa, po) for pa, po in zip(a.critic.parameters(), other.critic.parameters(), strict=True))


def test_discounts_survive_the_checkpoint_arrays() -> None:
    from guapo_robosuite.sac.replay import DISCOUNT_KEY

    buf = make_buffer(size=5)
    o = np.zeros((1, 4), np.float32)
    buf.add(o, o, np.zeros((1, 3)), np.array([-1.0]), np.array([0.0]), [{REPLAY_ACTION_KEY: np.zeros(3), DISCOUNT_KEY: 0.5}])
    other = make_buffer(size=5)
    other.load_state_arrays(buf.state_arrays())
    assert other.discounts[0, 0] == pytest.approx(0.5)


def test_steps_that_pi_mb_acts_after_are_not_observed_when_asked_and_the_rest_is_unchanged() -> None:
    """observe_mb_steps=False: zero observations (no render, no encode) where π_MB acts next, the same ones elsewhere."""
    torch.manual_seed(0)
    encoder = FrozenEncoder(BetaVAE())
    runs = {}
    for observe in (True, False):
        env = make_peg_in_hole(seed=0, box_placement="fixed", horizon=80)
        genv = GuapoEnv(env, encoder, EnvPerception(env, "simulated", seed=0), HybridEnvConfig(observe_mb_steps=observe))
        try:
            obs, _ = genv.reset(seed=0)
            rng = np.random.default_rng(0)
            seen = [obs]
            for _ in range(60):
                obs, _, term, trunc, info = genv.step(rng.uniform(-1, 1, 3).astype(np.float32))
                seen.append(obs if info["rl_active_next"] else None if observe else obs)
                if term or trunc:
                    break
            runs[observe] = seen
        finally:
            genv.close()
    full, blank = runs[True], runs[False]
    assert len(full) == len(blank)
    rl_next = [o is not None for o in full]
    assert any(rl_next) and not all(rl_next)  # both kinds of step occurred
    for o_full, o_blank in zip(full, blank, strict=True):
        if o_full is None:  # π_MB acts next: a zero observation
            assert not np.any(o_blank)
        else:
            np.testing.assert_array_equal(o_full, o_blank)
