"""The pieces a training run is built from: the env (PegInHole wrapped in
:class:`~guapo_robosuite.guapo.wrapper.GuapoEnv`), π_MB (:func:`attractor_for`) and SB3's SAC with the replay buffer
of executed actions (:class:`~guapo_robosuite.sac.replay.ExecutedActionReplayBuffer`, §III-C).
"""

from __future__ import annotations

from typing import Any

import torch
from stable_baselines3 import SAC

from guapo_robosuite.controllers.attractor import Attractor
from guapo_robosuite.environments.config import PegInHoleConfig
from guapo_robosuite.environments.perception import EnvPerception
from guapo_robosuite.environments.tasks import task_attractor_config
from guapo_robosuite.guapo.wrapper import GuapoEnv
from guapo_robosuite.methods import method_spec
from guapo_robosuite.sac.replay import ExecutedActionReplayBuffer
from guapo_robosuite.training.config import TrainConfig


def make_env(config: TrainConfig, encoder: Any, box_placement: str | None = None) -> GuapoEnv:
    """PegInHole on the tier ``config.task`` with ``config.env_changes`` (:meth:`TrainConfig.env_config`) and the arm
    ``config.robot`` (wrist camera, sparse reward for GUAPO / shaped for the baselines), wrapped in :class:`GuapoEnv`."""

    from guapo_robosuite.environments.make import make_peg_in_hole

    reward_mode = method_spec(config.method).reward_mode
    env = make_peg_in_hole(
        config.env_config(),
        robots=config.robot,
        seed=config.seed,
        horizon=config.horizon,
        reward_mode=reward_mode,
        box_placement=box_placement or config.box_placement,
        use_wrist_camera=True,
    )
    perception = EnvPerception(env, config.detector, seed=config.seed, config=config.estimator)
    return GuapoEnv(env, encoder, perception, config.switch, attractor=attractor_for(config, env.config))


def attractor_for(config: TrainConfig, env_config: PegInHoleConfig) -> Attractor:
    """π_MB on the task ``env_config`` (its alignment tolerances, :func:`task_attractor_config`): the switch's gains
    (``config.attractor``, GUAPO's) where the method switches (eq. 2), or the default ones, as MB-DOPE's."""
    switches = method_spec(config.method).acts == "switch"
    return Attractor(task_attractor_config(env_config, config.attractor if switches else None))


def build_sac(config: TrainConfig, env: GuapoEnv) -> SAC:
    """SB3 SAC rebuilt from the config (the checkpoint's states are loaded into it, never unpickled)."""
    from guapo_robosuite.sac.fast_sac import FastSAC

    model = (FastSAC if config.sac.fast_update else SAC)(
        "MlpPolicy",
        env,
        learning_rate=config.sac.learning_rate,
        buffer_size=config.sac.buffer_size,
        learning_starts=config.sac.learning_starts,
        batch_size=config.sac.batch_size,
        tau=config.sac.tau,
        gamma=config.sac.gamma,
        train_freq=1,
        gradient_steps=config.sac.gradient_steps,
        replay_buffer_class=ExecutedActionReplayBuffer,
        replay_buffer_kwargs={"gamma": config.sac.gamma},
        ent_coef=f"auto_{config.sac.ent_coef_init}",
        target_entropy=config.sac.target_entropy,
        policy_kwargs={"net_arch": list(config.sac.net_arch)},
        seed=config.seed,
        device="cpu",
        verbose=0,
    )
    if method_spec(config.method).acts == "mb-plus-rl" and config.sac.residual_zero_init:
        mu = model.actor.mu  # the last layer of the actor's mean (nn.Linear)
        assert isinstance(mu, torch.nn.Linear)
        with torch.no_grad():
            mu.weight.zero_()
            mu.bias.zero_()
    return model
