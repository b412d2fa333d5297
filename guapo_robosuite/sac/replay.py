"""SAC's replay for the switched policy of eq. 2: π_RL's decision transitions, with their executed actions (§III-C).

**The MDP that π_RL faces.** GUAPO's executed policy is π(s) = π_RL(o^l) inside Ŝ_u and π_MB(s) outside (eq. 2).
A critic trained on one-step transitions (s_t, a_t, r_t, s_{t+1}) bootstraps with π_RL(s_{t+1}) even where
s_{t+1} ∉ Ŝ_u and π_MB is the policy that acts next, and the actor is then also trained on states where only
π_MB acts. Seen from π_RL, a step that leaves Ŝ_u starts a stretch of k − 1 π_MB steps that ends at the next
state where π_RL decides again (or at the end of the episode): a temporally extended action of a semi-MDP
(Sutton, Precup & Singh 1999). Its correct backup is the k-step one

    y = R + γᵏ (1 − d) · V(s_{t+k}),   R = Σ_{i<k} γⁱ r_{t+i},   V(s) = E_{a∼π_RL}[Q(s, a) − α log π_RL(a|s)],

which SB3's SAC computes as ``rewards + (1 − dones) · discounts · next_q`` when the minibatch carries
``discounts`` (:class:`~stable_baselines3.common.type_aliases.ReplayBufferSamples`). :class:`DecisionTransitions`
folds env steps into such transitions: every step's reward enters the buffer (the π_MB steps inside the
transition that precedes them, §III-C), every stored state is one where π_RL acts (so the actor and the
temperature are trained on exactly those states), and the stored action is the one executed there. The π_MB
approach of an episode before its first π_RL decision belongs to no π_RL decision and is not stored. For the
baselines, which act everywhere, every transition is a one-step one (k = 1).

**Executed actions.** :class:`GuapoEnv` reports the executed action in π_RL's own parametrisation in
``info[REPLAY_ACTION_KEY]`` (executed / rl_action_scale, not clipped); :class:`ExecutedActionReplayBuffer` stores
that instead of the proposal, as SB3's maintainers advise (DLR-RM/stable-baselines3#278: override ``add``), and
``info[DISCOUNT_KEY]`` (γᵏ) beside it.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, cast

import numpy as np
from stable_baselines3.common.buffers import ReplayBuffer
from stable_baselines3.common.type_aliases import ReplayBufferSamples
from stable_baselines3.common.vec_env import VecNormalize

from guapo_robosuite.errors import ConfigError, EnvStateError
from guapo_robosuite.keys import REPLAY_ACTION_KEY

#: The info key holding a transition's bootstrap discount γᵏ (k env steps to the next π_RL decision).
DISCOUNT_KEY = "discount"


class ExecutedActionReplayBuffer(ReplayBuffer):
    """SB3 ``ReplayBuffer`` storing ``infos[i][REPLAY_ACTION_KEY]`` as the action and ``infos[i][DISCOUNT_KEY]``
    (default ``gamma``: a one-step transition) as the transition's discount, sampled as ``discounts``.

    A transition without the action key raises :class:`EnvStateError` rather than silently storing the proposal.
    """

    def __init__(self, *args: Any, gamma: float = 0.99, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        if isinstance(gamma, bool) or not isinstance(gamma, (int, float)) or not 0.0 < gamma < 1.0:
            raise ConfigError(f"gamma must be in (0, 1), got {gamma!r}")
        self.gamma = float(gamma)
        self.discounts = np.full((self.buffer_size, self.n_envs), self.gamma, dtype=np.float32)

    def add(
        self,
        obs: np.ndarray,
        next_obs: np.ndarray,
        action: np.ndarray,
        reward: np.ndarray,
        done: np.ndarray,
        infos: list[dict[str, Any]],
    ) -> None:
        """Store one step of ``n_envs`` transitions: obs/next_obs (n_envs, obs_dim), action (n_envs, 3), ..."""
        if len(infos) != self.n_envs:
            raise EnvStateError(f"expected {self.n_envs} infos (one per env), got {len(infos)}")
        executed = []
        discounts = []
        for i, info in enumerate(infos):
            if REPLAY_ACTION_KEY not in info:
                raise EnvStateError(
                    f"infos[{i}] has no {REPLAY_ACTION_KEY!r}: the env must report the executed action (use GuapoEnv)"
                )
            executed.append(np.asarray(info[REPLAY_ACTION_KEY], dtype=np.float32).reshape(self.action_dim))
            d = float(info.get(DISCOUNT_KEY, self.gamma))
            if not 0.0 < d < 1.0:
                raise EnvStateError(f"infos[{i}][{DISCOUNT_KEY!r}] must be a discount in (0, 1), got {d!r}")
            discounts.append(d)
        self.discounts[self.pos] = np.array(discounts, dtype=np.float32)
        super().add(obs, next_obs, np.stack(executed), reward, done, infos)  # (n_envs, action_dim)

    def _get_samples(self, batch_inds: np.ndarray, env: VecNormalize | None = None) -> ReplayBufferSamples:
        """SB3's ``ReplayBuffer._get_samples`` (same draws, same order) plus the per-transition ``discounts`` (B, 1)."""
        if self.optimize_memory_usage:
            raise ConfigError("optimize_memory_usage is not supported with per-transition discounts")
        env_indices = np.random.randint(0, high=self.n_envs, size=(len(batch_inds),))
        data = (
            self._normalize_obs(self.observations[batch_inds, env_indices, :], env),
            self.actions[batch_inds, env_indices, :],
            self._normalize_obs(self.next_observations[batch_inds, env_indices, :], env),
            (self.dones[batch_inds, env_indices] * (1 - self.timeouts[batch_inds, env_indices])).reshape(-1, 1),
            self._normalize_reward(self.rewards[batch_inds, env_indices].reshape(-1, 1), env),
            self.discounts[batch_inds, env_indices].reshape(-1, 1),
        )
        # a ReplayBuffer's observations are arrays, so _normalize_obs returns an array here (its declared return
        # type also allows a dict, for DictReplayBuffer)
        return ReplayBufferSamples(*(self.to_torch(cast(np.ndarray, x)) for x in data))

    def state_arrays(self) -> dict[str, np.ndarray]:
        """The filled part of the buffer as plain arrays (for ``np.savez``), plus ``pos`` and ``full``."""
        n = self.buffer_size if self.full else self.pos
        return {
            "observations": self.observations[:n],
            "next_observations": self.next_observations[:n],
            "actions": self.actions[:n],
            "rewards": self.rewards[:n],
            "dones": self.dones[:n],
            "timeouts": self.timeouts[:n],
            "discounts": self.discounts[:n],
            "pos": np.array(self.pos, dtype=np.int64),
            "full": np.array(self.full, dtype=np.bool_),
            "buffer_size": np.array(self.buffer_size, dtype=np.int64),
        }

    def load_state_arrays(self, arrays: dict[str, np.ndarray]) -> None:
        """Inverse of :meth:`state_arrays`; shapes are checked by the caller (checkpoint loader)."""
        n = int(arrays["observations"].shape[0])
        for name in ("observations", "next_observations", "actions", "rewards", "dones", "timeouts"):
            getattr(self, name)[:n] = arrays[name]
        self.discounts[:n] = arrays["discounts"] if "discounts" in arrays else self.gamma  # (one-step transitions)
        self.pos = int(arrays["pos"])
        self.full = bool(arrays["full"])


