"""Scripted demo collection for the β-VAE's off-line data set (paper §IV-C, §IV-D).

The VAE must encode what π_RL sees inside Ŝ_u: wrist frames of the model-based funnel toward the
hole, of exploratory motion inside and around S_u, of successful insertions and of pegs stuck on
the rim. Each episode therefore follows a per-episode :class:`EpisodePlan` drawn from its seed:

1. **Varied approach.** The attractor's gains are drawn per episode (approach height
   h ~ U(approach_height_range_m), gain k ~ U(gain_per_step_range), step cap ~ U(max_step_range_m));
   with probability ``via_point_prob`` the peg first visits a random via point v = o + U(via_box_m)
   above the box area (o the true hole opening) for at most ``via_steps`` steps.
2. **Offset phase (rim misses).** For the first T_off ~ U{miss_phase_steps} steps the MB policy
   aims at o + δ, δ = r (cos φ, sin φ, 0), r ~ U(0, miss_offset_max_m), φ ~ U(0, 2π): with the
   6 mm clearance, r ≳ 3 mm lands the peg on the rim. With probability ``p_no_recovery`` the offset
   is kept for the whole episode (it ends at the horizon, on the rim, unless r is small).
3. **Recovery.** Then the MB policy aims at o itself and inserts (the attractor's funnel re-centres).

Throughout, the MB policy adds displacement noise ε ~ N(0, σ_mb² I₃), σ_mb ~ U(mb_noise_std_range_m)
(σ = 2.5 cm is MB-Rand-Perfect, §V-A), and when the peg tip lies in S_u inflated by
``explore_scale`` (inside and around S_u) an exploratory action perturbation
η ~ N(0, σ_ex² I₃), σ_ex ~ U(explore_std_range) in action units, is added for the first
T_ex ~ U{explore_steps_range} steps spent there: a = clip(π_MB(o') + η, −1, 1). After that the MB
policy finishes alone, so the data hold both perturbed motion in S_u and completed insertions.

Episode k of a collection with seed s uses the seed ``SeedSequence([s, k])`` (as
:mod:`guapo_robosuite.experiments.evaluation` does) for the env's box placement, the plan and the
noise, so a resumed collection writes the same demos as an uninterrupted one.

Cost (measured on this shared 2-core machine): about 175 frames/s, the 64×64 wrist camera rendered
and the HDF5 writes included (20 episodes, 4,222 frames in 24 s after a 3 s env build).
"""

from __future__ import annotations

import math
import os
import signal
import threading
import time
from collections.abc import Callable, Iterator, Mapping
from contextlib import contextmanager
from dataclasses import asdict, dataclass, fields
from types import FrameType
from typing import Any

import numpy as np
from numpy.typing import NDArray

from guapo_robosuite.controllers.attractor import Attractor, AttractorConfig
from guapo_robosuite.controllers.scripted import MBPolicy
from guapo_robosuite.demos.hdf5_layout import OBS_KEYS, ROBOSUITE_ENV_TYPE, Demo, json_roundtrip
from guapo_robosuite.demos.hdf5_writer import DemoWriter
from guapo_robosuite.errors import ConfigError
from guapo_robosuite.keys import PEG_TIP_KEY
from guapo_robosuite.seeding import episode_seed

FloatArray = NDArray[np.float64]
ENV_NAME = "PegInHole"


