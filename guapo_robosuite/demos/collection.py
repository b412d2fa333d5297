"""Scripted demo collection for the β-VAE's off-line data set (paper §IV-C, §IV-D): :func:`collect` runs the
scripted policy of :mod:`guapo_robosuite.demos.scripted_policy` (:class:`CollectionConfig`, :class:`EpisodePlan`,
:class:`CollectionPolicy`) in PegInHole, episode by episode (:func:`run_episode`), and writes each demo to the
robomimic-layout HDF5 file (:class:`~guapo_robosuite.demos.hdf5_writer.DemoWriter`), resumably.

Episode k of a collection with seed s uses the seed ``SeedSequence([s, k])`` (as
:mod:`guapo_robosuite.experiments.evaluation` does) for the env's box placement, the plan and the
noise, so a resumed collection writes the same demos as an uninterrupted one.

Cost (measured on this shared 2-core machine): about 175 frames/s, the 64×64 wrist camera rendered
and the HDF5 writes included (20 episodes, 4,222 frames in 24 s after a 3 s env build).
"""

from __future__ import annotations

import os
import signal
import threading
import time
from collections.abc import Callable, Iterator, Mapping
from contextlib import contextmanager
from dataclasses import asdict
from types import FrameType
from typing import Any

import numpy as np

from guapo_robosuite.demos.hdf5_layout import OBS_KEYS, ROBOSUITE_ENV_TYPE, Demo, json_roundtrip
from guapo_robosuite.demos.hdf5_writer import DemoWriter
from guapo_robosuite.demos.scripted_policy import CollectionConfig, CollectionPolicy, EpisodePlan
from guapo_robosuite.errors import ConfigError
from guapo_robosuite.seeding import episode_seed

ENV_NAME = "PegInHole"


def make_env(env_kwargs: Mapping[str, Any], seed: int) -> Any:
    """``robosuite.make("PegInHole", robots="Panda", seed=seed, **env_kwargs)`` with the wrist camera on."""
    from guapo_robosuite.environments.make import make_peg_in_hole

    if env_kwargs.get("use_wrist_camera", True) is False:
        raise ConfigError("use_wrist_camera must be True for demo collection (the VAE trains on the wrist image)")
    return make_peg_in_hole(seed=seed, **env_kwargs)


def env_args_of(env: Any, extra_kwargs: Mapping[str, Any]) -> dict[str, Any]:
    """robomimic's ``env_args``: env name, type 1 (robosuite), version, and every env kwarg.

    ``env_kwargs`` holds ``robots`` and every :class:`PegInHoleConfig` field, plus the non-config
    kwargs the caller passed (JSON-able ones only), so ``robosuite.make(env_name, **env_kwargs)``
    rebuilds the same env. ``task`` names the tier those fields are (``task_name_of``; ``"custom"`` for none).
    """
    import robosuite

    from guapo_robosuite.environments.tasks import task_name_of

    config_fields = set(env.config.to_dict())
    extra = {k: v for k, v in extra_kwargs.items() if k not in config_fields and k not in ("robots", "task")}
    try:
        extra = json_roundtrip(extra)
    except TypeError as exc:
        raise ConfigError(f"env kwargs must be JSON-serialisable to be stored in the file: {exc}") from exc
    return {
        "env_name": ENV_NAME,
        "type": ROBOSUITE_ENV_TYPE,
        "env_version": robosuite.__version__,
        "task": task_name_of(env.config),
        "env_kwargs": {"robots": env.arm_spec.name, **env.config.to_dict(), **extra},
    }


