"""Trained GUAPO / SAC / Residual policies as ``experiments.evaluation.Method`` objects (Table I, §V-B).

:func:`load_learned_method` reads a training run (or one of its checkpoints), rebuilds the SAC actor from the
stored config and weights (no pickle), and returns a ``Method`` whose

* ``policy.predict(obs)`` takes the robosuite observation dict of ``env.step`` and applies the same switch as in
  training (:class:`~guapo_robosuite.guapo.switch.HybridController`; eq. 2 for GUAPO), encoding the wrist
  image with the run's frozen β-VAE only when π_RL acts; the RL action is the deterministic (mean) SAC action;
* ``setup(env, episode_seed)`` forms Ŝ_u and μ̂_hole for the episode, in one of two settings:

  - ``"fixed"`` (the paper's set-up): the box is put back at the training pose (read from the checkpoint; the
    episode's reset drew a pose from the evaluation seed, which is overridden) and the localisation carries over
    from training: a GUAPO run that closed the loop uses Ŝ_u = S_u(ĥ) without perception; otherwise perception
    runs (reseeded with the episode seed). The first observation was rendered before the box was moved back; the
    tip starts ≥ 30 cm from the hole, so for GUAPO that first step is π_MB's anyway.
  - ``"perceive"``: the training box pose, as ``"fixed"``, but no localisation is carried over: perception runs in
    every episode (reseeded with the episode seed) and Ŝ_u is the detector's estimate, as on a new pose. This is
    where π_RL has to search Ŝ_u on the pose it trained on.
  - ``"moved"``: a new random box pose every episode (the evaluation's own), perception every episode, no
    localisation carried over.

The env must render the wrist camera (``use_wrist_camera=True``) or the policy renders it itself on demand.
"""

from __future__ import annotations

import json
from collections.abc import Mapping
from pathlib import Path
from typing import Any, Literal

import numpy as np
from gymnasium import spaces
from numpy.typing import NDArray
from stable_baselines3.sac.policies import SACPolicy

from guapo_robosuite.controllers.attractor import Attractor
from guapo_robosuite.environments.peg_in_hole import PegInHole
from guapo_robosuite.environments.perception import DETECTORS, EnvPerception
from guapo_robosuite.environments.tasks import task_name_of
from guapo_robosuite.errors import ConfigError, DataFileError
from guapo_robosuite.experiments.method import SETTINGS, TRAINING_POSE_SETTINGS, Method
from guapo_robosuite.guapo.switch import (
    HybridController,
    HybridEnvConfig,
    LatentEncoder,
    Localization,
    mode_spec,
    observation_dim,
    start_episode,
)
from guapo_robosuite.io.provenance import file_sha256
from guapo_robosuite.keys import PEG_TIP_KEY, WRIST_IMAGE_KEY
from guapo_robosuite.sac.checkpoint import (
    STATE,
    check_trained_env,
    load_into_policy,
    read_meta,
    resolve_checkpoint,
    trained_env,
)
from guapo_robosuite.training import TrainConfig, attractor_for
from guapo_robosuite.training.config import recorded_train_config


class HybridPolicy:
    """A trained learner behind the ``Policy`` protocol: ``predict(robosuite obs) -> action (3,) in [-1, 1]``."""

    def __init__(
        self,
        actor: SACPolicy,
        encoder: LatentEncoder,
        env: PegInHole,
        switch: HybridEnvConfig,
        attractor: Attractor | None = None,
    ) -> None:
        """``switch``: the trained run's switch settings (its mode, π_RL's action range, ``TrainConfig.switch``)."""
        self.controller = HybridController(switch.for_env(env.config), attractor)  # the task's π_RL range if None
        self.actor = actor
        self.encoder = encoder
        self.env = env
        self.rl_steps = 0
        self._rl_abs_sum = np.zeros(3)  # (3,) Σ |a_RL| over this episode's RL steps

    @property
    def mode(self) -> str:
        return self.controller.mode

    def set_localization(self, loc: Localization) -> None:
        """Ŝ_u and μ̂_hole for the coming episode."""
        self.controller.set_localization(loc)

    def reset(self) -> None:
        """New episode: the switch is stateless; the RL-step counter and action sums restart."""
        self.rl_steps = 0
        self._rl_abs_sum = np.zeros(3)

    def episode_stats(self) -> dict[str, Any]:
        """This episode's ``rl_steps`` and ``rl_action_abs_mean``: mean |a_RL| per world axis (x, y, z) of the
        deterministic SAC action, in [0, 1] (None without RL steps). A π_RL that never found the hole tends to
        saturate sideways (|a| near 1), which carries the peg to the edge of Ŝ_u, where π_MB takes over."""
        mean = None if self.rl_steps == 0 else (self._rl_abs_sum / self.rl_steps).tolist()
        return {"rl_steps": self.rl_steps, "rl_action_abs_mean": mean}

    def predict(self, obs: Mapping[str, NDArray[np.float64]]) -> NDArray[np.float64]:
        """Eq. 2 (GUAPO) / a_RL (SAC) / clip(a_MB + a_RL) (Residual) with the deterministic SAC action."""
        tip = np.asarray(obs[PEG_TIP_KEY], dtype=np.float64)  # (3,) world metres
        if not self.controller.rl_active(tip):
            executed, _, _ = self.controller.act(tip, np.zeros(3))  # π_MB; no need to encode the image
            return executed
        full: Mapping[str, Any] = obs
        if WRIST_IMAGE_KEY not in obs:
            full = {**obs, WRIST_IMAGE_KEY: self.env.render_wrist()}
        o = self.controller.observation(self.encoder, full, tip)  # (71,) or (74,)
        a_rl, _ = self.actor.predict(o, deterministic=True)
        a_rl = np.asarray(a_rl, dtype=np.float64).reshape(3)  # (3,) in [-1, 1]
        executed, _, _ = self.controller.act(tip, a_rl)
        self.rl_steps += 1
        self._rl_abs_sum += np.abs(a_rl)
        return np.asarray(executed, dtype=np.float64)


