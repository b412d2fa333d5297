"""The ``guapo`` console script's launcher: the command line of :mod:`guapo_robosuite.cli`, without robosuite's
import-time warnings.

Importing robosuite (which ``import guapo_robosuite`` does first) logs warnings about set-up this package does not
need: no private macro file, no ``robosuite_models``, no mink whole-body IK. They would be printed by every
command, ``guapo --help`` included. This module lives outside ``guapo_robosuite`` because any module inside it runs
the package's ``__init__`` (and so imports robosuite) before its own first line. Only the command line silences them,
and only during the import: robosuite's logger works as usual afterwards, and library users (``import
guapo_robosuite``) keep robosuite's behaviour.
"""

from __future__ import annotations

import logging
import warnings
from collections.abc import Sequence

#: The logger robosuite writes its messages to (``robosuite.utils.log_utils.ROBOSUITE_DEFAULT_LOGGER``).
ROBOSUITE_LOGGER = "robosuite_logs"


def import_quietly() -> None:
    """Import robosuite and guapo_robosuite with robosuite's logger and Python warnings silenced."""
    logger = logging.getLogger(ROBOSUITE_LOGGER)
    was_disabled = logger.disabled
    logger.disabled = True
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            import robosuite  # noqa: F401

            import guapo_robosuite  # noqa: F401
    finally:
        logger.disabled = was_disabled


def main(argv: Sequence[str] | None = None) -> int:
    """The ``guapo`` command (see :func:`guapo_robosuite.cli.main`)."""
    import_quietly()
    from guapo_robosuite.cli import main as cli_main

    return cli_main(argv)
