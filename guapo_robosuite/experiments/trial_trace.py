"""What π_RL did in an evaluation trial: where a failed trial ended, the tip's path, and their sums per evaluation.

**Where a failure ends** (:func:`trial_end`, the trial record's ``end``), from the env's own region tests at the
last step (``PegInHole.S_u``, ``PegInHole.S_u_hat``, :meth:`BoxRegion.contains`), the tip p being the peg tip:

* ``None``: a success (p ∈ S_g);
* ``"wedged"``: p ∈ S_u but p ∉ S_g — at the hole, not inserted (on the rim, in the chamfer, jammed part way);
* ``"parked"``: p ∈ Ŝ_u, p ∉ S_u — inside π_RL's region but away from the hole (π_RL's search fell short, or a
  scripted π_MB holds the tip at a wrong estimate);
* ``"outside"``: p ∉ Ŝ_u and p ∉ S_u — in π_MB's region (π_RL left Ŝ_u, or π_MB never reached it). A method
  without Ŝ_u (perfect state) has no π_RL region: a failure away from the hole is ``"outside"``.

**The tip path** (:class:`TipTrace`, the trial record's ``tip_path``): the peg tip relative to the true hole
opening, p − p_hole, in world axes and millimetres rounded to 0.1 mm, before the first action and after every step
(``steps + 1`` points), and per step a character ``"1"`` where π_RL chose that step's action (``"0"``: π_MB, or
a method without π_RL), ``steps`` characters; with the hole's geometry to draw it (its square opening's side and
chamfer, the box yaw, the peg radius: the tip's centre has hole_width/2 − peg_radius of play per side). The points
are one string, ``"x,y,z x,y,z ..."`` (:func:`path_points` reads it back as an array): the records are indented
JSON, where a list would take a line per number, some 30 bytes, and a 1000-step trial 90 kB.

**Per evaluation** (:func:`rl_summary`): ``rl_steps_per_success``, the mean π_RL steps over the successful trials
(None without a success or without π_RL); ``rl_step_share``, Σ rl_steps / Σ steps over all trials (None without
π_RL); ``failure_ends``, the count of each failure end.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
from numpy.typing import NDArray

from guapo_robosuite.environments.peg_in_hole import PegInHole

#: Where a failed trial can end (:func:`trial_end`), in the order the reports show them.
FAILURE_ENDS: tuple[str, ...] = ("wedged", "parked", "outside")
#: The path's resolution: millimetres, one decimal (0.1 mm).
PATH_DECIMALS = 1


def trial_end(env: PegInHole, success: bool) -> str | None:
    """Where the trial ended (module docstring): None for a success, else ``"wedged"``, ``"parked"`` or
    ``"outside"``, from the env's current peg tip, S_u and Ŝ_u."""
    if success:
        return None
    tip = env.peg_tip_pos_world
    if env.S_u.contains(tip):
        return "wedged"
    if env.S_u_hat is not None and env.S_u_hat.contains(tip):
        return "parked"
    return "outside"


class TipTrace:
    """The tip path of one trial (module docstring): :meth:`add` the tip after the set-up and after every step."""

    def __init__(self, env: PegInHole) -> None:
        """Start at the env's current tip, relative to its current hole opening (the box does not move mid-trial)."""
        self.env = env
        self.hole = np.array(env.hole_pos_world)  # (3,) world metres
        self.points: list[str] = []
        self.rl = ""
        self._add_point()

    def _add_point(self) -> None:
        rel_mm = 1000.0 * (self.env.peg_tip_pos_world - self.hole)  # (3,) mm
        self.points.append(",".join(f"{v:.{PATH_DECIMALS}f}" for v in rel_mm))

    def add(self, rl_acted: bool) -> None:
        """The tip after a step whose action π_RL chose (``rl_acted``) or not."""
        self.rl += "1" if rl_acted else "0"
        self._add_point()

    def record(self) -> dict[str, Any]:
        """The trial record's ``tip_path``."""
        c = self.env.config
        return {"xyz_mm": " ".join(self.points), "rl": self.rl, "hole_width_mm": 1000.0 * c.hole_width_m,
                "chamfer_mm": 1000.0 * c.chamfer_m, "peg_radius_mm": 1000.0 * c.peg_radius_m,
                "box_yaw_rad": float(self.env.box_yaw_rad)}


def path_points(tip_path: Mapping[str, Any]) -> NDArray[np.float64]:
    """The points of a ``tip_path`` (its ``xyz_mm`` string), (steps + 1, 3), mm relative to the hole opening."""
    text = str(tip_path["xyz_mm"]).split()
    return np.array([[float(v) for v in point.split(",")] for point in text], dtype=np.float64).reshape(-1, 3)


def rl_summary(episodes: Sequence[dict[str, Any]]) -> dict[str, Any]:
    """``rl_steps_per_success``, ``rl_step_share`` and ``failure_ends`` of an evaluation's trial records (module
    docstring); trials without ``rl_steps`` (scripted methods) have no π_RL, trials without ``end`` are not counted."""
    with_rl = [e for e in episodes if e.get("rl_steps") is not None]
    rl_success = [e["rl_steps"] for e in with_rl if e["success"]]
    total = sum(e["steps"] for e in with_rl)
    ends = dict.fromkeys(FAILURE_ENDS, 0)
    for e in episodes:
        if e.get("end") is not None:
            ends[e["end"]] += 1
    return {
        "rl_steps_per_success": float(np.mean(rl_success)) if rl_success else None,
        "rl_step_share": sum(e["rl_steps"] for e in with_rl) / total if with_rl and total else None,
        "failure_ends": ends,
    }


__all__ = ["FAILURE_ENDS", "PATH_DECIMALS", "TipTrace", "path_points", "rl_summary", "trial_end"]
