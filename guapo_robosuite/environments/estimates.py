"""The env's estimate of the hole: Ŝ_u with μ̂_hole and σ, filled at reset (``S_u_hat_source``) and observed on request.

``PegInHoleConfig.S_u_hat_source`` says where the estimate comes from at every reset ('manual': the caller's
``set_S_u_hat``; 'true': the true S_u; 'simulated_perception': the simulated detector on the workspace camera), and
``PegInHoleConfig.estimate_observation`` adds it to the observations as :data:`HOLE_POS_ESTIMATE_KEY` (μ̂_hole,
world frame, metres, (3,)) and :data:`HOLE_POS_STD_KEY` (σ per world axis, metres, (3,)).
"""

from __future__ import annotations

from collections import OrderedDict
from typing import TYPE_CHECKING, Any, NamedTuple

import numpy as np
from numpy.typing import NDArray
from robosuite.utils.observables import Observable, sensor

from guapo_robosuite.geometry.regions import BoxRegion

if TYPE_CHECKING:
    from guapo_robosuite.environments.peg_in_hole import PegInHole
    from guapo_robosuite.environments.perception import EnvPerception

FloatArray = NDArray[np.float64]

#: Observation key of μ̂_hole: the estimated centre of the hole opening, world frame, metres, (3,).
HOLE_POS_ESTIMATE_KEY = "hole_pos_estimate"
#: Observation key of σ: the per-world-axis standard deviation of μ̂_hole, metres, (3,).
HOLE_POS_STD_KEY = "hole_pos_std"
#: The observable modality of both keys; robosuite concatenates them into ``estimate-state``.
ESTIMATE_MODALITY = "estimate"
#: Mixed into the env seed for the simulated detector's stream (apart from the box placement's and the start noise's).
_PERCEPTION_SEED_TAG = 0x70657263


class HoleEstimate(NamedTuple):
    """μ̂_hole (world frame, metres, (3,)) and σ (per world axis, metres, (3,))."""

    mu_hole_world: FloatArray
    sigma_hole_m: FloatArray


def estimate_of_region(region: BoxRegion, S_u_half_extents_m: Any) -> HoleEstimate:
    """The estimate a region Ŝ_u stands for: its centre, and its widening beyond S_u (perception widens S_u by σ)."""
    sigma = np.maximum(np.asarray(region.half_extents_m, dtype=np.float64) - np.asarray(S_u_half_extents_m), 0.0)
    return HoleEstimate(np.array(region.center_world, dtype=np.float64), sigma)


def perception_seed(env_seed: int | None) -> int | None:
    """The simulated detector's seed, derived from the env seed (None: fresh entropy)."""
    if env_seed is None:
        return None
    return int(np.random.SeedSequence([int(env_seed), _PERCEPTION_SEED_TAG]).generate_state(1)[0])


def make_perception(env: PegInHole, env_seed: int | None) -> EnvPerception:
    """The simulated-detector perception of ``env`` ('simulated_perception')."""
    from guapo_robosuite.environments.perception import EnvPerception

    return EnvPerception(env, "simulated", seed=perception_seed(env_seed))


def fill_at_reset(env: PegInHole) -> None:
    """Set the env's Ŝ_u for the new episode from ``config.S_u_hat_source`` (the box is placed already)."""
    source = env.config.S_u_hat_source
    if source == "manual":
        if env.config.box_placement == "random":
            env.set_S_u_hat(None)  # a new box: the caller's estimate of the old one no longer holds
        return
    if source == "true":
        env.set_S_u_hat(BoxRegion(env.hole_pos_world, np.array(env.config.S_u_half_extents_m), 0.0, name="S_u_hat"))
        return
    estimate = env.perception().estimate(env)
    env.set_S_u_hat(estimate.S_u_hat)
    env.hole_estimate = HoleEstimate(np.array(estimate.mu_hole_world), np.array(estimate.sigma_hole_m))
    env.pose_estimate = estimate


def current_estimate(env: PegInHole) -> HoleEstimate:
    """The env's estimate, or the wide prior region's centre and half extents where none is set."""
    if env.hole_estimate is not None:
        return env.hole_estimate
    prior = env.prior_region
    return HoleEstimate(np.array(prior.center_world), np.array(prior.half_extents_m))


def estimate_observables(env: PegInHole) -> OrderedDict[str, Observable]:
    """The :data:`HOLE_POS_ESTIMATE_KEY` and :data:`HOLE_POS_STD_KEY` observables (``estimate_observation``)."""

    @sensor(modality=ESTIMATE_MODALITY)
    def hole_pos_estimate(obs_cache: dict[str, Any]) -> FloatArray:
        return current_estimate(env).mu_hole_world

    @sensor(modality=ESTIMATE_MODALITY)
    def hole_pos_std(obs_cache: dict[str, Any]) -> FloatArray:
        return current_estimate(env).sigma_hole_m

    out: OrderedDict[str, Observable] = OrderedDict()
    for name, fn in ((HOLE_POS_ESTIMATE_KEY, hole_pos_estimate), (HOLE_POS_STD_KEY, hole_pos_std)):
        out[name] = Observable(name=name, sensor=fn, sampling_rate=env.control_freq)
    return out
