"""Property tests of every config of the package, with strategies derived from the declarations alone.

Every subclass of :class:`guapo_robosuite.config.Config` defined in the package is found by importing each of its
modules and walking ``Config.__subclasses__()`` recursively, so a new config is swept without a change here. From
each field's :class:`~guapo_robosuite.config.FieldSpec` (kind, bounds -- numbers or the name of another field --,
choices, tuple lengths, nullability, nested config) come

* valid values: inside the bounds, of the field's type. A drawn config (a few fields changed from the defaults, the
  required ones and those bounded by another field always drawn) passes :func:`~guapo_robosuite.config.check_fields`
  -- the declarations admit what they declare -- and, where the config's own cross-field rules (``check``) admit it
  too, survives ``from_dict(to_dict(c))`` and a JSON round trip unchanged;
* invalid values, per field: a wrong type (a bool for a number, a float for an integer, a list for a tuple, a
  mapping for a nested config, ...), a non-finite number, a number just or far outside its bounds (field-referenced
  bounds included), a tuple of the wrong length or with one bad element, a value outside the choices. Each, in an
  otherwise valid config, raises :class:`~guapo_robosuite.errors.ConfigError` naming ``Config.field``.

tests/test_bad_input_hypothesis.py keeps the hand-written sweeps of the constructors that are not configs and the
regression cases of particular fields.
"""

from __future__ import annotations

import dataclasses
import importlib
import json
import math
import pkgutil
from typing import Any

import numpy as np
import pytest
from hypothesis import HealthCheck, given, reject, settings
from hypothesis import strategies as st

import guapo_robosuite
from guapo_robosuite.config import Config, FieldSpec, check_fields, field_specs
from guapo_robosuite.errors import ConfigError

VALID = settings(max_examples=30, deadline=None, suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much])
INVALID = settings(max_examples=12, deadline=None, suppress_health_check=[HealthCheck.too_slow])
#: The span drawn above an open-ended lower bound (and around zero without bounds).
SPAN = 1e6
#: Configs that read a list (or an array) given for a tuple field as a tuple, rather than refuse it, and why.
READS_LISTS_AS_TUPLES = {
    "PegInHoleConfig": "robosuite keyword arguments and JSON give lists; its __post_init__ reads them as tuples",
    "ImpedanceConfig": "nested in PegInHoleConfig, it is given lists the same way and reads them as tuples",
}


def package_configs() -> list[type[Config]]:
    """Every Config subclass the package defines (each module imported first; ``__main__`` modules run a CLI)."""
    for module in pkgutil.walk_packages(guapo_robosuite.__path__, "guapo_robosuite."):
        if module.name.rsplit(".", 1)[-1] != "__main__":
            importlib.import_module(module.name)
    found: set[type[Config]] = set()
    todo = [Config]
    while todo:
        for sub in todo.pop().__subclasses__():
            if sub not in found:
                found.add(sub)
                todo.append(sub)
    return sorted((c for c in found if c.__module__.startswith("guapo_robosuite.")), key=lambda c: c.__name__)


CONFIGS = package_configs()
BY_NAME = {c.__name__: c for c in CONFIGS}
FIELDS = [(c.__name__, name) for c in CONFIGS for name in field_specs(c)]


def test_the_sweep_finds_the_package_configs() -> None:
    expected = {"TrainConfig", "SACConfig", "CollectionConfig", "VAETrainingConfig", "StudyPreset", "PegInHoleConfig",
                "AttractorConfig", "HybridEnvConfig", "EstimatorConfig", "PerceptionTrainingConfig", "ProbeConfig",
                "ExplorationConfig"}
    assert expected <= set(BY_NAME), sorted(expected - set(BY_NAME))
    assert len(FIELDS) > 150 and all(dataclasses.is_dataclass(c) for c in CONFIGS)


# ------------------------------------------------------------------------------------------------
# bounds
# ------------------------------------------------------------------------------------------------
def _bound(spec: FieldSpec, which: str, values: dict[str, Any]) -> float | None:
    b = getattr(spec.bounds, which)
    return float(values[b]) if isinstance(b, str) else b


def _range(spec: FieldSpec, values: dict[str, Any]) -> tuple[float | None, float | None]:
    return _bound(spec, "low", values), _bound(spec, "high", values)


