"""Training GUAPO and its learning baselines (§IV-D, §V-A): ``guapo train --method guapo|sac|residual ...``.

The paper's schedule (§IV-D): 60 iterations × 2 episodes × at most 1000 steps (20 Hz), episodes ending at success.
Each env step applies the switch of eq. 2 (:class:`~guapo_robosuite.guapo.hybrid_env.GuapoEnv`); where π_RL
acts next, the 64×64 wrist image is rendered and encoded once with the frozen β-VAE (§IV-C). Steps are folded into π_RL's decision transitions
(:class:`~guapo_robosuite.sac.replay.DecisionTransitions`: a π_RL step and the π_MB stretch after it form one
k-step transition with discount γᵏ, so every reward enters the buffer and the critic bootstraps only at states where
π_RL acts), stored with the *executed* action (§III-C,
:class:`~guapo_robosuite.sac.replay.ExecutedActionReplayBuffer`); each stored transition is followed by
``gradient_steps`` SAC updates once ``learning_starts`` env steps have been taken.

The loop is written here, not SB3's ``learn()``: ``learn`` counts steps, not episodes, and its callback can only
stop it *before* a transition is stored; this loop calls the same pieces (``predict``, the warm-up
``action_space.sample()``, ``ReplayBuffer.add``, ``SAC.train``) in the same order as SB3's ``collect_rollouts``.
In place of SB3's callbacks, ``train(..., callbacks=[...])`` takes the trainer's own hooks
(:class:`~guapo_robosuite.callbacks.TrainingCallback`: env made, model built, episode start/end, iteration
end, training end; ``guapo dev bench train`` times the training step's pieces with them).

Output folder ``DIR``::

    vae.pt            a copy of the frozen β-VAE used (the run is self-contained; SHA-256 in meta.json)
    progress.csv      one row per iteration (see :data:`PROGRESS_COLUMNS`)
    tb/               TensorBoard logs (SAC losses, entropy coefficient, per-iteration metrics)
    checkpoints/...   the latest checkpoint (every iteration; the last one is the final state), see sac/checkpoint.py
    latest.json       pointer to it

**Resume.** Checkpoints are taken at iteration boundaries (no episode in flight) and hold every state that the
future depends on: networks, optimisers, log α, the replay buffer, step/update counters, localisation, and the RNG
states of numpy (replay sampling), python, torch (SAC's action sampling) and the action space (warm-up actions).
The env and perception streams are re-derived instead: episode k is reset with the seed
:func:`training_episode_seed` (seed, k) (perception noise, and the box pose when it is placed at random), and a
fixed box is placed from ``seed`` itself. With torch's deterministic algorithms and a fixed thread count, a resumed
run therefore reproduces the uninterrupted run bit for bit (tests/test_training.py checks progress.csv and the
final parameters).

**SAC hyper-parameters** (the paper gives none; chosen on training seeds only; see :class:`TrainConfig`):
``learning_starts=1000`` (one full episode of warm-up data; for GUAPO most of it is π_MB's approach, which is cheap
guidance, and uniform random actions inside Ŝ_u, the exploration that can find the hole), ``batch_size=256``,
one gradient step per stored decision transition (the UTD ratio of SAC; more would multiply the ~17 ms update cost),
``buffer_size=120_000`` (the whole 120-episode budget: nothing is ever overwritten), ``gamma=0.99`` (a 100-step
effective horizon, longer than a typical insertion phase inside Ŝ_u, which matters with the −1 per step reward),
the learnt entropy coefficient with target −dim(A) = −3 started at α = 0.1 instead of SB3's 1.0 (with rewards of
magnitude ≤ 1 per step, α = 1 makes the first thousands of updates pure entropy maximisation) and held there until
the first success is in the buffer (``ent_coef_hold_until_success``: with −1 on every step and an entropy above the target, the automatic
tuning otherwise lowers α steadily before anything rewarding has been found), τ = 0.005,
lr = 3e-4 and the 2-layer 256-unit MLP of §IV-C for actor and critics.
"""

from __future__ import annotations

