"""When the simulated state can no longer be trusted: the check that ends a PegInHole episode early.

A state is unstable when qpos, qvel or qacc is not finite; when MuJoCo has raised one of :data:`UNSTABLE_WARNINGS`
since the last check (bad qacc, qpos or qvel: MuJoCo then resets the state itself); or when the peg tip has sunk more
than :data:`PENETRATION_TOLERANCE_M` into the table top or, inside the hole's footprint, through the hole's floor
(contact penetration). The env reports the reason as ``info["sim_unstable"]``.
"""

from __future__ import annotations

import mujoco
import numpy as np
from numpy.typing import NDArray

from guapo_robosuite.geometry.regions import BoxRegion

#: MuJoCo warnings that mean the simulation diverged (MuJoCo resets the state when they fire).
UNSTABLE_WARNINGS = (mujoco.mjtWarning.mjWARN_BADQACC, mujoco.mjtWarning.mjWARN_BADQPOS, mujoco.mjtWarning.mjWARN_BADQVEL)
#: How far the peg tip may sink into the table top or the hole's floor before it counts as penetration, metres.
PENETRATION_TOLERANCE_M = 0.01


def unstable_warning_count(data: mujoco.MjData) -> int:
    """How many times MuJoCo has raised any of :data:`UNSTABLE_WARNINGS` on ``data``."""
    return sum(int(data.warning[int(w)].number) for w in UNSTABLE_WARNINGS)


def instability(
    data: mujoco.MjData, warnings_seen: int, tip_world: NDArray[np.float64], table_top_z: float, hole_floor_z: float,
    goal: BoxRegion,
) -> tuple[str | None, int]:
    """(why the state cannot be trusted or None, the warning count to compare the next check with).

    ``warnings_seen`` is :func:`unstable_warning_count` at the previous check (or the reset); ``goal`` is S_g, whose
    footprint is the hole's.
    """
    if not (np.all(np.isfinite(data.qpos)) and np.all(np.isfinite(data.qvel)) and np.all(np.isfinite(data.qacc))):
        return "non-finite qpos, qvel or qacc", warnings_seen
    warnings = unstable_warning_count(data)
    if warnings > warnings_seen:
        return "MuJoCo reported an unstable simulation (bad qacc, qpos or qvel)", warnings
    return penetration(tip_world, table_top_z, hole_floor_z, goal), warnings_seen


def penetration(tip_world: NDArray[np.float64], table_top_z: float, hole_floor_z: float, goal: BoxRegion) -> str | None:
    """The contact penetration of the peg tip, if any: below the table top, or through the floor of the hole."""
    if tip_world[2] < table_top_z - PENETRATION_TOLERANCE_M:
        return f"contact penetration: peg tip {table_top_z - tip_world[2]:.3f} m below the table top"
    local = goal.to_local(tip_world)
    inside = np.all(np.abs(local[:2]) <= goal.half_extents_m[:2])
    if inside and tip_world[2] < hole_floor_z - PENETRATION_TOLERANCE_M:
        return f"contact penetration: peg tip {hole_floor_z - tip_world[2]:.3f} m through the floor of the hole"
    return None
