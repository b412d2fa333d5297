"""What a config field's declaration says: :func:`setting` (the default and its :class:`Bounds`), and
:func:`field_specs`, which reads each field of a config class once (the annotation, the default, the bounds and the
attribute docstring) into a :class:`FieldSpec`; :func:`leaves` and :func:`default_at` walk nested configs.

Everything else of :mod:`guapo_robosuite.config` (validation, the dict form, the flags) is derived from these specs.
This module imports only the standard library.
"""

from __future__ import annotations

import ast
import dataclasses
import inspect
import textwrap
import types
import typing
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, Literal, Union

from guapo_robosuite.errors import ConfigError

if TYPE_CHECKING:
    from guapo_robosuite.config.base import Config

_META = "guapo_config"

#: The largest seed a config admits: SB3's ``set_random_seed`` and torch's CPU generator are seeded through numpy's
#: legacy generator, which takes 32 bits.
MAX_SEED = 2**32 - 1

#: The largest count a command-line integer outside the configs admits (trials, episodes, workers): far beyond any
#: run, and small enough that no product of counts overflows NumPy's 64-bit sizes.
MAX_COUNT = 10**9

Bound = Union[float, str, None]
"""A bound: a number, the name of another field of the same config (its value is the bound), or None (none)."""


@dataclass(frozen=True)
class Bounds:
    """What a field admits beyond its type: ``low``/``high`` (ends closed unless ``*_open``) apply to a number or to
    each number of a tuple; ``lengths`` are the admissible tuple lengths (default: the annotation's, or >= 1 for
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

    @property
    def refers(self) -> bool:
        """Whether a bound is the name of another field (checked once that field is valid)."""
        return isinstance(self.low, str) or isinstance(self.high, str)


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
    """A config field with ``default`` and its admissible values (:class:`Bounds`); see :mod:`guapo_robosuite.config`."""
    bounds = Bounds(low, high, low_open, high_open, lengths, None if choices is None else tuple(choices))
    return dataclasses.field(default=default, metadata={_META: bounds})


def setting_like(default: Any, cls: type[Config], name: str) -> Any:
    """A config field with ``default`` that admits what field ``name`` of ``cls`` admits (its :class:`Bounds`), for
    a setting that stands for another config's field (a ``None`` default: "take that config's value")."""
    return dataclasses.field(default=default, metadata={_META: field_specs(cls)[name].bounds})


@dataclass(frozen=True)
class FieldSpec:
    """One field as its declaration states it: ``kind`` is ``"bool"``, ``"int"``, ``"float"``, ``"str"``,
    ``"config"``, ``"mapping"`` (a ``Mapping``/``dict`` annotation: any mapping, e.g. keyword arguments passed on)
    or ``"tuple"``; then ``item`` is the kind of its numbers or strings and ``item_lengths``, for a tuple of tuples
    (``tuple[tuple[float, float], ...]``), the admissible lengths of each inner tuple (None: a flat tuple).
    ``config`` is the nested class of a ``"config"`` field."""

    name: str
    kind: str
    default: Any
    bounds: Bounds
    nullable: bool = False
    item: str | None = None
    config: type[Config] | None = None
    doc: str = ""
    item_lengths: tuple[int, ...] | None = None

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
            rng = self.bounds.describe(owner)
            if self.kind == "tuple":
                assert self.item is not None
                lengths = self.bounds.lengths
                size = "non-empty" if lengths is None else " or ".join(map(str, lengths))
                items = f"{noun[self.item].split(' ', 1)[1]}s"
                if self.item_lengths is not None:
                    items = f"tuples of {' or '.join(map(str, self.item_lengths))} {items}"
                text = f"a tuple of {size} {items}" + (f", each {rng}" if rng else "")
            else:
                text = noun[self.kind] + (f" {rng}" if rng else "")
        return text + (" or None" if self.nullable else "")


_SCALARS = {bool: "bool", int: "int", float: "float", str: "str"}


def is_config_class(hint: Any) -> bool:
    """Whether ``hint`` is a config class (a dataclass with the :class:`~guapo_robosuite.config.base.Config` dict
    form; this module sits below the base class, so it recognises one by what it has)."""
    return (isinstance(hint, type) and dataclasses.is_dataclass(hint)
            and callable(getattr(hint, "from_dict", None)) and callable(getattr(hint, "to_dict", None)))


