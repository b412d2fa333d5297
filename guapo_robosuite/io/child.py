"""Run a call in a forked child process, so that a crash (a signal) or an endless loop in C code takes down the
child, not the caller: :func:`run_in_fork`.

The child inherits the caller's imported modules (a fork costs milliseconds, a new interpreter seconds), runs the
call, writes its one-line answer to a pipe and exits with ``os._exit``; the caller waits at most ``timeout_s``.
"""

from __future__ import annotations

import os
import select
import signal
import time
from collections.abc import Callable


def run_in_fork(call: Callable[[], str], timeout_s: float) -> tuple[str, str]:
    """``("ok", answer)`` with the text ``call()`` returned in the child, ``("error", text)`` when it raised,
    ``("crash", signal name)`` or ``("hang", "")`` (the child is killed after ``timeout_s`` seconds)."""
    r, w = os.pipe()
    pid = os.fork()
    if pid == 0:  # the child: answer on the pipe and exit, never return into the caller's code
        status = 0
        try:
            os.close(r)
            try:
                answer = "ok " + call()
            except BaseException as exc:  # noqa: BLE001 (reported to the caller)
                answer = f"error {type(exc).__name__}: {exc}".replace("\n", " ")
            os.write(w, answer.encode("utf-8", "replace")[:8000])
        except BaseException:  # noqa: BLE001
            status = 3
        finally:
            os._exit(status)
    os.close(w)
    chunks: list[bytes] = []
    deadline = time.monotonic() + timeout_s
    try:
        while True:
            ready, _, _ = select.select([r], [], [], max(0.0, deadline - time.monotonic()))
            if not ready:
                os.kill(pid, signal.SIGKILL)
                os.waitpid(pid, 0)
                return "hang", ""
            chunk = os.read(r, 8192)
            if not chunk:
                break
            chunks.append(chunk)
    finally:
        os.close(r)
    _, status = os.waitpid(pid, 0)
    if os.WIFSIGNALED(status):
        return "crash", signal.Signals(os.WTERMSIG(status)).name
    kind, _, text = b"".join(chunks).decode("utf-8", "replace").partition(" ")
    return (kind if kind in ("ok", "error") else "crash"), text


__all__ = ["run_in_fork"]