import csv
import io
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, ClassVar, Literal

import numpy as np
import torch
from stable_baselines3 import SAC
from stable_baselines3.common.logger import configure
from tqdm import tqdm

from guapo_robosuite.callbacks import CallbackList, TrainingCallback
from guapo_robosuite.config import Config, setting
from guapo_robosuite.controllers.attractor import Attractor, AttractorConfig
from guapo_robosuite.environments.perception import EnvPerception
from guapo_robosuite.errors import ConfigError, DataFileError, OutputExistsError
from guapo_robosuite.guapo.hybrid_env import (
    REPLAY_ACTION_KEY,
    GuapoEnv,
    HybridEnvConfig,
    Localization,
    Mode,
    box_pose_of,
)
from guapo_robosuite.io.atomic import atomic_write_bytes, remove_stale_temp_files
from guapo_robosuite.io.provenance import file_sha256, versions
from guapo_robosuite.io.resume import check_identity, decide_start
from guapo_robosuite.perception.estimate import EstimatorConfig
from guapo_robosuite.sac.checkpoint import (
    CHECKPOINTS_DIR,
    LATEST,
    read_meta,
    resolve_checkpoint,
    restore_sac,
    save_checkpoint,
)
from guapo_robosuite.sac.replay import DISCOUNT_KEY, DecisionTransitions, ExecutedActionReplayBuffer

VAE_COPY = "vae.pt"
PROGRESS = "progress.csv"
#: Columns of progress.csv; the wall-time columns are the only ones that differ between identical runs.
PROGRESS_COLUMNS: tuple[str, ...] = (
    "iteration",
    "episodes",
    "env_steps",
    "success",
    "steps_to_success",
    "entered_S_u",
    "entered_S_u_hat",
    "rl_fraction",
    "goal_localized",
    "perception_runs",
    "mean_return",
    "wall_time_s",
    "total_wall_time_s",
)
#: The libraries whose versions a checkpoint's meta.json records.
TRAINING_DISTRIBUTIONS = ("guapo_robosuite", "stable_baselines3", "torch", "numpy", "gymnasium", "robosuite", "mujoco")
#: The largest training seed: SB3's ``set_random_seed`` seeds numpy's legacy generator, which takes 32 bits.
MAX_SEED = 2**32 - 1
#: Mixed into the training episode seeds so they never coincide with ``evaluation.episode_seed(seed, trial)``.
TRAIN_SEED_TAG = 0x67756170


def training_episode_seed(seed: int, episode: int) -> int:
    """The 32-bit seed of training episode ``episode`` (perception noise; box pose when placed at random)."""
    return int(np.random.SeedSequence([seed, TRAIN_SEED_TAG, episode]).generate_state(1)[0])


