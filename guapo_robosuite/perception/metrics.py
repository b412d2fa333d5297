"""Calibration metrics of a pose estimate against the truth (used by ``guapo evaluate-perception``).

Per trial: the hole error |μ̂_hole − h_true|, whether Ŝ_u covers the true S_u (the paper's method
needs Ŝ_u ⊇ S_u, §III-A), and the volume ratio vol(Ŝ_u) / vol(S_u). A failed estimate falls back to
the wide prior region, which covers S_u; its error and volume are left out of the means.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from guapo_robosuite.geometry.regions import BoxRegion
from guapo_robosuite.perception.estimate import PoseEstimate


def trial_record(estimate: PoseEstimate, hole_true_world: np.ndarray, S_u_true: BoxRegion) -> dict[str, Any]:
    """The metrics of one estimate: failure and reason, hole error (cm), coverage, volume ratio, σ (cm)."""
    return {
        "failed": bool(estimate.failed),
        "reason": estimate.reason,
        "hole_error_cm": None if estimate.failed else 100.0 * float(np.linalg.norm(estimate.mu_hole_world - hole_true_world)),
        "covered": bool(estimate.S_u_hat.contains_region(S_u_true)),
        "volume_ratio": None if estimate.failed else estimate.S_u_hat.volume_m3 / S_u_true.volume_m3,
        "sigma_cm": None if estimate.failed else (100.0 * estimate.sigma_hole_m).tolist(),
    }


def summarize_trials(records: Sequence[dict[str, Any]]) -> dict[str, Any]:
    """Aggregate :func:`trial_record` dicts: error mean/median/p90, coverage, volume ratio, σ, failures. The figures
    over successful trials are None where no trial succeeded (JSON ``null``: not NaN, which strict JSON readers
    refuse)."""
    ok = [r for r in records if not r["failed"]]
    errors = np.array([r["hole_error_cm"] for r in ok])
    reasons: dict[str, int] = {}
    for r in records:
        if r["failed"]:
            key = r["reason"].split(":")[0]
            reasons[key] = reasons.get(key, 0) + 1
    return {
        "hole_error_cm": {
            "mean": float(np.mean(errors)) if ok else None,
            "median": float(np.median(errors)) if ok else None,
            "p90": float(np.percentile(errors, 90)) if ok else None,
        },
        "coverage_S_u_hat": float(np.mean([r["covered"] for r in records])),
        "volume_ratio_S_u_hat": float(np.mean([r["volume_ratio"] for r in ok])) if ok else None,
        "sigma_cm": np.mean([r["sigma_cm"] for r in ok], axis=0).tolist() if ok else None,
        "failures": len(records) - len(ok),
        "failure_reasons": reasons,
    }


def calibration_summary(records: Sequence[dict[str, Any]]) -> dict[str, Any]:
    """:func:`summarize_trials` with the calibration keys (``coverage``, ``volume_ratio``, ``n_trials``)."""
    summary = summarize_trials(records)
    return {
        "hole_error_cm": summary["hole_error_cm"],
        "coverage": summary["coverage_S_u_hat"],
        "volume_ratio": summary["volume_ratio_S_u_hat"],
        "sigma_cm": summary["sigma_cm"],
        "failures": summary["failures"],
        "failure_reasons": summary["failure_reasons"],
        "n_trials": len(records),
    }
