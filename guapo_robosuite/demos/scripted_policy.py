"""The scripted demo policy of the β-VAE's off-line data set (paper §IV-C, §IV-D): its settings
(:class:`CollectionConfig`), one episode's draws from them (:class:`EpisodePlan`) and the policy that acts them out
(:class:`CollectionPolicy`); :mod:`guapo_robosuite.demos.collection` runs it in the env and writes the demos.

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
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from guapo_robosuite.config import Config, setting
from guapo_robosuite.controllers.attractor import Attractor, AttractorConfig
from guapo_robosuite.controllers.scripted import MBPolicy
from guapo_robosuite.errors import ConfigError
from guapo_robosuite.keys import PEG_TIP_KEY

FloatArray = NDArray[np.float64]

#: The (low, high) ranges of :class:`CollectionConfig`, each drawn from uniformly: low <= high.
RANGE_FIELDS = ("miss_phase_steps", "mb_noise_std_range_m", "explore_std_range", "explore_steps_range",
                "approach_height_range_m", "gain_per_step_range", "max_step_range_m")


@dataclass(frozen=True)
class CollectionConfig(Config):
    """How the scripted collection policy mixes its behaviours (see the module docstring). Each range is a
    (low, high) pair with low <= high, drawn from uniformly per episode (integers: both ends included)."""

    horizon: int = setting(300, low=1, high=100_000)
    """Steps per demo at most, policy steps (20 Hz). Passed to the env as its ``horizon``."""
    miss_offset_max_m: float = setting(0.03, low=0.0)
    """Largest horizontal offset r of the aim point during the offset phase, metres (0–3 cm)."""
    miss_phase_steps: tuple[int, int] = setting((20, 150), low=0, high=100_000)
    """Range (inclusive) of T_off, the steps aimed at the offset point before recovery, policy steps."""
    p_no_recovery: float = setting(0.2, low=0.0, high=1.0)
    """Probability that an episode keeps the offset aim to the end (rim misses), in [0, 1]."""
    mb_noise_std_range_m: tuple[float, float] = setting((0.0, 0.015), low=0.0)
    """Range of σ_mb, the MB policy's displacement noise per axis, metres."""
    explore_std_range: tuple[float, float] = setting((0.1, 0.5), low=0.0)
    """Range of σ_ex, the exploratory action perturbation inside/around S_u, action units (1 = action_scale_m)."""
    explore_steps_range: tuple[int, int] = setting((0, 80), low=0, high=100_000)
    """Range (inclusive) of the number of steps inside the exploration region that get the perturbation, policy
    steps."""
    explore_scale: float = setting(1.5, low=1.0)
    """Factor on S_u's half-extents that gives the region where exploration is added, dimensionless, >= 1."""
    approach_height_range_m: tuple[float, float] = setting((0.03, 0.10), low=0.0)
    """Range of the attractor's approach height above the target, metres."""
    gain_per_step_range: tuple[float, float] = setting((0.3, 0.7), low=0.0, low_open=True, high=1.0)
    """Range of the attractor's fraction of the error closed per step, dimensionless, in (0, 1]."""
    max_step_range_m: tuple[float, float] = setting((0.015, 0.03), low=0.0, low_open=True)
    """Range of the attractor's step cap, metres per step, > 0 (capped at the env's ``action_scale_m``)."""
    via_point_prob: float = setting(0.3, low=0.0, high=1.0)
    """Probability of a via point before the offset phase, in [0, 1]."""
    via_box_m: tuple[tuple[float, float], tuple[float, float], tuple[float, float]] = setting(
        ((-0.10, 0.10), (-0.10, 0.10), (0.05, 0.15)))
    """Via point range relative to the hole opening, metres: a (low, high) pair per axis (x, y, z)."""
    via_steps: int = setting(25, low=0, high=100_000)
    """Most steps spent going to the via point, policy steps."""

    def check(self) -> None:
        """Each range, and each axis of ``via_box_m``, is ordered (low <= high)."""
        pairs = [(name, getattr(self, name)) for name in RANGE_FIELDS]
        pairs += [(f"via_box_m[{axis}]", pair) for axis, pair in zip("xyz", self.via_box_m)]
        for name, (low, high) in pairs:
            if low > high:
                raise ConfigError(f"CollectionConfig.{name} must be a (low, high) pair with low <= high, "
                                  f"got {(low, high)!r}")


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


__all__ = ["RANGE_FIELDS", "CollectionConfig", "CollectionPolicy", "EpisodePlan"]
