"""The ``guapo`` command line (see :mod:`.parsing`)."""

from guapo_robosuite.cli.parsing import (
    TRAIN_FLAGS,
    DefaultsHelpFormatter,
    build_parser,
    ensure_populated,
    main,
    name_flags,
)

__all__ = ["TRAIN_FLAGS", "DefaultsHelpFormatter", "build_parser", "ensure_populated", "main", "name_flags"]
