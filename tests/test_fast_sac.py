"""fast_train keeps SB3's SAC maths: same losses, parameters, optimiser states and RNG streams as SAC.train."""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
import pytest
import torch
from gymnasium import spaces
from stable_baselines3 import SAC

from guapo_robosuite.keys import REPLAY_ACTION_KEY
from guapo_robosuite.sac.fast_sac import FastSAC, fast_train, fast_train_unsupported_reason
from guapo_robosuite.sac.logger import silent_logger
from guapo_robosuite.sac.replay import ExecutedActionReplayBuffer

OBS_DIM, ACT_DIM, N_TRANSITIONS, BATCH = 71, 3, 600, 64
LOSS_KEYS = ("train/critic_loss", "train/actor_loss", "train/ent_coef", "train/ent_coef_loss", "train/learning_rate")


class _Spaces(gym.Env[Any, Any]):
    observation_space = spaces.Box(-np.inf, np.inf, (OBS_DIM,), np.float32)
    action_space = spaces.Box(-1.0, 1.0, (ACT_DIM,), np.float32)

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None) -> tuple[Any, dict[str, Any]]:
        return np.zeros(OBS_DIM, np.float32), {}

    def step(self, action: Any) -> tuple[Any, float, bool, bool, dict[str, Any]]:
        return np.zeros(OBS_DIM, np.float32), 0.0, False, False, {}


def make_model(cls: type[SAC] = SAC, fill: int = N_TRANSITIONS, **kwargs: Any) -> SAC:
    """A GUAPO-like SAC (71-d obs, executed-action buffer, learnt α from 0.1) with a buffer of random transitions."""
    settings: dict[str, Any] = dict(
        buffer_size=N_TRANSITIONS,
        learning_starts=0,
        batch_size=BATCH,
        ent_coef="auto_0.1",
        target_entropy=-3.0,
        policy_kwargs={"net_arch": [64, 64]},
        replay_buffer_class=ExecutedActionReplayBuffer,
        seed=0,
        device="cpu",
    )
    settings.update(kwargs)
    model = cls("MlpPolicy", _Spaces(), **settings)
    model.set_logger(silent_logger())
    rng = np.random.default_rng(0)
    buffer = model.replay_buffer
    assert buffer is not None
    for _ in range(fill):
        a = rng.uniform(-1, 1, (1, ACT_DIM)).astype(np.float32)
        buffer.add(
            rng.normal(size=(1, OBS_DIM)).astype(np.float32),
            rng.normal(size=(1, OBS_DIM)).astype(np.float32),
            a,
            np.array([rng.choice([-1.0, 0.0])], np.float32),
            np.array([rng.random() < 0.05]),
            [{REPLAY_ACTION_KEY: a[0], "TimeLimit.truncated": bool(rng.random() < 0.5)}],
        )
    return model


def run(model: SAC, updates: int, fast: bool, fused_adam: bool = True, gradient_steps: int = 1) -> SAC:
    np.random.seed(123)
    torch.manual_seed(123)
    for _ in range(updates):
        if fast:
            fast_train(model, gradient_steps, BATCH, fused_adam=fused_adam)
        else:
            model.train(gradient_steps, BATCH)
    return model


def optimizers(model: SAC) -> dict[str, torch.optim.Optimizer]:
    out = {"actor": model.actor.optimizer, "critic": model.critic.optimizer}
    assert model.ent_coef_optimizer is not None
    out["ent_coef"] = model.ent_coef_optimizer
    return out


