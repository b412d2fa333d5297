"""What a PegInHole reset does beyond robosuite's: the start joints, the box placement and the held orientation.

* Start joints: q_0 = ``init_qpos`` + ε, ε ~ U(−``init_qpos_noise_rad``, +``init_qpos_noise_rad``) per joint, drawn
  from a stream of its own (:func:`start_noise_rng`), so that no two trials start alike (§V).
* Box placement: the box centre is drawn uniformly from ``box_x_range_m`` × ``box_y_range_m`` on the table top and
  its yaw from ``box_yaw_range_rad`` (the env's ``rng``), re-drawn until the peg tip starts at least
  ``min_start_distance_m`` from the hole opening (at most :data:`MAX_PLACEMENT_TRIES` draws).
* Held orientation (``hold_orientation``): robosuite's OSC_POSITION re-bases its orientation goal on the current
  orientation at every step; :func:`pin_orientation_goal` keeps the reset's hand orientation as the goal instead, as
  the paper's RMP controller does.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from guapo_robosuite.environments.config import PegInHoleConfig
from guapo_robosuite.errors import ConfigError

if TYPE_CHECKING:
    from guapo_robosuite.environments.peg_in_hole import PegInHole

FloatArray = NDArray[np.float64]

#: How many times a reset re-samples the box before giving up on ``min_start_distance_m``.
MAX_PLACEMENT_TRIES = 100
#: Mixed into the env seed for the start-noise stream (apart from the box placement's).
START_NOISE_SEED_TAG = 0x71706F73


def start_noise_rng(seed: int | None) -> np.random.Generator:
    """The stream of ``init_qpos_noise_rad``: derived from the env seed, apart from the box placement's."""
    return np.random.default_rng(None if seed is None else np.random.SeedSequence([int(seed), START_NOISE_SEED_TAG]))


def sample_box_pose(rng: np.random.Generator, config: PegInHoleConfig, table_top_z: float) -> tuple[FloatArray, float]:
    """One draw of the box pose: its centre on the table top (world frame, metres) and its yaw about world z (rad)."""
    x = rng.uniform(*config.box_x_range_m)
    y = rng.uniform(*config.box_y_range_m)
    yaw = float(rng.uniform(*config.box_yaw_range_rad))
    return np.array([x, y, table_top_z + config.box_height_m / 2]), yaw


def yaw_of_quat_wxyz(quat_wxyz: Any) -> float:
    """The yaw ψ of a rotation about world z given as (w, x, y, z) = (cos ψ/2, 0, 0, sin ψ/2)."""
    q = np.asarray(quat_wxyz, dtype=np.float64)
    return 2.0 * float(np.arctan2(q[3], q[0]))


def place_box_away_from_start(env: PegInHole) -> None:
    """Draw box poses with the env's ``rng`` until the peg tip is ``min_start_distance_m`` from the hole opening;
    :class:`ConfigError` after :data:`MAX_PLACEMENT_TRIES` draws."""
    c = env.config
    for _ in range(MAX_PLACEMENT_TRIES):
        env.set_box_pose(*sample_box_pose(env.rng, c, env.table_top_z))
        if np.linalg.norm(env.peg_tip_pos_world - env.hole_pos_world) >= c.min_start_distance_m:
            return
    raise ConfigError(
        f"no box pose in box_x_range_m={c.box_x_range_m}, box_y_range_m={c.box_y_range_m} is "
        f"min_start_distance_m={c.min_start_distance_m} from the start after {MAX_PLACEMENT_TRIES} tries"
    )


def pin_orientation_goal(arm: Any, held_ori_world: FloatArray) -> None:
    """Make robosuite's own controller keep ``held_ori_world`` as its orientation goal (hold_orientation).

    robosuite builds a new controller at every reset, so this wraps that instance's ``set_goal``: after robosuite
    computes its goal, the orientation goal (in the controller's base frame, R_base^T R_held when the controller's
    input frame is its base) is replaced by the held one.
    """
    original = arm.set_goal
    base_ori = np.array(arm.origin_ori) if arm.origin_ori is not None else np.eye(3)
    goal_ori_base = base_ori.T @ held_ori_world if arm.input_ref_frame == "base" else held_ori_world

    def set_goal(action: Any) -> None:
        original(action)
        arm.goal_ori = np.array(goal_ori_base)

    arm.set_goal = set_goal
