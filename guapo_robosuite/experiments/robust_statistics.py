"""Statistics of success that hold up with few seeds: pooled binomial intervals, the interquartile mean and the
probability of improvement, as rliable computes them (Agarwal et al., "Deep Reinforcement Learning at the Edge of the
Statistical Precipice", NeurIPS 2021).

**Pooled success.** With k_s successes in n_s trials in seed s, the pooled rate is p̂ = K / N, K = Σ_s k_s,
N = Σ_s n_s, with two 95 % binomial intervals: Clopper–Pearson's exact one
(:func:`~guapo_robosuite.experiments.statistics.clopper_pearson`) and Wilson's score interval (:func:`wilson`).
Pooling treats the N trials as one sample; the seed-to-seed spread is what the IQM's interval shows.

**Interquartile mean (IQM).** Of the per-seed success rates x_1..x_n (one task here, so rliable's runs × tasks
matrix is one column): the 25 % trimmed mean, ``scipy.stats.trim_mean(x, 0.25)``: sort x, drop ⌊n/4⌋ values at each
end, average the rest (5 seeds: the mean of the middle 3; fewer than 4 seeds: the plain mean).

**Probability of improvement.** For X's per-seed scores x_1..x_n and Y's y_1..y_m,

    P(X > Y) = (1 / (n m)) Σ_i Σ_j S(x_i, y_j),   S(x, y) = 1 if x > y, 1/2 if x = y, 0 if x < y,

the Mann–Whitney U statistic over n m (rliable's ``probability_of_improvement``); P(X > Y) + P(Y > X) = 1.

**Stratified bootstrap CI.** rliable's ``StratifiedBootstrap`` resamples the runs with replacement within each
task; with one task that is the ordinary bootstrap over seeds. Each of ``reps`` replications draws n seeds of X
with replacement (and, for P(X > Y), independently m seeds of Y: rliable's ``StratifiedIndependentBootstrap``),
computes the statistic, and the 95 % interval is the 2.5 and 97.5 percentiles of the replications (the
percentile method, numpy's linear interpolation, as ``arch``'s ``conf_int(method="percentile")``). The
replications come from ``numpy.random.default_rng(seed)``, so a report is the same every time it is written;
``reps`` defaults to rliable's ``get_interval_estimates`` default, 50,000.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np

from guapo_robosuite.errors import ConfigError
from guapo_robosuite.experiments.statistics import CONFIDENCE, clopper_pearson

#: Bootstrap replications of every interval (rliable's ``get_interval_estimates`` default).
DEFAULT_REPS = 50_000
#: Seed of the bootstrap's ``numpy.random.Generator`` (a report is reproducible).
DEFAULT_BOOTSTRAP_SEED = 0
#: Proportion trimmed at each end by the interquartile mean.
IQM_TRIM = 0.25


def _check_confidence(confidence: float) -> None:
    if not 0.0 < confidence < 1.0:
        raise ConfigError(f"confidence must be in (0, 1), got {confidence!r}")


def _scores(values: Sequence[float], name: str) -> np.ndarray:
    """``values`` as a 1-D float array, refusing an empty, non-numeric or non-finite one (naming ``name``)."""
    try:
        arr = np.asarray(values, dtype=np.float64)
    except (TypeError, ValueError):
        raise ConfigError(f"{name} must be a sequence of finite numbers, got {values!r}") from None
    if arr.ndim != 1 or arr.size == 0 or not np.all(np.isfinite(arr)):
        raise ConfigError(f"{name} must be a non-empty sequence of finite numbers, got {values!r}")
    return arr


def _reps(reps: int) -> int:
    if isinstance(reps, bool) or not isinstance(reps, int) or reps < 1:
        raise ConfigError(f"reps must be a positive integer, got {reps!r}")
    return reps


def wilson(successes: int, trials: int, confidence: float = CONFIDENCE) -> tuple[float, float]:
    """Wilson's score interval of a binomial rate, k successes in n trials, p̂ = k / n, z the normal quantile:

        centre = (p̂ + z² / 2n) / (1 + z² / n),   half = z / (1 + z² / n) · √(p̂ (1 − p̂) / n + z² / 4n²).
    """
    clopper_pearson(successes, trials, confidence)  # the same checks of k, n and the confidence
    from scipy import stats

    z = float(stats.norm.ppf(0.5 + confidence / 2))
    p, n = successes / trials, trials
    denom = 1.0 + z * z / n
    centre = (p + z * z / (2 * n)) / denom
    half = z / denom * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n))
    # the bounds are 0 at k = 0 and 1 at k = n exactly (rounding would leave 1 − 1e-16)
    return (0.0 if successes == 0 else centre - half), (1.0 if successes == trials else centre + half)


def pooled_success(successes: Sequence[int], trials: Sequence[int], confidence: float = CONFIDENCE) -> dict[str, Any]:
    """``{"successes": K, "trials": N, "rate": K / N, "clopper_pearson95": [lo, hi], "wilson95": [lo, hi]}`` over the
    seeds' success counts ``successes[s]`` of ``trials[s]`` trials (aligned lists, one entry per seed)."""
    if len(successes) != len(trials) or not trials:
        raise ConfigError(f"successes and trials must be non-empty and aligned (one per seed), got {len(successes)} "
                          f"and {len(trials)}")
    for k, n in zip(successes, trials, strict=True):
        clopper_pearson(k, n, confidence)  # each seed's k and n are valid counts
    big_k, big_n = int(sum(successes)), int(sum(trials))
    return {"successes": big_k, "trials": big_n, "rate": big_k / big_n,
            "clopper_pearson95": list(clopper_pearson(big_k, big_n, confidence)),
            "wilson95": list(wilson(big_k, big_n, confidence))}


