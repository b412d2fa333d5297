"""``FIELD=VALUE`` overrides of a config (``guapo reproduce --set train.iterations=120``), parsed by the declarations.

Each override names a leaf field by its dotted path from the config (``train.sac.batch_size``), and its value is
read as that field's declared kind: an integer, a number, a string, ``true``/``false`` for a bool, a
comma-separated list for a tuple (``generalisation_box_y_range_m=-0.26,-0.20``) and ``none`` where the field may
be None. The changed config is built with :meth:`Config.replace`, so its validation is the config's own and a bad
value is refused with the field's admissible values; an unknown path is refused naming the known ones.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

from guapo_robosuite.config.base import C, Config
from guapo_robosuite.config.fields import FieldSpec, leaves, parse_token, unknown_field
from guapo_robosuite.errors import ConfigError


def _scalar(kind: str, text: str, where: str, spec: FieldSpec) -> Any:
    try:
        return parse_token(kind, text.strip())
    except ValueError:
        raise ConfigError(f"{where}: expected {spec.describe()}, got {text!r}") from None


def parse_value(spec: FieldSpec, text: str, where: str) -> Any:
    """``text`` as a value of the field ``spec`` (see the module docstring); ``where`` names it in errors."""
    if spec.nullable and text.strip().lower() == "none":
        return None
    if spec.kind == "tuple":
        if spec.item_lengths is not None:
            raise ConfigError(f"{where} ({spec.describe()}) cannot be set from the command line")
        assert spec.item is not None
        return tuple(_scalar(spec.item, part, where, spec) for part in text.split(",") if part.strip())
    if spec.kind not in ("bool", "int", "float", "str"):
        raise ConfigError(f"{where} ({spec.describe()}) cannot be set from the command line")
    return _scalar(spec.kind, text, where, spec)


def apply_overrides(config: C, overrides: Sequence[str]) -> C:
    """``config`` with each ``"path=value"`` of ``overrides`` applied (later ones win), validated as a whole."""
    changes = parse_overrides(type(config), overrides)
    return config.replace(**changes) if changes else config


def parse_overrides(cls: type[Config], overrides: Sequence[str]) -> dict[str, Any]:
    """The changes ``overrides`` (``"path=value"`` strings) make to a ``cls``, as nested dicts of field values (the
    form :meth:`Config.replace` takes); later ones win."""
    if isinstance(overrides, str):
        raise ConfigError(f"overrides must be a list of 'field=value' strings, got the string {overrides!r}")
    specs = leaves(cls)
    changes: dict[str, Any] = {}
    for item in overrides:
        path, sep, text = str(item).partition("=")
        path = path.strip()
        if not sep or not path:
            raise ConfigError(f"an override must read FIELD=VALUE, got {item!r}")
        key = tuple(path.split("."))
        if key not in specs:
            raise unknown_field(cls, key)
        node = changes
        for part in key[:-1]:
            node = node.setdefault(part, {})
        node[key[-1]] = parse_value(specs[key], text, f"{cls.__name__}.{path}")
    return changes


__all__ = ["apply_overrides", "parse_overrides", "parse_value"]
