"""A package's re-exported names, imported on first use (PEP 562's module ``__getattr__``).

A package that re-exports the names of its modules would import all of them, torch and SB3 included, as soon as
one is read. :func:`lazy_exports` gives the package a ``__getattr__`` that imports the module of a name when the
name is first read (``from guapo_robosuite.training import TrainConfig`` imports only ``training.config``), so that
the settings a command line is built from (``guapo --help``) load without the libraries that train.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from importlib import import_module
from typing import Any


def lazy_exports(package: str, exports: Mapping[str, str]) -> Callable[[str], Any]:
    """The ``__getattr__`` of ``package`` (its ``__name__``) for ``exports``: name → the submodule that defines it
    (relative, ``"config"``). A name read once is kept in the package's namespace; any other name is an
    AttributeError, as for a module without it."""
    namespace = import_module(package).__dict__

    def __getattr__(name: str) -> Any:
        if name not in exports:
            raise AttributeError(f"module {package!r} has no attribute {name!r}")
        value = getattr(import_module(f"{package}.{exports[name]}"), name)
        namespace[name] = value
        return value

    return __getattr__
