"""A trained run as a policy for one's own loop: :func:`load_policy` (``guapo train``'s output folder).

``SAC.load`` cannot read a run: its checkpoints are pickle-free (weights, optimiser and replay files, and
meta.json), so the actor is rebuilt from the stored config (:mod:`~guapo_robosuite.experiments.learned_methods`).
:func:`load_policy` returns a :class:`TrainedPolicy`, which holds the env it acts in (a PegInHole like the one the
run was trained in, the arm recorded in meta.json, unless one is given) and runs an episode as the evaluation does:

    policy = load_policy("runs/guapo")
    obs = policy.reset(seed=0)                   # reset, then Ŝ_u for the episode (the run's ``setting``)
    while True:
        obs, reward, done, info = policy.env.step(policy.predict(obs))   # π_MB outside Ŝ_u, π_RL inside (eq. 2)
        if done:
            break

``predict`` takes the robosuite observation dict of ``env.step`` and returns the executed Δx (3,) in [-1, 1]; the RL
action is SAC's deterministic (mean) action; :meth:`TrainedPolicy.acting` says who acts at an observation, ``"MB"``
or ``"RL"``.
"""

from __future__ import annotations

import os
from collections.abc import Mapping
from typing import Any, Literal

import numpy as np
from numpy.typing import NDArray

from guapo_robosuite.compat import fresh_observations
from guapo_robosuite.environments.make import make_peg_in_hole
from guapo_robosuite.environments.peg_in_hole import PegInHole
from guapo_robosuite.experiments.learned_methods import load_learned_method, run_env_kwargs
from guapo_robosuite.experiments.method import Method
from guapo_robosuite.experiments.videos import active_controller
from guapo_robosuite.sac.checkpoint import read_meta, resolve_checkpoint


class TrainedPolicy:
    """A trained GUAPO / SAC / Residual run with the env it acts in (see the module docstring)."""

    def __init__(self, method: Method, env: PegInHole, name: str) -> None:
        self.method = method
        #: The PegInHole the policy acts in.
        self.env = env
        #: The method the run trained: ``"guapo"``, ``"sac"`` or ``"residual"``.
        self.name = name

    def reset(self, seed: int | None = None) -> dict[str, Any]:
        """Start an episode: reseed (``seed``; None keeps the env's RNG running), reset, form Ŝ_u and μ̂_hole for it
        (the training box pose and localisation in the ``"fixed"`` setting, the training pose and perception in
        ``"perceive"``, a new pose and perception in ``"moved"``). Returns the
        first observation, after the set-up (which may move the box)."""
        if seed is not None:
            self.env.reseed(seed)
        self.env.reset()
        self.method.policy.reset()
        self.method.last_estimate = None
        self.method.setup(self.env, 0 if seed is None else seed)
        return fresh_observations(self.env)

    def predict(self, obs: Mapping[str, Any]) -> NDArray[np.float64]:
        """The action for the robosuite observation ``obs``: Δx (3,) in [-1, 1]."""
        return self.method.policy.predict(obs)

    def acting(self, obs: Mapping[str, Any]) -> str:
        """Who acts at the observation ``obs``: ``"RL"`` (π_RL, α = 1 in eq. 2) or ``"MB"`` (π_MB, α = 0); SAC and
        Residual are always ``"RL"``."""
        return active_controller(self.method, obs)

    def close(self) -> None:
        """Free the env's renderers and the env."""
        self.env.close_renderers()
        self.env.close()


def load_policy(
    run: str | os.PathLike[str],
    env: PegInHole | None = None,
    setting: Literal["fixed", "perceive", "moved"] = "fixed",
    detector: str | None = None,
    **env_kwargs: Any,
) -> TrainedPolicy:
    """The trained policy of ``run`` (a ``guapo train`` folder, its latest checkpoint, or a checkpoint folder).

    Args:
        run: the run folder or a checkpoint folder.
        env: the PegInHole to act in; None makes one with the run's recorded env (its arm and task) and the wrist
            camera.
            An env with another arm than the run's is a ConfigError naming both.
        setting: ``"fixed"`` (the training box pose, the run's localisation), ``"perceive"`` (the training box pose,
            perception every episode) or ``"moved"`` (a new pose and perception every episode).
        detector: the perception of the episodes that perceive; None: the run's own.
        **env_kwargs: ``robosuite.make`` arguments for the env made here (``horizon=...``); refused with ``env``.
    """
    from guapo_robosuite.errors import ConfigError

    ckpt = resolve_checkpoint(run)
    meta = read_meta(ckpt)
    if env is not None and env_kwargs:
        raise ConfigError(f"the arguments {sorted(env_kwargs)} make a new env, but env is given: pass them to "
                          "robosuite.make for that env instead")
    made = env is None
    if env is None:
        env = make_peg_in_hole(**run_env_kwargs(meta, {"use_wrist_camera": True, **env_kwargs}))  # its arm and task
    try:
        method = load_learned_method(str(meta["method"]), ckpt, env, detector, setting)
    except BaseException:
        if made:
            env.close()
        raise
    return TrainedPolicy(method, env, str(meta["method"]))