def assert_same(ref: SAC, other: SAC, atol: float) -> None:
    """Every policy tensor, log α, every Adam state tensor and the logged losses agree to ``atol``."""
    close = (lambda a, b: torch.equal(a, b)) if atol == 0 else (lambda a, b: torch.allclose(a, b, rtol=0, atol=atol))
    sd_ref, sd = ref.policy.state_dict(), other.policy.state_dict()
    assert sd_ref.keys() == sd.keys()
    for name in sd_ref:
        assert close(sd_ref[name], sd[name]), f"{name}: max diff {(sd_ref[name] - sd[name]).abs().max().item()}"
    assert ref.log_ent_coef is not None and other.log_ent_coef is not None
    assert close(ref.log_ent_coef.detach(), other.log_ent_coef.detach())
    for key, opt_ref in optimizers(ref).items():
        s_ref, s = opt_ref.state_dict(), optimizers(other)[key].state_dict()
        assert s_ref["param_groups"] == s["param_groups"], key
        assert s_ref["state"].keys() == s["state"].keys(), key
        for i, st in s_ref["state"].items():
            for field in ("step", "exp_avg", "exp_avg_sq"):
                assert close(st[field], s["state"][i][field]), f"{key} state {i} {field}"
    for k in LOSS_KEYS:
        a, b = ref.logger.name_to_value[k], other.logger.name_to_value[k]
        assert abs(a - b) <= max(atol, 0.0) * max(1.0, abs(a)) * 10, (k, a, b)
    assert ref._n_updates == other._n_updates


def test_fast_path_is_taken_for_guapo_setup() -> None:
    assert fast_train_unsupported_reason(make_model(fill=10)) is None


def test_reference_adam_is_bit_identical_to_sb3() -> None:
    ref = run(make_model(), 6, fast=False)
    rng_np, rng_torch = np.random.get_state(), torch.get_rng_state()
    fast = run(make_model(), 6, fast=True, fused_adam=False)
    assert_same(ref, fast, atol=0.0)
    # the same numpy (replay sampling) and torch (ε) streams were consumed
    assert all(np.array_equal(a, b) for a, b in zip(rng_np[1:3], np.random.get_state()[1:3]))
    assert torch.equal(rng_torch, torch.get_rng_state())


def test_fused_adam_matches_sb3_to_tolerance() -> None:
    ref = run(make_model(), 6, fast=False)
    fast = run(make_model(), 6, fast=True, fused_adam=True)
    assert_same(ref, fast, atol=1e-6)


@pytest.mark.parametrize("interval", [1, 2])
def test_several_gradient_steps_and_target_interval(interval: int) -> None:
    ref = run(make_model(target_update_interval=interval), 2, fast=False, gradient_steps=3)
    fast = run(make_model(target_update_interval=interval), 2, fast=True, fused_adam=False, gradient_steps=3)
    assert_same(ref, fast, atol=0.0)
    assert fast._n_updates == 6


def test_switching_between_updates_and_state_dict_round_trip() -> None:
    """fast then SB3 == SB3 throughout; states written after fast updates load into a fresh SAC and continue."""
    ref = run(make_model(), 6, fast=False)
    mixed = make_model()
    np.random.seed(123)
    torch.manual_seed(123)
    for _ in range(3):
        fast_train(mixed, 1, BATCH, fused_adam=False)
    policy_sd = {k: v.clone() for k, v in mixed.policy.state_dict().items()}
    opt_sd = {k: o.state_dict() for k, o in optimizers(mixed).items()}
    assert mixed.log_ent_coef is not None
    log_alpha = mixed.log_ent_coef.detach().clone()
    np_state, torch_state = np.random.get_state(), torch.get_rng_state()
    fresh = make_model()
    fresh.policy.load_state_dict(policy_sd, strict=True)
    for k, o in optimizers(fresh).items():
        o.load_state_dict(opt_sd[k])
    assert fresh.log_ent_coef is not None
    with torch.no_grad():
        fresh.log_ent_coef.copy_(log_alpha)
    fresh._n_updates = mixed._n_updates
    np.random.set_state(np_state)
    torch.set_rng_state(torch_state)
    for _ in range(3):
        fresh.train(1, BATCH)  # SB3's own update, resumed from the fast update's states
    assert_same(ref, fresh, atol=0.0)


def test_fast_sac_class_and_fallback() -> None:
    model = make_model(cls=FastSAC)
    assert isinstance(model, SAC)
    ref = run(make_model(), 3, fast=False)
    FastSAC.fused_adam = False
    try:
        run(model, 3, fast=False)  # model.train is FastSAC.train -> fast_train
    finally:
        FastSAC.fused_adam = True
    assert_same(ref, model, atol=0.0)
    sde = make_model(use_sde=True, fill=50)
    assert fast_train_unsupported_reason(sde) == "gSDE"
    fast_train(sde, 1, 16)  # falls back to SAC.train
    assert sde._n_updates == 1