@dataclass(frozen=True)
class SACConfig(Config):
    """SAC's settings (the paper gives none; chosen on training seeds only, see the module docstring)."""

    learning_starts: int = setting(1000, low=0)
    """Env steps of uniform random agent actions before SAC updates start, steps."""
    batch_size: int = setting(256, low=1)
    """SAC minibatch size, transitions."""
    gradient_steps: int = setting(1, low=1)
    """SAC updates per env step (update-to-data ratio)."""
    buffer_size: int = setting(120_000, low=1)
    """Replay capacity, transitions (default: the whole 60 × 2 × 1000-step budget)."""
    gamma: float = setting(0.99, low=0.0, low_open=True, high=1.0, high_open=True)
    """Discount factor per 20 Hz step, dimensionless."""
    tau: float = setting(0.005, low=0.0, low_open=True, high=1.0)
    """Polyak coefficient of the target critics, dimensionless."""
    learning_rate: float = setting(3e-4, low=0.0, low_open=True)
    """Adam learning rate of actor, critics and entropy coefficient."""
    ent_coef_init: float = setting(0.1, low=0.0, low_open=True)
    """Initial value of SAC's learnt entropy coefficient α."""
    target_entropy: float = -3.0
    """SAC's entropy target, nats (−dim(A) for the 3-D Δx action)."""
    net_arch: tuple[int, ...] = setting((256, 256), low=1)
    """Hidden layer widths of the actor and critic MLPs (§IV-C: a 2-layer MLP)."""
    residual_zero_init: bool = True
    """Residual only: zero the actor's mean layer so the initial residual mean is 0 (as RPL does)."""
    ent_coef_hold_until_success: bool = True
    """Hold SAC's temperature α at ``ent_coef_init`` until the buffer holds a success, then learn it as usual
    (Haarnoja et al. 2018's automatic tuning). With −1 on every step and no reward yet, the automatic tuning drives
    α toward 0 and the policy toward a deterministic action before anything has been found; False is SB3's
    default (learn α from the first update)."""
    exploration_noise: Literal["white", "pink"] = "pink"
    """How π_RL's exploratory actions are drawn: ``"white"`` is SAC's own tanh(μ + σ ⊙ ε) with ε i.i.d. per step
    (the paper's SAC); ``"pink"`` draws ε from a 1/f (pink) noise sequence per episode and action axis (Eberhard et
    al., ICLR 2023), so exploratory steps are correlated in time and the tip sweeps across Ŝ_u instead of jittering
    in place. The SAC update is unchanged. The measurements behind the default are in docs/results/learning_fixes.md."""
    fast_update: bool = True
    """Run SAC's gradient update through :func:`~guapo_robosuite.sac.fast_sac.fast_train`: SB3's maths with
    fewer Python-level tensor ops and a fused Adam (parameters agree with SB3's update to ~1e-8; with
    ``fused_adam=False`` bit for bit). False uses SB3's own ``SAC.train``."""


#: Where the keys of the flat TrainConfig layout (written before the configs were composed: checkpoints'
#: meta.json, study jobs' ``train_config``) live now; :meth:`Config.from_dict` moves them.
_FLAT_TRAIN_KEYS: dict[str, tuple[str, ...]] = {
    "loop_closure": ("switch", "loop_closure"),
    "rl_action_scale": ("switch", "rl_action_scale"),
    "perception_covariance_scale": ("estimator", "covariance_scale"),
    "attractor_funnel_slope": ("attractor", "funnel_slope"),
    **{name: ("sac", name) for name in (
        "learning_starts", "batch_size", "gradient_steps", "buffer_size", "gamma", "tau", "learning_rate",
        "ent_coef_init", "target_entropy", "net_arch", "residual_zero_init", "ent_coef_hold_until_success",
        "exploration_noise", "fast_update")},
}


