"""A method as the evaluation runs it (Table I, §V-B): a policy and what it does at the start of each episode.

:class:`Method` is what :func:`~guapo_robosuite.experiments.evaluation.make_method` returns for a scripted method
and :func:`~guapo_robosuite.experiments.learned_methods.load_learned_method` for a trained one; both modules import
it from here, so that neither imports the other's module to share it.
"""

from __future__ import annotations

import typing
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, Literal

from guapo_robosuite.config import MAX_COUNT, MAX_SEED, Config, setting
from guapo_robosuite.controllers.policy import Policy
from guapo_robosuite.environments.peg_in_hole import PegInHole
from guapo_robosuite.environments.perception import EnvPerception
from guapo_robosuite.perception.estimate import PoseEstimate

#: Called after each reset, before the first action: sets targets, runs perception, fills Ŝ_u.
EpisodeSetup = Callable[[PegInHole, int], None]


@dataclass
class Method:
    """A policy plus what it must do at the start of each episode.

    ``perception`` is set for methods that estimate the hole; ``last_estimate`` then holds the
    estimate of the current episode, for the trial record. ``episode_stats``, when set, returns what the
    policy gathered over the episode (the learned methods: π_RL's steps and mean |a_RL|), merged into the record.
    ``rl_steps``, when set, returns how many of this episode's actions π_RL chose so far (the learned methods; None:
    π_RL never acts), so that a trace can flag each step's controller.
    """

    name: str
    policy: Policy
    setup: EpisodeSetup
    perception: EnvPerception | None = None
    last_estimate: PoseEstimate | None = None
    episode_stats: Callable[[], dict[str, Any]] | None = None
    rl_steps: Callable[[], int] | None = None


#: Evaluation settings of the learned methods (``experiments.learned_methods``):
#:
#: * ``"fixed"``: the training box pose, the localisation carried over from training (Algorithm 1's own);
#: * ``"perceive"``: the training box pose, perception in every trial and no localisation carried over;
#: * ``"moved"``: a new box pose every trial, perception in every trial.
Setting = Literal["fixed", "perceive", "moved"]
SETTINGS: tuple[str, ...] = typing.get_args(Setting)
#: The settings that put the box back at the training pose (refused for a run trained on a moving box).
TRAINING_POSE_SETTINGS: tuple[str, ...] = ("fixed", "perceive")



@dataclass(frozen=True)
class EvaluationConfig(Config):
    """An evaluation's size and setting (Table I: 30 trials per method and seed, §V-B): the defaults of
    :func:`~guapo_robosuite.experiments.evaluation.evaluate`, of ``guapo evaluate``'s flags and of a study's
    evaluation size (``StudyPreset.eval_trials``)."""

    trials: int = setting(30, low=1, high=MAX_COUNT)
    """Trials; trial i starts from its own episode seed ``episode_seed(seed, i)`` (the paper: 30)."""
    seed: int = setting(0, low=0, high=MAX_SEED)
    """Evaluation seed (keep it apart from the training seeds)."""
    trace_trials: int = setting(3, low=0, high=MAX_COUNT)
    """The first trials whose peg-tip path is recorded (``tip_path``), trials; 0: none."""
    setting: Setting = "fixed"  # (declared last: from here on ``setting`` in this class body is the field)
    """A learned method's evaluation setting (:data:`SETTINGS`): the training box pose with the localisation carried
    over (fixed), the training box pose with perception every trial (perceive), or a new pose every trial (moved)."""


__all__ = ["SETTINGS", "TRAINING_POSE_SETTINGS", "EpisodeSetup", "EvaluationConfig", "Method", "Setting"]
