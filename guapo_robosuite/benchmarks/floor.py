"""The floor of a training step, measured bare, beside where a real run's steps went (``guapo dev bench train``).

A training step of SAC or Residual cannot cost less than its parts run back to back with nothing between them:
one wrist frame (``render``), one encoding of it (``encode``), one policy step of the lean controller and MuJoCo
(``control`` + ``physics``) and, after ``learning_starts``, one SAC update (``update``). :class:`FloorCallback`
measures each of them bare on the run's own env, encoder and model, *after* the last episode (through the trainer's
``on_training_end`` hook, so the run is the run without it): along ``reps`` env steps of random actions, each step's
control and physics (the wrist frame deferred; timed by the env's own
:class:`~guapo_robosuite.controllers.step_clock.StepClock`), then its wrist frame and that frame's encoding, each
timed alone; and ``reps`` updates on the run's filled replay buffer. Their medians make the floor of the run:

    floor = steps × (render + encode + control + physics) + updates × update

and :func:`floor_ratio` = the run's episode wall time (its ``step_breakdown``) ÷ floor: 1 would mean that nothing
but these parts took time (issue 32's target: at most 1.25 for an SAC job).
"""

from __future__ import annotations

import statistics
import time
from collections.abc import Callable
from typing import Any

import numpy as np

from guapo_robosuite.training.callbacks import TrainingCallback

#: The parts of the floor, ms each (``step`` is ``control`` + ``physics`` of one policy step).
FLOOR_PARTS: tuple[str, ...] = ("render", "encode", "control", "physics", "update")


def _median_ms(fn: Callable[[], Any], reps: int) -> float:
    fn()  # warm: the first call may build a renderer or allocate
    times = []
    for _ in range(reps):
        t = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t)
    return 1e3 * statistics.median(times)


class FloorCallback(TrainingCallback):
    """Measures the floor's parts bare after training (module docstring); :attr:`floor_ms` holds them, ms each.

    Put it *first* in ``train(..., callbacks=[...])``: it keeps the env's, encoder's and model's methods as they are
    when it is handed them, before a later callback (the benchmark's timers) wraps them.
    """

    def __init__(self, reps: int = 50) -> None:
        self.reps = int(reps)
        self.floor_ms: dict[str, float] = {}
        self._genv: Any = None
        self._update: Callable[..., Any] | None = None
        self._render: Callable[[], Any] | None = None
        self._encoder: Any = None

    def on_env_made(self, genv: Any) -> None:
        self._genv, self._render, self._encoder = genv, genv.env.render_wrist, genv.encoder

    def on_model_built(self, model: Any) -> None:
        self._update = model.train

    def on_training_end(self, model: Any, summary: dict[str, Any]) -> None:
        render, update, encoder = self._render, self._update, self._encoder
        assert render is not None and update is not None
        env, reps = self._genv.env, self.reps
        joint_vel = np.zeros(7, dtype=np.float32)
        env.reset()
        env.defer_wrist_render, deferred = True, env.defer_wrist_render  # the frame is drawn and timed apart
        rng = np.random.default_rng(0)
        times: dict[str, list[float]] = {"render": [], "encode": [], "control": [], "physics": []}
        encoder(render(), joint_vel)  # warm
        try:
            for _ in range(reps):  # each part timed alone, on the states of a random-action rollout
                if env.done:
                    env.reset()
                clock = env.step_clock
                c0, p0 = clock.control, clock.physics
                env.step(rng.uniform(-1.0, 1.0, 3))
                times["control"].append(clock.control - c0)
                times["physics"].append(clock.physics - p0)
                t = time.perf_counter()
                frame = render()
                times["render"].append(time.perf_counter() - t)
                t = time.perf_counter()
                encoder(frame, joint_vel)
                times["encode"].append(time.perf_counter() - t)
        finally:
            env.defer_wrist_render = deferred
        out = {k: 1e3 * statistics.median(v) for k, v in times.items()}
        if model.replay_buffer is not None and model.replay_buffer.size() > 0:  # (SB3 samples with replacement)
            out["update"] = _median_ms(lambda: update(gradient_steps=1, batch_size=model.batch_size), reps)
        self.floor_ms = out


def floor_ratio(breakdown: dict[str, Any], floor_ms: dict[str, float], updates: int) -> dict[str, Any]:
    """The run's wall time against its floor (module docstring): ``floor_s``, ``wall_s``, ``ratio`` and the floor's
    ms per step of each part."""
    steps = int(breakdown["steps"])
    per_step = sum(floor_ms.get(p, 0.0) for p in FLOOR_PARTS if p != "update")
    floor_s = 1e-3 * (steps * per_step + updates * floor_ms.get("update", 0.0))
    wall = float(breakdown["wall_s"])
    return {"floor_s": floor_s, "wall_s": wall, "ratio": wall / floor_s if floor_s > 0 else None,
            "floor_ms": dict(floor_ms), "steps": steps, "updates": updates}


def format_floor(ratio: dict[str, Any], breakdown: dict[str, Any]) -> list[str]:
    """Lines of :func:`floor_ratio` beside the run's own ms per step."""
    lines = ["  part      run ms/step  bare ms (floor)"]
    for p in FLOOR_PARTS:
        bare = ratio["floor_ms"].get(p)
        lines.append(f"  {p:<8} {breakdown['per_step_ms'][p]:11.3f}  " + ("-" if bare is None else f"{bare:9.3f}"))
    lines.append(f"  other    {breakdown['per_step_ms']['other']:11.3f}")
    r = ratio["ratio"]
    lines.append(f"  wall {ratio['wall_s']:.1f} s against a floor of {ratio['floor_s']:.1f} s "
                 f"({ratio['steps']} steps, {ratio['updates']} updates): " + ("-" if r is None else f"{r:.2f}x"))
    return lines


__all__ = ["FLOOR_PARTS", "FloorCallback", "floor_ratio", "format_floor"]
