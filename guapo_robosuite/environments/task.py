"""The task's sets and reward on a state (§II, §IV-E): S_u, S_g, the wide prior region, and the per-step reward.

With p_hole the centre of the hole opening (world frame, metres) and ψ the box's yaw about world z:

* S_u (the user-sized uncertain region, §II): the box of half-extents ``S_u_half_extents_m`` centred on p_hole,
  axis-aligned with the world.
* S_g (the goal set): the peg tip at least ``goal_depth_m`` below the opening and inside the hole's square
  footprint, i.e. the box of half-extents (w/2, w/2, (d − g)/2) centred g + (d − g)/2 below p_hole, turned by ψ
  (w = ``hole_width_m``, d = ``hole_depth_m``, g = ``goal_depth_m``). Success is tip ∈ S_g.
* The prior region (the fallback Ŝ_u when perception fails, §III-A): every p_hole the placement ranges allow,
  widened by S_u's half-extents and :data:`PRIOR_MARGIN_M`.
* The reward r(s): sparse (GUAPO, §IV-E) r = 0 on success, else −1; shaped (the SAC and Residual baselines)
  r = 1 on success, 0 with the tip in Ŝ_u, else −‖tip − μ̂_hole‖ (μ̂_hole the centre of Ŝ_u).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from guapo_robosuite.environments.config import PegInHoleConfig
from guapo_robosuite.errors import EnvStateError
from guapo_robosuite.geometry.regions import BoxRegion

FloatArray = NDArray[np.float64]

#: Extra margin of the fallback prior region beyond every allowed S_u, metres.
PRIOR_MARGIN_M = 0.005
#: The smallest half-height of S_g, metres (for a goal depth at the hole's floor).
MIN_GOAL_HALF_HEIGHT_M = 1e-4


def uncertain_region(config: PegInHoleConfig, hole_pos_world: FloatArray) -> BoxRegion:
    """The true uncertain region S_u: the user-sized box centred on the hole opening (§II, §IV-A)."""
    return BoxRegion(hole_pos_world, np.array(config.S_u_half_extents_m), 0.0, name="S_u")


def goal_region(config: PegInHoleConfig, hole_pos_world: FloatArray, box_yaw_rad: float) -> BoxRegion:
    """The goal set S_g: tip at least ``goal_depth_m`` below the opening and inside the hole's footprint."""
    depth_span = config.hole_depth_m - config.goal_depth_m
    center = hole_pos_world - np.array([0.0, 0.0, config.goal_depth_m + depth_span / 2])
    half_width = config.hole_width_m / 2
    half = np.array([half_width, half_width, max(depth_span / 2, MIN_GOAL_HALF_HEIGHT_M)])
    return BoxRegion(center, half, box_yaw_rad, name="S_g")


class TaskRegions:
    """S_u and S_g of one env's box pose, made once per pose and shared: the box does not move within an episode,
    and the success check, the stability check and each step's info read them at every step. Their arrays are
    read-only, so no caller can change the cached regions."""

    def __init__(self, config: PegInHoleConfig) -> None:
        self.config = config
        self._key: tuple[bytes, float] | None = None
        self._regions: tuple[BoxRegion, BoxRegion] | None = None

    def of(self, hole_pos_world: FloatArray, box_yaw_rad: float) -> tuple[BoxRegion, BoxRegion]:
        """(S_u, S_g) of the hole at ``hole_pos_world`` (metres, (3,)) in a box turned by ``box_yaw_rad``."""
        key = (np.asarray(hole_pos_world, dtype=np.float64).tobytes(), float(box_yaw_rad))
        if self._regions is None or key != self._key:
            regions = uncertain_region(self.config, hole_pos_world), goal_region(self.config, hole_pos_world, box_yaw_rad)
            for region in regions:
                region.center_world.flags.writeable = False
                region.half_extents_m.flags.writeable = False
            self._key, self._regions = key, regions
        return self._regions


def prior_region(config: PegInHoleConfig, table_top_z: float) -> BoxRegion:
    """The wide prior Ŝ_u used when perception fails: every hole position the placement ranges allow, widened by
    S_u's half-extents and :data:`PRIOR_MARGIN_M` (the documented fallback of §III-A's estimate)."""
    (x0, x1), (y0, y1) = config.box_x_range_m, config.box_y_range_m
    # a yawed box keeps its hole at the box centre, so yaw does not widen the region
    center = np.array([(x0 + x1) / 2, (y0 + y1) / 2, table_top_z + config.box_height_m])
    half = np.array([(x1 - x0) / 2, (y1 - y0) / 2, 0.0]) + np.array(config.S_u_half_extents_m) + PRIOR_MARGIN_M
    return BoxRegion(center, half, 0.0, name="prior")


def task_reward(config: PegInHoleConfig, success: bool, tip_world: FloatArray, S_u_hat: BoxRegion | None) -> float:
    """r(s) of ``config.reward_mode``: sparse (§IV-E, GUAPO) −1 per step, 0 on success; shaped (baselines)
    −‖tip − μ̂_hole‖, 0 in Ŝ_u, 1 on success. The shaped reward needs Ŝ_u (else :class:`EnvStateError`)."""
    if config.reward_mode == "sparse":
        return 0.0 if success else -1.0
    if S_u_hat is None:
        raise EnvStateError("reward_mode='shaped' needs the estimate Ŝ_u: call set_S_u_hat(region) after each reset, "
                            "or make the env with S_u_hat_source='true' or 'simulated_perception' to fill it at "
                            "every reset (as a gymnasium or SB3 user must)")
    if success:
        return 1.0
    if S_u_hat.contains(tip_world):
        return 0.0
    return -float(np.linalg.norm(tip_world - S_u_hat.center_world))
