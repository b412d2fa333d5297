"""Validation from the declarations: :func:`check_fields` checks and normalises every field of a config against its
:class:`~guapo_robosuite.config.fields.FieldSpec` (type, finiteness, range, choices, tuple lengths), each refusal a
:class:`~guapo_robosuite.errors.ConfigError` naming the config, the field, the admissible values and the bad value.
"""

from __future__ import annotations

import dataclasses
import math
import numbers
from collections.abc import Mapping
from typing import TYPE_CHECKING, Any

from guapo_robosuite.config.fields import Bound, Bounds, FieldSpec, field_specs
from guapo_robosuite.errors import ConfigError

if TYPE_CHECKING:
    from guapo_robosuite.config.base import Config


def _convert(kind: str, value: Any) -> Any:
    """``value`` as the Python type of ``kind`` (NumPy scalars become ints / floats), or raise ``TypeError``."""
    if kind == "bool":
        if isinstance(value, bool):
            return value
        raise TypeError
    if isinstance(value, bool) or type(value).__name__ == "bool_":
        raise TypeError
    if kind == "int":
        if isinstance(value, numbers.Integral):
            return int(value)
        raise TypeError
    if kind == "float":
        if not isinstance(value, numbers.Real):
            raise TypeError
        try:
            out = float(value)
        except OverflowError:  # an int beyond the float range
            raise TypeError from None
        if not math.isfinite(out):
            raise TypeError
        return out
    if kind == "str":
        if isinstance(value, str):
            return value
        raise TypeError
    raise TypeError


def _bound(owner: Any, b: Bound) -> float | None:
    return getattr(owner, b) if isinstance(b, str) else b


def _in_range(bounds: Bounds, owner: Any, v: float) -> bool:
    low, high = _bound(owner, bounds.low), _bound(owner, bounds.high)
    if low is not None and (v < low or (bounds.low_open and v == low)):
        return False
    return not (high is not None and (v > high or (bounds.high_open and v == high)))


def _scalar(kind: str, b: Bounds, owner: Any, value: Any) -> Any:
    """One number, bool or string converted, if its kind, the choices and the range admit it."""
    out = _convert(kind, value)
    if b.choices is not None and out not in b.choices:
        raise TypeError
    if kind in ("int", "float") and not _in_range(b, owner, out):
        raise TypeError
    return out


def _tuple(spec: FieldSpec, b: Bounds, owner: Any, value: Any) -> tuple[Any, ...]:
    """A tuple field's value converted: its length, each inner tuple's length and each scalar checked."""
    assert spec.item is not None
    if not isinstance(value, tuple) or (len(value) not in b.lengths if b.lengths else not value):
        raise TypeError
    if spec.item_lengths is None:
        return tuple(_scalar(spec.item, b, owner, v) for v in value)
    if not all(isinstance(inner, tuple) and len(inner) in spec.item_lengths for inner in value):
        raise TypeError
    return tuple(tuple(_scalar(spec.item, b, owner, v) for v in inner) for inner in value)


def _checked(owner: Any, spec: FieldSpec, value: Any, *, with_refs: bool) -> Any:
    """``value`` converted, if it is admissible (``with_refs``: also against field-referenced bounds)."""
    if value is None and spec.nullable:
        return None
    b = spec.bounds if with_refs else dataclasses.replace(
        spec.bounds, low=None if isinstance(spec.bounds.low, str) else spec.bounds.low,
        high=None if isinstance(spec.bounds.high, str) else spec.bounds.high)
    if spec.kind == "config":
        assert spec.config is not None
        if type(value) is not spec.config:
            raise TypeError
        return value
    if spec.kind == "mapping":
        if not isinstance(value, Mapping):
            raise TypeError
        return value
    if spec.kind == "tuple":
        return _tuple(spec, b, owner, value)
    return _scalar(spec.kind, b, owner, value)


def check_fields(config: Config) -> None:
    """Validate and normalise every field of ``config`` against its declaration: fields with numeric bounds first,
    then the bounds that name another field (which is valid by then)."""
    specs = field_specs(type(config))
    for with_refs in (False, True):
        for name, spec in specs.items():
            value = getattr(config, name)
            if with_refs and not spec.bounds.refers:
                continue
            try:
                object.__setattr__(config, name, _checked(config, spec, value, with_refs=with_refs))
            except (TypeError, ValueError):
                raise ConfigError(
                    f"{type(config).__name__}.{name} must be {spec.describe(config if with_refs else None)}, "
                    f"got {show(value)}") from None


def show(value: Any) -> str:
    """``value`` as an error message shows it (long ones cut)."""
    text = repr(value)
    return text if len(text) <= 80 else f"{type(value).__name__} {text[:60]}..."


__all__ = ["check_fields", "show"]
