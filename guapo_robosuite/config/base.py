"""The base class :class:`Config`: a subclass is checked when built (:func:`~guapo_robosuite.config.checks.check_fields`,
then its own :meth:`Config.check`), and has a dict form (:meth:`Config.to_dict` / :meth:`Config.from_dict`, with the
keys of an older flat layout, :attr:`Config.LEGACY_KEYS`, moved to their nested place) and :meth:`Config.replace`.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from typing import Any, ClassVar, TypeVar

from guapo_robosuite.config.checks import check_fields, show
from guapo_robosuite.config.fields import field_specs
from guapo_robosuite.errors import ConfigError

C = TypeVar("C", bound="Config")


def _plain(v: Any) -> Any:
    """A field's value as :meth:`Config.to_dict` gives it: nested configs as dicts, tuples (nested ones too) as lists."""
    if isinstance(v, Config):
        return v.to_dict()
    if isinstance(v, Mapping):
        return dict(v)
    return [_plain(x) for x in v] if isinstance(v, tuple) else v


def _tuples(v: Any) -> Any:
    """A tuple field's value from its dict form: lists (nested ones too) as tuples; anything else as it is."""
    return tuple(_tuples(x) for x in v) if isinstance(v, (list, tuple)) else v


class Config:
    """Base of the package's configs (subclasses are ``@dataclass(frozen=True)``); see :mod:`guapo_robosuite.config`."""

    LEGACY_KEYS: ClassVar[Mapping[str, tuple[str, ...]]] = {}
    """Keys of an older, flat ``to_dict`` layout → their path in today's nested one (:meth:`from_dict`)."""

    def __post_init__(self) -> None:
        check_fields(self)
        self.check()

    def check(self) -> None:
        """Cross-field rules that are not a bound (:class:`ConfigError` naming the fields); none by default."""

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready values: nested configs as dicts, tuples as lists."""
        return {name: _plain(getattr(self, name)) for name in field_specs(type(self))}

    @classmethod
    def from_dict(cls: type[C], values: Mapping[str, Any]) -> C:
        """Inverse of :meth:`to_dict`; missing keys take the defaults (in a nested dict: those of the holder's default
        config), keys of :attr:`LEGACY_KEYS` are moved to their
        nested place, unknown keys raise :class:`ConfigError` naming them and the known ones."""
        if not isinstance(values, Mapping):
            raise ConfigError(f"{cls.__name__} must be given as a mapping of its fields, got {show(values)}")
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
                v = _tuples(v)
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


def sequences_as_tuples(config: Config) -> None:
    """In ``config``'s ``__post_init__``, before the checks: its tuple fields given as lists or NumPy arrays (robosuite
    keyword arguments, JSON values) are stored as tuples. A config that robosuite's keyword arguments reach
    (``PegInHoleConfig`` and the configs nested in it) calls it; the others keep refusing a list."""
    import numpy as np

    for name, spec in field_specs(type(config)).items():
        value = getattr(config, name)
        if spec.kind == "tuple" and isinstance(value, (list, np.ndarray)):
            object.__setattr__(config, name, tuple(value.tolist() if isinstance(value, np.ndarray) else value))


def _merged(base: Mapping[str, Any], changes: Mapping[str, Any]) -> dict[str, Any]:
    """``base`` with ``changes`` applied, nested dicts merged key by key."""
    out = dict(base)
    for k, v in changes.items():
        out[k] = _merged(out[k], v) if isinstance(v, Mapping) and isinstance(out.get(k), Mapping) else v
    return out


__all__ = ["C", "Config", "sequences_as_tuples"]
