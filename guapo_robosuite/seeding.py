"""Per-episode seeds: one stream of independent 32-bit seeds per base seed.

Episode (or trial) i of a run with base seed s is seeded with the first word of ``SeedSequence([s, i])``; NumPy's
SeedSequence hashes its whole entropy, so the seeds of neighbouring i (and of neighbouring s) are unrelated, and a
run that restarts at episode i draws the same seed it would have drawn without the restart. The demo collection
and the evaluation both use this stream (with disjoint base seeds, see ``experiments/study/plan.py``); training tags its
stream apart (``training_episode_seed``).
"""

from __future__ import annotations

import numpy as np


def episode_seed(seed: int, episode: int) -> int:
    """The 32-bit seed of episode (trial) ``episode`` of a run with base ``seed``: ``SeedSequence([seed, episode])``."""
    return int(np.random.SeedSequence([seed, episode]).generate_state(1)[0])
