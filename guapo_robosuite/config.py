"""The config base: typed, frozen dataclasses whose field declarations say everything once.

A config is a ``@dataclass(frozen=True)`` subclass of :class:`Config` whose fields are declared with
:func:`setting`::

    @dataclass(frozen=True)
    class AttractorConfig(Config):
        gain_per_step: float = setting(0.5, low=0.0, low_open=True, high=1.0)
        \"\"\"Fraction of the remaining error closed per 20 Hz step, dimensionless.\"\"\"

From the declaration (the annotation, the default, the :class:`Bounds` and the attribute docstring) come:

* validation in ``__post_init__`` (:func:`check_fields`): the type (``bool``, ``int``, ``float``, ``str``,
  ``Literal[...]`` choices, ``X | None``, ``tuple[X, ...]`` / ``tuple[X, X, X]`` lengths, nested configs), finiteness,
  the range ``low``/``high`` (either a number or *the name of another field*: ``high="action_scale_m"`` states the
  cross-field rule ``max_step_m <= action_scale_m`` once, as data), each refusal a :class:`ConfigError` naming the
  config, the field, the admissible values and the bad value. Rules that are not a bound stay small explicit
  checks in the config's :meth:`Config.check`;
* :meth:`Config.to_dict` / :meth:`Config.from_dict` (nested configs as nested dicts, tuples as lists; unknown keys
  refused naming them and the known ones; :attr:`Config.LEGACY_KEYS` maps the keys of an older flat layout onto
  nested fields, in one place) and :meth:`Config.replace` (a nested config may be given as a mapping of changes);
* command-line flags (:func:`add_arguments`, :func:`from_args`): one naming rule, ``--<prefix><field-name>`` with
  ``_`` written ``-``, where the field name is the *leaf* name (``TrainConfig.attractor.funnel_slope`` is
  ``--funnel-slope``), the type, choices, ``nargs`` and help (the docstring's first sentence) from the declaration;
* the introspection that property tests draw valid and invalid values from (:func:`field_specs`).

Why the standard library and not a library: pydantic and attrs validate types but not the package's ranges with
field-referenced bounds, unit-bearing help and its error wording without as much glue as this module; tyro and
simple-parsing would generate the CLI but not the strategies or the legacy-layout mapping, and none of them is
installed here (a new dependency must install offline). ``dataclasses`` keeps the classes, their names, their
equality and their pickling exactly as they were, which checkpoint and study files rely on. This module imports
only :mod:`guapo_robosuite.errors` and the standard library, so every layer can use it.
"""

from __future__ import annotations

import argparse
import ast
import dataclasses
import inspect
import math
import numbers
import re
import textwrap
import types
import typing
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any, ClassVar, Literal, TypeVar, Union

from guapo_robosuite.errors import ConfigError

_META = "guapo_config"
C = TypeVar("C", bound="Config")

Bound = Union[float, str, None]
"""A bound: a number, the name of another field of the same config (its value is the bound), or None (none)."""


@dataclass(frozen=True)
class Bounds:
    """What a field admits beyond its type: ``low``/``high`` (ends closed unless ``*_open``) apply to a number or to
    each element of a tuple; ``lengths`` are the admissible tuple lengths (default: the annotation's, or >= 1 for
    ``tuple[X, ...]``); ``choices`` the admissible values (a ``Literal`` annotation gives them itself)."""

    low: Bound = None
    high: Bound = None
    low_open: bool = False
    high_open: bool = False
    lengths: tuple[int, ...] | None = None
    choices: tuple[Any, ...] | None = None

    def describe(self, owner: Any = None) -> str:
        """``"a number in (0, 1]"``-like text; field-referenced bounds show the field and, with ``owner``, its value."""
        def show(b: Bound) -> str:
            if isinstance(b, str):
                return f"{b}={getattr(owner, b)!r}" if owner is not None else b
            return repr(b)

        if self.low is not None and self.high is not None:
            return f"in {'(' if self.low_open else '['}{show(self.low)}, {show(self.high)}{')' if self.high_open else ']'}"
        if self.low is not None:
            return f"{'>' if self.low_open else '>='} {show(self.low)}"
        if self.high is not None:
            return f"{'<' if self.high_open else '<='} {show(self.high)}"
        return ""


