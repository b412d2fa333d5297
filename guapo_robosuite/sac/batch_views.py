"""The replay buffer as torch tensors for :func:`~guapo_robosuite.sac.fast_sac.fast_train`: zero-copy views of its
numpy arrays and a pre-allocated minibatch filled in place, with the discount of each transition (γᵏ of a k-step
decision transition of :class:`~guapo_robosuite.sac.replay.ExecutedActionReplayBuffer`, §III-C; γ otherwise).
"""

from __future__ import annotations

import weakref
from dataclasses import dataclass

import numpy as np
import torch
from stable_baselines3.common.buffers import ReplayBuffer
from torch import Tensor


@dataclass
class Batch:
    """Pre-allocated minibatch tensors, filled in place by ``index_select``."""

    observations: Tensor  # (B, obs_dim)
    actions: Tensor  # (B, act_dim)
    next_observations: Tensor  # (B, obs_dim)
    dones: Tensor  # (B, 1)
    timeouts: Tensor  # (B, 1)
    rewards: Tensor  # (B, 1)
    discounts: Tensor  # (B, 1): γ for a plain buffer, γᵏ per transition for ExecutedActionReplayBuffer


class BufferViews:
    """Zero-copy torch views of a replay buffer's numpy arrays, flattened over (position, env)."""

    def __init__(self, buffer: ReplayBuffer, gamma: float) -> None:
        self.gamma = gamma
        self.arrays = (
            buffer.observations,
            buffer.actions,
            buffer.next_observations,
            buffer.dones,
            buffer.timeouts,
            buffer.rewards,
            discounts_of(buffer, gamma),
        )
        n = buffer.buffer_size * buffer.n_envs
        self.observations = torch.from_numpy(buffer.observations).view(n, -1)
        self.actions = torch.from_numpy(buffer.actions).view(n, -1)
        self.next_observations = torch.from_numpy(buffer.next_observations).view(n, -1)
        self.dones = torch.from_numpy(buffer.dones).view(n, 1)
        self.timeouts = torch.from_numpy(buffer.timeouts).view(n, 1)
        self.rewards = torch.from_numpy(buffer.rewards).view(n, 1)
        self.discounts = torch.from_numpy(self.arrays[6]).view(n, 1)
        self.batch: Batch | None = None

    def valid_for(self, buffer: ReplayBuffer, gamma: float) -> bool:
        mine = self.arrays
        return (
            mine[0] is buffer.observations
            and mine[1] is buffer.actions
            and mine[2] is buffer.next_observations
            and mine[3] is buffer.dones
            and mine[4] is buffer.timeouts
            and mine[5] is buffer.rewards
            and (mine[6] is buffer.discounts if hasattr(buffer, "discounts") else self.gamma == gamma)
        )

    def sample(self, flat_indices: Tensor) -> Batch:
        """Gather rows ``flat_indices`` (B,) int64 into the pre-allocated batch (reallocated when B changes)."""
        b = int(flat_indices.shape[0])
        if self.batch is None or self.batch.rewards.shape[0] != b:
            self.batch = Batch(
                *(
                    torch.empty((b, src.shape[1]), dtype=src.dtype)
                    for src in (
                        self.observations,
                        self.actions,
                        self.next_observations,
                        self.dones,
                        self.timeouts,
                        self.rewards,
                        self.discounts,
                    )
                )
            )
        out = self.batch
        torch.index_select(self.observations, 0, flat_indices, out=out.observations)
        torch.index_select(self.actions, 0, flat_indices, out=out.actions)
        torch.index_select(self.next_observations, 0, flat_indices, out=out.next_observations)
        torch.index_select(self.dones, 0, flat_indices, out=out.dones)
        torch.index_select(self.timeouts, 0, flat_indices, out=out.timeouts)
        torch.index_select(self.rewards, 0, flat_indices, out=out.rewards)
        torch.index_select(self.discounts, 0, flat_indices, out=out.discounts)
        return out


def discounts_of(buffer: ReplayBuffer, gamma: float) -> np.ndarray:
    """The buffer's per-transition discounts (ExecutedActionReplayBuffer), else γ for every (one-step) transition."""
    d = getattr(buffer, "discounts", None)
    if isinstance(d, np.ndarray) and d.shape == buffer.rewards.shape and d.dtype == np.float32:
        return d
    return np.full(buffer.rewards.shape, gamma, dtype=np.float32)


_VIEWS: weakref.WeakKeyDictionary[ReplayBuffer, BufferViews] = weakref.WeakKeyDictionary()


def views_of(buffer: ReplayBuffer, gamma: float) -> BufferViews:
    """The views of ``buffer`` with discount ``gamma``, made once per buffer (rebuilt if its arrays were replaced)."""
    views = _VIEWS.get(buffer)
    if views is None or not views.valid_for(buffer, gamma):
        views = BufferViews(buffer, gamma)
        _VIEWS[buffer] = views
    return views
