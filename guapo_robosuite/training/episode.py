"""One training episode (Algorithm 1's inner loop), as SB3's ``collect_rollouts`` + ``train`` would run it on
π_RL's decision transitions, and the seed that episode is reset with.

Each env step applies the switch of eq. 2 (:class:`~guapo_robosuite.guapo.wrapper.GuapoEnv`). Steps are folded into
π_RL's decision transitions (:class:`~guapo_robosuite.sac.replay.DecisionTransitions`: a π_RL step and the π_MB
stretch after it form one k-step transition with discount γᵏ), stored with the *executed* action (§III-C); each
stored transition is followed by ``gradient_steps`` SAC updates once ``learning_starts`` env steps have been taken.
π_RL explores with SAC's own white noise or with pink (1/f) noise per episode (``SACConfig.exploration_noise``), and
α may be held at its initial value until the first success (``SACConfig.ent_coef_hold_until_success``).
"""

from __future__ import annotations

import time
from typing import Any

import numpy as np
import torch
from stable_baselines3 import SAC

from guapo_robosuite.guapo.wrapper import GuapoEnv
from guapo_robosuite.keys import REPLAY_ACTION_KEY
from guapo_robosuite.sac.replay import DISCOUNT_KEY, DecisionTransitions, ExecutedActionReplayBuffer
from guapo_robosuite.training.config import TrainConfig

#: Mixed into the training episode seeds so they never coincide with ``evaluation.episode_seed(seed, trial)``.
TRAIN_SEED_TAG = 0x67756170


def training_episode_seed(seed: int, episode: int) -> int:
    """The 32-bit seed of training episode ``episode`` (perception noise; box pose when placed at random)."""
    return int(np.random.SeedSequence([seed, TRAIN_SEED_TAG, episode]).generate_state(1)[0])


def exploration_noise(config: TrainConfig, seed: int) -> np.ndarray | None:
    """ε (horizon, 3) of ``exploration_noise="pink"``: unit-variance 1/f noise per action axis (power spectral density
    ∝ 1/f, ``colorednoise.powerlaw_psd_gaussian(1, ...)``; Eberhard et al., ICLR 2023), drawn from the episode seed;
    None for ``"white"`` (SAC's own sampling)."""
    if config.sac.exploration_noise != "pink":
        return None
    return pink_noise(seed, config.horizon)


def pink_noise(seed: int, horizon: int) -> np.ndarray:
    """ε (horizon, 3): unit-variance 1/f noise per action axis, ``colorednoise.powerlaw_psd_gaussian(1, ...)`` from
    ``seed`` (a training episode's, :func:`exploration_noise`)."""
    import colorednoise

    rng = np.random.default_rng(np.random.SeedSequence([seed, 0x70696E6B]))
    return np.asarray(colorednoise.powerlaw_psd_gaussian(1.0, (3, horizon), random_state=rng)).T


def _explore(model: SAC, obs: np.ndarray, eps: np.ndarray | None) -> np.ndarray:
    """π_RL's exploratory action: SAC's own sample (white noise), or tanh(μ + σ ⊙ ε_t) with the pink ε_t."""
    if eps is None:
        action, _ = model.predict(obs, deterministic=False)
        return np.asarray(action, dtype=np.float32)
    with torch.no_grad():
        # (log σ comes clamped to SB3's [LOG_STD_MIN, LOG_STD_MAX])
        mean, log_std, _ = model.actor.get_action_dist_params(torch.as_tensor(obs[None], dtype=torch.float32))
        u = mean + log_std.exp() * torch.as_tensor(eps[None], dtype=torch.float32)
    return np.asarray(torch.tanh(u)[0].numpy(), dtype=np.float32)


def _has_success(buffer: ExecutedActionReplayBuffer) -> bool:
    """Whether the buffer holds a success (a termination that is not a time-out: success is the only one)."""
    n = buffer.buffer_size if buffer.full else buffer.pos
    return bool(np.any(buffer.dones[:n] * (1.0 - buffer.timeouts[:n]) > 0.5))