def setting(
    default: Any,
    *,
    low: Bound = None,
    high: Bound = None,
    low_open: bool = False,
    high_open: bool = False,
    lengths: tuple[int, ...] | None = None,
    choices: Sequence[Any] | None = None,
) -> Any:
    """A config field with ``default`` and its admissible values (:class:`Bounds`); see the module docstring."""
    bounds = Bounds(low, high, low_open, high_open, lengths, None if choices is None else tuple(choices))
    return dataclasses.field(default=default, metadata={_META: bounds})


def setting_like(default: Any, cls: type[Config], name: str) -> Any:
    """A config field with ``default`` that admits what field ``name`` of ``cls`` admits (its :class:`Bounds`), for
    a setting that stands for another config's field (a ``None`` default: "take that config's value")."""
    return dataclasses.field(default=default, metadata={_META: field_specs(cls)[name].bounds})


# ------------------------------------------------------------------------------------------------
# what a declaration says
# ------------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class FieldSpec:
    """One field as its declaration states it: ``kind`` is ``"bool"``, ``"int"``, ``"float"``, ``"str"``,
    ``"config"``, ``"mapping"`` (a ``Mapping``/``dict`` annotation: any mapping, e.g. keyword arguments passed on)
    or ``"tuple"`` (then ``item`` is the elements' kind); ``config`` the nested class."""

    name: str
    kind: str
    default: Any
    bounds: Bounds
    nullable: bool = False
    item: str | None = None
    config: type[Config] | None = None
    doc: str = ""

    @property
    def choices(self) -> tuple[Any, ...] | None:
        return self.bounds.choices

    def describe(self, owner: Any = None) -> str:
        """The admissible values in words, e.g. ``"an integer >= 1"``, ``"one of ('fixed', 'random')"``."""
        if self.choices is not None:
            text = f"one of {self.choices}"
        elif self.kind == "mapping":
            text = "a mapping"
        elif self.kind == "config":
            assert self.config is not None
            text = f"a {self.config.__name__}"
        else:
            noun = {"bool": "a bool", "int": "an integer", "float": "a finite number", "str": "a string"}
            if self.kind == "tuple":
                assert self.item is not None
                lengths = self.bounds.lengths
                size = "non-empty" if lengths is None else " or ".join(map(str, lengths))
                text = f"a tuple of {size} {noun[self.item].split(' ', 1)[1]}s"
                rng = self.bounds.describe(owner)
                text += f", each {rng}" if rng else ""
            else:
                rng = self.bounds.describe(owner)
                text = noun[self.kind] + (f" {rng}" if rng else "")
        return text + (" or None" if self.nullable else "")


_SCALARS = {bool: "bool", int: "int", float: "float", str: "str"}


def _kind_of(hint: Any) -> tuple[str, tuple[Any, ...] | None, type[Config] | None]:
    """(kind, Literal choices or None, nested config class or None) of a non-optional annotation."""
    if hint in _SCALARS:
        return _SCALARS[hint], None, None
    if typing.get_origin(hint) is Literal:
        choices = typing.get_args(hint)
        return _SCALARS[type(choices[0])], choices, None
    if isinstance(hint, type) and issubclass(hint, Config):
        return "config", None, hint
    if hint in (dict, Mapping) or typing.get_origin(hint) in (dict, Mapping):
        return "mapping", None, None
    raise TypeError(f"unsupported config annotation {hint!r}")


_SPECS: dict[type, dict[str, FieldSpec]] = {}


def field_specs(cls: type[Config]) -> dict[str, FieldSpec]:
    """Name → :class:`FieldSpec` of every init field of ``cls``, in declaration order (read once per class)."""
    if cls not in _SPECS:
        _SPECS[cls] = _read_specs(cls)
    return _SPECS[cls]