@dataclass(frozen=True)
class TrainConfig(Config):
    """One training run (defaults: the paper's schedule, §IV-D), holding the configs of its parts.

    ``from_dict`` also reads the flat layout of files written before the parts were nested (``rl_action_scale``,
    ``attractor_funnel_slope``, ``gamma``, ...: :data:`_FLAT_TRAIN_KEYS`).
    """

    LEGACY_KEYS: ClassVar[Mapping[str, tuple[str, ...]]] = _FLAT_TRAIN_KEYS

    method: Mode = "guapo"
    """Which learner: GUAPO (switch, sparse reward), SAC (RL everywhere) or Residual (a_MB + a_RL), §V-A."""
    vae_path: str = ""
    """Path of the frozen β-VAE checkpoint (``guapo train-vae``), copied into the run folder; ``""``: the encoder
    shipped with the package (:func:`guapo_robosuite.models.default_vae_path`)."""
    detector: Literal["learned", "simulated"] = "learned"
    """Perception at reset: the trained keypoint CNN (DOPE stand-in) or the simulated detector."""
    iterations: int = setting(60, low=1)
    """Training iterations; a checkpoint is written after each (§IV-D: 60)."""
    episodes_per_iteration: int = setting(2, low=1)
    """Episodes per iteration (§IV-D: 2)."""
    horizon: int = setting(1000, low=1)
    """Maximum steps per episode at 20 Hz; an episode also ends at success (§IV-D: 1000)."""
    seed: int = setting(0, low=0, high=MAX_SEED)
    """Training seed (networks, replay sampling, perception noise, box pose); at most 2**32 - 1, the seeds SB3's
    ``set_random_seed`` (numpy's legacy seeding) takes. Keep it apart from evaluation seeds."""
    box_placement: Literal["fixed", "random"] = "fixed"
    """'fixed': one box pose for the whole run (the paper's set-up, where loop closure pays off); 'random': a new
    pose every episode (localisation is then forgotten at every reset)."""
    torch_threads: int = setting(1, low=1)
    """torch CPU threads (1 measured fastest for these small nets on a shared 2-core machine)."""
    switch: HybridEnvConfig = HybridEnvConfig(observe_mb_steps=False)
    """The switch of eq. 2 (:class:`HybridEnvConfig`: loop closure, π_RL's action range). Its ``mode`` is always
    ``method`` (set from it). ``observe_mb_steps`` is off: π_MB's steps are folded into decision transitions, so no
    frame is needed there."""
    estimator: EstimatorConfig = EstimatorConfig()
    """Perception's pose estimator (:class:`EstimatorConfig`); ``covariance_scale`` 1.0 is the paper's method,
    smaller values tighten Ŝ_u (choose on training renders, keeping coverage of S_u)."""
    attractor: AttractorConfig = AttractorConfig(funnel_slope=0.2)
    """GUAPO only: π_MB (:class:`AttractorConfig`), with a shallower approach cone (``funnel_slope`` 0.2) than the
    scripted MB baselines' 2.0, whose steep funnel re-centres a knocked peg by lifting it. For GUAPO, π_MB mostly
    re-captures exploratory steps that left Ŝ_u, and a steep cone lifts them to the top of Ŝ_u, away from the
    opening; ``guapo dev explore --funnel-slope 2.0`` against the default measures it (docs/results.md). The
    baselines (SAC, Residual) use the default :class:`AttractorConfig`, as MB-DOPE does."""
    sac: SACConfig = SACConfig()
    """SAC's settings (:class:`SACConfig`)."""

    def check(self) -> None:
        if self.switch.mode != self.method:  # the switch's mode is the run's method, never another one
            object.__setattr__(self, "switch", self.switch.replace(mode=self.method))


# ------------------------------------------------------------------------------------------------
# building the pieces
# ------------------------------------------------------------------------------------------------
def make_env(config: TrainConfig, encoder: Any, box_placement: str | None = None) -> GuapoEnv:
    """PegInHole (wrist camera, sparse reward for GUAPO / shaped for the baselines) wrapped in :class:`GuapoEnv`."""

    from guapo_robosuite.environments.make import make_peg_in_hole

    reward_mode = "sparse" if config.method == "guapo" else "shaped"
    env = make_peg_in_hole(
        seed=config.seed,
        horizon=config.horizon,
        reward_mode=reward_mode,
        box_placement=box_placement or config.box_placement,
        use_wrist_camera=True,
    )
    perception = EnvPerception(env, config.detector, seed=config.seed, config=config.estimator)
    return GuapoEnv(env, encoder, perception, config.switch, attractor=attractor_for(config))


def attractor_for(config: TrainConfig) -> Attractor | None:
    """GUAPO's π_MB (``config.attractor``); None (the default attractor, as MB-DOPE's) for the baselines."""
    if config.method != "guapo":
        return None
    return Attractor(config.attractor)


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
    if config.method == "residual" and config.sac.residual_zero_init:
        mu = model.actor.mu  # the last layer of the actor's mean (nn.Linear)
        assert isinstance(mu, torch.nn.Linear)
        with torch.no_grad():
            mu.weight.zero_()
            mu.bias.zero_()
    return model


def _write_progress(out: Path, rows: list[dict[str, Any]]) -> None:
    buf = io.StringIO()
    writer = csv.DictWriter(buf, fieldnames=list(PROGRESS_COLUMNS), lineterminator="\n")
    writer.writeheader()
    for row in rows:
        writer.writerow({k: "" if row.get(k) is None else row[k] for k in PROGRESS_COLUMNS})
    atomic_write_bytes(out / PROGRESS, buf.getvalue().encode())


