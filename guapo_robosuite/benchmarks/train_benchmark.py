"""``guapo dev bench train``: GUAPO training speed, its time split, and the naive pipeline measured in the same run.

**GUAPO** (:func:`bench_train`): the real trainer, :func:`guapo_robosuite.training.train`, runs ``steps``
env steps (``iterations × 1 episode × horizon``, horizon ≤ 1000; an episode ends early only at success) into a
temporary folder, with per-step timers put around the pieces *at benchmark time*, without editing them: a
:class:`~guapo_robosuite.training.callbacks.TrainingCallback` passed as ``train(..., callbacks=...)`` wraps methods
of the env and model instances the trainer hands it with timing closures, and clocks each episode between its
start and end events:

* ``physics``: ``PegInHole.step`` minus the wrist renders made inside it (controller, MuJoCo, observables);
* ``render``: ``PegInHole.render_wrist`` (the 64×64 wrist frame π_RL observes);
* ``encoder``: the frozen β-VAE call (image + joint velocities → μ), once per step;
* ``sac_update``: ``model.train`` (one SAC gradient step per env step after ``learning_starts``);
* ``policy``: ``model.predict`` (the stochastic action of π_RL; warm-up steps draw ``action_space.sample()``);
* ``reset``: episode resets (perception on the workspace camera, once per episode);
* ``rest``: everything else inside the episodes (GuapoEnv's switch and bookkeeping, ``ReplayBuffer.add``, the
  loop itself); the per-iteration checkpoint and TensorBoard writes are outside the episodes and reported
  separately as ``outside_episodes_s``.

The β-VAE has **random weights** (seeded, the ``cpu`` preset architecture, 64-d latent): the encoder's cost
depends on its architecture, not its weights, and this avoids collecting and training for a benchmark.
Perception uses the simulated detector (it runs once per episode, outside the per-step path).
``learning_starts`` defaults to min(1000, steps // 10) so that most steps carry an update, as in the paper's
budget (1000 warm-up steps of 120 000); ``update_phase_steps_per_s`` is measured over those steps only.

**Naive pipeline** (:mod:`~guapo_robosuite.benchmarks.naive_pipeline`, measured in the same call): stock SB3
``SAC("MultiInputPolicy")`` on robosuite's own ``GymWrapper`` around robosuite's OSC path and renderer, trained
end to end on the raw 64×64 wrist images. ``ratio_vs_naive`` = GUAPO's update-phase steps/s ÷ the naive
pipeline's update-phase steps/s.

**Where the steps went, and the floor** (same call): the trainer's own ``step_breakdown``
(:mod:`~guapo_robosuite.controllers.step_clock`) and the floor of the run, its parts measured bare after it
(:mod:`~guapo_robosuite.benchmarks.floor`); ``method`` picks the trainer's method (``sac`` for the baselines).

**Update micro-benchmark** (:mod:`~guapo_robosuite.benchmarks.update_benchmark`, same call): SB3's ``SAC.train``
against :func:`~guapo_robosuite.sac.fast_sac.fast_train`, median ms per update.
"""

from __future__ import annotations

import math
import platform
import tempfile
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import torch

from guapo_robosuite.benchmarks.floor import FloorCallback, floor_ratio, format_floor
from guapo_robosuite.benchmarks.naive_pipeline import BENCH_TASK, bench_naive
from guapo_robosuite.benchmarks.update_benchmark import bench_update
from guapo_robosuite.controllers.step_clock import format_breakdown
from guapo_robosuite.geometry.validation import check_int
from guapo_robosuite.methods import method_spec
from guapo_robosuite.training.callbacks import TrainingCallback

#: Timed buckets of one GUAPO training step, in the order they are reported.
BUCKETS: tuple[str, ...] = ("physics", "render", "encoder", "sac_update", "policy", "reset", "rest")


@dataclass
class StepTimers:
    """Accumulated seconds per bucket of :data:`BUCKETS`, and counters (filled by :class:`TimingCallback`)."""

    seconds: dict[str, float] = field(default_factory=lambda: dict.fromkeys(BUCKETS, 0.0))
    env_step_s: float = 0.0
    render_in_step_s: float = 0.0
    in_step: bool = False
    episodes_s: float = 0.0
    steps: int = 0
    updates: int = 0
    update_phase_s: float = 0.0
    update_phase_steps: int = 0
    renders: int = 0
    encodes: int = 0
    last_update: float | None = None


