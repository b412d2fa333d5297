"""One writer per output: :class:`OutputLock` holds an exclusive ``fcntl.flock`` on ``.<name>.lock`` beside the
output (a file or a run folder) for as long as a run writes it.

A second writer is refused at once with :class:`~guapo_robosuite.errors.OutputLockedError` naming the holder's pid
(the lock file holds it). The kernel drops a flock when its process dies, however it dies, so the lock of a
killed run is free: the next run takes it over without any guess about whether the pid is still alive. The lock
file is deleted on release; a writer that took the lock of a file another one deleted meanwhile sees it (the path
no longer names its inode) and tries again, so two writers never both hold a lock.
"""

from __future__ import annotations

import fcntl
import os
from pathlib import Path
from types import TracebackType

from guapo_robosuite.errors import OutputLockedError
from guapo_robosuite.io.atomic import write_error


def lock_path(target: str | os.PathLike[str]) -> Path:
    """``.<name>.lock`` beside ``target``."""
    p = Path(target)
    return p.with_name(f".{p.name}.lock")


def holder_pid(target: str | os.PathLike[str]) -> int | None:
    """The pid a live writer of ``target`` wrote into its lock file, or None when no live process holds the lock."""
    path = lock_path(target)
    try:
        fd = os.open(path, os.O_RDONLY | getattr(os, "O_CLOEXEC", 0))
    except OSError:
        return None
    try:
        try:
            fcntl.flock(fd, fcntl.LOCK_SH | fcntl.LOCK_NB)
        except BlockingIOError:
            return _read_pid(fd) or -1
        fcntl.flock(fd, fcntl.LOCK_UN)
        return None
    finally:
        os.close(fd)


def _read_pid(fd: int) -> int | None:
    try:
        text = os.pread(fd, 32, 0).decode("ascii", "replace").strip()
    except OSError:
        return None
    return int(text) if text.isdigit() else None


class OutputLock:
    """The exclusive lock of the writer of ``target`` (a context manager; :meth:`acquire` / :meth:`release`).

    ``what`` names the output in the refusal (``"demo file"``, ``"run folder"``).
    """

    def __init__(self, target: str | os.PathLike[str], what: str = "output") -> None:
        self.target = Path(target)
        self.path = lock_path(target)
        self.what = what
        self._fd: int | None = None

    @property
    def held(self) -> bool:
        return self._fd is not None

    def acquire(self) -> OutputLock:
        """Take the lock or raise :class:`OutputLockedError` naming the holder's pid. Where the lock file cannot be
        made (a read-only or missing folder, no permission) the :class:`OSError` becomes the
        :class:`~guapo_robosuite.errors.OutputWriteError` of the output itself, which names it and the cause."""
        if self._fd is not None:
            return self
        for _ in range(100):
            try:
                self.path.parent.mkdir(parents=True, exist_ok=True)
                fd = os.open(self.path, os.O_RDWR | os.O_CREAT | getattr(os, "O_CLOEXEC", 0), 0o666)
            except OSError as exc:
                raise write_error(self.target, exc, "nothing was written") from exc
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except BlockingIOError:
                pid = _read_pid(fd)
                os.close(fd)
                who = f"process {pid}" if pid else "another process"
                raise OutputLockedError(
                    f"the {self.what} {str(self.target)!r} is being written by {who} (it holds {str(self.path)!r}); "
                    f"wait for it to finish or stop it") from None
            except BaseException:
                os.close(fd)
                raise
            try:
                same = os.stat(self.path).st_ino == os.fstat(fd).st_ino
            except FileNotFoundError:
                same = False
            if not same:  # the file was deleted by the writer that released it: take the new one
                os.close(fd)
                continue
            try:
                os.ftruncate(fd, 0)
                os.pwrite(fd, f"{os.getpid()}\n".encode(), 0)
            except BaseException:
                os.close(fd)
                raise
            self._fd = fd
            return self
        raise OutputLockedError(f"the lock {str(self.path)!r} of {str(self.target)!r} keeps changing; try again")

    def release(self) -> None:
        """Delete the lock file and drop the lock (idempotent)."""
        if self._fd is None:
            return
        fd, self._fd = self._fd, None
        try:
            self.path.unlink(missing_ok=True)
        except OSError:
            pass
        os.close(fd)

    def __enter__(self) -> OutputLock:
        return self.acquire()

    def __exit__(self, exc_type: type[BaseException] | None, exc: BaseException | None,
                 tb: TracebackType | None) -> None:
        self.release()

    def __del__(self) -> None:
        if getattr(self, "_fd", None) is not None:
            try:
                self.release()
            except Exception:  # noqa: BLE001 (at interpreter exit the kernel drops the lock anyway)
                pass


__all__ = ["OutputLock", "holder_pid", "lock_path"]