def _read_specs(cls: type[Config]) -> dict[str, FieldSpec]:
    hints = typing.get_type_hints(cls)
    docs = _attribute_docs(cls)
    out: dict[str, FieldSpec] = {}
    for f in dataclasses.fields(cls):  # type: ignore[arg-type]
        if not f.init:
            continue
        hint, nullable = hints[f.name], False
        args = typing.get_args(hint)
        if typing.get_origin(hint) in (Union, types.UnionType) and type(None) in args:
            (hint,) = (a for a in args if a is not type(None))
            nullable = True
        bounds: Bounds = f.metadata.get(_META, Bounds())
        default = f.default
        if default is dataclasses.MISSING and f.default_factory is not dataclasses.MISSING:
            default = f.default_factory()
        if typing.get_origin(hint) is tuple:
            targs = typing.get_args(hint)
            item, choices, _ = _kind_of(targs[0])
            if bounds.lengths is None and not (len(targs) == 2 and targs[1] is Ellipsis):
                bounds = dataclasses.replace(bounds, lengths=(len(targs),))
            out[f.name] = FieldSpec(f.name, "tuple", default, bounds, nullable, item, None, docs.get(f.name, ""))
            continue
        kind, choices, nested = _kind_of(hint)
        if choices is not None and bounds.choices is None:
            bounds = dataclasses.replace(bounds, choices=choices)
        out[f.name] = FieldSpec(f.name, kind, default, bounds, nullable, None, nested, docs.get(f.name, ""))
    return out


def _attribute_docs(cls: type) -> dict[str, str]:
    """The docstring under each field of ``cls`` and its bases (the string literal after the annotation)."""
    docs: dict[str, str] = {}
    for klass in reversed(cls.__mro__):
        if klass is object or not dataclasses.is_dataclass(klass):
            continue
        try:
            tree = ast.parse(textwrap.dedent(inspect.getsource(klass)))
        except (OSError, TypeError):  # no source (e.g. a frozen install): help falls back to the field name
            continue
        body = tree.body[0].body if tree.body and isinstance(tree.body[0], ast.ClassDef) else []
        for node, nxt in zip(body, body[1:]):
            if (isinstance(node, ast.AnnAssign) and isinstance(node.target, ast.Name) and isinstance(nxt, ast.Expr)
                    and isinstance(nxt.value, ast.Constant) and isinstance(nxt.value.value, str)):
                docs[node.target.id] = " ".join(nxt.value.value.split())
    return docs


# ------------------------------------------------------------------------------------------------
# validation
# ------------------------------------------------------------------------------------------------
def _convert(spec: FieldSpec, kind: str, value: Any) -> Any:
    """``value`` as the Python type of ``kind`` (NumPy scalars become ints / floats), or raise ``TypeError``."""
    if kind == "bool":
        if type(value).__name__ == "bool_" or isinstance(value, bool):
            if not isinstance(value, bool):
                raise TypeError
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
        assert spec.item is not None
        if not isinstance(value, tuple) or (len(value) not in b.lengths if b.lengths else not value):
            raise TypeError
        items = tuple(_convert(spec, spec.item, v) for v in value)
        if spec.item in ("int", "float") and not all(_in_range(b, owner, v) for v in items):
            raise TypeError
        return items
    out = _convert(spec, spec.kind, value)
    if b.choices is not None and out not in b.choices:
        raise TypeError
    if spec.kind in ("int", "float") and not _in_range(b, owner, out):
        raise TypeError
    return out


def check_fields(config: Config) -> None:
    """Validate and normalise every field of ``config`` against its declaration (the module docstring): fields with
    numeric bounds first, then the bounds that name another field (which is valid by then)."""
    specs = field_specs(type(config))
    for with_refs in (False, True):
        for name, spec in specs.items():
            value = getattr(config, name)
            if with_refs and not (isinstance(spec.bounds.low, str) or isinstance(spec.bounds.high, str)):
                continue
            try:
                object.__setattr__(config, name, _checked(config, spec, value, with_refs=with_refs))
            except (TypeError, ValueError):
                raise ConfigError(
                    f"{type(config).__name__}.{name} must be {spec.describe(config if with_refs else None)}, "
                    f"got {_show(value)}") from None


def _show(value: Any) -> str:
    text = repr(value)
    return text if len(text) <= 80 else f"{type(value).__name__} {text[:60]}..."