def _within(spec: FieldSpec, value: Any, values: dict[str, Any]) -> bool:
    """Whether the number ``value`` (or None where ``spec`` admits it) lies within ``spec``'s bounds."""
    if value is None:
        return spec.nullable
    low, high = _range(spec, values)
    if low is not None and (value < low or (spec.bounds.low_open and value == low)):
        return False
    return not (high is not None and (value > high or (spec.bounds.high_open and value == high)))


def _required(spec: FieldSpec) -> bool:
    return spec.default is dataclasses.MISSING


# ------------------------------------------------------------------------------------------------
# valid values
# ------------------------------------------------------------------------------------------------
def valid_scalar(spec: FieldSpec, kind: str, values: dict[str, Any]) -> st.SearchStrategy[Any]:
    """A number, bool or string of ``kind`` that ``spec``'s choices and bounds admit."""
    if spec.choices is not None:
        return st.sampled_from(spec.choices)
    if kind == "bool":
        return st.booleans()
    if kind == "str":
        return st.text(max_size=8)
    low, high = _range(spec, values)
    if kind == "int":
        lo = None if low is None else (math.floor(low) + 1 if spec.bounds.low_open else math.ceil(low))
        hi = None if high is None else (math.ceil(high) - 1 if spec.bounds.high_open else math.floor(high))
        lo = lo if lo is not None else (-int(SPAN) if hi is None else hi - int(SPAN))
        hi = hi if hi is not None else lo + int(SPAN)
        return st.integers(lo, hi) if lo <= hi else st.nothing()  # (a bound another drawn field set too tight)
    lo_f = low if low is not None else (-SPAN if high is None else high - SPAN)
    hi_f = high if high is not None else lo_f + SPAN
    if low is not None and spec.bounds.low_open:
        lo_f = math.nextafter(lo_f, math.inf)
    if high is not None and spec.bounds.high_open:
        hi_f = math.nextafter(hi_f, -math.inf)
    return st.floats(lo_f, hi_f, allow_nan=False, allow_infinity=False) if lo_f <= hi_f else st.nothing()


def valid_tuple(spec: FieldSpec, values: dict[str, Any]) -> st.SearchStrategy[tuple[Any, ...]]:
    assert spec.item is not None
    element = valid_scalar(spec, spec.item, values)
    if spec.item_lengths is not None:
        inner = st.sampled_from(spec.item_lengths).flatmap(lambda n: st.tuples(*[element] * n))
        element = inner
    lengths = spec.bounds.lengths or (1, 2, 3)
    return st.sampled_from(lengths).flatmap(lambda n: st.tuples(*[element] * n))


def valid_value(data: st.DataObject, spec: FieldSpec, values: dict[str, Any], label: str) -> Any:
    """Draw a value of ``spec`` that its declaration admits (``values``: the config's other fields, for bounds)."""
    if spec.nullable and data.draw(st.booleans(), label=f"{label} is None"):
        return None
    if spec.kind == "config":
        assert spec.config is not None
        base = spec.default if isinstance(spec.default, spec.config) else None
        return draw_config(data, spec.config, base, label)
    if spec.kind == "mapping":
        keys = st.text(alphabet="abcdefgh_", min_size=1, max_size=5)
        return data.draw(st.dictionaries(keys, st.integers(-5, 5) | st.text(max_size=3), max_size=2), label=label)
    if spec.kind == "tuple":
        return data.draw(valid_tuple(spec, values), label=label)
    return data.draw(valid_scalar(spec, spec.kind, values), label=label)


def draw_config(data: st.DataObject, cls: type[Config], base: Config | None, label: str) -> Config:
    """A valid ``cls``: ``base``'s values (default: the declared defaults), a few fields drawn anew; the required
    fields and the fields bounded by another field are always drawn. A draw that the config's own cross-field rules
    refuse is rejected (the declarations cannot state those rules)."""
    specs = field_specs(cls)
    values = {n: getattr(base, n) if base is not None else s.default for n, s in specs.items()}
    changed = data.draw(st.sets(st.sampled_from(sorted(specs)), max_size=3), label=f"{label} fields")
    plain = [n for n, s in specs.items() if not s.bounds.refers]
    for name in plain:
        if name in changed or _required(specs[name]):
            values[name] = valid_value(data, specs[name], values, f"{label}.{name}")
    for name in (n for n in specs if n not in plain):  # (in declaration order: a bound may be such a field too)
        if name in changed or not _within(specs[name], values[name], values):
            values[name] = valid_value(data, specs[name], values, f"{label}.{name}")
    unchecked = object.__new__(cls)
    for name, value in values.items():
        object.__setattr__(unchecked, name, value)
    check_fields(unchecked)  # the declarations admit every value drawn from them
    try:
        return cls(**values)
    except ConfigError:
        reject()  # a cross-field rule of the config's check()