def _flat_fields(values: Mapping[str, Any], prefix: str = "") -> dict[str, Any]:
    """Nested config dicts as one level of dotted names (``{"sac": {"gamma": g}}`` → ``{"sac.gamma": g}``)."""
    out: dict[str, Any] = {}
    for k, v in values.items():
        out.update(_flat_fields(v, f"{prefix}{k}.") if isinstance(v, Mapping) else {f"{prefix}{k}": v})
    return out


def _resume_identity(saved: Mapping[str, Any], path: Path) -> dict[str, Any]:
    """A checkpoint's config as dotted field names, loaded through :meth:`TrainConfig.from_dict` first so that a
    checkpoint written in the flat layout of older versions compares field by field with today's nested one."""
    try:
        return _flat_fields(TrainConfig.from_dict(dict(saved)).to_dict())
    except ConfigError as exc:
        raise ConfigError(f"cannot resume {str(path)!r}: its config does not load ({exc})") from None


def _check_resumable(saved: Mapping[str, Any], config: TrainConfig, path: Path) -> None:
    """Every field but ``iterations`` (a run may be extended) must match the checkpoint's config, compared field by
    field after loading both through :class:`TrainConfig` (so the flat layout of older checkpoints resumes)."""
    check_identity(_resume_identity(saved, path), _flat_fields(config.to_dict()), path, ignore=("iterations",),
                   remedy="resume with the same settings (only iterations may change), or train into another folder")


# ------------------------------------------------------------------------------------------------
# the training loop
# ------------------------------------------------------------------------------------------------
def train(
    config: TrainConfig,
    out_dir: str | Path,
    resume: bool = False,
    progress: bool = True,
    *,
    callbacks: Sequence[TrainingCallback] = (),
) -> dict[str, Any]:
    """Train ``config.method`` into ``out_dir`` (see the module docstring); returns a summary dict.

    Without ``resume`` an existing non-empty ``out_dir`` raises :class:`OutputExistsError`. With ``resume`` the
    run continues from the latest checkpoint in ``out_dir`` (or starts there if it has none yet) up to
    ``config.iterations``; its config must otherwise equal the checkpoint's (:class:`ConfigError` names the
    fields that differ), and a checkpoint of another method raises :class:`DataFileError`.

    ``callbacks``: :class:`~guapo_robosuite.callbacks.TrainingCallback` hooks, called in the order given
    at the events listed in ``callbacks.py`` (env made, model built, episode start/end, iteration end, training
    end); none by default. Hooks that only observe (or time) what they are handed leave the run bit for bit as
    it is without them.
    """
    if not isinstance(config, TrainConfig):
        raise ConfigError(f"config must be a TrainConfig, got {type(config).__name__}")
    hooks = CallbackList(callbacks)
    from guapo_robosuite.vae.beta_vae import FrozenEncoder

    out = Path(out_dir)
    if out.exists() and not out.is_dir():
        raise OutputExistsError(f"output {str(out)!r} exists and is not a folder")
    ckpt: Path | None = None
    meta: dict[str, Any] = {}
    # the folder is the run's state (there is no separate output, and no --force): resume it, or refuse it if not empty
    plan = decide_start(None, out, resume=resume, force=False, state_exists=out.is_dir() and any(out.iterdir()),
                         state_holds="files of an earlier run", force_flag=None)
    if plan.resume and (out / LATEST).exists():  # resumed before its first checkpoint: it starts at iteration 0
        ckpt = resolve_checkpoint(out)
        meta = read_meta(ckpt, config.method)
        _check_resumable(meta["config"], config, ckpt / "meta.json")
    src: Path | None = None
    if ckpt is None:  # a fresh run: check the β-VAE before the output folder is created or written
        from guapo_robosuite.models import default_vae_path

        src = Path(config.vae_path) if config.vae_path else default_vae_path()
        if not src.is_file():
            raise DataFileError(f"{str(src)!r}: vae_path is not a file")
        FrozenEncoder.load(src)  # validate before copying
    if resume and out.is_dir():
        # the .<name>.<random>.tmp files of atomic writes a kill interrupted (no other run may write this folder)
        for folder in (out, out / CHECKPOINTS_DIR, ckpt):
            if folder is not None:
                remove_stale_temp_files(folder)
    out.mkdir(parents=True, exist_ok=True)

    vae_copy = out / VAE_COPY
    if src is not None:
        atomic_write_bytes(vae_copy, src.read_bytes())
    vae_sha = file_sha256(vae_copy) if vae_copy.is_file() else ""
    if ckpt is not None and meta.get("vae_sha256") != vae_sha:
        raise DataFileError(f"{str(vae_copy)!r}: SHA-256 differs from the one recorded in the checkpoint")
    encoder = FrozenEncoder.load(vae_copy)

    old_threads = torch.get_num_threads()
    old_det = torch.are_deterministic_algorithms_enabled()
    torch.set_num_threads(config.torch_threads)
    torch.use_deterministic_algorithms(True)
    genv = make_env(config, encoder)
    try:
        hooks.on_env_made(genv)
        return _run(config, out, ckpt, genv, vae_sha, progress, hooks)
    finally:
        genv.close()
        torch.set_num_threads(old_threads)
        torch.use_deterministic_algorithms(old_det)


