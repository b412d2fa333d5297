"""Training GUAPO and its learning baselines (§IV-D, §V-A): Algorithm 1's outer loop, with bit-exact resume.

* :mod:`~guapo_robosuite.training.config`: :class:`TrainConfig` (the run: §IV-D's 60 iterations × 2 episodes ×
  1000 steps) composed of the switch's, perception's, π_MB's and SAC's settings (:class:`SACConfig`), and the rule
  that a resumed run keeps its checkpoint's settings.
* :mod:`~guapo_robosuite.training.build`: the env, π_MB and SB3's SAC with the executed-action replay buffer.
* :mod:`~guapo_robosuite.training.episode`: one episode of π_RL's decision transitions and SAC updates, and the
  seed each training episode is reset with.
* :mod:`~guapo_robosuite.training.progress`: ``progress.csv``, one row per iteration.
* :mod:`~guapo_robosuite.training.loop`: :func:`train`, the iterations, checkpoints and resume.
* :mod:`~guapo_robosuite.training.callbacks`: the trainer's hooks (:class:`TrainingCallback`).

This package re-exports the names callers use.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from guapo_robosuite.lazy import lazy_exports

if TYPE_CHECKING:
    from guapo_robosuite.training.build import attractor_for, build_sac, make_env
    from guapo_robosuite.training.callbacks import CallbackList, TrainingCallback
    from guapo_robosuite.training.config import MAX_SEED, SACConfig, TrainConfig
    from guapo_robosuite.training.episode import TRAIN_SEED_TAG, run_episode, training_episode_seed
    from guapo_robosuite.training.loop import TRAINING_DISTRIBUTIONS, VAE_COPY, train
    from guapo_robosuite.training.progress import PROGRESS, PROGRESS_COLUMNS

#: The re-exported names and their modules, imported on first use (:mod:`guapo_robosuite.lazy`): reading a run's
#: settings (:class:`TrainConfig`, as the CLI's flags do) imports neither torch nor SB3.
__getattr__ = lazy_exports(__name__, {
    "attractor_for": "build", "build_sac": "build", "make_env": "build",
    "CallbackList": "callbacks", "TrainingCallback": "callbacks",
    "MAX_SEED": "config", "SACConfig": "config", "TrainConfig": "config",
    "TRAIN_SEED_TAG": "episode", "run_episode": "episode", "training_episode_seed": "episode",
    "TRAINING_DISTRIBUTIONS": "loop", "VAE_COPY": "loop", "train": "loop",
    "PROGRESS": "progress", "PROGRESS_COLUMNS": "progress",
})

__all__ = [
    "MAX_SEED", "PROGRESS", "PROGRESS_COLUMNS", "TRAINING_DISTRIBUTIONS", "TRAIN_SEED_TAG", "VAE_COPY",
    "CallbackList", "SACConfig", "TrainConfig", "TrainingCallback", "attractor_for", "build_sac", "make_env",
    "run_episode", "train", "training_episode_seed",
]