def write_random_vae(path: Path, seed: int = 0) -> Path:
    """A β-VAE checkpoint with seeded random weights (``cpu`` preset architecture), loadable by ``FrozenEncoder``,
    written as every β-VAE checkpoint is (atomically, with its content hash)."""
    from guapo_robosuite.vae import BetaVAE, VAETrainingConfig
    from guapo_robosuite.vae.checkpoint import CHECKPOINT, write_torch_file

    torch.manual_seed(seed)
    cfg = VAETrainingConfig()
    model = BetaVAE.from_config(cfg)
    write_torch_file(path, {
        **CHECKPOINT.header(),
        "state_dict": {k: v.detach().clone() for k, v in model.state_dict().items()},
        "metadata": {"config": cfg.to_dict(), "note": "random weights, for speed benchmarks only"},
    })
    return path


def _timed(fn: Callable[..., Any], add: Callable[[float], None]) -> Callable[..., Any]:
    def wrapper(*args: Any, **kwargs: Any) -> Any:
        t = time.perf_counter()
        try:
            return fn(*args, **kwargs)
        finally:
            add(time.perf_counter() - t)

    return wrapper


class _TimedEncoder:
    """The frozen encoder with a timer around each call (keeps ``latent_dim``)."""

    def __init__(self, encoder: Any, add: Callable[[float], None]) -> None:
        self.encoder = encoder
        self.latent_dim = int(encoder.latent_dim)
        self.add = add

    def __call__(self, image: Any, joint_vel: Any) -> Any:
        t = time.perf_counter()
        try:
            return self.encoder(image, joint_vel)
        finally:
            self.add(time.perf_counter() - t)


class TimingCallback(TrainingCallback):
    """The benchmark's timers, put in through the trainer's hooks (:mod:`guapo_robosuite.training.callbacks`).

    ``on_env_made`` / ``on_model_built`` wrap methods of the env and model instances they are handed (the trainer's
    module is left alone); each wrapper returns what the method returns and draws no random numbers, so the timed
    run is the run :func:`~guapo_robosuite.training.train` makes without callbacks.
    """

    def __init__(self, timers: StepTimers) -> None:
        self.timers = timers
        self._episode_t0 = 0.0
        self._episode_steps0 = 0

    def on_env_made(self, genv: Any) -> None:
        timers, sec = self.timers, self.timers.seconds
        env: Any = genv.env
        raw_render, raw_step = env.render_wrist, env.step

        def render_wrist() -> Any:
            t = time.perf_counter()
            out = raw_render()
            dt = time.perf_counter() - t
            sec["render"] += dt
            timers.renders += 1
            if timers.in_step:
                timers.render_in_step_s += dt
            return out

        def step(action: Any) -> Any:
            timers.in_step = True
            t = time.perf_counter()
            try:
                return raw_step(action)
            finally:
                timers.env_step_s += time.perf_counter() - t
                timers.in_step = False

        def add_encoder(dt: float) -> None:
            sec["encoder"] += dt
            timers.encodes += 1

        env.render_wrist = render_wrist
        env.step = step
        genv.encoder = _TimedEncoder(genv.encoder, add_encoder)
        genv.reset = _timed(genv.reset, lambda dt: sec.__setitem__("reset", sec["reset"] + dt))

    def on_model_built(self, model: Any) -> None:
        timers, sec = self.timers, self.timers.seconds
        update = model.train  # FastSAC.train when config.sac.fast_update

        def timed_update(gradient_steps: int, batch_size: int = 64) -> None:
            t = time.perf_counter()
            update(gradient_steps=gradient_steps, batch_size=batch_size)
            now = time.perf_counter()
            sec["sac_update"] += now - t
            timers.updates += 1
            if timers.last_update is not None:  # consecutive updates are one env step apart
                timers.update_phase_s += now - timers.last_update
                timers.update_phase_steps += 1
            timers.last_update = now

        model.train = timed_update
        model.predict = _timed(model.predict, lambda dt: sec.__setitem__("policy", sec["policy"] + dt))

    def on_episode_start(self, model: Any, genv: Any, episode: int) -> None:
        self._episode_steps0 = model.num_timesteps
        self.timers.last_update = None  # the update-phase clock skips the reset between episodes
        self._episode_t0 = time.perf_counter()

    def on_episode_end(self, model: Any, genv: Any, episode: int, record: dict[str, Any]) -> None:
        self.timers.episodes_s += time.perf_counter() - self._episode_t0
        self.timers.steps += model.num_timesteps - self._episode_steps0


def _schedule(steps: int) -> tuple[int, int]:
    """(iterations, horizon): one episode per iteration, horizon ≤ 1000, iterations × horizon ≥ steps (minimal)."""
    iterations = max(1, math.ceil(steps / 1000))
    return iterations, math.ceil(steps / iterations)