def _run(
    config: TrainConfig, out: Path, ckpt: Path | None, genv: GuapoEnv, vae_sha: str, progress: bool, hooks: CallbackList
) -> dict[str, Any]:
    model = build_sac(config, genv)
    model.set_logger(configure(str(out / "tb"), ["tensorboard"]))
    rows: list[dict[str, Any]] = []
    iteration = episode = 0
    total_wall = 0.0
    fixed_pose: list[float] | None = None
    if ckpt is not None:
        state = restore_sac(model, ckpt)
        try:
            iteration, episode = int(state["iteration"]), int(state["episode"])
            rows = list(state["progress"])
            total_wall = float(state["total_wall_time_s"])
            fixed_pose = state["box_pose"]
            genv.restore_localization(Localization.from_dict(state["localization"]))
        except (KeyError, TypeError, ValueError, ConfigError) as exc:
            raise DataFileError(f"{str(ckpt / 'state.json')!r}: malformed trainer state: {exc}") from exc
    hooks.on_model_built(model)
    if config.box_placement == "fixed":
        genv.env.reseed(config.seed)  # the fixed box pose is a function of the seed alone
    buffer = model.replay_buffer
    assert isinstance(buffer, ExecutedActionReplayBuffer)
    meta = {
        "method": config.method,
        "config": config.to_dict(),
        "versions": versions(TRAINING_DISTRIBUTIONS),
        "observation_dim": int(genv.observation_space.shape[0]) if genv.observation_space.shape else 0,
        "vae_file": VAE_COPY,
        "vae_sha256": vae_sha,
        "hybrid_env": genv.config.to_dict(),
    }
    start_steps = model.num_timesteps
    t_run = time.perf_counter()
    bar = tqdm(range(iteration, config.iterations), desc=f"train {config.method}", unit="it", disable=not progress,
               initial=iteration, total=config.iterations)
    for it in bar:
        t0 = time.perf_counter()
        ep_records = []
        for _ in range(config.episodes_per_iteration):
            hooks.on_episode_start(model, genv, episode)
            record = _run_episode(model, genv, buffer, training_episode_seed(config.seed, episode), config)
            hooks.on_episode_end(model, genv, episode, record)
            ep_records.append(record)
            episode += 1
            pose = list(box_pose_of(genv.env))
            if config.box_placement == "fixed":
                if fixed_pose is not None and fixed_pose != pose:
                    raise DataFileError(f"{str(out)!r}: the fixed box pose differs from the checkpoint's ({fixed_pose} vs {pose})")
                fixed_pose = pose
        wall = time.perf_counter() - t0
        total_wall += wall
        row = _iteration_row(it + 1, episode, model.num_timesteps, ep_records, genv, wall, total_wall)
        rows.append(row)
        for key in ("success", "steps_to_success", "entered_S_u", "entered_S_u_hat", "rl_fraction", "mean_return"):
            if row[key] is not None:
                model.logger.record(f"iteration/{key}", row[key])
        model.logger.record("iteration/goal_localized", int(row["goal_localized"]))
        model.logger.dump(model.num_timesteps)
        state_out = {
            "iteration": it + 1,
            "episode": episode,
            "progress": rows,
            "total_wall_time_s": total_wall,
            "localization": genv.localization.to_dict(),
            "box_pose": fixed_pose if config.box_placement == "fixed" else None,
        }
        _write_progress(out, rows)
        save_checkpoint(out, f"iter_{it + 1:06d}", model, meta, state_out)
        hooks.on_iteration_end(model, it + 1, row)
        bar.set_postfix(success=row["success"], rl=f"{row['rl_fraction']:.2f}", loc=int(row["goal_localized"]))
    elapsed = time.perf_counter() - t_run
    steps = model.num_timesteps - start_steps
    if ckpt is None and not rows:
        _write_progress(out, rows)
    if model.logger is not None:
        model.logger.close()
    summary = {
        "out_dir": str(out),
        "method": config.method,
        "iterations": len(rows),
        "env_steps": int(model.num_timesteps),
        "steps_this_call": int(steps),
        "steps_per_s": steps / elapsed if elapsed > 0 and steps else None,
        "final": rows[-1] if rows else None,
        "checkpoint": str(resolve_checkpoint(out)) if (out / LATEST).exists() else None,
        "goal_localized": genv.goal_localized,
    }
    hooks.on_training_end(model, summary)
    return summary


