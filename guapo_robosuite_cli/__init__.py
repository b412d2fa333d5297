"""The ``guapo`` console script's launcher: the command line of :mod:`guapo_robosuite.cli`.

It imports nothing of robosuite or MuJoCo before ``guapo_robosuite``, whose ``__init__`` picks the headless GL
backend (``MUJOCO_GL=egl`` where unset) and imports robosuite without its import-time warnings
(:mod:`guapo_robosuite.verbosity`). ``guapo --verbose ...`` sets ``GUAPO_VERBOSE=1`` before that import, so that
robosuite's messages, in this process and in the workers it starts, are printed as robosuite prints them. This module
lives outside ``guapo_robosuite`` because any module inside it runs the package's ``__init__`` (and so imports
robosuite) before its own first line.
"""

from __future__ import annotations

import os
import sys
from collections.abc import Sequence

#: The flag (before the command) that keeps robosuite's messages; ``guapo_robosuite.cli`` declares it too.
VERBOSE_FLAG = "--verbose"


def import_quietly(verbose: bool = False) -> None:
    """Import guapo_robosuite (and robosuite through it); with ``verbose``, with robosuite's messages
    (``GUAPO_VERBOSE=1``, inherited by worker processes)."""
    if verbose:
        os.environ["GUAPO_VERBOSE"] = "1"
    import guapo_robosuite  # noqa: F401


def main(argv: Sequence[str] | None = None) -> int:
    """The ``guapo`` command (see :func:`guapo_robosuite.cli.main`)."""
    args = list(sys.argv[1:] if argv is None else argv)
    import_quietly(verbose=VERBOSE_FLAG in args)
    from guapo_robosuite.cli import main as cli_main

    return cli_main(args)
