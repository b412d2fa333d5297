"""The one policy interface of the package.

Every policy (the scripted model-based baselines of paper §V-A, the RL policy π_RL, and the GUAPO
switch π = (1 − α(s))·π_MB + α(s)·π_RL of paper Eq. 2) implements :class:`Policy`: the runner calls
``reset()`` at the start of each episode and ``predict(obs)`` once per 20 Hz control step.

Actions are robosuite ``OSC_POSITION`` deltas: shape (3,), float64, each entry in [-1, 1], where 1.0
asks the end effector to move by the controller's output scale (0.05 m on the Panda) along that
world axis.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Protocol, runtime_checkable

import numpy as np
from numpy.typing import NDArray

#: An observation: robosuite-style dict of named arrays (e.g. ``"peg_tip_pos"`` → (3,) metres, world).
Observation = Mapping[str, NDArray[np.float64]]


@runtime_checkable
class Policy(Protocol):
    """A policy over normalised end-effector position deltas.

    ``isinstance(obj, Policy)`` checks only that both methods exist (runtime_checkable Protocol).
    """

    def reset(self) -> None:
        """Prepare for a new episode (called once before the first ``predict`` of each episode)."""
        ...

    def predict(self, obs: Mapping[str, NDArray[np.float64]]) -> NDArray[np.float64]:
        """The action for observation ``obs``: shape (3,), float64, entries in [-1, 1]."""
        ...
