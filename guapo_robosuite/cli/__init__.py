"""The ``guapo`` command line: thin wrappers that parse, call a library function and exit.

Usage errors (bad flags, bad values, an output that exists without ``--force``) end with a one-line
message and exit status 2; the library's own errors (:class:`guapo_robosuite.errors.GuapoError`)
are reported the same way, without a traceback, and with the library's names for a value (``vae_path``,
``checkpoint``, ``setting='moved'``) replaced by the flag the user typed (``--vae``, ``--checkpoint``,
``--setting moved``): see :func:`~.flag_names.name_flags`. An OS error (disk full, read-only, no permission, an
``--out`` under a file), an overflow or a memory error ends with one line naming the path or value and exit
status 1, never a traceback.

Every option's ``--help`` line ends with its default (:class:`~.parsing.DefaultsHelpFormatter`).

One module per command group: :mod:`.evaluate` (``evaluate``, ``evaluate-perception``, ``video``, ``curves``,
``probe-latent``), :mod:`.data` (``collect``), :mod:`.learn` (``train-vae``, ``train``, ``train-perception``),
:mod:`.study` (``reproduce``) and :mod:`.dev` (``dev``); :mod:`.parsing` and :mod:`.flag_names` are what they share.

The ``guapo`` console script starts in :mod:`guapo_robosuite_cli`, which imports the library (robosuite's
import-time warnings silenced unless ``--verbose``: :mod:`guapo_robosuite.verbosity`), then calls :func:`main`;
``python -m guapo_robosuite.cli`` runs :func:`main` too.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Callable, Sequence

import guapo_robosuite
from guapo_robosuite.cli import data, dev, evaluate, learn, study
from guapo_robosuite.cli.flag_names import config_field_names, name_flags, record_flag_names
from guapo_robosuite.cli.parsing import Parser
from guapo_robosuite.errors import GuapoError, describe_os_error
from guapo_robosuite.verbosity import verbosity


def build_parser() -> argparse.ArgumentParser:
    """The ``guapo`` parser: every command, in the order ``guapo --help`` lists them."""
    parser = argparse.ArgumentParser(prog="guapo", description="GUAPO on robosuite: evaluate, benchmark, reproduce.")
    parser.add_argument("--version", action="version", version=f"guapo {guapo_robosuite.__version__}")
    parser.add_argument("--verbose", action="store_true",
                        help="print robosuite's messages (its import-time warnings included), here and in workers")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND", parser_class=Parser)
    for add in (evaluate.add_evaluate, evaluate.add_evaluate_perception, data.add_collect, learn.add_train_vae,
                learn.add_train, learn.add_train_perception, study.add_reproduce, evaluate.add_video, evaluate.add_curves,
                evaluate.add_probe_latent, dev.add_dev):
        add(sub)
    record_flag_names(parser)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    args.argv = list(sys.argv[1:] if argv is None else argv)  # the command line as given, for the records
    func: Callable[[argparse.Namespace], int] = args.func
    command = " ".join(c for c in (args.command, getattr(args, "bench_command", None)) if c)
    try:
        with verbosity(args.verbose):  # robosuite's messages: only with --verbose
            return func(args)
    except GuapoError as exc:
        flags = getattr(args, "flag_names", {})
        message = name_flags(config_field_names(str(exc), flags), flags)
        print(f"guapo {command}: error: {one_line(message)}", file=sys.stderr)
        return 1 if isinstance(exc, OSError) and not isinstance(exc, FileExistsError) else 2
    except OSError as exc:  # disk full, read-only, no permission, an --out under a file, ...
        print(f"guapo {command}: error: {one_line(describe_os_error(exc))}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:  # Ctrl-C in a command with nothing to resume (a command that has says so itself)
        print(f"guapo {command}: interrupted", file=sys.stderr)
        return 130
    except (OverflowError, MemoryError) as exc:  # a value too large for the library (every integer flag is bounded)
        print(f"guapo {command}: error: {type(exc).__name__}: {one_line(str(exc))}", file=sys.stderr)
        return 1


def one_line(message: str) -> str:
    """``message`` with its line breaks (a library's multi-line text) joined into one line."""
    return " ".join(message.split("\n")).strip()


__all__ = ["build_parser", "main"]