# ------------------------------------------------------------------------------------------------
# the base class
# ------------------------------------------------------------------------------------------------
class Config:
    """Base of the package's configs (subclasses are ``@dataclass(frozen=True)``); see the module docstring."""

    LEGACY_KEYS: ClassVar[Mapping[str, tuple[str, ...]]] = {}
    """Keys of an older, flat ``to_dict`` layout → their path in today's nested one (:meth:`from_dict`)."""

    def __post_init__(self) -> None:
        check_fields(self)
        self.check()

    def check(self) -> None:
        """Cross-field rules that are not a bound (:class:`ConfigError` naming the fields); none by default."""

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready values: nested configs as dicts, tuples as lists."""
        def plain(v: Any) -> Any:
            if isinstance(v, Config):
                return v.to_dict()
            if isinstance(v, Mapping):
                return dict(v)
            return list(v) if isinstance(v, tuple) else v

        return {name: plain(getattr(self, name)) for name in field_specs(type(self))}

    @classmethod
    def from_dict(cls: type[C], values: Mapping[str, Any]) -> C:
        """Inverse of :meth:`to_dict`; missing keys take the defaults (in a nested dict: those of the holder's default
        config), keys of :attr:`LEGACY_KEYS` are moved to their
        nested place, unknown keys raise :class:`ConfigError` naming them and the known ones."""
        if not isinstance(values, Mapping):
            raise ConfigError(f"{cls.__name__} must be given as a mapping of its fields, got {_show(values)}")
        values = cls._upgrade(values)
        specs = field_specs(cls)
        unknown = sorted(set(values) - set(specs))
        if unknown:
            raise ConfigError(f"unknown {cls.__name__} key(s) {unknown}; known: {sorted(specs)}")
        kwargs: dict[str, Any] = {}
        for name, v in values.items():
            spec = specs[name]
            if spec.kind == "config" and isinstance(v, Mapping):
                assert spec.config is not None  # missing keys take the holder's default (TrainConfig.attractor's)
                base = spec.default.to_dict() if isinstance(spec.default, Config) else {}
                v = spec.config.from_dict(_merged(base, spec.config._upgrade(v)))
            elif spec.kind == "tuple" and isinstance(v, list):
                v = tuple(v)
            kwargs[name] = v
        return cls(**kwargs)

    @classmethod
    def _upgrade(cls, values: Mapping[str, Any]) -> dict[str, Any]:
        """``values`` with the keys of :attr:`LEGACY_KEYS` moved into nested dicts at their place (a key given both
        flat and nested is refused)."""
        out: dict[str, Any] = dict(values)
        for key in [k for k in values if k in cls.LEGACY_KEYS and k not in field_specs(cls)]:
            *parents, leaf = cls.LEGACY_KEYS[key]
            node = out
            for p in parents:
                child = node.get(p, {})
                node[p] = child = child.to_dict() if isinstance(child, Config) else dict(child)
                node = child
            if leaf in node:
                raise ConfigError(f"{cls.__name__} key {key!r} is given twice (flat and as {'.'.join(cls.LEGACY_KEYS[key])})")
            node[leaf] = out.pop(key)
        return out

    def replace(self: C, **changes: Any) -> C:
        """A copy with ``changes`` (a nested config may be given as a mapping of its own changes); unknown names
        raise :class:`ConfigError` naming them and the known ones. Keys of :attr:`LEGACY_KEYS` are accepted too
        (``TrainConfig().replace(gamma=0.9)`` changes ``sac.gamma``)."""
        changes = type(self)._upgrade(changes)
        specs = field_specs(type(self))
        unknown = sorted(set(changes) - set(specs))
        if unknown:
            raise ConfigError(f"unknown {type(self).__name__} field(s) {unknown}; known: {sorted(specs)}")
        for name, v in changes.items():
            current = getattr(self, name)
            if specs[name].kind == "config" and isinstance(v, Mapping) and isinstance(current, Config):
                changes[name] = current.replace(**v)
        return dataclasses.replace(self, **changes)  # type: ignore[type-var]


def _merged(base: Mapping[str, Any], changes: Mapping[str, Any]) -> dict[str, Any]:
    """``base`` with ``changes`` applied, nested dicts merged key by key."""
    out = dict(base)
    for k, v in changes.items():
        out[k] = _merged(out[k], v) if isinstance(v, Mapping) and isinstance(out.get(k), Mapping) else v
    return out


def leaves(cls: type[Config], path: tuple[str, ...] = ()) -> dict[tuple[str, ...], FieldSpec]:
    """Path → spec of every non-config field of ``cls`` and of its nested configs."""
    out: dict[tuple[str, ...], FieldSpec] = {}
    for name, spec in field_specs(cls).items():
        if spec.kind == "config":
            assert spec.config is not None
            out.update(leaves(spec.config, (*path, name)))
        else:
            out[(*path, name)] = spec
    return out


def default_at(cls: type[Config], path: Sequence[str]) -> Any:
    """The default of the field at ``path`` (the default of a nested config's field is its holder's default's)."""
    value: Any = field_specs(cls)[path[0]].default
    for name in path[1:]:
        value = getattr(value, name)
    return value


# ------------------------------------------------------------------------------------------------
# command-line flags
# ------------------------------------------------------------------------------------------------
def flag_of(path: Sequence[str], prefix: str = "") -> str:
    """The flag of the field at ``path``: ``--<prefix><leaf name>`` with ``_`` written ``-``."""
    return "--" + (prefix + path[-1]).replace("_", "-")


def _arg_type(owner: str, spec: FieldSpec) -> Any:
    """An argparse ``type`` that parses one token of ``spec`` (ranges are checked by the config itself)."""
    kind = spec.item if spec.kind == "tuple" else spec.kind

    def parse(text: str) -> Any:
        if spec.nullable and text.lower() == "none":
            return None
        try:
            return {"int": int, "float": float, "str": str}[kind or "str"](text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected {spec.describe()}, got {text!r}") from None

    parse.__name__ = f"{owner}.{spec.name}"
    return parse


def add_arguments(
    parser: argparse.ArgumentParser | Any,
    cls: type[Config],
    paths: Sequence[str],
    *,
    prefix: str = "",
    aliases: Mapping[str, Sequence[str]] | None = None,
    help: Mapping[str, str] | None = None,
) -> dict[str, str]:
    """Add a flag for each field ``paths`` names (dotted, ``"attractor.funnel_slope"``) of ``cls``: its name
    (:func:`flag_of`), ``default`` (the field's), ``choices``, ``nargs`` and help (``help[path]`` or the first
    sentence of the field's docstring) come from the declaration; ``aliases`` adds older spellings of a flag.

    Returns the library name (the leaf field name) → flag map, for error messages.
    """
    flags: dict[str, str] = {}
    all_leaves = leaves(cls)
    for dotted in paths:
        path = tuple(dotted.split("."))
        spec = all_leaves.get(path)
        if spec is None:
            raise ConfigError(f"{cls.__name__} has no field {dotted!r}; fields: {sorted('.'.join(p) for p in all_leaves)}")
        flag = flag_of(path, prefix)
        text = (help or {}).get(dotted) or re.split(r"\.\s+(?=[A-Z(`])", spec.doc)[0].rstrip(".") or spec.name
        kw: dict[str, Any] = {"dest": _dest(path, prefix), "default": default_at(cls, path), "help": text}
        if spec.kind == "bool":
            kw["action"] = argparse.BooleanOptionalAction
        else:
            kw["type"] = _arg_type(cls.__name__, spec)
            if spec.choices is not None:
                kw["choices"] = spec.choices
            if spec.kind == "tuple":
                lengths = spec.bounds.lengths
                kw["nargs"] = lengths[0] if lengths and len(lengths) == 1 else "+"
                kw["metavar"] = spec.name.split("_")[0].upper()
            elif spec.choices is None:
                kw["metavar"] = spec.name.upper()
        parser.add_argument(flag, *(aliases or {}).get(dotted, ()), **kw)
        flags[spec.name] = flag
    return flags


def _dest(path: Sequence[str], prefix: str) -> str:
    return (prefix + "__".join(path)).replace("-", "_")


def from_args(args: argparse.Namespace, cls: type[C], paths: Sequence[str], *, prefix: str = "",
              **fixed: Any) -> C:
    """``cls`` from the flags :func:`add_arguments` added for ``paths`` (nested dicts built from the dotted paths),
    over ``fixed`` (fields the command sets itself); a bad value raises the config's :class:`ConfigError`."""
    values: dict[str, Any] = dict(fixed)
    for dotted in paths:
        path = tuple(dotted.split("."))
        node = values
        for p in path[:-1]:
            node = node.setdefault(p, {})
        node[path[-1]] = getattr(args, _dest(path, prefix))
    return cls.from_dict(values)


__all__ = [
    "Bounds", "Config", "FieldSpec", "add_arguments", "check_fields", "default_at", "field_specs", "flag_of",
    "from_args", "leaves", "setting", "setting_like",
]