@dataclass(frozen=True)
class CollectionConfig:
    """How the scripted collection policy mixes its behaviours (see the module docstring)."""

    horizon: int = 300
    """Episode length cap for collection, policy steps (20 Hz); passed to the env as ``horizon``."""
    miss_offset_max_m: float = 0.03
    """Largest horizontal offset r of the aim point during the offset phase, metres (0–3 cm)."""
    miss_phase_steps: tuple[int, int] = (20, 150)
    """Range (inclusive) of T_off, the steps aimed at the offset point before recovery, policy steps."""
    p_no_recovery: float = 0.2
    """Probability that an episode keeps the offset aim to the end (rim misses), in [0, 1]."""
    mb_noise_std_range_m: tuple[float, float] = (0.0, 0.015)
    """Range of σ_mb, the MB policy's displacement noise per axis, metres."""
    explore_std_range: tuple[float, float] = (0.1, 0.5)
    """Range of σ_ex, the exploratory action perturbation inside/around S_u, action units (1 = action_scale_m)."""
    explore_steps_range: tuple[int, int] = (0, 80)
    """Range (inclusive) of the number of steps inside the exploration region that get the perturbation, policy steps."""
    explore_scale: float = 1.5
    """S_u's half-extents are multiplied by this to get the region where exploration is added, ≥ 1."""
    approach_height_range_m: tuple[float, float] = (0.03, 0.10)
    """Range of the attractor's approach height above the target, metres."""
    gain_per_step_range: tuple[float, float] = (0.3, 0.7)
    """Range of the attractor's fraction of error closed per step, in (0, 1]."""
    max_step_range_m: tuple[float, float] = (0.015, 0.03)
    """Range of the attractor's step cap, metres per step (≤ action_scale_m)."""
    via_point_prob: float = 0.3
    """Probability of a via point before the offset phase, in [0, 1]."""
    via_box_m: tuple[tuple[float, float], tuple[float, float], tuple[float, float]] = (
        (-0.10, 0.10),
        (-0.10, 0.10),
        (0.05, 0.15),
    )
    """Via point range relative to the hole opening, metres, per axis (x, y, z)."""
    via_steps: int = 25
    """Most steps spent going to the via point, policy steps."""

    def __post_init__(self) -> None:
        for f in fields(self):
            _check_collection_field(f.name, getattr(self, f.name))
        for name in ("p_no_recovery", "via_point_prob"):
            if getattr(self, name) > 1:
                raise ConfigError(f"{name} must be a probability in [0, 1], got {getattr(self, name)!r}")
        if self.explore_scale < 1:
            raise ConfigError(f"explore_scale must be >= 1, got {self.explore_scale!r}")
        if not (0 < self.gain_per_step_range[0] and self.gain_per_step_range[1] <= 1):
            raise ConfigError(f"gain_per_step_range must lie in (0, 1], got {self.gain_per_step_range!r}")
        if self.max_step_range_m[0] <= 0:
            raise ConfigError(f"max_step_range_m must be positive, got {self.max_step_range_m!r}")

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready values."""
        out: dict[str, Any] = json_roundtrip(asdict(self))
        return out


def _is_int(v: Any) -> bool:
    return isinstance(v, int) and not isinstance(v, bool)


def _check_collection_field(name: str, value: Any) -> None:
    """The type and range of one :class:`CollectionConfig` field (its kind by name: step counts, pairs of step
    counts, the via box, (low, high) pairs, or a non-negative number); :class:`ConfigError` naming it otherwise."""
    if name in ("horizon", "via_steps"):
        if not _is_int(value) or value < (1 if name == "horizon" else 0):
            raise ConfigError(f"{name} must be a {'positive' if name == 'horizon' else 'non-negative'} integer, got {value!r}")
    elif name in ("miss_phase_steps", "explore_steps_range"):
        if len(value) != 2 or any(not _is_int(v) or v < 0 for v in value) or value[0] > value[1]:
            raise ConfigError(f"{name} must be a (low, high) pair of non-negative ints, got {value!r}")
    elif name == "via_box_m":
        if len(value) != 3 or any(len(r) != 2 or not all(math.isfinite(v) for v in r) or r[0] > r[1] for r in value):
            raise ConfigError(f"via_box_m must be three finite (low, high) pairs, got {value!r}")
    elif isinstance(value, tuple):
        if len(value) != 2 or not all(math.isfinite(v) and v >= 0 for v in value) or value[0] > value[1]:
            raise ConfigError(f"{name} must be a (low, high) pair with 0 <= low <= high, got {value!r}")
    elif isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value) or value < 0:
        raise ConfigError(f"{name} must be a non-negative finite number, got {value!r}")


@dataclass(frozen=True)
class EpisodePlan:
    """One episode's draws from :class:`CollectionConfig` (stored with the demo)."""

    offset_world_m: tuple[float, float, float]
    """δ added to the hole opening during the offset phase, world frame, metres."""
    offset_steps: int
    """T_off: steps aimed at o + δ (the whole episode when ``recover`` is False)."""
    recover: bool
    """Whether the aim switches to the true opening after T_off."""
    mb_noise_std_m: float
    """σ_mb, metres per axis."""
    explore_std: float
    """σ_ex, action units."""
    explore_steps: int
    """How many steps inside the exploration region get the perturbation η."""
    approach_height_m: float
    gain_per_step: float
    max_step_m: float
    via_offset_m: tuple[float, float, float] | None
    """Via point relative to the opening, metres, or None."""

    @staticmethod
    def draw(config: CollectionConfig, rng: np.random.Generator) -> EpisodePlan:
        c = config
        r = rng.uniform(0.0, c.miss_offset_max_m)
        phi = rng.uniform(0.0, 2 * math.pi)
        via = None
        if rng.uniform() < c.via_point_prob:
            via = tuple(float(rng.uniform(lo, hi)) for lo, hi in c.via_box_m)
        return EpisodePlan(
            offset_world_m=(float(r * math.cos(phi)), float(r * math.sin(phi)), 0.0),
            offset_steps=int(rng.integers(c.miss_phase_steps[0], c.miss_phase_steps[1] + 1)),
            recover=bool(rng.uniform() >= c.p_no_recovery),
            mb_noise_std_m=float(rng.uniform(*c.mb_noise_std_range_m)),
            explore_std=float(rng.uniform(*c.explore_std_range)),
            explore_steps=int(rng.integers(c.explore_steps_range[0], c.explore_steps_range[1] + 1)),
            approach_height_m=float(rng.uniform(*c.approach_height_range_m)),
            gain_per_step=float(rng.uniform(*c.gain_per_step_range)),
            max_step_m=float(rng.uniform(*c.max_step_range_m)),
            via_offset_m=via,  # type: ignore[arg-type]
        )