def run_episode(env: Any, config: CollectionConfig, ep_seed: int) -> tuple[Demo, dict[str, Any]]:
    """One collection episode: reseed, reset, act with :class:`CollectionPolicy` until done.

    Returns the demo (arrays as the file stores them) and a small record for the summary.
    """
    env.reseed(ep_seed)
    obs = env.reset()
    model_file = env.sim.model.get_xml()
    rng = np.random.default_rng(np.random.SeedSequence([ep_seed, 0]))
    plan = EpisodePlan.draw(config, rng)
    s_u = env.S_u
    policy = CollectionPolicy(
        plan,
        env.hole_pos_world,
        np.asarray(s_u.center_world),
        np.asarray(s_u.half_extents_m) * config.explore_scale,
        env.config.action_scale_m,
        seed=ep_seed,
        via_steps=config.via_steps,
    )
    obs_buf: dict[str, list[Any]] = {k: [] for k in OBS_KEYS}
    next_buf: dict[str, list[Any]] = {k: [] for k in OBS_KEYS}
    actions, rewards, dones, states = [], [], [], []
    entered_s_u = False
    done, t = False, 0
    info: dict[str, Any] = {}
    while not done:
        states.append(env.sim.get_state().flatten())  # (D,) before the action
        action = policy.predict(obs, t)
        for k in OBS_KEYS:
            obs_buf[k].append(obs[k])
        obs, reward, done, info = env.step(action)
        for k in OBS_KEYS:
            next_buf[k].append(obs[k])
        actions.append(action)
        rewards.append(reward)
        dones.append(int(done))
        entered_s_u |= bool(info["in_S_u"])
        t += 1
    success = bool(info["is_success"])
    record = {
        "episode_seed": ep_seed,
        "steps": t,
        "success": success,
        "entered_S_u": entered_s_u,
        "recover": plan.recover,
        "offset_m": float(np.linalg.norm(plan.offset_world_m)),
    }
    demo = Demo(
        obs={k: np.stack(v) for k, v in obs_buf.items()},
        next_obs={k: np.stack(v) for k, v in next_buf.items()},
        actions=np.asarray(actions, dtype=np.float64),  # (N, 3)
        rewards=np.asarray(rewards, dtype=np.float64),  # (N,)
        dones=np.asarray(dones, dtype=np.int64),  # (N,)
        states=np.asarray(states, dtype=np.float64),  # (N, D)
        model_file=model_file,
        attrs={
            "episode_seed": ep_seed,
            "success": success,
            "entered_S_u": entered_s_u,
            "box_pos_world": env.box_pos_world.copy(),
            "box_yaw_rad": float(env.box_yaw_rad),
            "hole_pos_world": env.hole_pos_world.copy(),
            "plan": json_roundtrip(asdict(plan)),
        },
    )
    return demo, record


def stored_settings(stored: Mapping[str, Any], seed: int | None, config: CollectionConfig | None,
                    default: CollectionConfig, out: str | os.PathLike[str]) -> tuple[int, CollectionConfig]:
    """The seed and policy mixture a resumed collection continues with: those ``stored`` in the file (recorded when
    it was created, so a run killed before its first demo resumes with its own seed too), where ``seed`` /
    ``config`` are None; a given one that differs from the stored one raises :class:`ConfigError`."""
    recorded = stored.get("seed")
    base_seed = int(recorded) if isinstance(recorded, int) and not isinstance(recorded, bool) else 0
    if seed is not None and "seed" in stored and seed != base_seed:
        raise ConfigError(f"--seed {seed} differs from the seed {recorded} stored in {str(out)!r}")
    if seed is not None:
        base_seed = seed
    cfg = default
    if config is None and "config" in stored:
        cfg = CollectionConfig.from_dict(stored["config"])
    elif stored.get("config", cfg.to_dict()) != cfg.to_dict():
        raise ConfigError(f"the collection config differs from the one stored in {str(out)!r}")
    return base_seed, cfg


class CollectionInterrupted(KeyboardInterrupt):
    """Ctrl-C or SIGTERM stopped :func:`collect`; ``summary`` describes what the file holds."""

    def __init__(self, summary: dict[str, Any]) -> None:
        super().__init__("collection interrupted")
        self.summary = summary


@contextmanager
def _sigterm_as_keyboard_interrupt() -> Iterator[None]:
    if threading.current_thread() is not threading.main_thread():
        yield
        return

    def handler(signum: int, frame: FrameType | None) -> None:
        raise KeyboardInterrupt

    old = signal.signal(signal.SIGTERM, handler)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, old)


