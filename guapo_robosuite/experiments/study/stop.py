"""Ctrl-C in the study's driver, taken as a request that the driver's loop answers, not as an exception raised at
whatever line the main thread runs.

Python raises :class:`KeyboardInterrupt` at the bytecode the main thread runs when SIGINT arrives. When that is a
finalizer (a ``__del__`` or a weakref callback run by the garbage collector), the exception is printed as
"Exception ignored" and dropped, and the study would go on as if nothing had been pressed. While
:class:`StopRequest` is entered, SIGINT only records the request; the driver calls :meth:`StopRequest.check`
between its waits on the engine (every :data:`POLL_S` at most), which raises KeyboardInterrupt there. A second
Ctrl-C raises at once. Where SIGINT is ignored (a job started in the background by a non-interactive shell) or
handled by the caller, or off the main thread, the handler is left as it is.
"""

from __future__ import annotations

import signal
import threading
from types import FrameType, TracebackType
from typing import Any

#: Seconds between two looks at the request while the driver waits for its jobs.
POLL_S = 0.5


class StopRequest:
    """A context manager: SIGINT sets :attr:`requested` while entered (module docstring)."""

    def __init__(self) -> None:
        self.requested = False
        self._previous: Any = None

    def __enter__(self) -> StopRequest:
        if threading.current_thread() is threading.main_thread() and (
                signal.getsignal(signal.SIGINT) is signal.default_int_handler):
            self._previous = signal.signal(signal.SIGINT, self._handle)
        return self

    def _handle(self, signum: int, frame: FrameType | None) -> None:
        if self.requested:  # pressed again: stop now
            raise KeyboardInterrupt
        self.requested = True

    def check(self) -> None:
        """Raise :class:`KeyboardInterrupt` if Ctrl-C was pressed."""
        if self.requested:
            raise KeyboardInterrupt

    def __exit__(self, exc_type: type[BaseException] | None, exc: BaseException | None,
                 tb: TracebackType | None) -> None:
        if self._previous is not None:
            signal.signal(signal.SIGINT, self._previous)
            self._previous = None


__all__ = ["POLL_S", "StopRequest"]
