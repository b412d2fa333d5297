"""The config base: typed, frozen dataclasses whose field declarations say everything once.

A config is a ``@dataclass(frozen=True)`` subclass of :class:`Config` whose fields are declared with
:func:`setting`::

    @dataclass(frozen=True)
    class AttractorConfig(Config):
        gain_per_step: float = setting(0.5, low=0.0, low_open=True, high=1.0)
        \"\"\"Fraction of the remaining error closed per 20 Hz step, dimensionless.\"\"\"

From the declaration (the annotation, the default, the :class:`Bounds` and the attribute docstring) come:

* validation in ``__post_init__`` (:func:`check_fields`): the type (``bool``, ``int``, ``float``, ``str``,
  ``Literal[...]`` choices, ``X | None``, ``tuple[X, ...]`` / ``tuple[X, X, X]`` lengths, tuples of fixed-length tuples
  such as ``tuple[tuple[float, float], ...]``, nested configs), finiteness,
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

One module per job: :mod:`.fields` (the declarations: :func:`setting`, :class:`Bounds`, :class:`FieldSpec`,
:func:`field_specs`), :mod:`.checks` (validation), :mod:`.base` (the class :class:`Config`: the checks at
construction, the dict form, ``LEGACY_KEYS``, ``replace``), :mod:`.flags` (the command-line flags) and
:mod:`.overrides` (``FIELD=VALUE`` changes), each
importing only those before it (the first two name :class:`Config` for the type checker only); this package
re-exports their public names.

Why the standard library and not a library: pydantic and attrs validate types but not the package's ranges with
field-referenced bounds, unit-bearing help and its error wording without as much glue as this package; tyro and
simple-parsing would generate the CLI but not the strategies or the legacy-layout mapping, and none of them is
installed here (a new dependency must install offline). ``dataclasses`` keeps the classes, their names, their
equality and their pickling exactly as they were, which checkpoint and study files rely on. This package imports
only :mod:`guapo_robosuite.errors` and the standard library, so every layer can use it.
"""

from __future__ import annotations

from guapo_robosuite.config.base import Config, sequences_as_tuples
from guapo_robosuite.config.checks import check_fields
from guapo_robosuite.config.fields import (
    MAX_COUNT,
    MAX_SEED,
    Bound,
    Bounds,
    FieldSpec,
    default_at,
    field_specs,
    leaves,
    setting,
    setting_like,
)
from guapo_robosuite.config.flags import CONFIG_FIELD, add_arguments, flag_of, from_args
from guapo_robosuite.config.overrides import apply_overrides, parse_overrides

__all__ = [
    "CONFIG_FIELD", "MAX_COUNT", "MAX_SEED", "Bound", "Bounds", "Config", "FieldSpec", "add_arguments", "apply_overrides", "check_fields", "parse_overrides", "default_at",
    "field_specs", "flag_of", "from_args", "leaves", "sequences_as_tuples", "setting", "setting_like",
]
