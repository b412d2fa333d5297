"""A model-based target attractor with box barriers: the stand-in for the paper's RMPs.

The paper's model-based controller π_MB (§IV-B) is a Riemannian-Motion-Policy target attractor that
drives the end effector to the estimated hole opening μ̂_hole, the centre of Ŝ_u; obstacles are
avoided by barrier-type RMPs (§III-B, "Our formulation can be extended for obstacle avoidance").
Here the same behaviour is written directly in the 20 Hz OSC_POSITION action space.

One call maps the controlled point p (the peg tip, world frame, metres) and the target t to a
displacement Δ (metres, world frame) for the next 20 Hz step, in four stages:

1. **Approach from above (the funnel).** With e_xy = ‖p_xy − t_xy‖, the waypoint lies on a cone
   above the target:

       h(e)  = min(approach_height_m, funnel_slope · max(0, e − xy_align_tol_m))
       w     = t                                   if e_xy ≤ xy_align_tol_m
       w     = (t_x, t_y, t_z + h(e_xy))           otherwise,

   so far from the target the point travels at the safe height z_s = t_z + approach_height_m, and
   it comes down the cone as it closes in horizontally; it reaches t_z only once aligned. A peg
   knocked off-centre near the opening (by contact or by random actions) rises just enough to
   re-centre instead of leaving the funnel: it is funnelled into the opening rather than slid
   across the box top.
2. **Proportional step with rise-first gating.** Δ = k (w − p) with k = gain_per_step (the fraction
   of the error closed in one step). While not aligned and below the safe height, the horizontal
   part is scaled by s = clip(1 − (w_z − p_z) / rise_band_m, 0, 1): a point more than rise_band_m
   below z_s first rises vertically, then curves over (a point below the box top cannot clip it).
3. **Barriers** (barrier-type RMPs, §III-B), for each obstacle box B with signed distance d(p) and
   outward unit normal n = ∇d (see :func:`box_signed_distance`), when d < barrier_margin_m (= m):

   * velocity projection: if Δ·n < 0, Δ ← Δ − (Δ·n) n (the motion into B is removed);
   * head-on tie-break: with c = −Δ·n / ‖Δ‖ ∈ (0, 1] (1 when moving straight at B) and
     u = normalise(e_z − (e_z·n) n) the upward tangent of B's surface,
     Δ ← Δ + slide_gain · c · (−Δ·n) · u, so motion against a wall turns into sliding up and
     over it instead of stalling in the local minimum of attraction + barrier;
   * repulsion: Δ ← Δ + barrier_gain · (1 / max(d, d_min) − 1 / m) · n, which is 0 at d = m and
     grows like 1/d near the surface (d_min = barrier_min_distance_m bounds it, also inside B).

   With several obstacles, the projections are then repeated (alternating projections onto the
   half-spaces Δ·n_i ≥ 0) so no active barrier is violated by another one's terms.
4. **Saturation.** Δ ← Δ · min(1, max_step_m / ‖Δ‖). The action is a = clip(Δ / action_scale_m,
   −1, 1); since max_step_m ≤ action_scale_m the clip never binds and a · action_scale_m = Δ.

Safety argument: the signed distance of a convex box is a convex function, so d(p + Δ) ≥ d(p) + n·Δ.
Within the margin every term leaves n·Δ ≥ 0, hence d never decreases; outside it a step of at most
max_step_m < barrier_margin_m cannot reach the surface. A single obstacle is therefore never entered
by the kinematic point p ← p + Δ. Limitations: a target inside an obstacle's margin may not be
reached, and motion straight down onto a box top (n = e_z, no upward tangent) stalls above it.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from guapo_robosuite.config import Config, setting
from guapo_robosuite.errors import ActionError, ConfigError
from guapo_robosuite.geometry.frames import yaw_matrix
from guapo_robosuite.geometry.validation import finite_vector

if TYPE_CHECKING:  # imported only for typing: importing controllers stays light (pure NumPy)
    from guapo_robosuite.geometry.regions import BoxRegion

FloatArray = NDArray[np.float64]

_E_Z = np.array([0.0, 0.0, 1.0])


@dataclass(frozen=True)
class AttractorConfig(Config):
    """Gains and limits of :class:`Attractor` (defaults: Panda, robosuite OSC_POSITION at 20 Hz)."""

    gain_per_step: float = setting(0.5, low=0.0, low_open=True, high=1.0)
    """Fraction of the remaining error closed per 20 Hz step, dimensionless."""
    max_step_m: float = setting(0.03, low=0.0, low_open=True, high="action_scale_m")
    """Saturation of the step length ‖Δ‖, metres per step."""
    approach_height_m: float = setting(0.06, low=0.0)
    """Height above the target at which the point travels while far from it horizontally, metres."""
    funnel_slope: float = setting(2.0, low=0.0, low_open=True)
    """Slope of the approach cone h(e) = funnel_slope · (e − xy_align_tol_m), metres of height per metre of
    horizontal error, dimensionless. 2.0 is the scripted baselines' steep funnel, which re-centres a knocked peg by
    lifting it; GUAPO trains with a shallower one (``TrainConfig.attractor``)."""
    approach_funnel_slope: float | None = setting(None, low=0.0, low_open=True)
    """The cone's slope while the point *approaches* (the caller says when: GUAPO's switch until the tip first
    enters Ŝ_u, :class:`~guapo_robosuite.guapo.switch.HybridController`), dimensionless; None: ``funnel_slope``
    throughout. A steep approach (2.0, the scripted baselines' cone) keeps the peg above the box top until it is
    over the target, where a shallow re-capture cone, its path meeting the box's side when the target is estimated
    low on the approach side, may leave the tip pressed against that side (docs/results.md, the ``paper`` tier)."""
    xy_align_tol_m: float = setting(0.004, low=0.0, low_open=True)
    """Horizontal error below which the point descends onto the target, metres."""
    xy_release_tol_m: float | None = setting(None, low=0.0, low_open=True)
    """The scripted π_MB (:class:`~guapo_robosuite.controllers.scripted.MBPolicy`) only: a tip below the opening
    keeps descending while its horizontal error is at most this, metres; None: ``xy_align_tol_m``. Inside the
    hole the walls bound the error by the play per side, which may exceed a tight alignment tolerance."""
    rise_band_m: float = setting(0.06, low=0.0, low_open=True)
    """Height band below the safe height over which horizontal motion fades in; further below, the point rises
    vertically first, metres."""
    barrier_margin_m: float = setting(0.05, low=0.0, low_open=True)
    """Influence distance of obstacle barriers, metres (with obstacles it must exceed max_step_m, so one step
    cannot jump into an obstacle)."""
    barrier_gain: float = setting(1e-4, low=0.0)
    """Strength k_b of the repulsion k_b (1/d − 1/m), square metres (metres of push per 1/metre)."""
    barrier_min_distance_m: float = setting(0.002, low=0.0, low_open=True, high="barrier_margin_m", high_open=True)
    """d_min, lower bound on d in the repulsion, metres."""
    slide_gain: float = setting(1.0, low=0.0)
    """Weight of the head-on tie-break that slides up over an obstacle, dimensionless."""
    action_scale_m: float = setting(0.05, low=0.0, low_open=True)
    """End-effector displacement of an action of 1.0, metres per step (robosuite OSC_POSITION output_max = 0.05)."""


def _point(name: str, value: ArrayLike) -> FloatArray:
    """``value`` as a finite float64 (3,) array, else :class:`ActionError` naming ``name``."""
    return finite_vector(name, value, ActionError)


def box_signed_distance(box: BoxRegion, point_world: ArrayLike) -> tuple[float, FloatArray]:
    """Signed distance from ``point_world`` to ``box`` and the outward unit normal n = ∇d (world).

    With q = Rᵀ (p − c) the point in the box frame (``BoxRegion.to_local``), h the half-extents and
    e = |q| − h (per axis):

        outside (some e_i > 0):  d = ‖max(e, 0)‖,        n_local = sign(q) ⊙ max(e, 0) / d
        inside  (all e_i ≤ 0):   d = max_i e_i  (≤ 0),   n_local = sign(q_i*) e_i*,  i* = argmax_i e_i

    and n = R n_local. sign(0) is taken as +1. Returns (d in metres, n of shape (3,)).
    """
    p = _point("point_world", point_world)
    q = box.to_local(p)  # (3,) box frame
    excess = np.abs(q) - box.half_extents_m  # (3,)
    sign = np.where(q >= 0.0, 1.0, -1.0)  # (3,)
    outside = np.maximum(excess, 0.0)  # (3,)
    d_out = float(np.linalg.norm(outside))
    if d_out > 0.0:
        dist = d_out
        n_local = sign * outside / d_out  # (3,)
    else:
        i = int(np.argmax(excess))
        dist = float(excess[i])
        n_local = np.zeros(3)
        n_local[i] = sign[i]
    return dist, yaw_matrix(box.yaw_rad) @ n_local


def _check_box(index: int, box: Any) -> None:
    """Duck-typed check that ``box`` is a BoxRegion (avoids importing the environments package)."""
    ok = all(hasattr(box, attr) for attr in ("to_local", "half_extents_m", "yaw_rad", "center_world"))
    if not ok or np.shape(box.half_extents_m) != (3,):
        raise ConfigError(f"obstacles[{index}] must be a BoxRegion, got {type(box).__name__}")


class Attractor:
    """Target attractor with approach from above and box barriers (paper §III-B, §IV-B).

    See the module docstring for the formulas. ``obstacles`` are the (over-approximated) obstacle
    sets Ŝ_u^obst to be kept out of, as :class:`~guapo_robosuite.geometry.regions.BoxRegion`.
    """

    def __init__(self, config: AttractorConfig | None = None, obstacles: Sequence[BoxRegion] = ()) -> None:
        if config is None:
            config = AttractorConfig()
        if not isinstance(config, AttractorConfig):
            raise ConfigError(f"config must be an AttractorConfig, got {type(config).__name__}")
        if isinstance(obstacles, (str, bytes)) or not isinstance(obstacles, Sequence):
            raise ConfigError(f"obstacles must be a sequence of BoxRegion, got {type(obstacles).__name__}")
        for i, box in enumerate(obstacles):
            _check_box(i, box)
        if obstacles and config.max_step_m >= config.barrier_margin_m:
            raise ConfigError(
                f"barrier_margin_m must exceed max_step_m={config.max_step_m} when obstacles are given "
                f"(one step must not jump into an obstacle), got {config.barrier_margin_m}"
            )
        self._config = config
        self._obstacles: tuple[BoxRegion, ...] = tuple(obstacles)

    @property
    def config(self) -> AttractorConfig:
        """The gains and limits."""
        return self._config

    @property
    def obstacles(self) -> tuple[BoxRegion, ...]:
        """The obstacle boxes, world frame."""
        return self._obstacles

    def waypoint(self, point_world: ArrayLike, target_world: ArrayLike, approaching: bool = False) -> FloatArray:
        """The point aimed at this step, (3,) world metres: t if aligned, else (t_x, t_y, t_z + h(e_xy))."""
        p = _point("point_world", point_world)
        t = _point("target_world", target_world)
        return self._waypoint(p, t, approaching)

    def _waypoint(self, p: FloatArray, t: FloatArray, approaching: bool) -> FloatArray:
        cfg = self._config
        err_xy = float(np.linalg.norm(p[:2] - t[:2]))
        if err_xy <= cfg.xy_align_tol_m:
            return t.copy()
        slope = cfg.approach_funnel_slope if approaching and cfg.approach_funnel_slope is not None else cfg.funnel_slope
        height = min(cfg.approach_height_m, slope * (err_xy - cfg.xy_align_tol_m))
        return np.array([t[0], t[1], t[2] + height])  # (3,)

    def displacement_m(self, point_world: ArrayLike, target_world: ArrayLike, approaching: bool = False) -> FloatArray:
        """The step Δ for the next 20 Hz step, (3,) world metres, ‖Δ‖ ≤ max_step_m.

        ``point_world`` is the controlled point (peg tip), ``target_world`` the goal, both (3,)
        world metres; ``approaching``: the cone of ``approach_funnel_slope`` (where set) instead of ``funnel_slope``.
        :class:`ActionError` names the argument if either point is malformed or non-finite, and
        names both if they are so far apart (~1e154 m and more) that their distance overflows the float range.
        """
        p = _point("point_world", point_world)  # (3,)
        t = _point("target_world", target_world)  # (3,)
        with np.errstate(over="ignore", invalid="ignore"):
            gap_m = float(np.linalg.norm(t - p))  # inf if t - p or its norm overflows
        if not math.isfinite(gap_m):
            raise ActionError(
                f"point_world {p.tolist()} and target_world {t.tolist()} are too far apart: their distance is "
                "not a finite float"
            )
        cfg = self._config
        w = self._waypoint(p, t, approaching)  # (3,)
        delta = cfg.gain_per_step * (w - p)  # (3,)
        aligned = float(np.linalg.norm(p[:2] - t[:2])) <= cfg.xy_align_tol_m
        if not aligned:
            deficit = w[2] - p[2]
            if deficit > 0.0:
                delta[:2] *= min(max(1.0 - deficit / cfg.rise_band_m, 0.0), 1.0)
        if self._obstacles:
            delta = self._apply_barriers(p, delta)
        norm = float(np.linalg.norm(delta))
        if norm > cfg.max_step_m:
            delta *= cfg.max_step_m / norm
        return delta

    def action(self, point_world: ArrayLike, target_world: ArrayLike, approaching: bool = False) -> FloatArray:
        """The normalised OSC_POSITION action a = clip(Δ / action_scale_m, −1, 1), (3,) float64."""
        delta = self.displacement_m(point_world, target_world, approaching)
        return np.clip(delta / self._config.action_scale_m, -1.0, 1.0)

    def _apply_barriers(self, p: FloatArray, delta: FloatArray) -> FloatArray:
        """Projection, head-on tie-break and repulsion of every obstacle within the margin."""
        cfg = self._config
        v = delta.copy()  # (3,)
        active: list[FloatArray] = []
        for box in self._obstacles:
            dist, n = box_signed_distance(box, p)  # float, (3,)
            if dist >= cfg.barrier_margin_m:
                continue
            active.append(n)
            inward = float(v @ n)
            if inward < 0.0:
                speed = float(np.linalg.norm(v))
                v = v - inward * n  # remove the motion into the obstacle
                up = _E_Z - float(_E_Z @ n) * n  # (3,) upward tangent of the surface
                up_norm = float(np.linalg.norm(up))
                if up_norm > 1e-9 and speed > 0.0:
                    head_on = -inward / speed  # cos of the angle between Δ and −n, in (0, 1]
                    v = v + cfg.slide_gain * head_on * (-inward) * up / up_norm
            v = v + cfg.barrier_gain * (1.0 / max(dist, cfg.barrier_min_distance_m) - 1.0 / cfg.barrier_margin_m) * n
        if len(active) > 1:
            for _ in range(20):  # alternating projections onto {Δ : Δ·n_i ≥ 0}
                violated = False
                for n in active:
                    inward = float(v @ n)
                    if inward < -1e-12:
                        v = v - inward * n
                        violated = True
                if not violated:
                    break
        return v
