"""Command-line flags from the declarations: :func:`add_arguments` adds one argparse option per named field (its
name by :func:`flag_of`, its type, default, choices, ``nargs`` and help from the field's spec) and :func:`from_args`
builds the config back from the parsed options. Each option it adds carries the field it stands for
(:data:`CONFIG_FIELD`), so a test can compare every flag's default with its field's.
"""

from __future__ import annotations

import argparse
import re
from collections.abc import Mapping, Sequence
from typing import Any

from guapo_robosuite.config.base import C, Config
from guapo_robosuite.config.fields import FieldSpec, default_at, leaves, parse_token, unknown_field
from guapo_robosuite.errors import ConfigError

#: The attribute of an argparse action that :func:`add_arguments` added: ``(config class, field path)``.
CONFIG_FIELD = "config_field"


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
            return parse_token(kind or "str", text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected {spec.describe()}, got {text!r}") from None

    parse.__name__ = f"{owner}.{spec.name}"
    return parse


#: A Sphinx role with its target (``:mod:`~a.b.c```, ``:class:`C```): the ``~`` and the target, and a literal.
_ROLE = re.compile(r":[a-z]+:`(~?)([^`]+)`")
_LITERAL = re.compile(r"``([^`]+)``")


def plain_text(doc: str) -> str:
    """A docstring's reST markup as a terminal shows it plainly: a role becomes its target (the last dotted part where
    the target starts with ``~``, as Sphinx shows it), a ``literal`` its text."""
    text = _ROLE.sub(lambda m: m.group(2).rsplit(".", 1)[-1] if m.group(1) else m.group(2), doc)
    return _LITERAL.sub(r"\1", text)


def _help_of(spec: FieldSpec, given: str | None) -> str:
    """``given``, else the first sentence of the field's docstring (its markup shown plainly), else its name."""
    return given or plain_text(re.split(r"\.\s+(?=[A-Z(`])", spec.doc)[0].rstrip(".")) or spec.name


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
            raise unknown_field(cls, path)
        if spec.kind == "mapping" or spec.item_lengths is not None:
            raise ConfigError(f"{cls.__name__}.{dotted} ({spec.describe()}) has no command-line form")
        flag = flag_of(path, prefix)
        kw: dict[str, Any] = {"dest": _dest(path, prefix), "default": default_at(cls, path),
                              "help": _help_of(spec, (help or {}).get(dotted))}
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
        action = parser.add_argument(flag, *(aliases or {}).get(dotted, ()), **kw)
        setattr(action, CONFIG_FIELD, (cls, path))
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


__all__ = ["CONFIG_FIELD", "add_arguments", "flag_of", "from_args"]
