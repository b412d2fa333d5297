"""Algorithm 1's outer loop for GUAPO and its learning baselines (§IV-D, §V-A): ``guapo train --method
guapo|sac|residual ...``, :func:`train`.

The paper's schedule (§IV-D): 60 iterations × 2 episodes × at most 1000 steps (20 Hz), episodes ending at success;
each episode is :func:`~guapo_robosuite.training.episode.run_episode` (π_RL's decision transitions, stored with the
executed action, §III-C, and SAC's updates), and a checkpoint is written after every iteration.

The loop is written here, not SB3's ``learn()``: ``learn`` counts steps, not episodes, and its callback can only
stop it *before* a transition is stored; this loop calls the same pieces (``predict``, the warm-up
``action_space.sample()``, ``ReplayBuffer.add``, ``SAC.train``) in the same order as SB3's ``collect_rollouts``.
In place of SB3's callbacks, ``train(..., callbacks=[...])`` takes the trainer's own hooks
(:class:`~guapo_robosuite.training.callbacks.TrainingCallback`: env made, model built, episode start/end, iteration
end, training end; ``guapo dev bench train`` times the training step's pieces with them).

Output folder ``DIR``::

    vae.pt            a copy of the frozen β-VAE used (the run is self-contained; SHA-256 in meta.json)
    progress.csv      one row per iteration (see :data:`~guapo_robosuite.training.progress.PROGRESS_COLUMNS`)
    tb/               TensorBoard logs (SAC losses, entropy coefficient, per-iteration metrics)
    checkpoints/...   the latest checkpoint (every iteration; the last one is the final state), see sac/checkpoint.py
    latest.json       pointer to it

**Where the steps went.** The summary's ``step_breakdown`` (also in each checkpoint's state.json, so that a resumed
run sums over all its calls) gives the seconds of render, control, physics, encode, update and other, summed over
the run's episodes, and per step (:class:`~guapo_robosuite.controllers.step_clock.StepClock`).

**Resume.** Checkpoints are taken at iteration boundaries (no episode in flight) and hold every state that the
future depends on: networks, optimisers, log α, the replay buffer, step/update counters, localisation, and the RNG
states of numpy (replay sampling), python, torch (SAC's action sampling) and the action space (warm-up actions).
The env and perception streams are re-derived instead: episode k is reset with the seed
:func:`~guapo_robosuite.training.episode.training_episode_seed` (seed, k) (perception noise, and the box pose when it is placed at random), and a
fixed box is placed from ``seed`` itself. With torch's deterministic algorithms and a fixed thread count, a resumed
run therefore reproduces the uninterrupted run bit for bit (tests/test_training.py checks progress.csv and the
final parameters).
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import torch
from stable_baselines3.common.logger import configure
from tqdm import tqdm

from guapo_robosuite.compat import set_deterministic_kernels
from guapo_robosuite.errors import ConfigError, DataFileError, OutputExistsError
from guapo_robosuite.guapo.switch import Localization, box_pose_of
from guapo_robosuite.guapo.wrapper import GuapoEnv
from guapo_robosuite.io.atomic import atomic_write_bytes, remove_stale_temp_files
from guapo_robosuite.io.lock import OutputLock
from guapo_robosuite.io.provenance import file_sha256, versions
from guapo_robosuite.io.resume import decide_start
from guapo_robosuite.sac.checkpoint import (
    CHECKPOINTS_DIR,
    ENV_IDENTITY,
    LATEST,
    read_meta,
    resolve_checkpoint,
    restore_sac,
    save_checkpoint,
)
from guapo_robosuite.sac.replay import ExecutedActionReplayBuffer
from guapo_robosuite.training.build import build_sac, make_env
from guapo_robosuite.training.callbacks import CallbackList, TrainingCallback
from guapo_robosuite.training.config import TrainConfig, check_resumable
from guapo_robosuite.training.episode import run_episode, training_episode_seed
from guapo_robosuite.training.progress import iteration_row, write_progress

VAE_COPY = "vae.pt"
#: The libraries whose versions a checkpoint's meta.json records.
TRAINING_DISTRIBUTIONS = ("guapo_robosuite", "stable_baselines3", "torch", "numpy", "gymnasium", "robosuite", "mujoco")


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

    ``callbacks``: :class:`~guapo_robosuite.training.callbacks.TrainingCallback` hooks, called in the order given
    at the events listed in :mod:`~guapo_robosuite.training.callbacks` (env made, model built, episode start/end, iteration end, training
    end); none by default. Hooks that only observe (or time) what they are handed leave the run bit for bit as
    it is without them.
    """
    if not isinstance(config, TrainConfig):
        raise ConfigError(f"config must be a TrainConfig, got {type(config).__name__}")
    config = config.with_task_defaults()  # the checkpoint keeps the numbers its task decided (π_RL's range)
    hooks = CallbackList(callbacks)
    from guapo_robosuite.vae.frozen import FrozenEncoder

    out = Path(out_dir)
    if out.exists() and not out.is_dir():
        raise OutputExistsError(f"output {str(out)!r} exists and is not a folder")
    lock = OutputLock(out, "run folder").acquire()  # one writer per run folder, held for the run
    try:
        ckpt: Path | None = None
        meta: dict[str, Any] = {}
        # the folder is the run's state (there is no separate output, and no --force): resume it, or refuse it if not empty
        plan = decide_start(None, out, resume=resume, force=False, state_exists=out.is_dir() and any(out.iterdir()),
                             state_holds="files of an earlier run", force_flag=None)
        if plan.resume and (out / LATEST).exists():  # resumed before its first checkpoint: it starts at iteration 0
            ckpt = resolve_checkpoint(out)
            meta = read_meta(ckpt, config.method)
            check_resumable(meta["config"], config, ckpt / "meta.json")
        src: Path | None = None
        if ckpt is None:  # a fresh run: check the β-VAE before the output folder is created or written
            from guapo_robosuite.models import task_vae_path

            src = Path(config.vae_path) if config.vae_path else task_vae_path(config.task)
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
        set_deterministic_kernels(True)
        genv = make_env(config, encoder)
        try:
            hooks.on_env_made(genv)
            return _run(config, out, ckpt, genv, vae_sha, progress, hooks)
        finally:
            genv.close()
            torch.set_num_threads(old_threads)
            set_deterministic_kernels(old_det)
    finally:
        lock.release()