def _bench_guapo(steps: int, seed: int, learning_starts: int, fast_update: bool, torch_threads: int,
                 method: str = "guapo") -> dict[str, Any]:
    from guapo_robosuite.training import SACConfig, TrainConfig, train

    iterations, horizon = _schedule(steps)
    timers = StepTimers()
    floor = FloorCallback()  # first: it keeps the methods unwrapped by the timers
    with tempfile.TemporaryDirectory(prefix="guapo_bench_train_") as tmp:
        vae_path = write_random_vae(Path(tmp) / "vae_random.pt", seed)
        config = TrainConfig(
            method=method, vae_path=str(vae_path), detector="simulated", iterations=iterations, task=BENCH_TASK,  # type: ignore[arg-type]
            episodes_per_iteration=1, horizon=horizon, seed=seed, torch_threads=torch_threads,
            sac=SACConfig(learning_starts=learning_starts, buffer_size=max(steps, 1) + horizon, fast_update=fast_update),
        )  # fmt: skip
        t = time.perf_counter()
        summary = train(config, Path(tmp) / "run", progress=False, callbacks=[floor, TimingCallback(timers)])
        wall = time.perf_counter() - t
    s = timers.seconds
    s["physics"] = max(0.0, timers.env_step_s - timers.render_in_step_s)
    timed = sum(v for k, v in s.items() if k != "rest")
    s["rest"] = max(0.0, timers.episodes_s - timed)
    n = max(timers.steps, 1)
    per_step_ms = {k: 1e3 * v / n for k, v in s.items()}
    update_ms = 1e3 * s["sac_update"] / timers.updates if timers.updates else None
    up_rate = timers.update_phase_steps / timers.update_phase_s if timers.update_phase_s > 0 else None
    return {
        "method": method,
        "step_breakdown": summary["step_breakdown"],
        "floor": floor_ratio(summary["step_breakdown"], floor.floor_ms, timers.updates),
        "env_steps": timers.steps,
        "iterations": iterations,
        "horizon": horizon,
        "learning_starts": learning_starts,
        "sac_updates": timers.updates,
        "fast_update": fast_update,
        "torch_threads": torch_threads,
        "steps_per_s": timers.steps / timers.episodes_s if timers.episodes_s > 0 else None,
        "update_phase_steps_per_s": up_rate,
        "update_phase_steps": timers.update_phase_steps,
        "time_s": dict(s),
        # shares of the timed total: that is the episodes' time, or more when the timers' sum exceeds it (a reset
        # or clock jitter on a loaded machine), where ``rest`` is 0 and the shares must still add up to 1
        "time_fraction": {k: (v / total if (total := sum(s.values())) > 0 else 0.0) for k, v in s.items()},
        "per_step_ms": per_step_ms,
        "sac_update_ms": update_ms,
        "renders_per_step": timers.renders / n,
        "encodes_per_step": timers.encodes / n,
        "episodes_s": timers.episodes_s,
        "outside_episodes_s": wall - timers.episodes_s,
        "train_wall_s": wall,
        "successes": None if summary.get("final") is None else summary["final"].get("success"),
    }


