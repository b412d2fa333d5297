"""Validation helpers shared by every layer: finite numbers, vectors and integers, or an error that names the value.

The ``finite_*`` and ``check_*`` functions raise the package's :class:`~guapo_robosuite.errors.ConfigError` (or the
error type given) with the argument's name and its value; the ``is_*`` predicates only answer. This module imports
only NumPy, so that the pure-NumPy parts of the package (controllers, perception maths) stay importable without
robosuite.
"""

from __future__ import annotations

import math
import numbers
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from guapo_robosuite.errors import ConfigError, GuapoError

FloatArray = NDArray[np.float64]


def describe(value: object) -> str:
    """``repr(value)`` on one line, for error messages (never raises: an int whose decimal form is longer than
    Python's integer-string limit, or an object with a broken ``__repr__``, is described by its type)."""
    try:
        text = repr(value)
    except Exception:  # noqa: BLE001 - e.g. ValueError: exceeds the limit for integer string conversion
        text = f"<{type(value).__name__} with no printable value>"
    return " ".join(text.split())


def finite_vector(name: str, value: ArrayLike, error: type[GuapoError] = ConfigError, size: int = 3) -> FloatArray:
    """``value`` as a finite float64 array of shape (size,); otherwise ``error`` naming ``name`` and the value.

    An int beyond the float range (``10**309``) is refused like inf; so is any shape but ``(size,)``
    (``(1, size)`` and ``(size, 1)`` included).
    """
    try:
        arr = np.array(value, dtype=np.float64)
    except (TypeError, ValueError, OverflowError) as exc:
        raise error(f"{name} must be a numeric array of shape ({size},), got {describe(value)}") from exc
    if arr.shape != (size,):
        raise error(f"{name} must have shape ({size},), got shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise error(f"{name} must be finite, got {arr.tolist()}")
    return arr


def finite_scalar(name: str, value: object, error: type[GuapoError] = ConfigError) -> float:
    """``value`` as a finite float; otherwise ``error`` naming ``name`` and the value (a bool, a string, None,
    NaN, inf and an int beyond the float range are refused; NumPy scalars and 0-d arrays are accepted)."""
    if isinstance(value, np.ndarray) and value.ndim == 0:
        value = value.item()
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (numbers.Real, np.floating, np.integer)):
        raise error(f"{name} must be a finite real number, got {describe(value)}")
    try:
        out = float(value)
    except (TypeError, ValueError, OverflowError):  # an int beyond the float range
        out = math.inf
    if not math.isfinite(out):
        raise error(f"{name} must be a finite real number, got {describe(value)}")
    return out


def check_int(name: str, value: object, low: int, *, numpy_ok: bool = True,
              error: type[GuapoError] = ConfigError) -> None:
    """``value`` must be an integer >= ``low``; otherwise ``error`` naming ``name`` and the value.

    Bools are refused. NumPy integers are accepted unless ``numpy_ok`` is False (for values that go to JSON
    unconverted, where ``np.int64`` would not serialise).
    """
    kinds: tuple[type, ...] = (int, np.integer) if numpy_ok else (int,)
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, kinds) or value < low:  # type: ignore[operator]
        raise error(f"{name} must be an integer >= {low}, got {describe(value)}")


def check_real(name: str, value: object, *, low: float | None = None, high: float | None = None,
               low_open: bool = False, error: type[GuapoError] = ConfigError) -> None:
    """``value`` must be a finite Python int or float (a JSON-ready config value) in [low, high] (``(low, high]``
    with ``low_open``); otherwise ``error`` naming ``name``, the bounds and the value. Unlike
    :func:`finite_scalar`, NumPy scalars other than ``np.float64`` (a ``float``) are refused."""
    if (isinstance(value, bool) or not isinstance(value, (int, float))
            or not abs(value) <= np.finfo(np.float64).max):
        raise error(f"{name} must be a finite number, got {describe(value)}")
    if (low is not None and (value < low or (low_open and value == low))) or (high is not None and value > high):
        bounds = ([f"{'>' if low_open else '>='} {low}"] if low is not None else []) + (
            [f"<= {high}"] if high is not None else [])
        raise error(f"{name} must be {' and '.join(bounds)}, got {describe(value)}")


def is_finite_real(value: Any) -> bool:
    """Whether ``value`` is a real number (not a bool) within the finite float range (no NaN, inf or huge int)."""
    if not isinstance(value, numbers.Real) or isinstance(value, bool):
        return False
    try:
        return math.isfinite(value)
    except OverflowError:  # an int beyond the float range
        return False


def is_finite_reals(value: Any, n: int) -> bool:
    """Whether ``value`` is a sequence (tuple, list, 1-d array) of exactly ``n`` finite real numbers."""
    if isinstance(value, (str, bytes)) or not hasattr(value, "__len__") or not hasattr(value, "__getitem__"):
        return False
    return len(value) == n and all(is_finite_real(value[i]) for i in range(n))
