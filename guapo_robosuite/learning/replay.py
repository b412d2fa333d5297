"""A replay buffer that stores the action that was executed, not the agent's proposal (§III-C).

GUAPO adds every transition to SAC's buffer, "no matter if they come from π_MB or π_RL" (§III-C). SB3 stores the
policy's own (scaled) proposal, which for a step taken by π_MB was never executed. :class:`GuapoEnv` reports the
right action in ``info[REPLAY_ACTION_KEY]`` (normalised [-1, 1]); this buffer's :meth:`add` stores that instead, as
SB3's maintainers advise for such cases (DLR-RM/stable-baselines3#278: override ``add``).
"""

from __future__ import annotations

from typing import Any

import numpy as np
from stable_baselines3.common.buffers import ReplayBuffer

from guapo_robosuite.errors import EnvStateError
from guapo_robosuite.learning.hybrid_env import REPLAY_ACTION_KEY


class ExecutedActionReplayBuffer(ReplayBuffer):
    """SB3 ``ReplayBuffer`` whose ``add`` replaces ``action`` by ``infos[i][REPLAY_ACTION_KEY]`` for every env i.

    A transition without that key raises :class:`EnvStateError` rather than silently storing the proposal.
    """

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
        for i, info in enumerate(infos):
            if REPLAY_ACTION_KEY not in info:
                raise EnvStateError(
                    f"infos[{i}] has no {REPLAY_ACTION_KEY!r}: the env must report the executed action (use GuapoEnv)"
                )
            executed.append(np.asarray(info[REPLAY_ACTION_KEY], dtype=np.float32).reshape(self.action_dim))
        super().add(obs, next_obs, np.stack(executed), reward, done, infos)  # (n_envs, action_dim)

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
            "pos": np.array(self.pos, dtype=np.int64),
            "full": np.array(self.full, dtype=np.bool_),
            "buffer_size": np.array(self.buffer_size, dtype=np.int64),
        }

    def load_state_arrays(self, arrays: dict[str, np.ndarray]) -> None:
        """Inverse of :meth:`state_arrays`; shapes are checked by the caller (checkpoint loader)."""
        n = int(arrays["observations"].shape[0])
        for name in ("observations", "next_observations", "actions", "rewards", "dones", "timeouts"):
            getattr(self, name)[:n] = arrays[name]
        self.pos = int(arrays["pos"])
        self.full = bool(arrays["full"])
