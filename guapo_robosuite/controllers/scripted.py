"""Scripted model-based baselines (paper §V-A): MB-Perfect and MB-Rand-Perfect.

:class:`MBPolicy` is π_MB of the paper: the :class:`~guapo_robosuite.controllers.attractor.Attractor`
(the RMP stand-in, §IV-B) drives the peg tip p = ``obs["peg_tip_pos"]`` to the hole opening o and
then through it to the insertion goal g = o − [0, 0, insertion_depth_m]:

    target(p) = g   if ‖p_xy − o_xy‖ ≤ xy_align_tol_m   (aligned above the hole: descend through it)
              = g   if p_z < o_z and ‖p_xy − o_xy‖ ≤ xy_release_tol_m   (in the hole: keep descending)
              = o   otherwise                            (approach the opening from above)
    Δ = attractor.displacement_m(p, target(p)) + ε,     ε ~ N(0, noise_std_m² I₃)   (metres)
    a = clip(Δ / action_scale_m, −1, 1)

This is stateless in p: it equals the attractor aimed at g with the approach height raised by the
insertion depth, so the peg still travels at approach_height_m above the opening.

MB-Perfect uses the true hole position and ε = 0. MB-Rand-Perfect adds ε with σ = 2.5 cm per axis,
"the perception uncertainty from DOPE (around 2.5 cm to 3 cm)" (§V-A). MB-DOPE / MB-Rand-DOPE are
the same policies given a perceived hole position (see :meth:`MBPolicy.set_target`).
"""

from __future__ import annotations

from collections.abc import Mapping
from numbers import Integral

import numpy as np
from numpy.typing import ArrayLike, NDArray

from guapo_robosuite.controllers.attractor import Attractor, FloatArray
from guapo_robosuite.errors import ActionError, ConfigError
from guapo_robosuite.geometry.validation import finite_scalar, finite_vector
from guapo_robosuite.keys import PEG_TIP_KEY

#: Default σ of MB-Rand-Perfect's additive noise, metres of displacement per axis (paper §V-A).
DOPE_NOISE_STD_M = 0.025


def _rng(seed: int | None) -> np.random.Generator:
    if seed is not None and (isinstance(seed, bool) or not isinstance(seed, Integral) or seed < 0):
        raise ConfigError(f"seed must be None or a non-negative int, got {seed!r}")
    return np.random.default_rng(None if seed is None else int(seed))


