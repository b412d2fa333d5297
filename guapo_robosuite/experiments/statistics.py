"""Mean and Student-t 95 % confidence interval over seeds (the cells of the reproduced Table I).

For values x_1..x_n (one per seed) the interval is

    mean ± t_{0.975, n−1} · s / √n,      s the sample standard deviation (ddof = 1),

the usual small-sample interval for the mean. With n = 1 there is no spread to estimate: the interval is
[mean, mean] and :func:`mean_ci` flags it (``"degenerate": True``). Missing values (``None``, e.g. the average
steps to success of a seed without any success) are left out and counted in ``n_missing``.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np

from guapo_robosuite.errors import ConfigError

#: Two-sided confidence level of every interval in the study.
CONFIDENCE = 0.95


def t_quantile(p: float, dof: int) -> float:
    """The ``p`` quantile of Student's t with ``dof`` degrees of freedom (scipy's ``t.ppf``)."""
    if isinstance(dof, bool) or not isinstance(dof, int) or dof < 1:
        raise ConfigError(f"dof must be a positive integer, got {dof!r}")
    if not 0.0 < p < 1.0:
        raise ConfigError(f"p must be in (0, 1), got {p!r}")
    from scipy import stats

    return float(stats.t.ppf(p, dof))


def mean_ci(values: Sequence[float | None], confidence: float = CONFIDENCE) -> dict[str, Any]:
    """``{"mean", "ci95": [lo, hi], "std", "n", "n_missing", "degenerate"}`` over the non-None ``values``.

    ``mean`` and ``ci95`` are None when every value is missing; ``degenerate`` is True when fewer than two
    values are present (the interval collapses to the mean, or is None).
    """
    if not 0.0 < confidence < 1.0:
        raise ConfigError(f"confidence must be in (0, 1), got {confidence!r}")
    present = [float(v) for v in values if v is not None]
    for v in present:
        if not math.isfinite(v):
            raise ConfigError(f"values must be finite numbers or None, got {v!r}")
    n = len(present)
    out: dict[str, Any] = {"mean": None, "ci95": None, "std": None, "n": n, "n_missing": len(values) - n,
                           "degenerate": n < 2}
    if n == 0:
        return out
    arr = np.asarray(present, dtype=np.float64)
    mean = float(arr.mean())
    if n == 1:
        return {**out, "mean": mean, "ci95": [mean, mean], "std": 0.0}
    std = float(arr.std(ddof=1))
    half = t_quantile(0.5 + confidence / 2, n - 1) * std / math.sqrt(n)
    return {**out, "mean": mean, "ci95": [mean - half, mean + half], "std": std}


def band(values_per_seed: Sequence[Sequence[float | None]], confidence: float = CONFIDENCE) -> dict[str, list[Any]]:
    """Per-position mean and CI over seeds of aligned series (one list per seed; shorter lists are padded).

    Returns ``{"mean": [...], "lo": [...], "hi": [...], "n": [...]}``, None where a position has no value.
    """
    length = max((len(s) for s in values_per_seed), default=0)
    mean: list[float | None] = []
    lo: list[float | None] = []
    hi: list[float | None] = []
    n: list[int] = []
    for i in range(length):
        cell = mean_ci([s[i] if i < len(s) else None for s in values_per_seed], confidence)
        mean.append(cell["mean"])
        lo.append(None if cell["ci95"] is None else cell["ci95"][0])
        hi.append(None if cell["ci95"] is None else cell["ci95"][1])
        n.append(cell["n"])
    return {"mean": mean, "lo": lo, "hi": hi, "n": n}


def clopper_pearson(successes: int, trials: int, confidence: float = CONFIDENCE) -> tuple[float, float]:
    """The exact (Clopper–Pearson) two-sided interval of a binomial success rate, k successes in n trials:

        lo = B(α/2; k, n − k + 1),   hi = B(1 − α/2; k + 1, n − k),   α = 1 − confidence,

    B the beta quantile, lo = 0 when k = 0 and hi = 1 when k = n (30 of 30 gives [0.884, 1]).
    """
    if isinstance(trials, bool) or not isinstance(trials, int) or trials < 1:
        raise ConfigError(f"trials must be a positive integer, got {trials!r}")
    if isinstance(successes, bool) or not isinstance(successes, int) or not 0 <= successes <= trials:
        raise ConfigError(f"successes must be an integer in [0, trials={trials}], got {successes!r}")
    if not 0.0 < confidence < 1.0:
        raise ConfigError(f"confidence must be in (0, 1), got {confidence!r}")
    from scipy import stats

    alpha = 1.0 - confidence
    lo = 0.0 if successes == 0 else float(stats.beta.ppf(alpha / 2, successes, trials - successes + 1))
    hi = 1.0 if successes == trials else float(stats.beta.ppf(1 - alpha / 2, successes + 1, trials - successes))
    return lo, hi
