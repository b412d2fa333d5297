"""How much robosuite prints through this package: by default, nothing but its errors' own messages.

``import robosuite`` logs warnings about set-up this package does not need (no private macro file, no
``robosuite_models``, no mink whole-body IK), and every ``load_composite_controller_config`` logs an INFO line
naming the JSON file it read (``basic.json`` for PegInHole, whose arm is then given OSC_POSITION). By default the
package's import of robosuite (:func:`quiet_robosuite` around it, in ``guapo_robosuite/__init__.py``) and its own
controller-config loads run with robosuite's logger disabled and Python's warnings ignored; robosuite's logger
works as usual otherwise. Where robosuite was imported before this package, its import-time warnings were printed
then.

Verbose (every message as robosuite prints it): the environment variable ``GUAPO_VERBOSE=1``, which worker
processes inherit, ``guapo --verbose ...``, or :func:`set_verbose` (later loads only). This module imports neither
robosuite nor MuJoCo.
"""

from __future__ import annotations

import logging
import os
import warnings
from collections.abc import Iterator
from contextlib import contextmanager

#: The logger robosuite writes its messages to (``robosuite.utils.log_utils.ROBOSUITE_DEFAULT_LOGGER``).
ROBOSUITE_LOGGER = "robosuite_logs"
#: The environment variable that makes the package verbose (any value but empty, 0, false, no or off).
VERBOSE_ENV = "GUAPO_VERBOSE"


def is_verbose() -> bool:
    """Whether ``GUAPO_VERBOSE`` asks for robosuite's messages."""
    return os.environ.get(VERBOSE_ENV, "").strip().lower() not in ("", "0", "false", "no", "off")


def set_verbose(verbose: bool) -> None:
    """Set ``GUAPO_VERBOSE`` for this process and the worker processes it starts later, and robosuite's logger level:
    INFO (robosuite's default) when verbose, else ERROR, which also hides the messages of robosuite's own envs (the
    stock Lift of ``guapo dev bench env``)."""
    os.environ[VERBOSE_ENV] = "1" if verbose else "0"
    logging.getLogger(ROBOSUITE_LOGGER).setLevel(logging.INFO if verbose else logging.ERROR)


@contextmanager
def verbosity(verbose: bool) -> Iterator[None]:
    """:func:`set_verbose` inside the block (a ``guapo`` command), both settings restored after it."""
    logger = logging.getLogger(ROBOSUITE_LOGGER)
    level, value = logger.level, os.environ.get(VERBOSE_ENV)
    set_verbose(verbose)
    try:
        yield
    finally:
        logger.setLevel(level)
        if value is None:
            os.environ.pop(VERBOSE_ENV, None)
        else:
            os.environ[VERBOSE_ENV] = value


@contextmanager
def quiet_robosuite() -> Iterator[None]:
    """robosuite's logger disabled and Python's warnings ignored inside the block, unless :func:`is_verbose`."""
    if is_verbose():
        yield
        return
    logger = logging.getLogger(ROBOSUITE_LOGGER)
    was_disabled = logger.disabled
    logger.disabled = True
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            yield
    finally:
        logger.disabled = was_disabled