def load_actor(config: TrainConfig, ckpt_dir: Path, obs_dim: int) -> SACPolicy:
    """The SACPolicy built from ``config`` with the checkpoint's weights, in eval mode."""
    lr = config.sac.learning_rate
    policy = SACPolicy(
        spaces.Box(-np.inf, np.inf, shape=(obs_dim,), dtype=np.float32),
        spaces.Box(-1.0, 1.0, shape=(3,), dtype=np.float32),
        lambda _: lr,
        net_arch=list(config.sac.net_arch),
    )
    load_into_policy(policy, ckpt_dir)
    policy.set_training_mode(False)
    return policy


def _checkpoint_config(checkpoint_dir: str | Path, name: str) -> TrainConfig:
    ckpt = resolve_checkpoint(checkpoint_dir)
    try:
        return recorded_train_config(read_meta(ckpt, name)["config"])
    except (ConfigError, TypeError) as exc:
        raise DataFileError(f"{str(ckpt / 'meta.json')!r}: invalid config: {exc}") from exc


def checkpoint_task(checkpoint_dir: str | Path, name: str) -> str:
    """The task tier the run ``name`` in ``checkpoint_dir`` was trained on (``TrainConfig.task``, in meta.json; a
    meta.json naming none is ``loose``'s: :func:`~guapo_robosuite.training.config.recorded_train_config`)."""
    return _checkpoint_config(checkpoint_dir, name).task


def checkpoint_env_kwargs(checkpoint_dir: str | Path, name: str) -> dict[str, Any]:
    """The env the run ``name`` in ``checkpoint_dir`` was trained in, as ``make_peg_in_hole`` keywords: its tier
    (:func:`checkpoint_task`) and its ``TrainConfig.env_changes``."""
    config = _checkpoint_config(checkpoint_dir, name)
    return {"task": config.task, **config.env_changes}


def run_env_kwargs(meta: Mapping[str, Any], env_kwargs: Mapping[str, Any]) -> dict[str, Any]:
    """The ``make_peg_in_hole`` keywords of an env for the run whose meta.json is ``meta``: the env it recorded (its
    arm), its task tier (``TrainConfig.task``; ``loose`` where none is recorded) and ``env_changes`` unless
    ``env_kwargs`` give a task or a ``task_config``, then ``env_kwargs``."""
    config = recorded_train_config(meta.get("config") or {})
    task = {} if "task" in env_kwargs or "task_config" in env_kwargs else {"task": config.task, **config.env_changes}
    return {**trained_env(dict(meta)), **task, **env_kwargs}


