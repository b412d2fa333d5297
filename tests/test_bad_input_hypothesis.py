"""Property-based sweeps of bad input (hypothesis): every public constructor and entry point refuses a bad value with
the package's own exception (``guapo_robosuite.errors``) whose message names the argument, and accepts every valid
value. tests/test_bad_input.py holds the hand-picked cases; this file draws them.

A bad value is drawn per field from its kind: NaN, ±inf, a bool, a string, None, a list, an int beyond the float
range (10**309 and up), a number outside the documented range, a tuple of the wrong length or with one bad element.
A valid value is drawn inside the documented range, one field at a time from the defaults (cross-field constraints,
such as the hole being wider than the peg, hold against the other defaults).

Every init field of the dataclass configs is swept (test_every_validated_field_is_swept); the fields that were once
left unvalidated keep a hand-picked regression test each.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass, fields
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import robosuite
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from guapo_robosuite.controllers.attractor import Attractor, AttractorConfig
from guapo_robosuite.demos import DemoFile, DemoWriter
from guapo_robosuite.environments import PegInHole, PegInHoleConfig
from guapo_robosuite.environments.perception import DETECTORS
from guapo_robosuite.errors import ActionError, ConfigError, DataFileError
from guapo_robosuite.experiments.study import PRESETS as STUDY_PRESETS
from guapo_robosuite.experiments.study import StudyPreset, get_preset
from guapo_robosuite.geometry.regions import BoxRegion
from guapo_robosuite.guapo.switch import MODES, HybridController, HybridEnvConfig
from guapo_robosuite.perception.detectors import SimulatedDetectorConfig
from guapo_robosuite.perception.estimate import EstimatorConfig
from guapo_robosuite.perception.learned import PerceptionTrainingConfig
from guapo_robosuite.perception.pnp import SUPPORTED_FLAGS
from guapo_robosuite.training import TrainConfig
from guapo_robosuite.vae.config import PRESETS as VAE_PRESETS
from guapo_robosuite.vae.config import VAETrainingConfig

SWEEP = settings(max_examples=250, deadline=None, suppress_health_check=[HealthCheck.too_slow])
VALID = settings(max_examples=100, deadline=None, suppress_health_check=[HealthCheck.too_slow])

# ------------------------------------------------------------------------------------------------
# strategies of bad values
# ------------------------------------------------------------------------------------------------
NONFINITE = st.sampled_from([math.nan, math.inf, -math.inf])
HUGE_INT = st.integers(min_value=10**309, max_value=10**320) | st.integers(min_value=-(10**320), max_value=-(10**309))
NOT_A_NUMBER = st.one_of(
    st.none(), st.text(max_size=4), st.binary(max_size=3), st.lists(st.integers(0, 3), max_size=3),
    st.dictionaries(st.text(max_size=2), st.integers(), max_size=1), st.builds(object), st.complex_numbers(max_magnitude=2),
)
BAD_SCALAR = NONFINITE | st.booleans() | NOT_A_NUMBER | HUGE_INT


def _floats(lo: float, hi: float, *, lo_open: bool = False, hi_open: bool = False) -> st.SearchStrategy[float]:
    return st.floats(lo, hi, exclude_min=lo_open, exclude_max=hi_open, allow_nan=False, allow_infinity=False)


def bad_real(lo: float | None = None, hi: float | None = None, *, lo_open: bool = False, hi_open: bool = False,
             finite: bool = True) -> st.SearchStrategy[Any]:
    """Values a finite real field in [lo, hi] (ends open as flagged) must refuse."""
    parts = [st.booleans(), NOT_A_NUMBER]
    if finite:
        parts += [NONFINITE, HUGE_INT]
    else:
        parts.append(st.just(math.nan))
    if lo is not None:
        below = st.floats(max_value=lo, exclude_max=not lo_open, allow_nan=False, allow_infinity=not finite)
        parts += [below.filter(lambda v: v < lo or (lo_open and v == lo)), st.integers(max_value=math.floor(lo) - 1)]
    if hi is not None:
        above = st.floats(min_value=hi, exclude_min=not hi_open, allow_nan=False, allow_infinity=not finite)
        parts += [above.filter(lambda v: v > hi or (hi_open and v == hi)), st.integers(min_value=math.floor(hi) + 1)]
    return st.one_of(*parts)


#: π_RL's action range: a number in (0, 1], or None (the task's).
SCALE_OR_TASKS = bad_real(0.0, 1.0, lo_open=True).filter(lambda v: v is not None)


def bad_int(low: int, high: int | None = None) -> st.SearchStrategy[Any]:
    """Values an integer field in [low, high] must refuse (floats, integral ones included, are refused)."""
    parts = [st.integers(max_value=low - 1), st.floats(), st.booleans(), st.none(), st.text(max_size=3),
             st.lists(st.integers(), max_size=2)]
    if high is not None:
        parts.append(st.integers(min_value=high + 1))
    return st.one_of(*parts)


def bad_bool() -> st.SearchStrategy[Any]:
    return st.one_of(st.integers(), st.floats(), st.none(), st.text(max_size=3), st.lists(st.booleans(), max_size=2))


def bad_choice(allowed: tuple[Any, ...]) -> st.SearchStrategy[Any]:
    return st.one_of(st.text(max_size=8), st.integers(), st.none(), st.booleans(), st.lists(st.text(max_size=2), max_size=2),
                     st.sampled_from([a.upper() for a in allowed if isinstance(a, str)] or [None])
                     ).filter(lambda v: not isinstance(v, str) or v not in allowed)


GOOD_ELEMENT = _floats(-1.0, 1.0)
BAD_ELEMENT = NONFINITE | st.booleans() | st.none() | st.text(max_size=2) | HUGE_INT | st.lists(st.floats(), max_size=2)


def one_bad_element(n: int, good: st.SearchStrategy[Any], bad: st.SearchStrategy[Any]) -> st.SearchStrategy[tuple[Any, ...]]:
    """n-tuples of ``good`` values with one position replaced by a ``bad`` one."""
    return st.tuples(st.lists(good, min_size=n, max_size=n), st.integers(0, n - 1), bad).map(
        lambda t: tuple(t[0][: t[1]] + [t[2]] + t[0][t[1] + 1:]))


def bad_tuple(n: int, good: st.SearchStrategy[Any] = GOOD_ELEMENT, extra: st.SearchStrategy[Any] | None = None
              ) -> st.SearchStrategy[Any]:
    """Values an n-tuple-of-reals field must refuse: wrong length, one bad element, a scalar, a string, None."""
    parts = [
        st.lists(good, max_size=n + 3).filter(lambda v: len(v) != n).map(tuple),
        one_bad_element(n, good, BAD_ELEMENT),
        st.floats(), st.integers(), st.none(), st.text(max_size=n + 1), st.booleans(),
    ]
    if extra is not None:
        parts.append(extra)
    return st.one_of(*parts)


REVERSED_PAIR = st.tuples(_floats(-10, 10), _floats(-10, 10)).filter(lambda t: t[0] != t[1]).map(
    lambda t: (max(t), min(t)))
ORDERED_PAIR = st.tuples(_floats(-10, 10), _floats(-10, 10)).map(lambda t: (min(t), max(t)))


def bad_net_arch() -> st.SearchStrategy[Any]:
    return st.one_of(st.just(()), st.lists(st.integers(1, 64), min_size=1, max_size=3),
                     one_bad_element(2, st.integers(1, 64), st.integers(max_value=0) | st.floats() | st.booleans()
                                     | st.none() | st.text(max_size=2)),
                     st.integers(), st.none(), st.text(max_size=3))


# ------------------------------------------------------------------------------------------------
# the constructors and their fields
# ------------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class Spec:
    """How to sweep one constructor: ``make(**{field: value})``; ``bad`` and ``valid`` per field; the names a
    refusal of a field may give (default: the field; a cross-field rule may name the other field)."""

    make: Callable[..., Any]
    bad: Mapping[str, st.SearchStrategy[Any]]
    valid: Mapping[str, st.SearchStrategy[Any]]
    names: Mapping[str, tuple[str, ...]] = None  # type: ignore[assignment]

    def names_of(self, name: str) -> tuple[str, ...]:
        return (self.names or {}).get(name, (name,))


#: PegInHoleConfig fields that were once not validated, with a bad value each (test_peg_in_hole_config_refuses_...)
PEG_ONCE_UNVALIDATED = {
    "use_wrist_camera": "yes", "hold_orientation": "no", "lean_control": None, "lean_wrist_render": 2,
    "global_camera_pos_world": (math.nan, 0.0, 1.0), "global_camera_target_world": "centre",
}
PEG_FLAGS = ("use_wrist_camera", "hold_orientation", "lean_control", "lean_wrist_render", "estimate_observation")

POS = bad_real(0.0, lo_open=True)
CAMERA_POINT = st.tuples(*[_floats(-3.0, 3.0)] * 3)
NONNEG = bad_real(0.0)
PEG = PegInHoleConfig()


def _peg_config(**fields: Any) -> PegInHoleConfig:
    """PegInHoleConfig(**fields), starting from ``init_qpos`` where it is given (the default start is the paper tier's
    hand position, and a config holds one start pose)."""
    return PegInHoleConfig(**({"start_hand_pos_world": None} if "init_qpos" in fields else {}), **fields)


PEG_SPEC = Spec(
    _peg_config,
    bad={
        **{n: POS for n in ("peg_radius_m", "peg_length_m", "hole_width_m", "hole_depth_m", "box_size_xy_m",
                            "box_height_m", "goal_depth_m", "control_freq_hz", "action_scale_m")},
        "global_camera_fovy_deg": bad_real(0.0, 180.0, lo_open=True, hi_open=True),
        **{n: bad_int(1) for n in ("horizon", "wrist_camera_size_px", "global_camera_width_px", "global_camera_height_px")},
        **{n: bad_tuple(2, extra=REVERSED_PAIR) for n in ("box_x_range_m", "box_y_range_m", "box_yaw_range_rad")},
        "S_u_half_extents_m": bad_tuple(3, _floats(1e-4, 0.1), extra=one_bad_element(3, _floats(1e-4, 0.1),
                                                                                      _floats(-1.0, 0.0))),
        "init_qpos": st.one_of(  # None is the arm's own start; 6 or 7 angles (UR5e, the others)
            st.lists(GOOD_ELEMENT, max_size=10).filter(lambda v: len(v) not in (6, 7)).map(tuple),
            one_bad_element(7, GOOD_ELEMENT, BAD_ELEMENT), one_bad_element(6, GOOD_ELEMENT, BAD_ELEMENT),
            st.floats(), st.integers(), st.text(max_size=8), st.booleans()),
        "min_start_distance_m": NONNEG,
        "contact_friction": NONNEG,
        "peg_contact_margin_m": NONNEG,
        "controller": bad_choice(("osc", "impedance")),
        "controller_dynamics": bad_choice(("substep", "control_step")),
        "wrist_view_geoms": bad_choice(("scene", "task")),
        "scripted_noise_std_m": NONNEG,
        "impedance": st.one_of(st.integers(), st.text(max_size=3), st.booleans(), st.lists(st.floats(), max_size=2)),
        "attractor_xy_align_tol_m": POS,
        "attractor_xy_release_tol_m": POS.filter(lambda v: v is not None),  # None: the alignment tolerance
        "start_hand_pos_world": bad_tuple(3).filter(lambda v: v is not None),  # None: the arm's own start
        "chamfer_m": bad_real(0.0, min(PEG.hole_depth_m, (PEG.box_size_xy_m - PEG.hole_width_m) / 2) / 2, hi_open=True),
        "init_qpos_noise_rad": bad_real(0.0, 0.5),
        "wrist_camera_pos_hand_m": bad_tuple(3),
        "wrist_camera_tilt_deg": bad_real(0.0, 90.0, hi_open=True),
        "wrist_camera_fovy_deg": bad_real(0.0, 180.0, lo_open=True, hi_open=True),
        "reward_mode": bad_choice(("sparse", "shaped")),
        "box_placement": bad_choice(("random", "fixed")),
        "S_u_hat_source": bad_choice(("manual", "true", "simulated_perception")),
        **{n: bad_bool() for n in PEG_FLAGS},
        **{n: bad_tuple(3, extra=st.just(getattr(PEG, other)))  # the other point: pos == target is refused
           for n, other in (("global_camera_pos_world", "global_camera_target_world"),
                            ("global_camera_target_world", "global_camera_pos_world"))},
    },
    valid={
        "peg_radius_m": _floats(1e-4, PEG.hole_width_m / 2, hi_open=True),
        "peg_length_m": _floats(1e-3, 1.0),
        # (the default chamfer needs walls wider than 2 · chamfer_m on each side of the hole)
        "hole_width_m": _floats(2 * PEG.peg_radius_m, PEG.box_size_xy_m - 4 * PEG.chamfer_m, lo_open=True,
                                hi_open=True),
        "hole_depth_m": _floats(PEG.goal_depth_m, PEG.box_height_m, hi_open=True),
        "box_size_xy_m": _floats(PEG.hole_width_m + 4 * PEG.chamfer_m, 1.0, lo_open=True),
        "box_height_m": _floats(PEG.hole_depth_m, 1.0, lo_open=True),
        "goal_depth_m": _floats(1e-4, PEG.hole_depth_m),
        "control_freq_hz": _floats(1.0, 500.0),
        "action_scale_m": _floats(1e-3, 0.2),
        "global_camera_fovy_deg": _floats(1.0, 180.0, hi_open=True),
        "horizon": st.integers(1, 10**6),
        "wrist_camera_size_px": st.integers(1, 512),
        "box_x_range_m": ORDERED_PAIR, "box_y_range_m": ORDERED_PAIR, "box_yaw_range_rad": ORDERED_PAIR,
        "S_u_half_extents_m": st.tuples(*[_floats(1e-4, 0.2)] * 3),
        "init_qpos": st.lists(_floats(-3.0, 3.0), min_size=7, max_size=7).map(tuple),
        "min_start_distance_m": _floats(0.0, 1.0),
        "contact_friction": _floats(0.0, 2.0),
        "peg_contact_margin_m": _floats(0.0, 0.005),
        "controller": st.sampled_from(["osc", "impedance"]),
        "controller_dynamics": st.sampled_from(["substep", "control_step"]),
        "wrist_view_geoms": st.sampled_from(["scene", "task"]),
        "scripted_noise_std_m": _floats(0.0, 0.05),
        "attractor_xy_align_tol_m": _floats(1e-5, 0.03),
        "attractor_xy_release_tol_m": st.none() | _floats(1e-5, 0.02),
        "chamfer_m": _floats(0.0, min(PEG.hole_depth_m, (PEG.box_size_xy_m - PEG.hole_width_m) / 2) / 2, hi_open=True),
        "init_qpos_noise_rad": _floats(0.0, 0.5),
        "wrist_camera_pos_hand_m": st.tuples(_floats(0.01, 0.2), _floats(-0.1, 0.1), _floats(-0.1, 0.1)),
        "wrist_camera_tilt_deg": _floats(0.0, 90.0, hi_open=True),
        "wrist_camera_fovy_deg": _floats(1.0, 180.0, hi_open=True),
        "reward_mode": st.sampled_from(["sparse", "shaped"]),
        "box_placement": st.sampled_from(["random", "fixed"]),
        "S_u_hat_source": st.sampled_from(["manual", "true", "simulated_perception"]),
        **{n: st.booleans() for n in PEG_FLAGS},
        "global_camera_pos_world": CAMERA_POINT.filter(lambda v: v != PEG.global_camera_target_world),
        "global_camera_target_world": CAMERA_POINT.filter(lambda v: v != PEG.global_camera_pos_world),
    },
)

TRAIN_SPEC = Spec(  # TrainConfig's fields by their flat names (TrainConfig.LEGACY_KEYS), each refused by its part
    lambda **kw: TrainConfig().replace(**kw),
    bad={
        "method": bad_choice(tuple(MODES)), "detector": bad_choice(tuple(DETECTORS)),
        "box_placement": bad_choice(("fixed", "random")),
        "vae_path": st.one_of(st.integers(), st.none(), st.binary(max_size=3), st.lists(st.text(max_size=2), max_size=2)),
        **{n: bad_int(1) for n in ("iterations", "episodes_per_iteration", "horizon", "batch_size", "gradient_steps",
                                    "buffer_size", "torch_threads")},
        "seed": bad_int(0, 2**32 - 1), "learning_starts": bad_int(0),
        "gamma": bad_real(0.0, 1.0, lo_open=True, hi_open=True),
        "tau": bad_real(0.0, 1.0, lo_open=True),
        "learning_rate": POS, "ent_coef_init": POS,
        "target_entropy": bad_real(),
        "perception_covariance_scale": bad_real(0.0, lo_open=True),
        "attractor_funnel_slope": bad_real(0.0, lo_open=True),
        "rl_action_scale": SCALE_OR_TASKS,
        "net_arch": bad_net_arch(),
        "loop_closure": bad_bool(), "residual_zero_init": bad_bool(), "fast_update": bad_bool(),
        "ent_coef_hold_until_success": bad_bool(), "exploration_noise": bad_choice(("white", "pink")),
    },
    valid={
        "method": st.sampled_from(list(MODES)), "detector": st.sampled_from(list(DETECTORS)),
        "vae_path": st.text(max_size=20),
        "iterations": st.integers(1, 10**4), "horizon": st.integers(1, 10**5), "batch_size": st.integers(1, 4096),
        "seed": st.integers(0, 2**32 - 1), "learning_starts": st.integers(0, 10**6),
        "gamma": _floats(0.0, 1.0, lo_open=True, hi_open=True), "tau": _floats(0.0, 1.0, lo_open=True),
        "learning_rate": _floats(1e-8, 1.0), "ent_coef_init": _floats(1e-8, 10.0),
        "target_entropy": _floats(-100.0, 100.0),
        "perception_covariance_scale": _floats(1e-6, 100.0), "attractor_funnel_slope": _floats(1e-6, 100.0),
        "rl_action_scale": _floats(0.0, 1.0, lo_open=True),
        "net_arch": st.lists(st.integers(1, 512), min_size=1, max_size=4).map(tuple),
        "loop_closure": st.booleans(), "residual_zero_init": st.booleans(), "fast_update": st.booleans(),
        "ent_coef_hold_until_success": st.booleans(), "exploration_noise": st.sampled_from(["white", "pink"]),
    },
    names={flat: (path[-1],) for flat, path in TrainConfig.LEGACY_KEYS.items()},
)

EST = EstimatorConfig()
ESTIMATOR_SPEC = Spec(
    EstimatorConfig,
    bad={
        "peak_smoothing_sigma_px": NONNEG, "peak_threshold": NONNEG, "fit_window_px": bad_int(1),
        "min_variance_px2": POS, "n_samples": bad_int(2), "min_valid_samples": bad_int(2, EST.n_samples),
        "min_keypoints": bad_int(4, 9),
        "pnp_flag": st.one_of(st.integers().filter(lambda v: v not in SUPPORTED_FLAGS), st.booleans(), st.none(),
                              st.floats(), st.text(max_size=3), st.lists(st.integers(), max_size=2)),
        "seed_samples_with_nominal": bad_bool(),
        "min_depth_m": st.one_of(NONNEG, _floats(EST.max_depth_m, 1e6)),
        "max_depth_m": bad_real(EST.min_depth_m, lo_open=True),
        "outlier_threshold_px": bad_real(0.0, lo_open=True).filter(lambda v: v is not None),
        "covariance_scale": POS,
    },
    valid={
        "peak_smoothing_sigma_px": _floats(0.0, 10.0), "peak_threshold": _floats(0.0, 1.0),
        "fit_window_px": st.integers(1, 50), "min_variance_px2": _floats(1e-6, 10.0),
        "n_samples": st.integers(EST.min_valid_samples, 1000), "min_valid_samples": st.integers(2, EST.n_samples),
        "min_keypoints": st.integers(4, 9), "pnp_flag": st.sampled_from(sorted(SUPPORTED_FLAGS)),
        "seed_samples_with_nominal": st.booleans(), "min_depth_m": _floats(0.0, EST.max_depth_m, hi_open=True),
        "max_depth_m": _floats(EST.min_depth_m, 1e3, lo_open=True),
        "outlier_threshold_px": st.none() | _floats(1e-3, 100.0), "covariance_scale": _floats(1e-6, 100.0),
    },
    names={"min_depth_m": ("min_depth_m", "max_depth_m"), "min_valid_samples": ("min_valid_samples",)},
)

SIM_SPEC = Spec(
    SimulatedDetectorConfig,
    bad={
        "stride": bad_int(1), "blob_sigma_px": POS, "keypoint_noise_px": NONNEG, "bias_px": NONNEG,
        "peak_amplitude": st.one_of(POS, _floats(0.0, SimulatedDetectorConfig().false_peak_amplitude)),
        "miss_prob": bad_real(0.0, 1.0), "false_peak_prob": bad_real(0.0, 1.0),
        "false_peak_amplitude": st.one_of(NONNEG, _floats(SimulatedDetectorConfig().peak_amplitude, 10.0)),
        "edge_margin_px": NONNEG,
    },
    valid={
        "stride": st.integers(1, 16), "blob_sigma_px": _floats(1e-3, 20.0), "keypoint_noise_px": _floats(0.0, 10.0),
        "bias_px": _floats(0.0, 10.0), "peak_amplitude": _floats(0.5, 10.0), "miss_prob": _floats(0.0, 1.0),
        "false_peak_prob": _floats(0.0, 1.0), "false_peak_amplitude": _floats(0.0, 1.0, hi_open=True),
        "edge_margin_px": _floats(0.0, 50.0),
    },
    names={"peak_amplitude": ("peak_amplitude",), "false_peak_amplitude": ("false_peak_amplitude",)},
)

ATT = AttractorConfig()
ATTRACTOR_SPEC = Spec(
    AttractorConfig,
    bad={
        "gain_per_step": bad_real(0.0, 1.0, lo_open=True),
        "max_step_m": bad_real(0.0, ATT.action_scale_m, lo_open=True),
        "approach_height_m": NONNEG,
        **{n: POS for n in ("funnel_slope", "xy_align_tol_m", "rise_band_m")},
        "xy_release_tol_m": POS.filter(lambda v: v is not None),  # None: xy_align_tol_m
        "approach_funnel_slope": POS.filter(lambda v: v is not None),  # None: funnel_slope throughout
        "barrier_margin_m": st.one_of(POS, _floats(0.0, ATT.barrier_min_distance_m, lo_open=True)),
        "barrier_gain": NONNEG, "slide_gain": NONNEG,
        "barrier_min_distance_m": bad_real(0.0, ATT.barrier_margin_m, lo_open=True, hi_open=True),
        "action_scale_m": st.one_of(POS, _floats(0.0, ATT.max_step_m, lo_open=True, hi_open=True)),
    },
    valid={
        "gain_per_step": _floats(0.0, 1.0, lo_open=True), "max_step_m": _floats(0.0, ATT.action_scale_m, lo_open=True),
        "approach_height_m": _floats(0.0, 1.0), "funnel_slope": _floats(1e-6, 100.0),
        "xy_align_tol_m": _floats(1e-6, 0.1), "rise_band_m": _floats(1e-6, 1.0),
        "xy_release_tol_m": st.none() | _floats(1e-6, 0.1),
        "approach_funnel_slope": st.none() | _floats(1e-6, 100.0),
        "barrier_margin_m": _floats(ATT.barrier_min_distance_m, 1.0, lo_open=True), "barrier_gain": _floats(0.0, 1.0),
        "slide_gain": _floats(0.0, 10.0), "barrier_min_distance_m": _floats(0.0, ATT.barrier_margin_m, lo_open=True,
                                                                            hi_open=True),
        "action_scale_m": _floats(ATT.max_step_m, 1.0),
    },
    # a bad margin or scale may be reported by the rule that ties it to its partner
    names={"barrier_margin_m": ("barrier_margin_m", "barrier_min_distance_m"),
           "action_scale_m": ("action_scale_m", "max_step_m")},
)

HYBRID_SPEC = Spec(
    HybridEnvConfig,
    bad={"mode": bad_choice(tuple(MODES)), "loop_closure": bad_bool(), "expose_estimate_obs": bad_bool(),
         "residual_insertion_depth_m": NONNEG, "rl_action_scale": SCALE_OR_TASKS,
         "observe_mb_steps": bad_bool()},
    valid={"mode": st.sampled_from(list(MODES)), "loop_closure": st.booleans(), "expose_estimate_obs": st.booleans(),
           "residual_insertion_depth_m": _floats(0.0, 1.0), "rl_action_scale": _floats(0.0, 1.0, lo_open=True),
           "observe_mb_steps": st.booleans()},
)

CONTROLLER_SPEC = Spec(
    lambda attractor=None, **kw: HybridController(HybridEnvConfig(rl_action_scale=1.0).replace(**{
        "residual_insertion_depth_m" if k == "insertion_depth_m" else k: v for k, v in kw.items()}), attractor),
    bad={"mode": bad_choice(tuple(MODES)), "rl_action_scale": SCALE_OR_TASKS,
         "insertion_depth_m": NONNEG,
         "attractor": st.one_of(st.text(max_size=3), st.integers(), st.builds(AttractorConfig), st.builds(object))},
    valid={"mode": st.sampled_from(list(MODES)), "rl_action_scale": _floats(0.0, 1.0, lo_open=True),
           "insertion_depth_m": _floats(0.0, 0.2), "attractor": st.none() | st.builds(Attractor)},
    names={"insertion_depth_m": ("residual_insertion_depth_m",)},
)

VAE_SPEC = Spec(
    VAETrainingConfig,
    bad={
        **{n: bad_int(1) for n in ("latent_dim", "epochs", "batch_size", "hidden_dim", "recon_grid_frames")},
        "num_threads": bad_int(1, 2),
        **{n: POS for n in ("beta", "learning_rate", "pixel_noise_std", "joint_vel_noise_std")},
        "max_frames": bad_int(2).filter(lambda v: v is not None),
        "channels": st.one_of(st.lists(st.integers(1, 64), max_size=6).filter(lambda v: len(v) != 4).map(tuple),
                              one_bad_element(4, st.integers(1, 64), st.integers(max_value=0) | st.floats()
                                              | st.booleans() | st.none()),
                              st.lists(st.integers(1, 64), min_size=4, max_size=4), st.integers(), st.none()),
        "val_fraction": bad_real(0.0, 1.0, lo_open=True, hi_open=True),
        "seed": bad_int(0, 2**32 - 1),
        "device": st.one_of(st.text(max_size=6).filter(lambda s: s != "cpu" and not s.startswith("cuda")), st.none(),
                            st.integers()),
        "preset_name": st.one_of(st.none(), st.integers(), st.lists(st.text(max_size=2), max_size=2)),
    },
    valid={
        "latent_dim": st.integers(1, 256), "epochs": st.integers(1, 100), "batch_size": st.integers(1, 1024),
        "num_threads": st.integers(1, 2), "beta": _floats(1e-6, 100.0), "learning_rate": _floats(1e-8, 1.0),
        "max_frames": st.none() | st.integers(2, 10**7),
        "channels": st.tuples(*[st.integers(1, 256)] * 4), "val_fraction": _floats(0.0, 1.0, lo_open=True, hi_open=True),
        "seed": st.integers(0, 2**32 - 1), "device": st.sampled_from(["cpu", "cuda", "cuda:0", "cuda:1"]),
        "preset_name": st.text(max_size=8),
    },
)

PERCEPTION_SPEC = Spec(
    PerceptionTrainingConfig,
    bad={
        "n_train_images": bad_int(1), "n_val_images": bad_int(0), "n_val_trials": bad_int(0),
        "input_downscale": bad_int(1), "roi_margin_px": bad_int(0), "box_xy_widen_m": NONNEG,
        "box_yaw_widen_rad": bad_real(0.0, 0.3), "epochs": bad_int(1), "batch_size": bad_int(1),
        "lr": POS, "lr_final_fraction": bad_real(0.0, 1.0), "weight_decay": NONNEG, "foreground_weight": NONNEG,
        "blob_sigma_cells": POS, "channels": bad_int(4), "n_stages": bad_int(1), "augment": bad_bool(),
        "seed": bad_int(0, 2**32 - 1), "torch_threads": bad_int(1),
    },
    valid={
        "n_train_images": st.integers(1, 10**5), "n_val_images": st.integers(0, 10**4),
        "n_val_trials": st.integers(0, 1000), "input_downscale": st.integers(1, 8), "roi_margin_px": st.integers(0, 100),
        "box_xy_widen_m": _floats(0.0, 0.5), "box_yaw_widen_rad": _floats(0.0, 0.3), "lr": _floats(1e-8, 1.0),
        "lr_final_fraction": _floats(0.0, 1.0), "weight_decay": _floats(0.0, 1.0),
        "foreground_weight": _floats(0.0, 100.0), "blob_sigma_cells": _floats(1e-3, 10.0),
        "channels": st.integers(4, 256), "n_stages": st.integers(1, 6), "augment": st.booleans(),
        "seed": st.integers(0, 2**32 - 1), "torch_threads": st.integers(1, 64) | st.sampled_from([np.int64(1)]),
    },
)

_STUDY_BASE: dict[str, Any] = dict(iterations=1, episodes_per_iteration=1, horizon=1, learning_starts=0)
#: The nested configs' names for the flat keys of StudyPreset.LEGACY_KEYS that the refusals give.
_STUDY_NESTED_NAMES = {"vae_preset": ("preset_name",), "vae_epochs": ("epochs",), "vae_max_frames": ("max_frames",),
                       "vae_batch_size": ("batch_size",), "vae_demo_horizon": ("horizon",)}
STUDY_SPEC = Spec(
    lambda **kw: StudyPreset(name=kw.pop("name", "t")).replace(**{**_STUDY_BASE, **kw}),
    bad={
        "name": st.one_of(st.just(""), st.none(), st.integers(), st.lists(st.text(max_size=2), max_size=2)),
        **{n: bad_int(1) for n in ("iterations", "episodes_per_iteration", "horizon", "eval_trials",
                                    "generalisation_trials", "vae_demo_episodes", "vae_demo_horizon", "vae_epochs",
                                    "vae_batch_size", "video_episodes", "video_stride", "batch_size")},
        "learning_starts": bad_int(0),
        "vae_max_frames": bad_int(2).filter(lambda v: v is not None),
        "vae_preset": bad_choice(("cpu", "paper")),
        **{n: st.one_of(st.lists(GOOD_ELEMENT, max_size=5).filter(lambda v: len(v) != 2).map(tuple), REVERSED_PAIR,
                        ORDERED_PAIR.map(list), one_bad_element(2, GOOD_ELEMENT, st.booleans() | st.none()
                                                                | st.text(max_size=2) | st.just(math.nan)),
                        st.floats(), st.none(), st.text(max_size=3))
           for n in ("generalisation_box_x_range_m", "generalisation_box_y_range_m", "generalisation_box_yaw_range_rad")},
        "net_arch": bad_net_arch(),
    },
    valid={
        "name": st.text(min_size=1, max_size=8), "iterations": st.integers(1, 100), "horizon": st.integers(1, 10**4),
        "learning_starts": st.integers(0, 10**4), "vae_max_frames": st.none() | st.integers(2, 10**6),
        "vae_preset": st.sampled_from(["cpu", "paper"]),
        "generalisation_box_x_range_m": ORDERED_PAIR, "generalisation_box_y_range_m": ORDERED_PAIR,
        "generalisation_box_yaw_range_rad": ORDERED_PAIR,
        "net_arch": st.lists(st.integers(1, 512), min_size=1, max_size=3).map(tuple),
    },
    names=_STUDY_NESTED_NAMES,
)

SPECS: dict[str, Spec] = {
    "PegInHoleConfig": PEG_SPEC, "TrainConfig": TRAIN_SPEC, "EstimatorConfig": ESTIMATOR_SPEC,
    "SimulatedDetectorConfig": SIM_SPEC, "AttractorConfig": ATTRACTOR_SPEC, "HybridEnvConfig": HYBRID_SPEC,
    "HybridController": CONTROLLER_SPEC, "VAETrainingConfig": VAE_SPEC, "PerceptionTrainingConfig": PERCEPTION_SPEC,
    "StudyPreset": STUDY_SPEC,
}


def _assert_names(exc: BaseException, names: tuple[str, ...]) -> None:
    assert any(n in str(exc) for n in names), f"{type(exc).__name__}({exc}) does not name {names}"


def _refused(make: Callable[..., Any], kwargs: dict[str, Any], names: tuple[str, ...]) -> None:
    with pytest.raises(ConfigError) as info:
        make(**kwargs)
    _assert_names(info.value, names)


def test_every_validated_field_is_swept() -> None:
    """The sweeps cover every init field of the dataclass configs (none is left unvalidated)."""
    unvalidated: dict[str, set[str]] = {}
    for key, spec in SPECS.items():
        cls = spec.make
        if not isinstance(cls, type):
            continue
        init = {f.name for f in fields(cls) if f.init}
        assert set(spec.bad) == init - unvalidated.get(key, set()), key


# ------------------------------------------------------------------------------------------------
# the config sweeps
# ------------------------------------------------------------------------------------------------
@pytest.mark.parametrize("key", sorted(SPECS))
@SWEEP
@given(data=st.data())
def test_a_bad_field_is_refused_naming_it(key: str, data: st.DataObject) -> None:
    spec = SPECS[key]
    name = data.draw(st.sampled_from(sorted(spec.bad)), label="field")
    value = data.draw(spec.bad[name], label="value")
    _refused(spec.make, {name: value}, spec.names_of(name))


@pytest.mark.parametrize("key", sorted(SPECS))
@VALID
@given(data=st.data())
def test_a_valid_field_is_accepted(key: str, data: st.DataObject) -> None:
    spec = SPECS[key]
    name = data.draw(st.sampled_from(sorted(spec.valid)), label="field")
    value = data.draw(spec.valid[name], label="value")
    obj = spec.make(**{name: value})
    if hasattr(obj, name) and value is not None:  # (None: a default is built, e.g. HybridController's attractor)
        assert getattr(obj, name) == value, name




@pytest.mark.parametrize("name", sorted(PEG_ONCE_UNVALIDATED))
def test_peg_in_hole_config_refuses_a_bad_flag_or_camera_point(name: str) -> None:
    """Once a gap: PegInHoleConfig took any value for its bool flags and global camera points."""
    _refused(PegInHoleConfig, {name: PEG_ONCE_UNVALIDATED[name]}, (name,))
    with pytest.raises(ConfigError, match="global_camera_target_world"):
        PegInHoleConfig(global_camera_pos_world=(0.5, 0.5, 1.0), global_camera_target_world=[0.5, 0.5, 1.0])


@pytest.mark.parametrize("change", [{"perception_covariance_scale": math.inf}, {"attractor_funnel_slope": math.inf},
                                    {"fast_update": "no"}, {"seed": 2**32}], ids=lambda c: next(iter(c)))
def test_train_config_refuses_an_infinite_scale_a_non_bool_flag_or_a_64_bit_seed(change: dict[str, Any]) -> None:
    """Once a gap: these passed TrainConfig and train() failed late, after creating the run folder."""
    _refused(TrainConfig().replace, change, tuple(TrainConfig.LEGACY_KEYS.get(k, (k,))[-1] for k in change))
    assert TrainConfig(seed=2**32 - 1).seed == 2**32 - 1  # the largest seed SB3's set_random_seed takes


@pytest.mark.parametrize("make", [TrainConfig.from_dict, TrainConfig().replace, VAETrainingConfig.from_dict,
                                  VAETrainingConfig().replace, PegInHoleConfig.from_dict, PegInHoleConfig().replace,
                                  PerceptionTrainingConfig.from_dict, STUDY_PRESETS["tiny"].replace],
                         ids=["TrainConfig.from_dict", "TrainConfig.replace", "VAETrainingConfig.from_dict",
                              "VAETrainingConfig.replace", "PegInHoleConfig.from_dict", "PegInHoleConfig.replace",
                              "PerceptionTrainingConfig.from_dict", "StudyPreset.replace"])
@settings(max_examples=25, deadline=None)
@given(keys=st.lists(st.text(alphabet="abcdefghijklmnopqrstuvwxyz_", min_size=1, max_size=12), min_size=1, max_size=3))
def test_unknown_field_names_are_refused_naming_them(make: Callable[..., Any], keys: list[str]) -> None:
    owner = getattr(make, "__self__", None)
    cls = owner if isinstance(owner, type) else type(owner)
    known = {f.name for f in fields(cls)} | set(getattr(cls, "LEGACY_KEYS", {}))  # (flat names of older files)
    unknown = [k for k in keys if k not in known]
    if not unknown:
        return
    with pytest.raises(ConfigError) as info:
        make({k: 1 for k in keys}) if make.__name__ == "from_dict" else make(**{k: 1 for k in keys})
    _assert_names(info.value, tuple(repr(k) for k in unknown))


@settings(max_examples=30, deadline=None)
@given(name=st.text(max_size=8).filter(lambda s: s not in VAE_PRESETS and s not in STUDY_PRESETS))
def test_unknown_preset_names_are_refused(name: str) -> None:
    for make in (VAETrainingConfig.preset, get_preset):
        with pytest.raises(ConfigError) as info:
            make(name)
        _assert_names(info.value, (repr(name),))


@settings(max_examples=30, deadline=None)
@given(data=st.data())
def test_robosuite_make_refuses_a_bad_setting_before_building(data: st.DataObject) -> None:
    """``robosuite.make("PegInHole", **settings)`` checks the settings first (no MuJoCo model is built)."""
    name = data.draw(st.sampled_from(sorted(PEG_SPEC.bad)), label="field")
    value = data.draw(PEG_SPEC.bad[name], label="value")
    with pytest.raises(ConfigError) as info:
        robosuite.make("PegInHole", robots="Panda", **{name: value})
    _assert_names(info.value, (name,))


# ------------------------------------------------------------------------------------------------
# regions, the attractor and actions
# ------------------------------------------------------------------------------------------------
#: strings that no float parser reads ("nan", "inf", "1e3" cannot be spelt from these letters)
NOT_NUMERIC_TEXT = st.text(alphabet="abcxyz", min_size=1, max_size=3)
VEC3 = st.tuples(*[_floats(-10.0, 10.0)] * 3)
POS3 = st.tuples(*[_floats(1e-6, 10.0)] * 3)


def bad_vector(n: int = 3, huge: bool = True) -> st.SearchStrategy[Any]:
    """What a (n,) finite vector argument must refuse: wrong shape, one non-finite or non-numeric entry, ...
    (``huge``: also an int beyond the float range as the entry)."""
    entry = NONFINITE | NOT_NUMERIC_TEXT | st.none() | (HUGE_INT if huge else st.nothing())
    return st.one_of(
        st.lists(_floats(-1.0, 1.0), max_size=n + 2).filter(lambda v: len(v) != n).map(np.array),
        st.lists(_floats(-1.0, 1.0), min_size=2 * n, max_size=2 * n).map(lambda v: np.array(v).reshape(2, n)),
        st.lists(_floats(-1.0, 1.0), min_size=n, max_size=n).map(lambda v: np.array(v).reshape(n, 1)),
        one_bad_element(n, _floats(-1.0, 1.0), entry),
        st.none(), st.text(max_size=3), st.floats(), st.builds(object),
        st.just([[0.0], [0.0, 1.0], [2.0]]),  # ragged
    )


@SWEEP
@given(center=VEC3, half=POS3, yaw=_floats(-10.0, 10.0), data=st.data())
def test_box_region_refuses_a_bad_argument_naming_it(center: Any, half: Any, yaw: float, data: st.DataObject) -> None:
    which = data.draw(st.sampled_from(["center_world", "half_extents_m", "yaw_rad"]), label="argument")
    args = {"center_world": center, "half_extents_m": half, "yaw_rad": yaw}
    if which == "yaw_rad":
        args[which] = data.draw(BAD_SCALAR | st.lists(st.floats(), min_size=1, max_size=3).map(tuple), label="bad")
    elif which == "half_extents_m":
        args[which] = data.draw(bad_vector() | one_bad_element(3, _floats(1e-3, 1.0), _floats(-1.0, 0.0)), label="bad")
    else:
        args[which] = data.draw(bad_vector(), label="bad")
    _refused(BoxRegion, args, (which,))


@VALID
@given(center=VEC3, half=POS3, yaw=_floats(-10.0, 10.0), points=st.lists(VEC3, min_size=1, max_size=5))
def test_a_valid_box_region_contains_its_centre_and_corners(center: Any, half: Any, yaw: float, points: list) -> None:
    region = BoxRegion(np.array(center), np.array(half), yaw, name="r")
    assert region.contains(np.array(center)) and region.widened(1e-6).contains_region(region)
    assert region.contains(np.array(points)).shape == (len(points),)
    with pytest.raises(ConfigError, match="points_world"):
        region.contains(np.zeros((len(points), 2)))


ATTRACTOR = Attractor()


@SWEEP
@given(good=VEC3, bad=bad_vector(), bad_first=st.booleans())
def test_attractor_action_refuses_a_bad_point_naming_it(good: Any, bad: Any, bad_first: bool) -> None:
    args = (bad, np.array(good)) if bad_first else (np.array(good), bad)
    with pytest.raises(ActionError) as info:
        ATTRACTOR.action(*args)
    _assert_names(info.value, ("point_world" if bad_first else "target_world",))


@SWEEP
@given(p=VEC3, t=VEC3)
def test_attractor_action_of_valid_points_is_finite_and_bounded(p: Any, t: Any) -> None:
    a = ATTRACTOR.action(np.array(p), np.array(t))
    assert a.shape == (3,) and np.all(np.isfinite(a)) and np.all(np.abs(a) <= 1.0)
    assert np.linalg.norm(a) * ATT.action_scale_m <= ATT.max_step_m * (1 + 1e-9)


@pytest.mark.parametrize("far", [1e308, 1e200], ids=["difference-overflows", "norm-overflows"])
def test_attractor_action_of_huge_finite_points_is_refused_naming_them(far: float) -> None:
    """Once a bug: points ~1e308 apart gave a NaN action (w − p overflowed, then inf · 0 in the saturation)."""
    with np.errstate(all="raise"):  # no overflow reaches NumPy's warnings either
        with pytest.raises(ActionError) as info:
            ATTRACTOR.action(np.array([-far, 0.0, 0.0]), np.array([far, 0.0, 0.0]))
    assert "point_world" in str(info.value) and "target_world" in str(info.value)
    assert np.all(np.isfinite(ATTRACTOR.action(np.array([-1e6, 0.0, 0.0]), np.array([1e6, 0.0, 0.0]))))


@settings(max_examples=40, deadline=None)
@given(config=st.one_of(st.integers(), st.text(max_size=3), st.builds(dict), st.builds(HybridEnvConfig)),
       obstacles=st.one_of(st.text(max_size=3), st.integers(), st.builds(object), st.lists(st.integers(), min_size=1,
                                                                                               max_size=2)))
def test_attractor_refuses_a_bad_config_or_obstacles(config: Any, obstacles: Any) -> None:
    _refused(Attractor, {"config": config}, ("config",))
    _refused(Attractor, {"obstacles": obstacles}, ("obstacles",))


@pytest.fixture(scope="module")
def peg_env(env_no_camera: PegInHole) -> PegInHole:
    env_no_camera.reset()
    return env_no_camera


@SWEEP
@given(action=bad_vector()
       | st.lists(_floats(-1, 1), min_size=3, max_size=3).map(lambda v: np.array(v).reshape(1, 3)))
def test_peg_in_hole_refuses_a_bad_action(peg_env: PegInHole, action: Any) -> None:
    with pytest.raises(ActionError) as info:
        peg_env.step(action)
    _assert_names(info.value, ("action",))


@SWEEP
@given(action=one_bad_element(3, _floats(-1.0, 1.0), HUGE_INT))
def test_peg_in_hole_refuses_an_action_with_a_huge_int(peg_env: PegInHole, action: tuple[Any, ...]) -> None:
    """Once a bug: the OverflowError of an int beyond the float range escaped PegInHole._validate_action."""
    with pytest.raises(ActionError) as info:
        peg_env.step(list(action))
    _assert_names(info.value, ("action",))


@VALID
@given(action=st.lists(st.floats(-1e6, 1e6, allow_nan=False), min_size=3, max_size=3),
       as_=st.sampled_from([list, tuple, np.array, lambda v: np.array(v, dtype=np.float32)]))
def test_peg_in_hole_accepts_a_finite_action_of_shape_3(peg_env: PegInHole, action: list, as_: Callable) -> None:
    a = peg_env._validate_action(as_(action))
    assert a.dtype == np.float64 and a.shape == (3,)
    np.testing.assert_array_equal(a, np.asarray(as_(action), dtype=np.float64))


def test_the_env_still_steps_after_the_refused_actions(peg_env: PegInHole) -> None:
    obs, _, _, _ = peg_env.step(np.zeros(3))
    assert np.all(np.isfinite(obs["robot0_joint_pos"]))


# ------------------------------------------------------------------------------------------------
# the robomimic HDF5 reader
# ------------------------------------------------------------------------------------------------
ENV_ARGS = {"env_name": "PegInHole", "type": 1, "env_version": "1.5.2", "env_kwargs": {"robots": "Panda"}}


@pytest.fixture(scope="module")
def demo_bytes(tmp_path_factory: pytest.TempPathFactory) -> bytes:
    """A valid two-demo file (the layout of ``guapo collect``, fake data), as bytes."""
    from tests.test_demos import _fake_demo

    path = tmp_path_factory.mktemp("h5") / "good.hdf5"
    writer = DemoWriter(path, ENV_ARGS)
    writer.append(_fake_demo(3))
    writer.append(_fake_demo(2))
    with DemoFile(path) as df:
        df.verify_data()
    return path.read_bytes()


@pytest.fixture(scope="module")
def scratch(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return tmp_path_factory.mktemp("fuzz")


def _read_all(path: Path) -> None:
    with DemoFile(path) as df:
        df.verify_data()
        for name in df.demo_names:
            df.load_demo(name)


HDF5_SIGNATURE = b"\x89HDF\r\n\x1a\n"


@SWEEP
@given(body=st.binary(max_size=4096), prefix=st.sampled_from([b"", HDF5_SIGNATURE]),
       name=st.text(alphabet="abcdefgh_-", min_size=1, max_size=8))
def test_random_bytes_are_a_data_file_error_naming_the_file(scratch: Path, body: bytes, prefix: bytes, name: str) -> None:
    path = scratch / f"{name}.hdf5"
    path.write_bytes(prefix + body)
    with pytest.raises(DataFileError) as info:
        _read_all(path)
    _assert_names(info.value, (str(path),))


@SWEEP
@given(fraction=st.floats(0.0, 1.0, exclude_max=True), header=st.booleans())
def test_a_truncated_file_is_a_data_file_error_naming_the_file(scratch: Path, demo_bytes: bytes, fraction: float,
                                                               header: bool) -> None:
    # ``header``: cut inside the first 4 KiB (superblock, root group), else anywhere
    size = int(fraction * (min(4096, len(demo_bytes)) if header else len(demo_bytes)))
    path = scratch / "truncated.hdf5"
    path.write_bytes(demo_bytes[:size])
    with pytest.raises(DataFileError) as info:
        _read_all(path)
    _assert_names(info.value, (str(path),))


@pytest.mark.parametrize("kind", ["missing", "directory"])
def test_a_missing_file_or_a_folder_is_a_data_file_error(scratch: Path, kind: str) -> None:
    path = scratch / f"{kind}.hdf5"
    if kind == "directory":
        path.mkdir(exist_ok=True)
    with pytest.raises(DataFileError) as info:
        DemoFile(path)
    _assert_names(info.value, (str(path),))