class MBPolicy:
    """π_MB: the attractor servoing the peg tip into the hole, optionally with Gaussian action noise.

    Args:
        target_world: the hole opening o, world frame, metres, (3,).
        attractor: the model-based controller; a default :class:`Attractor` when None.
        insertion_depth_m: how far below the opening the tip is driven, metres, ≥ 0.
        noise_std_m: σ of the per-axis displacement noise ε, metres, ≥ 0 (0 disables it).
        seed: seed of the policy's own ``np.random.Generator``; None draws fresh entropy.

    ``reset()`` does not reseed: the noise stream continues across episodes; ``seed(s)`` reseeds.
    """

    def __init__(
        self,
        target_world: ArrayLike,
        attractor: Attractor | None = None,
        insertion_depth_m: float = 0.04,
        noise_std_m: float = 0.0,
        seed: int | None = None,
    ) -> None:
        if attractor is None:
            attractor = Attractor()
        if not isinstance(attractor, Attractor):
            raise ConfigError(f"attractor must be an Attractor, got {type(attractor).__name__}")
        depth = finite_scalar("insertion_depth_m", insertion_depth_m)
        if depth < 0.0:
            raise ConfigError(f"insertion_depth_m must be >= 0, got {insertion_depth_m}")
        noise = finite_scalar("noise_std_m", noise_std_m)
        if noise < 0.0:
            raise ConfigError(f"noise_std_m must be >= 0, got {noise_std_m}")
        self._attractor = attractor
        self._depth = depth
        self._noise_std = noise
        self._target = finite_vector("target_world", target_world)
        self._gen = _rng(seed)

    @property
    def attractor(self) -> Attractor:
        """The model-based controller."""
        return self._attractor

    @property
    def target_world(self) -> FloatArray:
        """The hole opening o aimed at, world frame, metres, (3,) (a copy)."""
        return self._target.copy()

    @property
    def insertion_depth_m(self) -> float:
        """Depth below the opening the tip is driven to, metres."""
        return self._depth

    @property
    def noise_std_m(self) -> float:
        """σ of the additive displacement noise, metres per axis."""
        return self._noise_std

    def set_target(self, target_world: ArrayLike) -> None:
        """Aim at a new hole opening (e.g. a new episode's true or perceived hole), (3,) world metres."""
        self._target = finite_vector("target_world", target_world)

    def seed(self, seed: int | None) -> None:
        """Restart the noise stream from ``seed``."""
        self._gen = _rng(seed)

    def reset(self) -> None:
        """Start of an episode: the policy is stateless in the observation; the noise stream continues."""

    def insertion_goal(self) -> FloatArray:
        """g = o − [0, 0, insertion_depth_m], world metres, (3,)."""
        goal: FloatArray = self._target - np.array([0.0, 0.0, self._depth])
        return goal

    def current_target(self, peg_tip_world: ArrayLike) -> FloatArray:
        """g when the tip is horizontally aligned with the opening (within xy_align_tol_m), or below the opening
        within xy_release_tol_m (where that is set), else o."""
        tip = np.asarray(peg_tip_world, dtype=np.float64)
        e_xy = float(np.linalg.norm(tip[:2] - self._target[:2]))
        cfg = self._attractor.config
        release = cfg.xy_release_tol_m
        if e_xy <= cfg.xy_align_tol_m or (release is not None and tip[2] < self._target[2] and e_xy <= release):
            return self.insertion_goal()
        return self._target.copy()

    def displacement_m(self, obs: Mapping[str, NDArray[np.float64]]) -> FloatArray:
        """Δ in metres before normalisation (noise included), (3,)."""
        if PEG_TIP_KEY not in obs:
            raise ActionError(f'obs must contain "{PEG_TIP_KEY}" (peg tip, world, (3,)); keys: {sorted(obs)}')
        try:
            tip = np.asarray(obs[PEG_TIP_KEY], dtype=np.float64)
        except (TypeError, ValueError) as exc:
            raise ActionError(f'obs["{PEG_TIP_KEY}"] must be numeric, got {obs[PEG_TIP_KEY]!r}') from exc
        if tip.shape != (3,) or not np.all(np.isfinite(tip)):
            raise ActionError(f'obs["{PEG_TIP_KEY}"] must be a finite (3,) array, got {tip.tolist()}')
        delta = self._attractor.displacement_m(tip, self.current_target(tip))  # (3,)
        if self._noise_std > 0.0:
            delta = delta + self._gen.normal(0.0, self._noise_std, size=3)
        return delta

    def predict(self, obs: Mapping[str, NDArray[np.float64]]) -> NDArray[np.float64]:
        """a = clip(Δ / action_scale_m, −1, 1), (3,) float64."""
        delta = self.displacement_m(obs)
        action = np.clip(delta / self._attractor.config.action_scale_m, -1.0, 1.0)
        return np.asarray(action, dtype=np.float64)


def mb_perfect(
    hole_pos_world: ArrayLike, attractor: Attractor | None = None, insertion_depth_m: float = 0.04
) -> MBPolicy:
    """MB-Perfect (§V-A): the scripted policy given the true hole opening, no noise."""
    return MBPolicy(hole_pos_world, attractor=attractor, insertion_depth_m=insertion_depth_m)


def mb_rand_perfect(
    hole_pos_world: ArrayLike,
    noise_std_m: float = DOPE_NOISE_STD_M,
    seed: int | None = None,
    attractor: Attractor | None = None,
    insertion_depth_m: float = 0.04,
) -> MBPolicy:
    """MB-Rand-Perfect (§V-A): MB-Perfect plus N(0, σ²) displacement noise, σ = 2.5 cm by default."""
    return MBPolicy(
        hole_pos_world, attractor=attractor, insertion_depth_m=insertion_depth_m, noise_std_m=noise_std_m, seed=seed
    )