@pytest.mark.parametrize("name", sorted(BY_NAME))
@VALID
@given(data=st.data())
def test_a_valid_config_round_trips_through_its_dict_and_json(name: str, data: st.DataObject) -> None:
    cls = BY_NAME[name]
    config = draw_config(data, cls, None, name)
    assert cls.from_dict(config.to_dict()) == config
    assert cls.from_dict(json.loads(json.dumps(config.to_dict()))) == config


def example(cls: type[Config]) -> dict[str, Any]:
    """The keyword arguments of one valid ``cls`` without drawing: the defaults, and for a required field the
    smallest value its bounds admit (a non-empty string, a bool False)."""
    out: dict[str, Any] = {}
    for name, spec in field_specs(cls).items():
        if not _required(spec):
            continue
        if spec.kind == "str":
            out[name] = spec.choices[0] if spec.choices else "a"
        elif spec.kind in ("int", "float"):
            low = spec.bounds.low if isinstance(spec.bounds.low, (int, float)) else 0
            out[name] = (low + 1 if spec.bounds.low_open else low) if spec.kind == "float" else math.ceil(low) + 1
        else:
            raise AssertionError(f"{cls.__name__}.{name}: no example for a required {spec.kind} field")
    cls(**out)
    return out


@pytest.mark.parametrize("name", sorted(BY_NAME))
def test_the_defaults_round_trip(name: str) -> None:
    """Not drawn: every config's defaults (with the required fields filled in) round-trip, whatever rejections the
    drawn test above made."""
    cls = BY_NAME[name]
    config = cls(**example(cls))
    assert cls.from_dict(config.to_dict()) == config and cls.from_dict(json.loads(json.dumps(config.to_dict()))) == config


# ------------------------------------------------------------------------------------------------
# invalid values
# ------------------------------------------------------------------------------------------------
NONFINITE = st.sampled_from([math.nan, math.inf, -math.inf])
HUGE_INT = st.integers(min_value=10**309, max_value=10**320)
OTHER = st.one_of(st.builds(object), st.complex_numbers(max_magnitude=2), st.binary(max_size=3),
                  st.lists(st.integers(0, 3), max_size=2), st.dictionaries(st.text(max_size=2), st.integers(), max_size=1))


def outside(spec: FieldSpec, kind: str, values: dict[str, Any]) -> list[st.SearchStrategy[Any]]:
    """Numbers of ``kind`` just or far outside ``spec``'s bounds (nothing when it has none)."""
    low, high = _range(spec, values)
    parts: list[st.SearchStrategy[Any]] = []
    if kind == "float":
        if low is not None:
            parts.append(st.floats(max_value=low, exclude_max=not spec.bounds.low_open, allow_nan=False,
                                   allow_infinity=False))
        if high is not None:
            parts.append(st.floats(min_value=high, exclude_min=not spec.bounds.high_open, allow_nan=False,
                                   allow_infinity=False))
    elif kind == "int":
        if low is not None:
            parts.append(st.integers(max_value=math.ceil(low) - 1) if not spec.bounds.low_open or low != int(low)
                         else st.integers(max_value=int(low)))
        if high is not None:
            parts.append(st.integers(min_value=math.floor(high) + 1) if not spec.bounds.high_open or high != int(high)
                         else st.integers(min_value=int(high)))
    return parts


def invalid_scalar(spec: FieldSpec, kind: str, values: dict[str, Any]) -> st.SearchStrategy[Any]:
    """Values a number, bool or string of ``kind`` with ``spec``'s choices and bounds must refuse."""
    if kind == "bool":
        parts = [st.integers(), st.floats(), st.text(max_size=3), st.just(np.bool_(True)), OTHER]
    elif kind == "int":
        parts = [st.floats(), st.booleans(), st.text(max_size=3), OTHER, *outside(spec, kind, values)]
    elif kind == "float":
        parts = [NONFINITE, HUGE_INT, st.booleans(), st.text(max_size=3), OTHER, *outside(spec, kind, values)]
    else:
        parts = [st.integers(), st.floats(), st.booleans(), OTHER]
    if spec.choices is not None:
        allowed = spec.choices
        parts.append(st.text(max_size=8).filter(lambda v: v not in allowed) if kind == "str"
                     else st.integers().filter(lambda v: v not in allowed))
    return st.one_of(*parts)