def _exploration_noise(config: TrainConfig, seed: int) -> np.ndarray | None:
    """ε (horizon, 3) of ``exploration_noise="pink"``: unit-variance 1/f noise per action axis, from the episode seed."""
    if config.sac.exploration_noise != "pink":
        return None
    import colorednoise

    rng = np.random.default_rng(np.random.SeedSequence([seed, 0x70696E6B]))
    return np.asarray(colorednoise.powerlaw_psd_gaussian(1.0, (3, config.horizon), random_state=rng)).T


def _explore(model: SAC, obs: np.ndarray, eps: np.ndarray | None) -> np.ndarray:
    """π_RL's exploratory action: SAC's own sample (white noise), or tanh(μ + σ ⊙ ε_t) with the pink ε_t."""
    if eps is None:
        action, _ = model.predict(obs, deterministic=False)
        return np.asarray(action, dtype=np.float32)
    with torch.no_grad():
        # (log σ comes clamped to SB3's [LOG_STD_MIN, LOG_STD_MAX])
        mean, log_std, _ = model.actor.get_action_dist_params(torch.as_tensor(obs[None], dtype=torch.float32))
        u = mean + log_std.exp() * torch.as_tensor(eps[None], dtype=torch.float32)
    return np.asarray(torch.tanh(u)[0].numpy(), dtype=np.float32)


def _has_success(buffer: ExecutedActionReplayBuffer) -> bool:
    """Whether the buffer holds a success (a termination that is not a time-out: success is the only one)."""
    n = buffer.buffer_size if buffer.full else buffer.pos
    return bool(np.any(buffer.dones[:n] * (1.0 - buffer.timeouts[:n]) > 0.5))


def _hold_ent_coef(model: SAC, value: float) -> None:
    """Put log α back to log(value) (``ent_coef_hold_until_success``, before the first success)."""
    if model.log_ent_coef is not None:
        with torch.no_grad():
            model.log_ent_coef.fill_(float(np.log(value)))