class CollectionPolicy:
    """The scripted mixture of one episode: via point → offset aim → true aim, plus noise (module docstring).

    Args:
        plan: the episode's draws.
        hole_pos_world: the true hole opening o, world metres, (3,).
        explore_center_world, explore_half_m: the exploration region (S_u inflated), world metres, (3,) each.
        action_scale_m: metres per unit action (the env's ``action_scale_m``).
        seed: seed of the noise streams.
        via_steps: most steps spent going to the via point.
    """

    def __init__(
        self,
        plan: EpisodePlan,
        hole_pos_world: FloatArray,
        explore_center_world: FloatArray,
        explore_half_m: FloatArray,
        action_scale_m: float,
        seed: int,
        via_steps: int = CollectionConfig.via_steps,
    ) -> None:
        self.plan = plan
        self.via_steps = via_steps
        self.hole = np.asarray(hole_pos_world, dtype=np.float64).copy()
        self.explore_center = np.asarray(explore_center_world, dtype=np.float64)
        self.explore_half = np.asarray(explore_half_m, dtype=np.float64)
        attractor = Attractor(
            AttractorConfig(
                gain_per_step=plan.gain_per_step,
                max_step_m=min(plan.max_step_m, action_scale_m),
                approach_height_m=plan.approach_height_m,
                action_scale_m=action_scale_m,
            )
        )
        self.mb = MBPolicy(self.hole, attractor=attractor, noise_std_m=plan.mb_noise_std_m, seed=seed)
        self._rng = np.random.default_rng(np.random.SeedSequence([seed, 1]))
        self.explored_steps = 0
        self.phase = "via" if plan.via_offset_m is not None else "offset"
        self._phase_start = 0
        self._aim(self.phase)

    def _aim(self, phase: str) -> None:
        p = self.plan
        if phase == "via":
            assert p.via_offset_m is not None
            self.mb.set_target(self.hole + np.asarray(p.via_offset_m))
        elif phase == "offset":
            self.mb.set_target(self.hole + np.asarray(p.offset_world_m))
        else:
            self.mb.set_target(self.hole)

    def in_explore_region(self, tip: FloatArray) -> bool:
        return bool(np.all(np.abs(tip - self.explore_center) <= self.explore_half))

    def predict(self, obs: Mapping[str, Any], t: int) -> FloatArray:
        """The action at step t, (3,) in [−1, 1]."""
        tip = np.asarray(obs[PEG_TIP_KEY], dtype=np.float64)
        if self.phase == "via":
            reached = float(np.linalg.norm(tip - self.mb.target_world)) < 0.02
            if reached or t - self._phase_start >= self.via_steps:
                self.phase, self._phase_start = "offset", t
                self._aim("offset")
        if self.phase == "offset" and self.plan.recover and t - self._phase_start >= self.plan.offset_steps:
            self.phase, self._phase_start = "true", t
            self._aim("true")
        action = self.mb.predict(obs)  # (3,)
        if self.explored_steps < self.plan.explore_steps and self.in_explore_region(tip):
            action = action + self._rng.normal(0.0, self.plan.explore_std, size=3)
            self.explored_steps += 1
        return np.clip(action, -1.0, 1.0)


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
    rebuilds the same env.
    """
    import robosuite

    config_fields = set(env.config.to_dict())
    extra = {k: v for k, v in extra_kwargs.items() if k not in config_fields and k != "robots"}
    try:
        extra = json_roundtrip(extra)
    except TypeError as exc:
        raise ConfigError(f"env kwargs must be JSON-serialisable to be stored in the file: {exc}") from exc
    return {
        "env_name": ENV_NAME,
        "type": ROBOSUITE_ENV_TYPE,
        "env_version": robosuite.__version__,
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
            stored seed on resume (a different seed on resume raises :class:`ConfigError`).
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
            stored = writer.collection
            if resume and writer.num_demos > 0 and stored:
                if seed is None:
                    base_seed = int(stored.get("seed", 0))
                elif int(stored.get("seed", seed)) != seed:
                    raise ConfigError(f"--seed {seed} differs from the seed {stored.get('seed')} stored in {str(out)!r}")
                if config is None and "config" in stored:
                    cfg = CollectionConfig(**_config_from_json(stored["config"]))
                elif stored.get("config", cfg.to_dict()) != cfg.to_dict():
                    raise ConfigError(f"the collection config differs from the one stored in {str(out)!r}")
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
        if bar is not None:
            bar.close()
        env.close_renderers()
        env.close()
    return summary(False)


def _config_from_json(values: Mapping[str, Any]) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for f in fields(CollectionConfig):
        if f.name in values:
            v = values[f.name]
            out[f.name] = tuple(tuple(x) if isinstance(x, list) else x for x in v) if isinstance(v, list) else v
    return out