def _hold_ent_coef(model: SAC, value: float) -> None:
    """Put log α back to log(value) (``ent_coef_hold_until_success``, before the first success)."""
    if model.log_ent_coef is not None:
        with torch.no_grad():
            model.log_ent_coef.fill_(float(np.log(value)))


def run_episode(
    model: SAC, genv: GuapoEnv, buffer: ExecutedActionReplayBuffer, seed: int, config: TrainConfig
) -> dict[str, Any]:
    """One episode, as SB3's ``collect_rollouts`` + ``train`` would run it on π_RL's decision transitions.

    Every env step is folded by :class:`DecisionTransitions` (a π_RL step and the π_MB stretch after it form one
    k-step transition, stored with its executed action and γᵏ); each stored transition is followed by
    ``gradient_steps`` SAC updates once ``learning_starts`` env steps have been taken. The episode's wall time
    (reset included), its steps and its updates' seconds go to the env's ``step_clock``.
    """
    clock, started = genv.env.step_clock, time.perf_counter()
    folder = DecisionTransitions(float(model.gamma))
    eps = exploration_noise(config, seed)
    hold = config.sac.ent_coef_hold_until_success and not _has_success(buffer)
    obs, info = genv.reset(seed=seed)
    rl_now = genv.controller.rl_active(genv.env.peg_tip_pos_world)  # α(s_0)
    steps = rl_steps = decisions = 0
    ret = 0.0
    entered_s_u = bool(info["in_S_u"])
    entered_hat = bool(info["in_S_u_hat"])
    perceived = bool(info["perception_ran"])
    while True:
        if model.num_timesteps < model.learning_starts:
            action = np.asarray(model.action_space.sample(), dtype=np.float32)  # warm-up (SB3's _sample_action)
        elif rl_now:
            action = _explore(model, obs, None if eps is None else eps[steps % len(eps)])
        else:
            action = np.zeros(3, dtype=np.float32)  # π_MB acts at s_t: the agent's proposal is not used
        new_obs, reward, terminated, truncated, info = genv.step(action)
        model.num_timesteps += 1
        steps += 1
        rl_steps += int(info["rl_active"])
        ret += reward
        entered_s_u |= bool(info["in_S_u"])
        entered_hat |= bool(info["in_S_u_hat"])
        done = terminated or truncated
        tr = folder.step(obs, info[REPLAY_ACTION_KEY], reward, new_obs, rl_acted=bool(info["rl_active"]),
                         rl_next=bool(info["rl_active_next"]), terminated=terminated, truncated=truncated)
        obs = new_obs
        rl_now = bool(info["rl_active_next"])
        if tr is not None:
            decisions += 1
            buffer.add(
                tr.obs[None], tr.next_obs[None], tr.action[None], np.array([tr.reward], dtype=np.float32),
                np.array([tr.terminated or tr.truncated], dtype=np.float32),
                [{REPLAY_ACTION_KEY: tr.action, DISCOUNT_KEY: tr.discount, "TimeLimit.truncated": tr.truncated}],
            )  # obs (1, obs_dim)
            if model.num_timesteps > model.learning_starts:
                start = time.perf_counter()
                model.train(gradient_steps=model.gradient_steps, batch_size=model.batch_size)
                clock.update += time.perf_counter() - start
                if hold:
                    _hold_ent_coef(model, config.sac.ent_coef_init)
            if hold and tr.terminated:  # the first success is in the buffer: α is learnt from now on
                hold = False
                if model.ent_coef_optimizer is not None:
                    model.ent_coef_optimizer.state.clear()
        if done:
            break
    clock.wall += time.perf_counter() - started
    clock.steps += steps
    return {
        "success": bool(terminated),
        "steps": steps,
        "rl_steps": rl_steps,
        "decisions": decisions,
        "return": ret,
        "entered_S_u": entered_s_u,
        "entered_S_u_hat": entered_hat,
        "perceived": perceived,
    }