# ------------------------------------------------------------------------------------------------
# the command
# ------------------------------------------------------------------------------------------------
def bench_train(
    steps: int,
    seed: int = 0,
    include_naive: bool = True,
    naive_steps: int | None = None,
    *,
    learning_starts: int | None = None,
    fast_update: bool = True,
    torch_threads: int = 1,
    update_reps: int = 20,
    method: str = "guapo",
) -> dict[str, Any]:
    """GUAPO training speed over ``steps`` env steps, its time split, the naive pipeline and the update benchmark.

    Args:
        steps: GUAPO env steps (the trainer's real loop, random-weight β-VAE; see the module docstring).
        seed: seed of the runs.
        include_naive: also measure the naive pipeline (stock SB3 MultiInputPolicy on raw images) in this call.
        naive_steps: its env steps (default min(steps, 200): it is slow; its rate is a per-step steady state).
        learning_starts: warm-up steps without updates, for both pipelines (default min(1000, steps // 10)).
        fast_update: GUAPO's SAC update by :func:`~guapo_robosuite.sac.fast_sac.fast_train` (same maths) or
            SB3's ``SAC.train``.
        torch_threads: torch CPU threads of both pipelines.
        update_reps: updates per block of the SB3-vs-fast update micro-benchmark (0: skip it).
        method: the trainer's method (``guapo``, ``sac`` or ``residual``).

    Returns:
        a JSON-ready dict: ``guapo`` (steps/s, update-phase steps/s, per-bucket seconds, fractions and ms/step),
        ``naive`` (if measured), ``ratio_vs_naive`` (update-phase steps/s ratio), ``update`` (ms per update),
        ``paper_budget_minutes`` (120 000 steps at the measured rates: 1000 warm-up + 119 000 update steps).
    """
    check_int("steps", steps, 1, numpy_ok=False)
    check_int("seed", seed, 0, numpy_ok=False)
    check_int("torch_threads", torch_threads, 1, numpy_ok=False)
    check_int("update_reps", update_reps, 0, numpy_ok=False)
    if naive_steps is not None:
        check_int("naive_steps", naive_steps, 1, numpy_ok=False)
    ls = min(1000, steps // 10) if learning_starts is None else learning_starts
    check_int("learning_starts", ls, 0, numpy_ok=False)
    results: dict[str, Any] = {
        "steps": steps,
        "seed": seed,
        "machine": platform.processor() or platform.machine(),
        "torch": str(torch.__version__),
        "vae": "random weights (cpu preset architecture, 64-d latent)",
    }
    method_spec(method, learned=True)  # a learned method of the registry, else ConfigError naming them
    results["guapo"] = g = _bench_guapo(steps, seed, ls, fast_update, torch_threads, method)
    if g["update_phase_steps_per_s"] and g["steps_per_s"]:
        warm_rate = _warmup_rate(g)
        upd = g["update_phase_steps_per_s"]
        results["paper_budget_minutes"] = (1000 / warm_rate + 119_000 / upd) / 60 if warm_rate else 120_000 / upd / 60
    if include_naive:
        n_naive = min(steps, 200) if naive_steps is None else naive_steps
        n_ls = min(ls, max(n_naive // 4, 0))
        results["naive"] = nv = bench_naive(n_naive, seed, n_ls, torch_threads)
        if nv["update_phase_steps_per_s"] and g["update_phase_steps_per_s"]:
            results["ratio_vs_naive"] = g["update_phase_steps_per_s"] / nv["update_phase_steps_per_s"]
        elif nv["steps_per_s"] and g["steps_per_s"]:
            results["ratio_vs_naive"] = g["steps_per_s"] / nv["steps_per_s"]
    if update_reps:
        results["update"] = bench_update(reps=update_reps, seed=seed, threads=(torch_threads,))
    return results


def _warmup_rate(g: dict[str, Any]) -> float | None:
    """Steps/s of the warm-up steps (no update): all steps minus the update-phase ones."""
    steps = g["env_steps"] - g["update_phase_steps"]
    secs = g["episodes_s"] - (
        g["update_phase_steps"] / g["update_phase_steps_per_s"] if g["update_phase_steps_per_s"] else 0
    )
    return steps / secs if steps > 0 and secs > 0 else None


def format_train_bench(results: dict[str, Any]) -> str:
    """Human-readable lines of :func:`bench_train` results."""
    g = results["guapo"]
    lines = [
        f"{g['method']} training, {g['env_steps']} steps ({g['sac_updates']} SAC updates, "
        f"{'fast' if g['fast_update'] else 'SB3'} update, {g['torch_threads']} torch thread(s))",
        f"  steps/s, all steps          : {g['steps_per_s']:8.1f}",
    ]
    if g["update_phase_steps_per_s"]:
        lines.append(f"  steps/s, steps with update  : {g['update_phase_steps_per_s']:8.1f}")
    lines.append("  time per step (ms, share):")
    for k in BUCKETS:
        lines.append(f"    {k:<11}: {g['per_step_ms'][k]:7.2f} ms  {100 * g['time_fraction'][k]:5.1f} %")
    if g["sac_update_ms"] is not None:
        lines.append(f"  SAC update                  : {g['sac_update_ms']:8.2f} ms each")
    lines += format_breakdown(g["step_breakdown"])
    lines += ["  against its floor, the parts measured bare after the run:", *format_floor(g["floor"], g["step_breakdown"])]
    if "paper_budget_minutes" in results:
        lines.append(f"  paper budget (120k steps)   : {results['paper_budget_minutes']:8.1f} min")
    if "naive" in results:
        nv = results["naive"]
        rate = nv["update_phase_steps_per_s"] or nv["steps_per_s"]
        lines.append(f"naive pipeline (SB3 MultiInputPolicy, CNN on raw images), {nv['env_steps']} steps")
        lines.append(f"  steps/s, steps with update  : {rate:8.2f}")
        if "ratio_vs_naive" in results:
            lines.append(f"ratio GUAPO / naive            : {results['ratio_vs_naive']:8.1f}x")
    if "update" in results:
        for key, v in results["update"].items():
            if key.startswith("threads_"):
                lines.append(
                    f"SAC update ({key.replace('_', ' ')}): SB3 {v['sb3_ms']:.2f} ms, fast {v['fast_ms']:.2f} ms "
                    f"(reference Adam {v['fast_reference_adam_ms']:.2f} ms), {v['speedup_fast_vs_sb3']:.2f}x"
                )
    return "\n".join(lines)