def iqm(scores: Sequence[float]) -> float:
    """The interquartile mean of ``scores``: ``scipy.stats.trim_mean(scores, 0.25)`` (rliable's ``aggregate_iqm``)."""
    from scipy import stats

    return float(stats.trim_mean(_scores(scores, "scores"), IQM_TRIM))


def _iqm_rows(samples: np.ndarray) -> np.ndarray:
    """The IQM of each row of ``samples`` (reps × n), trimming as ``scipy.stats.trim_mean``."""
    n = samples.shape[1]
    cut = int(IQM_TRIM * n)
    return np.asarray(np.sort(samples, axis=1)[:, cut:n - cut].mean(axis=1))


def _comparisons(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """S(x_i, y_j) for every pair: 1, 1/2 or 0 (an n × m matrix)."""
    return np.asarray((x[:, None] > y[None, :]) + 0.5 * (x[:, None] == y[None, :]), dtype=np.float64)


def probability_of_improvement(x: Sequence[float], y: Sequence[float]) -> float:
    """P(X > Y) = mean over all pairs (i, j) of S(x_i, y_j) (see the module docstring)."""
    return float(_comparisons(_scores(x, "x"), _scores(y, "y")).mean())


def _percentile_interval(values: np.ndarray, confidence: float) -> list[float]:
    alpha = 1.0 - confidence
    lo, hi = np.percentile(values, [100 * alpha / 2, 100 * (1 - alpha / 2)])
    return [float(lo), float(hi)]


def _resample_counts(rng: np.random.Generator, n: int, reps: int) -> np.ndarray:
    """How often each of n runs is drawn in each of ``reps`` resamples of n with replacement (reps × n)."""
    return rng.multinomial(n, np.full(n, 1.0 / n), size=reps).astype(np.float64)


def iqm_interval(scores: Sequence[float], reps: int = DEFAULT_REPS, seed: int = DEFAULT_BOOTSTRAP_SEED,
                 confidence: float = CONFIDENCE) -> dict[str, Any]:
    """``{"iqm", "ci95": [lo, hi], "n", "reps"}``: the IQM of ``scores`` and its stratified bootstrap percentile
    interval (one task: ``reps`` resamples of the n runs with replacement)."""
    x = _scores(scores, "scores")
    _check_confidence(confidence)
    rng = np.random.default_rng(seed)
    stats = _iqm_rows(x[rng.integers(0, x.size, size=(_reps(reps), x.size))])
    return {"iqm": iqm(scores), "ci95": _percentile_interval(stats, confidence), "n": int(x.size), "reps": reps}


def improvement_interval(x: Sequence[float], y: Sequence[float], reps: int = DEFAULT_REPS,
                         seed: int = DEFAULT_BOOTSTRAP_SEED, confidence: float = CONFIDENCE) -> dict[str, Any]:
    """``{"p", "ci95": [lo, hi], "n_x", "n_y", "reps"}``: P(X > Y) and its bootstrap percentile interval, X's and Y's
    runs resampled independently (rliable's ``StratifiedIndependentBootstrap``).

    A resample that draws run i of X c_i times and run j of Y d_j times has P = Σ_ij c_i S_ij d_j / (n m).
    """
    xa, ya = _scores(x, "x"), _scores(y, "y")
    _check_confidence(confidence)
    s = _comparisons(xa, ya)
    rng = np.random.default_rng(seed)
    cx = _resample_counts(rng, xa.size, _reps(reps))
    cy = _resample_counts(rng, ya.size, reps)
    stats = np.einsum("ri,ij,rj->r", cx, s, cy) / (xa.size * ya.size)
    return {"p": float(s.mean()), "ci95": _percentile_interval(stats, confidence), "n_x": int(xa.size),
            "n_y": int(ya.size), "reps": reps}


__all__ = ["DEFAULT_BOOTSTRAP_SEED", "DEFAULT_REPS", "IQM_TRIM", "improvement_interval", "iqm", "iqm_interval",
           "pooled_success", "probability_of_improvement", "wilson"]