@dataclass
class _Pending:
    obs: np.ndarray
    action: np.ndarray
    ret: float
    discount: float
    steps: int


@dataclass(frozen=True)
class DecisionTransition:
    """One π_RL decision: (o_t, a_t executed, R = Σ_{i<k} γⁱ r_{t+i}, o_{t+k}, γᵏ, terminated, truncated), k steps."""

    obs: np.ndarray
    action: np.ndarray
    reward: float
    next_obs: np.ndarray
    discount: float
    terminated: bool
    truncated: bool
    steps: int


class DecisionTransitions:
    """Folds the env steps of one episode into π_RL's decision transitions (the semi-MDP of the module docstring).

    Call :meth:`step` after every env step with whether π_RL acted at s_t (``rl_acted``) and whether it acts at
    s_{t+1} (``rl_next``); it returns the finished transition, or None while a π_MB stretch is open. A transition
    opened by a π_RL step absorbs the rewards of the π_MB steps after it, R ← R + γᵏ r, γᵏ ← γ · γᵏ, until the
    next π_RL state, a termination (no bootstrap) or a truncation (bootstrap from the last state).
    """

    def __init__(self, gamma: float) -> None:
        if isinstance(gamma, bool) or not isinstance(gamma, (int, float)) or not 0.0 < gamma < 1.0:
            raise ConfigError(f"gamma must be in (0, 1), got {gamma!r}")
        self.gamma = float(gamma)
        self._open: _Pending | None = None

    def step(
        self,
        obs: np.ndarray,
        replay_action: np.ndarray,
        reward: float,
        next_obs: np.ndarray,
        *,
        rl_acted: bool,
        rl_next: bool,
        terminated: bool,
        truncated: bool,
    ) -> DecisionTransition | None:
        """Account for one env step (o_t, a_t, r_t, o_{t+1}); the finished decision transition, if any."""
        if rl_acted:
            if self._open is not None:  # the previous decision's stretch ended at this π_RL state
                raise EnvStateError("π_RL acted while a decision transition was open (rl_next was not reported)")
            self._open = _Pending(obs, np.asarray(replay_action, dtype=np.float32), float(reward), self.gamma, 1)
        elif self._open is not None:
            stretch = self._open
            stretch.ret += stretch.discount * float(reward)
            stretch.discount *= self.gamma
            stretch.steps += 1
        # else: π_MB's approach before the episode's first π_RL decision, part of no decision
        done = self._open
        if done is None or not (rl_next or terminated or truncated):
            return None
        self._open = None
        return DecisionTransition(done.obs, done.action, done.ret, next_obs, done.discount, bool(terminated),
                                  bool(truncated and not terminated), done.steps)
