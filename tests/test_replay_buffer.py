"""Every transition goes into the replay buffer with the action actually executed (§III-C, Algorithm 1):
π_MB's action for MB steps, SAC's for RL steps (SB3 would store SAC's unused proposal)."""

from __future__ import annotations

import numpy as np
import pytest
import robosuite
import torch
from gymnasium import spaces

import guapo_robosuite  # noqa: F401  (registers PegInHole)
from guapo_robosuite.environments.regions import BoxRegion
from guapo_robosuite.errors import EnvStateError
from guapo_robosuite.learning.hybrid_env import REPLAY_ACTION_KEY, GuapoEnv, HybridEnvConfig, Localization, box_pose_of
from guapo_robosuite.learning.replay import ExecutedActionReplayBuffer
from guapo_robosuite.learning.vae import BetaVAE, FrozenEncoder
from guapo_robosuite.perception.perceive import EnvPerception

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
    env = robosuite.make("PegInHole", robots="Panda", seed=0, box_placement="fixed", horizon=100)
    genv = GuapoEnv(env, FrozenEncoder(BetaVAE()), EnvPerception(env, "simulated", seed=0), HybridEnvConfig())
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