def _run_episode(
    model: SAC, genv: GuapoEnv, buffer: ExecutedActionReplayBuffer, seed: int, config: TrainConfig
) -> dict[str, Any]:
    """One episode, as SB3's ``collect_rollouts`` + ``train`` would run it on π_RL's decision transitions.

    Every env step is folded by :class:`DecisionTransitions` (a π_RL step and the π_MB stretch after it form one
    k-step transition, stored with its executed action and γᵏ); each stored transition is followed by
    ``gradient_steps`` SAC updates once ``learning_starts`` env steps have been taken.
    """
    folder = DecisionTransitions(float(model.gamma))
    eps = _exploration_noise(config, seed)
    hold = config.sac.ent_coef_hold_until_success and not _has_success(buffer)
    obs, info = genv.reset(seed=seed)
    rl_now = genv.controller.rl_active(genv.env.peg_tip_pos_world)  # α(s_0)
    steps = rl_steps = decisions = 0
    ret = 0.0
    entered_s_u = bool(info["in_S_u"])
    entered_hat = bool(info["in_S_u_hat"])
    perceived = bool(info["perception_ran"])
    while True:
        if model.num_timesteps < model.learning_starts:
            action = np.asarray(model.action_space.sample(), dtype=np.float32)  # warm-up (SB3's _sample_action)
        elif rl_now:
            action = _explore(model, obs, None if eps is None else eps[steps % len(eps)])
        else:
            action = np.zeros(3, dtype=np.float32)  # π_MB acts at s_t: the agent's proposal is not used
        new_obs, reward, terminated, truncated, info = genv.step(action)
        model.num_timesteps += 1
        steps += 1
        rl_steps += int(info["rl_active"])
        ret += reward
        entered_s_u |= bool(info["in_S_u"])
        entered_hat |= bool(info["in_S_u_hat"])
        done = terminated or truncated
        tr = folder.step(obs, info[REPLAY_ACTION_KEY], reward, new_obs, rl_acted=bool(info["rl_active"]),
                         rl_next=bool(info["rl_active_next"]), terminated=terminated, truncated=truncated)
        obs = new_obs
        rl_now = bool(info["rl_active_next"])
        if tr is not None:
            decisions += 1
            buffer.add(
                tr.obs[None], tr.next_obs[None], tr.action[None], np.array([tr.reward], dtype=np.float32),
                np.array([tr.terminated or tr.truncated], dtype=np.float32),
                [{REPLAY_ACTION_KEY: tr.action, DISCOUNT_KEY: tr.discount, "TimeLimit.truncated": tr.truncated}],
            )  # obs (1, obs_dim)
            if model.num_timesteps > model.learning_starts:
                model.train(gradient_steps=model.gradient_steps, batch_size=model.batch_size)
                if hold:
                    _hold_ent_coef(model, config.sac.ent_coef_init)
            if hold and tr.terminated:  # the first success is in the buffer: α is learnt from now on
                hold = False
                if model.ent_coef_optimizer is not None:
                    model.ent_coef_optimizer.state.clear()
        if done:
            break
    return {
        "success": bool(terminated),
        "steps": steps,
        "rl_steps": rl_steps,
        "decisions": decisions,
        "return": ret,
        "entered_S_u": entered_s_u,
        "entered_S_u_hat": entered_hat,
        "perceived": perceived,
    }


def _iteration_row(
    iteration: int, episodes: int, env_steps: int, eps: list[dict[str, Any]], genv: GuapoEnv, wall: float, total: float
) -> dict[str, Any]:
    successes = [e["steps"] for e in eps if e["success"]]
    steps = sum(e["steps"] for e in eps)
    return {
        "iteration": iteration,
        "episodes": episodes,
        "env_steps": env_steps,
        "success": float(np.mean([e["success"] for e in eps])),
        "steps_to_success": float(np.mean(successes)) if successes else None,
        "entered_S_u": float(np.mean([e["entered_S_u"] for e in eps])),
        "entered_S_u_hat": float(np.mean([e["entered_S_u_hat"] for e in eps])),
        "rl_fraction": sum(e["rl_steps"] for e in eps) / steps if steps else 0.0,
        "goal_localized": bool(genv.goal_localized),
        "perception_runs": int(sum(e["perceived"] for e in eps)),
        "mean_return": float(np.mean([e["return"] for e in eps])),
        "wall_time_s": round(wall, 3),
        "total_wall_time_s": round(total, 3),
    }
