"""What every ``guapo`` command's parser shares: the parser classes, ``--help`` defaults, argument types and the
``--json`` output.

Every option's ``--help`` line ends with its default (:class:`DefaultsHelpFormatter`); an option whose default a
config class holds shows that class's value (:func:`default_from`, looked up only when help is shown).
"""

from __future__ import annotations

import argparse
import dataclasses
import importlib
import sys
from collections.abc import Callable
from typing import Any

from guapo_robosuite.config.fields import MAX_COUNT, MAX_SEED


class DefaultsHelpFormatter(argparse.HelpFormatter):
    """Ends every option's help with ``(default: X)``.

    X is argparse's default; for an option whose default is ``None`` because a config class holds the real one, it
    is that class's value (:func:`default_from`, looked up only when help is shown); an option whose ``None`` means
    something else says so in its help text (``(default: ...)``), which is then left as written. Options that are off
    unless given (``store_true``) and required options show none.
    """

    def _get_help_string(self, action: argparse.Action) -> str | None:
        text = action.help or ""
        if "(default" in text or action.default is argparse.SUPPRESS or action.required or not action.option_strings:
            return text
        describe: Callable[[], str] | None = getattr(action, "describe_default", None)
        if describe is not None:
            return f"{text} (default: {describe()})".lstrip().replace("%", "%%")
        if action.default is None or (action.nargs == 0 and isinstance(action.default, bool)):
            return text
        return f"{text} (default: %(default)s)".lstrip()


def show_value(value: Any) -> str:
    """``value`` as ``--help`` shows a default: a bool as on / off, a sequence space-separated."""
    if isinstance(value, bool):
        return "on" if value else "off"
    if isinstance(value, (tuple, list)):
        return " ".join(map(str, value))
    return str(value)


def describe_default(action: argparse.Action, describe: Callable[[], str]) -> argparse.Action:
    """Show ``describe()`` as ``action``'s default in ``--help`` (called only when help is shown)."""
    action.describe_default = describe  # type: ignore[attr-defined]
    return action


#: The attribute of an option whose default a config holds (:func:`default_from`): ``(module, class, field path)``.
CONFIG_DEFAULT = "config_default"


def default_from(action: argparse.Action, module: str, cls: str, field: str) -> argparse.Action:
    """Show the default of ``module.cls.field`` (a dataclass field) as ``action``'s default in ``--help``; the
    option itself keeps ``None`` (the config applies its own default), so the value is written in one place only.
    The option records the field (:data:`CONFIG_DEFAULT`) for the test that compares flags with their fields."""
    setattr(action, CONFIG_DEFAULT, (module, cls, field))

    def describe() -> str:
        klass = getattr(importlib.import_module(module), cls)
        first, *rest = field.split(".")  # a dotted field: a field of a nested config (TrainConfig.switch....)
        (f,) = (f for f in dataclasses.fields(klass) if f.name == first)
        value = f.default
        for name in rest:
            value = getattr(value, name)
        return show_value(value)

    return describe_default(action, describe)


TRAIN_CONFIG = ("guapo_robosuite.training", "TrainConfig")


PERCEPTION_CONFIG = ("guapo_robosuite.perception.learned", "PerceptionTrainingConfig")


def int_at_least(minimum: int, what: str, maximum: int = MAX_COUNT) -> Callable[[str], int]:
    """An argparse type: an integer in ``[minimum, maximum]``; the message says what was expected."""

    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            value = minimum - 1
        if not minimum <= value <= maximum:
            raise argparse.ArgumentTypeError(f"expected {what} (at most {maximum}), got {text!r}")
        return value

    return parse


positive_int = int_at_least(1, "a positive integer")
non_negative_int = int_at_least(0, "a non-negative integer")
#: A seed: a non-negative integer of at most 32 bits (:data:`guapo_robosuite.config.MAX_SEED`).
seed_int = int_at_least(0, "a non-negative integer", MAX_SEED)


