"""Where a run's steps go: seconds summed per part of the step, measured with ``time.perf_counter`` as it runs.

One :class:`StepClock` belongs to each PegInHole env (``env.step_clock``). The pieces of the step add their own
time to it: the lean controller (``control``: the torque law; ``physics``: MuJoCo's ``mj_step1``/``mj_step2``), the
env's renderers (``render``), the GUAPO wrapper's encoder (``encode``) and the trainer's SAC update (``update``);
the trainer adds the episodes' wall time (``wall``) and steps, and ``other`` is what is left of ``wall``
(observables, reward, the switch, replay, the policy's action, resets and perception). The clock only reads the
time: it changes no state of the run, so a run is the same bit for bit with it.

A policy step on the lean path costs one pair of clock reads per substep (about 0.1 µs each) and one pair per
render, encode and update: nothing against the milliseconds they time.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

#: The parts of a step, in the order they are reported; ``other`` is the wall time none of the others holds.
PARTS: tuple[str, ...] = ("render", "control", "physics", "encode", "update", "other")


@dataclass
class StepClock:
    """Seconds summed per part of the step (:data:`PARTS` but ``other``), the episodes' wall seconds and steps."""

    render: float = 0.0
    """Camera frames drawn (wrist, workspace and named cameras), seconds."""
    control: float = 0.0
    """The arm's torque law on the lean path, at every substep, seconds."""
    physics: float = 0.0
    """MuJoCo's integration (``mj_step1``/``mj_step2``) at every substep, seconds; on robosuite's own controller path
    (``lean_control=False``) the whole of robosuite's step but its camera frames, the controller included."""
    encode: float = 0.0
    """The frozen β-VAE's encoding of the wrist frame into π_RL's observation, seconds."""
    update: float = 0.0
    """SAC's gradient updates, seconds."""
    wall: float = 0.0
    """Wall time of the episodes (reset included), seconds; the trainer adds it."""
    steps: int = 0
    """Env steps the episodes took; the trainer adds them."""

    def breakdown(self) -> dict[str, Any]:
        """The JSON form: ``seconds`` per part of :data:`PARTS` (``other`` = ``wall`` minus the rest, at least 0),
        ``per_step_ms`` (seconds / steps, in ms), ``wall_s`` and ``steps``."""
        seconds = {p: float(getattr(self, p)) for p in PARTS if p != "other"}
        seconds["other"] = max(0.0, self.wall - sum(seconds.values()))
        n = max(self.steps, 1)
        return {"seconds": {p: round(seconds[p], 4) for p in PARTS},
                "per_step_ms": {p: round(1e3 * seconds[p] / n, 4) for p in PARTS},
                "wall_s": round(self.wall, 4), "steps": int(self.steps)}

    def restore(self, breakdown: dict[str, Any] | None) -> None:
        """Continue from an earlier :meth:`breakdown` (a resumed run sums over all of its calls); None: from zero."""
        seconds = (breakdown or {}).get("seconds", {})
        for p in PARTS:
            if p != "other":
                setattr(self, p, float(seconds.get(p, 0.0)))
        self.wall = float((breakdown or {}).get("wall_s", 0.0))
        self.steps = int((breakdown or {}).get("steps", 0))


def format_breakdown(breakdown: dict[str, Any]) -> list[str]:
    """Lines of a :meth:`StepClock.breakdown`: each part's seconds, ms per step and share of the wall time."""
    wall = breakdown["wall_s"]
    lines = [f"where the {breakdown['steps']} steps went ({wall:.1f} s):"]
    for p in PARTS:
        s = breakdown["seconds"][p]
        share = 100 * s / wall if wall > 0 else 0.0
        lines.append(f"  {p:<8} {s:9.2f} s  {breakdown['per_step_ms'][p]:7.3f} ms/step  {share:5.1f} %")
    return lines


__all__ = ["PARTS", "StepClock", "format_breakdown"]