def load_learned_method(
    name: str,
    checkpoint_dir: str | Path,
    env: PegInHole,
    detector: str | None = None,
    setting: Literal["fixed", "perceive", "moved"] = "fixed",
    encoder: LatentEncoder | None = None,
) -> Method:
    """The trained ``name`` (``guapo``, ``sac`` or ``residual``) from a run folder or checkpoint folder.

    Args:
        name: the method; a checkpoint of another method raises :class:`DataFileError` naming meta.json.
            An ``env`` other than the one the run was trained in (its arm, recorded in meta.json) raises
            :class:`ConfigError` naming both.
        checkpoint_dir: the training output folder (its latest checkpoint is used) or a checkpoint folder.
        env: the evaluation PegInHole env (perception renders its workspace camera).
        detector: ``"learned"`` or ``"simulated"`` perception for the episodes that perceive; ``None`` (the default)
            is the detector the run was trained with (``TrainConfig.detector``, stored in the checkpoint's meta.json).
        setting: ``"fixed"`` (training box pose, localisation carried over), ``"perceive"`` (training box pose,
            perception every episode) or ``"moved"`` (see module docstring).
        encoder: override the run's β-VAE (default: the run's ``vae.pt``, checked against its SHA-256).
    """
    spec = mode_spec(name)
    if detector is not None and detector not in DETECTORS:
        raise ConfigError(f"detector must be one of {DETECTORS}, got {detector!r}")
    if setting not in SETTINGS:
        raise ConfigError(f"setting must be one of {SETTINGS}, got {setting!r}")
    ckpt = resolve_checkpoint(checkpoint_dir)
    meta = read_meta(ckpt, name)
    check_trained_env(meta, {"robots": env.arm_spec.name}, ckpt)  # e.g. a Panda's π_RL on a UR5e: refused here
    try:
        config = recorded_train_config(meta["config"])
    except (ConfigError, TypeError) as exc:
        raise DataFileError(f"{str(ckpt / 'meta.json')!r}: invalid config: {exc}") from exc
    if task_name_of(env.config) != config.task:
        raise ConfigError(f"{str(ckpt)!r} was trained on the task {config.task!r}, but the evaluation env is the task "
                          f"{task_name_of(env.config)!r}: evaluate it on {config.task!r} (the default for a checkpoint)")
    changed = {k: v for k, v in config.env_changes.items() if getattr(env.config, k) != v}
    if changed:
        raise ConfigError(f"{str(ckpt)!r} was trained with the env changes {changed}, which the evaluation env lacks "
                          f"({ {k: getattr(env.config, k) for k in changed} }): make it with them (the default for a "
                          "checkpoint)")
    if detector is None:
        detector = config.detector  # the run's own perception (meta.json's TrainConfig)
    if encoder is None:
        encoder = _run_encoder(ckpt, meta)
    obs_dim = observation_dim(name, int(encoder.latent_dim))
    if meta.get("observation_dim") != obs_dim:
        raise DataFileError(f"{str(ckpt / 'meta.json')!r}: observation_dim {meta.get('observation_dim')} != {obs_dim}")
    actor = load_actor(config, ckpt, obs_dim)
    trained_loc, box_pose = _trained_state(ckpt)
    if setting in TRAINING_POSE_SETTINGS and box_pose is None:
        raise ConfigError(f"{str(ckpt)!r} was trained with box_placement='random': only setting='moved' applies "
                          f"(setting={setting!r} needs a training box pose)")
    policy = HybridPolicy(actor, encoder, env, config.switch, attractor=attractor_for(config, env.config))
    method = Method(f"{name}", policy, lambda env, seed: None, perception=EnvPerception(env, detector, config=config.estimator),
                    episode_stats=policy.episode_stats, rl_steps=lambda: policy.rl_steps)

    def setup(env: PegInHole, episode_seed: int) -> None:
        belief = Localization()
        if setting in TRAINING_POSE_SETTINGS:
            assert box_pose is not None
            env.set_box_pose(np.array(box_pose[:3]), float(box_pose[3]))
            if setting == "fixed" and spec.loop_closure:
                belief = trained_loc  # kept while the box is at the training pose
        assert method.perception is not None
        loc, estimate = start_episode(env, belief, method.perception, perception_seed=episode_seed)
        if estimate is not None:
            method.last_estimate = estimate
        policy.set_localization(loc)

    method.setup = setup
    return method


def _run_encoder(ckpt: Path, meta: Mapping[str, Any]) -> LatentEncoder:
    """The run's own β-VAE (its copy beside the checkpoints, ``meta["vae_file"]``), if its SHA-256 is the one
    meta.json recorded; otherwise :class:`DataFileError` naming the file."""
    from guapo_robosuite.vae.frozen import FrozenEncoder

    vae = ckpt.parent.parent / str(meta.get("vae_file", "vae.pt"))
    if not vae.is_file():
        raise DataFileError(f"{str(vae)!r}: the run's β-VAE copy is missing")
    if file_sha256(vae) != meta.get("vae_sha256"):
        raise DataFileError(f"{str(vae)!r}: SHA-256 differs from the one recorded in {str(ckpt / 'meta.json')!r}")
    return FrozenEncoder.load(vae)


def _trained_state(ckpt: Path) -> tuple[Localization, list[float] | None]:
    """(the localisation the run ended with, its training box pose ``[x, y, z, yaw]`` in the world frame, metres
    and radians, or None for a run trained on a new pose every episode) from the checkpoint's trainer state."""
    state_path = ckpt / STATE
    try:
        state: dict[str, Any] = json.loads(state_path.read_text())
        trained_loc = Localization.from_dict(state["localization"])
        box_pose: list[float] | None = state.get("box_pose")
    except (OSError, ValueError, KeyError, ConfigError) as exc:
        raise DataFileError(f"{str(state_path)!r}: malformed trainer state: {exc}") from exc
    return trained_loc, box_pose


def fixed_carries_localisation(checkpoint_dir: str | Path, name: str) -> bool:
    """Whether the ``"fixed"`` setting of run ``name`` differs from ``"perceive"``: only a method with loop closure
    (GUAPO, Algorithm 1) whose training ended with the goal localised carries ĥ over. For every other run both
    settings put the box at the training pose and perceive at every reset with the episode's seed (the belief
    handed to :func:`~guapo_robosuite.guapo.switch.start_episode` is not localised, and an evaluation episode's
    success does not carry over), so they are the same episodes."""
    ckpt = resolve_checkpoint(checkpoint_dir)
    read_meta(ckpt, name)  # the run is of this method
    trained_loc, _ = _trained_state(ckpt)
    return mode_spec(name).loop_closure and trained_loc.goal_localized