def _run(
    config: TrainConfig, out: Path, ckpt: Path | None, genv: GuapoEnv, vae_sha: str, progress: bool, hooks: CallbackList
) -> dict[str, Any]:
    model = build_sac(config, genv)
    model.set_logger(configure(str(out / "tb"), ["tensorboard"]))
    rows: list[dict[str, Any]] = []
    iteration = episode = 0
    total_wall = 0.0
    fixed_pose: list[float] | None = None
    clock = genv.env.step_clock
    clock.restore(None)  # summed over the run's episodes: from zero, or from the checkpoint's sums
    if ckpt is not None:
        state = restore_sac(model, ckpt)
        clock.restore(state.get("step_breakdown"))  # (a checkpoint of a version without it: this call's only)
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
        ENV_IDENTITY: {"robots": genv.env.arm_spec.name},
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
            record = run_episode(model, genv, buffer, training_episode_seed(config.seed, episode), config)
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
        row = iteration_row(it + 1, episode, model.num_timesteps, ep_records, genv, wall, total_wall)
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
            "step_breakdown": clock.breakdown(),
        }
        write_progress(out, rows)
        save_checkpoint(out, f"iter_{it + 1:06d}", model, meta, state_out)
        hooks.on_iteration_end(model, it + 1, row)
        bar.set_postfix(success=row["success"], rl=f"{row['rl_fraction']:.2f}", loc=int(row["goal_localized"]))
    elapsed = time.perf_counter() - t_run
    steps = model.num_timesteps - start_steps
    if ckpt is None and not rows:
        write_progress(out, rows)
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
        "step_breakdown": clock.breakdown(),
    }
    hooks.on_training_end(model, summary)
    return summary