def add_json_output(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--json", help="write the results as JSON to this path (default: none, print only)")
    parser.add_argument("--force", action="store_true", help="overwrite an existing --json file")


def run_with_json(args: argparse.Namespace, run: Callable[[], dict[str, Any]], show: Callable[[dict[str, Any]], str]) -> int:
    """Refuse an existing ``--json`` (unless ``--force``) before running, print ``show(result)``, write the JSON atomically."""
    from guapo_robosuite.io.atomic import atomic_write_json, check_output_path

    if args.json:
        check_output_path(args.json, args.force)
    result = run()
    print(show(result))
    if args.json:
        atomic_write_json(args.json, result)
        print(f"wrote {args.json}")
    return 0


class Parser(argparse.ArgumentParser):
    """The subcommands' parser: its ``--help`` shows every default (:class:`DefaultsHelpFormatter`)."""

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        kwargs.setdefault("formatter_class", DefaultsHelpFormatter)
        super().__init__(*args, **kwargs)


class ConfigParser(Parser):
    """A subcommand whose config flags are added by its ``populate(parser)`` when it is first parsed or its help or
    usage is shown (:func:`ensure_populated`), so that building the whole parser imports no heavy module."""

    populate: Callable[[argparse.ArgumentParser], None] | None = None

    def parse_known_args(self, *args: Any, **kwargs: Any) -> Any:  # type: ignore[override]
        ensure_populated(self)
        return super().parse_known_args(*args, **kwargs)

    def format_help(self) -> str:
        ensure_populated(self)
        return super().format_help()

    def format_usage(self) -> str:
        ensure_populated(self)
        return super().format_usage()


def add_config_parser(sub: Any, name: str, populate: Callable[[argparse.ArgumentParser], dict[str, str]],
                      **kwargs: Any) -> argparse.ArgumentParser:
    """``sub.add_parser(name, **kwargs)`` as a :class:`ConfigParser` whose ``populate(parser)`` adds its config flags
    (:func:`guapo_robosuite.config.add_arguments`; it returns their names) when it is first parsed or its help shown."""
    previous = sub._parser_class
    sub._parser_class = ConfigParser  # (argparse's add_parser takes no parser class of its own)
    try:
        parser = sub.add_parser(name, **kwargs)
    finally:
        sub._parser_class = previous
    parser.populate = populate
    return parser  # type: ignore[no-any-return]


def ensure_populated(parser: argparse.ArgumentParser) -> argparse.ArgumentParser:
    """Add a :class:`ConfigParser`'s config flags (once) and its flag names for :func:`name_flags`."""
    populate = getattr(parser, "populate", None)
    if populate is not None:
        parser.populate = None  # type: ignore[attr-defined]
        names = populate(parser)
        parser.set_defaults(flag_names={**parser.get_default("flag_names"), **names})
    return parser


def add_task_flag(parser: argparse.ArgumentParser, default_help: str = "the default task ({default})") -> None:
    """``--task NAME``: a tier of :mod:`guapo_robosuite.environments.tasks` (default None: ``default_help``, in which
    ``{default}`` is the default tier, ``DEFAULT_TASK``)."""
    from guapo_robosuite.environments.tasks import DEFAULT_TASK, TASK_NAMES

    parser.add_argument("--task", choices=TASK_NAMES, default=None,
                        help=f"the task tier ({', '.join(TASK_NAMES)}; see the README); default: "
                             f"{default_help.format(default=DEFAULT_TASK)}")


__all__ = [
    "add_task_flag", "CONFIG_DEFAULT", "PERCEPTION_CONFIG", "TRAIN_CONFIG", "ConfigParser", "add_config_parser", "DefaultsHelpFormatter", "Parser", "add_json_output",
    "default_from", "describe_default", "ensure_populated", "int_at_least", "non_negative_int", "positive_int",
    "run_with_json", "seed_int", "show_value",
]


def add_progress_flag(parser: argparse.ArgumentParser) -> None:
    """``--no-progress``: every long command's switch for its progress bar (see :func:`show_progress`)."""
    parser.add_argument("--no-progress", action="store_true",
                        help="hide the progress bar (shown only when stderr is a terminal)")


def show_progress(args: argparse.Namespace) -> bool:
    """Whether to draw the progress bar: not ``--no-progress``, and stderr a terminal (a log file or a pipe gets the
    result only)."""
    return not args.no_progress and sys.stderr.isatty()
