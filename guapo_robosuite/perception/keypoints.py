"""Keypoints from belief maps: peaks, a 2-D Gaussian per peak, and keypoint-set sampling (paper §IV-A).

The paper's extension of DOPE "augments the peak estimation algorithm by fitting a 2d Gaussian around each found
peak" and then runs PnP "on n set of keypoints, where each set of keypoint is constructed by sampling from all
the 2d Gaussians". This module implements those two steps on belief maps of any resolution.

Belief-map resolution (stride):
    A belief map of shape (h, w) may be coarser than the image by an integer ``stride``: map cell ``(r, c)``
    covers image pixels ``[c*stride, (c+1)*stride - 1]`` horizontally, so its centre is at image pixel
    ``x_img = c * stride + (stride - 1) / 2`` (both in the integer-centred pixel convention of ``camera.py``).
    Means therefore map as ``x_img = x_map * stride + offset`` with ``offset = (stride - 1) / 2`` and
    covariances as ``Sigma_img = stride**2 * Sigma_map`` (:func:`belief_to_image_gaussian`).

Variance, not std:
    :func:`fit_gaussian` returns a *covariance* (pixels²). DOPE's ``run_sampling`` put the standard deviation
    where the covariance goes; here the sampler draws from ``N(mean, cov)`` with ``cov`` in pixels².
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np
from numpy.typing import ArrayLike, NDArray

from guapo_robosuite.errors import ConfigError

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class Peak:
    """A local maximum of a (smoothed) belief map.

    Attributes:
        row, col: integer cell of the maximum in the belief map.
        value: the smoothed belief at that cell (unitless, the network's belief scale).
    """

    row: int
    col: int
    value: float


def find_peaks(belief: ArrayLike, smoothing_sigma_px: float = 1.0, threshold: float = 0.1) -> list[Peak]:
    """Local peaks of one belief map, strongest first.

    Steps: Gaussian smoothing with std ``smoothing_sigma_px`` (belief-map pixels; 0 disables it), then
    non-maximum suppression (a cell is kept when it equals the maximum of its 3x3 neighbourhood) and a threshold
    ``smoothed > threshold``. Plateaus yield one peak per connected run only approximately (all cells equal to
    the neighbourhood max are kept), which is harmless because callers keep the strongest.

    Args:
        belief: belief map, shape (h, w), float; NaN is treated as 0.
        smoothing_sigma_px: std of the smoothing Gaussian, belief-map pixels, >= 0.
        threshold: minimum smoothed belief for a peak.

    Returns:
        Peaks sorted by decreasing smoothed value (empty if none passes the threshold).
    """
    b = np.nan_to_num(np.asarray(belief, dtype=np.float32), nan=0.0, posinf=0.0, neginf=0.0)
    if b.ndim != 2 or b.size == 0:
        raise ConfigError(f"belief must have shape (h, w), got shape {b.shape}")
    if smoothing_sigma_px < 0.0:
        raise ConfigError(f"smoothing_sigma_px must be >= 0, got {smoothing_sigma_px}")
    if smoothing_sigma_px > 0.0:
        smoothed = cv2.GaussianBlur(
            b, (0, 0), sigmaX=smoothing_sigma_px, sigmaY=smoothing_sigma_px, borderType=cv2.BORDER_CONSTANT
        )
    else:
        smoothed = b
    local_max = np.asarray(
        cv2.dilate(smoothed, np.ones((3, 3), np.uint8), borderType=cv2.BORDER_CONSTANT, borderValue=(0.0,))
    )
    mask = (smoothed >= local_max) & (smoothed > threshold)
    rows, cols = np.nonzero(mask)
    values = smoothed[rows, cols]
    order = np.argsort(-values, kind="stable")
    return [Peak(int(rows[i]), int(cols[i]), float(values[i])) for i in order]


def fit_gaussian(
    belief: ArrayLike, peak_rc: tuple[int, int], window: int = 5, min_variance_px2: float = 1.0 / 12.0
) -> tuple[FloatArray, FloatArray] | None:
    """Weighted mean and covariance of the belief values in a window around a peak.

    With weights ``w_ij = max(b_ij, 0)`` on cells ``p_ij = (x=col, y=row)`` inside the ``(2 window + 1)²`` square
    centred at the peak (clipped at the map border):

        mean = sum w p / sum w,        cov = sum w (p - mean)(p - mean)^T / sum w

    The covariance's eigenvalues are then floored at ``min_variance_px2`` (a variance, pixels²; the default
    1/12 is the variance of a uniform cell), so that a one-cell blob still gives a proper Gaussian.

    Args:
        belief: the raw (unsmoothed) belief map, shape (h, w).
        peak_rc: ``(row, col)`` of the peak cell.
        window: half-size of the square window, belief-map pixels, >= 1.
        min_variance_px2: floor on each principal variance, belief-map pixels², > 0.

    Returns:
        ``(mean (2,), cov (2, 2))`` in belief-map pixels ``(x, y) = (col, row)``, or None when the window holds
        no positive belief.
    """
    b = np.nan_to_num(np.asarray(belief, dtype=np.float64), nan=0.0, posinf=0.0, neginf=0.0)
    if b.ndim != 2:
        raise ConfigError(f"belief must have shape (h, w), got shape {b.shape}")
    if window < 1:
        raise ConfigError(f"window must be >= 1, got {window}")
    if not min_variance_px2 > 0.0:
        raise ConfigError(f"min_variance_px2 must be > 0, got {min_variance_px2}")
    h, w = b.shape
    r, c = int(peak_rc[0]), int(peak_rc[1])
    if not (0 <= r < h and 0 <= c < w):
        raise ConfigError(f"peak_rc {peak_rc} lies outside the belief map of shape {b.shape}")
    r0, r1 = max(0, r - window), min(h, r + window + 1)
    c0, c1 = max(0, c - window), min(w, c + window + 1)
    weights = np.clip(b[r0:r1, c0:c1], 0.0, None)  # (wh, ww)
    total = float(weights.sum())
    if not total > 0.0:
        return None
    ys, xs = np.mgrid[r0:r1, c0:c1].astype(np.float64)
    mean = np.array([(weights * xs).sum() / total, (weights * ys).sum() / total])  # (2,) (x, y)
    dx = xs - mean[0]
    dy = ys - mean[1]
    cov = (
        np.array(
            [
                [(weights * dx * dx).sum(), (weights * dx * dy).sum()],
                [(weights * dx * dy).sum(), (weights * dy * dy).sum()],
            ]
        )
        / total
    )  # (2, 2)
    return mean, floor_covariance(cov, min_variance_px2)


def floor_covariance(cov: ArrayLike, min_variance: float) -> FloatArray:
    """Symmetrise a 2x2 covariance and clamp its eigenvalues to ``>= min_variance``, (2, 2)."""
    c = np.asarray(cov, dtype=np.float64)
    c = 0.5 * (c + c.T)
    eigval, eigvec = np.linalg.eigh(c)
    eigval = np.maximum(eigval, min_variance)
    return np.asarray((eigvec * eigval) @ eigvec.T)


def belief_to_image_gaussian(mean_map: ArrayLike, cov_map: ArrayLike, stride: int) -> tuple[FloatArray, FloatArray]:
    """Map a Gaussian from belief-map pixels to image pixels.

    ``mean_img = mean_map * stride + (stride - 1) / 2`` and ``cov_img = stride**2 * cov_map`` (see module
    docstring). Works on (2,)/(2, 2) or batched (k, 2)/(k, 2, 2) inputs.
    """
    if isinstance(stride, bool) or not isinstance(stride, (int, np.integer)) or stride < 1:
        raise ConfigError(f"stride must be an integer >= 1, got {stride!r}")
    offset = (stride - 1) / 2.0
    mean_img = np.asarray(mean_map, dtype=np.float64) * stride + offset
    cov_img = np.asarray(cov_map, dtype=np.float64) * float(stride) ** 2
    return mean_img, cov_img


def sample_keypoint_sets(
    means_px: ArrayLike, covs_px: ArrayLike, valid: ArrayLike, n: int, rng: np.random.Generator
) -> FloatArray:
    """Draw ``n`` keypoint sets, one independent sample per keypoint from ``N(mean_k, cov_k)`` (paper §IV-A).

    Args:
        means_px: keypoint means, image pixels ``(x, y)``, shape (k, 2).
        covs_px: keypoint covariances, pixels², shape (k, 2, 2), symmetric positive definite where valid.
        valid: which keypoints were detected, shape (k,) bool; invalid keypoints come out as NaN.
        n: number of sets, >= 1.
        rng: the random generator (seeded by the caller).

    Returns:
        Samples, image pixels, shape (n, k, 2).
    """
    means = np.asarray(means_px, dtype=np.float64)
    covs = np.asarray(covs_px, dtype=np.float64)
    mask = np.asarray(valid, dtype=bool)
    k = means.shape[0]
    if means.shape != (k, 2) or covs.shape != (k, 2, 2) or mask.shape != (k,):
        raise ConfigError(
            f"means_px (k, 2), covs_px (k, 2, 2) and valid (k,) disagree: {means.shape}, {covs.shape}, {mask.shape}"
        )
    if n < 1:
        raise ConfigError(f"n must be >= 1, got {n}")
    out = np.full((n, k, 2), np.nan)  # (n, k, 2)
    idx = np.flatnonzero(mask)
    if idx.size == 0:
        return out
    chol = np.linalg.cholesky(covs[idx])  # (m, 2, 2)
    z = rng.standard_normal((n, idx.size, 2))  # (n, m, 2)
    out[:, idx, :] = means[idx][None] + np.einsum("mij,nmj->nmi", chol, z)
    return out
