"""``progress.csv``, one row per training iteration: what an iteration's episodes achieved (success, steps to
success, entering S_u and Ŝ_u, π_RL's share of the steps, the loop closure, returns) and its wall time.
"""

from __future__ import annotations

import csv
import io
from pathlib import Path
from typing import Any

import numpy as np

from guapo_robosuite.guapo.wrapper import GuapoEnv
from guapo_robosuite.io.atomic import atomic_write_bytes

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


def write_progress(out: Path, rows: list[dict[str, Any]]) -> None:
    buf = io.StringIO()
    writer = csv.DictWriter(buf, fieldnames=list(PROGRESS_COLUMNS), lineterminator="\n")
    writer.writeheader()
    for row in rows:
        writer.writerow({k: "" if row.get(k) is None else row[k] for k in PROGRESS_COLUMNS})
    atomic_write_bytes(out / PROGRESS, buf.getvalue().encode())


def iteration_row(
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