def collect(
    episodes: int,
    out: str | os.PathLike[str],
    seed: int | None = None,
    resume: bool = False,
    progress: bool = True,
    env_kwargs: Mapping[str, Any] | None = None,
    config: CollectionConfig | None = None,
    on_demo: Callable[[str, dict[str, Any]], None] | None = None,
) -> dict[str, Any]:
    """Collect demos into ``out`` until it holds ``episodes`` demos; returns a summary dict.

    Args:
        episodes: the number of demos the file should hold at the end (with ``resume``, the demos
            already in the file count: rerunning an interrupted command completes it).
        out: the ``.hdf5`` file (layout: :mod:`guapo_robosuite.demos.hdf5_layout`).
        seed: base seed; episode k uses ``episode_seed(seed, k)``. None: 0 for a new file, the
            stored seed on resume, also of a file killed before its first demo (a different seed on resume
            raises :class:`ConfigError`).
        resume: append to an existing ``out``; without it an existing ``out`` raises
            :class:`OutputExistsError`.
        progress: show a tqdm bar (demos, frames/s, success rate).
        env_kwargs: PegInHole kwargs (config fields such as ``horizon``); ``horizon`` defaults to
            ``config.horizon``. On resume they must match the file's ``env_args``.
        config: the policy mixture; default :class:`CollectionConfig()`. On resume the stored one is used
            when None, and a different one raises :class:`ConfigError`.
        on_demo: called as ``on_demo(name, record)`` after each demo is written and flushed.

    Ctrl-C or SIGTERM raises :class:`CollectionInterrupted` (a KeyboardInterrupt) with the summary,
    after closing the env; the file holds every finished demo.
    """
    from tqdm import tqdm

    if isinstance(episodes, bool) or not isinstance(episodes, int) or episodes < 1:
        raise ConfigError(f"episodes must be a positive integer, got {episodes!r}")
    if seed is not None and (isinstance(seed, bool) or not isinstance(seed, int) or seed < 0):
        raise ConfigError(f"seed must be a non-negative integer, got {seed!r}")
    if config is not None and not isinstance(config, CollectionConfig):
        raise ConfigError(f"config must be a CollectionConfig, got {type(config).__name__}")
    cfg = config or CollectionConfig()
    kwargs = dict(env_kwargs or {})
    kwargs.setdefault("horizon", cfg.horizon)

    t0 = time.perf_counter()
    env = make_env(kwargs, seed=0)
    records: list[dict[str, Any]] = []
    frames = 0
    writer: DemoWriter | None = None
    base_seed = 0 if seed is None else seed
    bar = None

    def summary(interrupted: bool) -> dict[str, Any]:
        elapsed = time.perf_counter() - t0
        return {
            "out": str(out),
            "episodes": episodes,
            "seed": base_seed,
            "existing_demos": existing,
            "collected": len(records),
            "total_demos": writer.num_demos if writer else existing,
            "total_samples": writer.total if writer else 0,
            "frames_collected": frames,
            "seconds": elapsed,
            "frames_per_s": frames / loop_seconds() if frames else 0.0,
            "success_rate": float(np.mean([r["success"] for r in records])) if records else None,
            "entered_S_u_rate": float(np.mean([r["entered_S_u"] for r in records])) if records else None,
            "dropped_incomplete": list(writer.dropped_incomplete) if writer else [],
            "interrupted": interrupted,
        }

    existing = 0
    t_loop: list[float] = []

    def loop_seconds() -> float:
        return time.perf_counter() - t_loop[0] if t_loop else 0.0

    try:
        with _sigterm_as_keyboard_interrupt():
            env_args = env_args_of(env, kwargs)
            collection_meta = {"seed": base_seed, "config": cfg.to_dict(), "obs_keys": list(OBS_KEYS)}
            writer = DemoWriter(out, env_args, resume=resume, collection=collection_meta)
            if resume and writer.collection:
                base_seed, cfg = stored_settings(writer.collection, seed, config, cfg, out)
            existing = writer.num_demos
            bar = tqdm(total=episodes, initial=min(existing, episodes), unit="demo", desc="collect", disable=not progress)
            t_loop.append(time.perf_counter())
            while writer.num_demos < episodes:
                k = writer.next_index
                demo, record = run_episode(env, cfg, episode_seed(base_seed, k))
                name = writer.append(demo)
                frames += demo.num_samples
                records.append({"demo": name, **record})
                bar.update(1)
                bar.set_postfix(
                    frames_per_s=f"{frames / loop_seconds():.0f}",
                    success=f"{np.mean([r['success'] for r in records]):.2f}",
                )
                if on_demo is not None:
                    on_demo(name, record)
    except KeyboardInterrupt as exc:
        raise CollectionInterrupted(summary(True)) from exc
    finally:
        if writer is not None:
            writer.close()
        if bar is not None:
            bar.close()
        env.close_renderers()
        env.close()
    return summary(False)


__all__ = ["ENV_NAME", "CollectionConfig", "CollectionInterrupted", "CollectionPolicy", "EpisodePlan", "collect",
           "env_args_of", "make_env", "run_episode", "stored_settings"]
