"""Hooks into the GUAPO trainer (:func:`guapo_robosuite.training.train`): ``train(..., callbacks=[...])``.

The trainer runs its own loop over iterations and episodes (§IV-D's schedule; see :mod:`~guapo_robosuite.training.loop`
for why it is not SB3's ``learn()``), so SB3's :class:`~stable_baselines3.common.callbacks.BaseCallback`, whose ``_on_step`` SB3
calls from ``collect_rollouts``, has no place to be called from. :class:`TrainingCallback` is the trainer's own
hook interface instead, at the granularity of its loop. Events, in the order one call of ``train`` emits them::

    on_env_made(genv)                         once: the GuapoEnv that every episode runs in
    on_model_built(model)                     once: the SAC model, built and (on resume) restored from the checkpoint
    for each iteration i (1-based) still to run:
        for each of its episodes k (0-based over the whole run):
            on_episode_start(model, genv, k)  before the episode's reset
            on_episode_end(model, genv, k, record)
                                              after its last step and SAC update; ``record`` is the episode summary
                                              (success, steps, rl_steps, decisions, return, entered_S_u, ...)
        on_iteration_end(model, i, row)       after progress.csv and the iteration's checkpoint are written;
                                              ``row`` is the progress.csv row (:data:`~guapo_robosuite.training.progress.PROGRESS_COLUMNS`)
    on_training_end(model, summary)           once, with the dict ``train`` returns

A hook may read anything it is handed and may wrap methods *of the objects it is handed* (e.g. put a timer
around ``genv.env.render_wrist`` or ``model.train``, as ``guapo dev bench train`` does) as long as the wrapper
returns what the method returns and draws no random numbers: the trainer's determinism and bit-exact resume rest
on every RNG stream being used exactly as without callbacks. Hooks return nothing and cannot stop training
(stopping mid-iteration would leave no checkpoint of the steps taken). With no callbacks (the default) the trainer
runs exactly as it did before this interface existed.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING, Any

from guapo_robosuite.errors import ConfigError

if TYPE_CHECKING:
    from stable_baselines3 import SAC

    from guapo_robosuite.guapo.wrapper import GuapoEnv


class TrainingCallback:
    """Base class of the trainer's hooks; every method does nothing. Override the ones you need (see the module
    docstring for the order of events and what a hook may do)."""

    def on_env_made(self, genv: GuapoEnv) -> None:
        """The env is built (PegInHole wrapped in :class:`~guapo_robosuite.guapo.wrapper.GuapoEnv`)."""

    def on_model_built(self, model: SAC) -> None:
        """The SAC model is built, its logger set and, on resume, its state restored from the checkpoint."""

    def on_episode_start(self, model: SAC, genv: GuapoEnv, episode: int) -> None:
        """Episode ``episode`` (0-based over the whole run, resumed episodes included) is about to be reset."""

    def on_episode_end(self, model: SAC, genv: GuapoEnv, episode: int, record: dict[str, Any]) -> None:
        """Episode ``episode`` ended (success or horizon); ``record`` is its summary (do not mutate it)."""

    def on_iteration_end(self, model: SAC, iteration: int, row: dict[str, Any]) -> None:
        """Iteration ``iteration`` (1-based) is written to progress.csv and checkpointed; ``row`` is its row."""

    def on_training_end(self, model: SAC, summary: dict[str, Any]) -> None:
        """The run is over; ``summary`` is the dict :func:`~guapo_robosuite.training.train` returns."""


class CallbackList(TrainingCallback):
    """Several callbacks as one: each event goes to each callback, in the order given."""

    def __init__(self, callbacks: Sequence[TrainingCallback] = ()) -> None:
        if isinstance(callbacks, TrainingCallback):
            callbacks = (callbacks,)
        if not isinstance(callbacks, Sequence) or isinstance(callbacks, (str, bytes)):
            raise ConfigError(f"callbacks must be a sequence of TrainingCallback, got {type(callbacks).__name__}")
        for i, cb in enumerate(callbacks):
            if not isinstance(cb, TrainingCallback):
                raise ConfigError(f"callbacks[{i}] must be a TrainingCallback, got {type(cb).__name__}")
        self.callbacks: tuple[TrainingCallback, ...] = tuple(callbacks)

    def on_env_made(self, genv: GuapoEnv) -> None:
        for cb in self.callbacks:
            cb.on_env_made(genv)

    def on_model_built(self, model: SAC) -> None:
        for cb in self.callbacks:
            cb.on_model_built(model)

    def on_episode_start(self, model: SAC, genv: GuapoEnv, episode: int) -> None:
        for cb in self.callbacks:
            cb.on_episode_start(model, genv, episode)

    def on_episode_end(self, model: SAC, genv: GuapoEnv, episode: int, record: dict[str, Any]) -> None:
        for cb in self.callbacks:
            cb.on_episode_end(model, genv, episode, record)

    def on_iteration_end(self, model: SAC, iteration: int, row: dict[str, Any]) -> None:
        for cb in self.callbacks:
            cb.on_iteration_end(model, iteration, row)

    def on_training_end(self, model: SAC, summary: dict[str, Any]) -> None:
        for cb in self.callbacks:
            cb.on_training_end(model, summary)