def with_one(values: list[Any], bad: Any, at: int) -> tuple[Any, ...]:
    return tuple(values[:at] + [bad] + values[at + 1:])


def invalid_tuple(spec: FieldSpec, values: dict[str, Any], lists: bool) -> st.SearchStrategy[Any]:
    """A wrong length (outer or inner), a scalar (``lists``: or a list) for the tuple, one bad number or inner
    tuple."""
    assert spec.item is not None
    good = valid_tuple(spec, values)
    lengths = spec.bounds.lengths
    element = st.sampled_from(spec.item_lengths).flatmap(
        lambda n: st.tuples(*[valid_scalar(spec, spec.item, values)] * n)) if spec.item_lengths else \
        valid_scalar(spec, spec.item, values)  # type: ignore[arg-type]
    bad_length = (st.lists(element, max_size=6).filter(lambda v: len(v) not in lengths).map(tuple) if lengths
                  else st.just(()))
    bad_scalar = invalid_scalar(spec, spec.item, values)
    if spec.item_lengths is None:
        bad_element = bad_scalar
    else:
        n_ok = spec.item_lengths
        bad_element = st.one_of(
            st.lists(valid_scalar(spec, spec.item, values), max_size=4).filter(lambda v: len(v) not in n_ok).map(tuple),
            st.sampled_from(n_ok).flatmap(lambda n: st.lists(valid_scalar(spec, spec.item, values), min_size=n,
                                                               max_size=n)),  # a list for an inner tuple
            bad_scalar.map(lambda v: (v,) * n_ok[0]), bad_scalar)
    one_bad = st.tuples(good, bad_element, st.integers(0, 10)).map(
        lambda t: with_one(list(t[0]), t[1], t[2] % len(t[0])))
    parts = [bad_length, one_bad, st.integers(), st.floats(), st.text(max_size=3)]
    if lists:
        return st.one_of(*parts, OTHER, good.map(list))
    return st.one_of(*parts, OTHER.filter(lambda v: not isinstance(v, list)))


def invalid_value(spec: FieldSpec, values: dict[str, Any], lists: bool = True) -> st.SearchStrategy[Any]:
    """Values field ``spec`` must refuse, the config's other fields being ``values`` (``lists``: a list given for a
    tuple is refused too)."""
    if spec.kind == "config":
        assert spec.config is not None
        nested = spec.config
        others = st.sampled_from([c for c in CONFIGS if c is not nested and not any(map(_required, field_specs(c).values()))])
        strategy = st.one_of(st.integers(), st.text(max_size=3), OTHER, others.map(lambda c: c()),
                             st.just(spec.default.to_dict() if isinstance(spec.default, Config) else {}))
    elif spec.kind == "mapping":
        strategy = st.one_of(st.integers(), st.text(max_size=3), st.lists(st.integers(), max_size=2), st.booleans())
    elif spec.kind == "tuple":
        strategy = invalid_tuple(spec, values, lists)
    else:
        strategy = invalid_scalar(spec, spec.kind, values)
    return strategy if spec.nullable else st.one_of(strategy, st.none())


@pytest.mark.parametrize("config_name, field", FIELDS, ids=[f"{c}.{f}" for c, f in FIELDS])
@INVALID
@given(data=st.data())
def test_an_invalid_value_is_refused_naming_the_field(config_name: str, field: str, data: st.DataObject) -> None:
    cls = BY_NAME[config_name]
    kwargs = example(cls)
    values = {n: kwargs.get(n, s.default) for n, s in field_specs(cls).items()}
    bad = data.draw(invalid_value(field_specs(cls)[field], values, config_name not in READS_LISTS_AS_TUPLES),
                    label="bad value")
    with pytest.raises(ConfigError) as info:
        cls(**{**kwargs, field: bad})
    assert f"{config_name}.{field}" in str(info.value), str(info.value)