def _kind_of(hint: Any) -> tuple[str, tuple[Any, ...] | None, type[Config] | None]:
    """(kind, Literal choices or None, nested config class or None) of a non-optional, non-tuple annotation."""
    if hint in _SCALARS:
        return _SCALARS[hint], None, None
    if typing.get_origin(hint) is Literal:
        choices = typing.get_args(hint)
        return _SCALARS[type(choices[0])], choices, None
    if is_config_class(hint):
        return "config", None, hint
    if hint in (dict, Mapping) or typing.get_origin(hint) in (dict, Mapping):
        return "mapping", None, None
    raise TypeError(f"unsupported config annotation {hint!r}")


def _tuple_shape(hint: Any) -> tuple[tuple[int, ...] | None, Any]:
    """(the lengths the annotation ``tuple[...]`` fixes, or None for ``tuple[X, ...]``; its element annotation)."""
    args = typing.get_args(hint)
    if len(args) == 2 and args[1] is Ellipsis:
        return None, args[0]
    if not args or any(a != args[0] for a in args):
        raise TypeError(f"unsupported config annotation {hint!r} (a tuple's elements must share one type)")
    return (len(args),), args[0]


def _tuple_spec(name: str, hint: Any, default: Any, bounds: Bounds, nullable: bool, doc: str) -> FieldSpec:
    """The spec of a ``tuple[X, ...]`` / ``tuple[X, X]`` field, X a scalar or a fixed-length tuple of scalars."""
    lengths, element = _tuple_shape(hint)
    if bounds.lengths is None and lengths is not None:
        bounds = dataclasses.replace(bounds, lengths=lengths)
    item_lengths = None
    if typing.get_origin(element) is tuple:
        item_lengths, element = _tuple_shape(element)
        if item_lengths is None or typing.get_origin(element) is tuple:
            raise TypeError(f"unsupported config annotation {hint!r} (inner tuples need a fixed length of scalars)")
    item, _, nested = _kind_of(element)
    if nested is not None or item == "mapping":
        raise TypeError(f"unsupported config annotation {hint!r} (a tuple holds numbers, bools or strings)")
    return FieldSpec(name, "tuple", default, bounds, nullable, item, None, doc, item_lengths)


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
        doc = docs.get(f.name, "")
        if typing.get_origin(hint) is tuple:
            out[f.name] = _tuple_spec(f.name, hint, default, bounds, nullable, doc)
            continue
        kind, choices, nested = _kind_of(hint)
        if choices is not None and bounds.choices is None:
            bounds = dataclasses.replace(bounds, choices=choices)
        out[f.name] = FieldSpec(f.name, kind, default, bounds, nullable, None, nested, doc)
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


def unknown_field(cls: type[Config], path: Sequence[str]) -> ConfigError:
    """The error for a dotted ``path`` that names no field of ``cls``: it lists the fields, and where the name is a
    derived property of the config it names (``clearance_m``) it says so, with the property's docstring."""
    owner: type[Config] | None = cls
    for name in path[:-1]:
        spec = field_specs(owner).get(name) if owner is not None else None
        owner = spec.config if spec is not None and spec.kind == "config" else None
    dotted = ".".join(path)
    attribute = inspect.getattr_static(owner, path[-1], None) if owner is not None else None
    derived = ""
    if isinstance(attribute, property):
        doc = " ".join((attribute.__doc__ or "").split()).rstrip(".")
        derived = f" ({dotted} is derived from other fields{': ' + doc if doc else ''}; set those instead)"
    return ConfigError(f"{cls.__name__} has no field {dotted!r}{derived}; fields: "
                       f"{sorted('.'.join(p) for p in leaves(cls))}")


__all__ = [
    "MAX_COUNT", "MAX_SEED", "Bound", "Bounds", "FieldSpec", "default_at", "field_specs", "is_config_class", "leaves", "setting",
    "setting_like", "unknown_field",
]


#: The words a bool field's value may be written as on a command line (case-insensitive).
BOOL_WORDS = {"true": True, "false": False, "on": True, "off": False, "1": True, "0": False}


def parse_token(kind: str, text: str) -> Any:
    """One command-line token as a value of a field of ``kind`` (``"bool"``, ``"int"``, ``"float"`` or ``"str"``,
    a tuple field's item kind included); ValueError where ``text`` is not one. Ranges are the config's to check."""
    if kind == "bool":
        if text.lower() not in BOOL_WORDS:
            raise ValueError(f"not a bool: {text!r}")
        return BOOL_WORDS[text.lower()]
    return {"int": int, "float": float, "str": str}[kind](text)

