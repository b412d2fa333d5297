"""An undo journal for a file changed in place (an HDF5 demo file to which a demo is appended): a failed or killed
change is rolled back to the file as it was before, byte for byte.

:class:`UndoJournal` is a file object over the target (what h5py's ``fileobj`` driver takes). Before it overwrites
any byte that the file held when it was opened, it copies the old bytes, in blocks of :data:`BLOCK_BYTES`, to the
journal ``.<name>.journal`` beside the target and makes them durable (``fsync``); writes past the old end (where an
appended demo's data goes) need no copy. :meth:`UndoJournal.commit` makes the target durable and deletes the
journal; :meth:`UndoJournal.rollback`, or :func:`roll_back` on a journal a dead process left, writes the saved
blocks back and truncates the target to its old size.

Journal layout: :data:`MAGIC`, the target's old size (``<Q``), then records ``<QI`` (offset, length) followed by
the old bytes. A record cut short by a kill is ignored: its block had not been overwritten yet. The journal is
fsynced before the block it saves is overwritten, so the rollback holds after a power loss too; an error while
writing the journal (a full disk) is raised before the target is touched.

Only one process may change the target at a time; the callers hold its :class:`~guapo_robosuite.io.lock.OutputLock`.
"""

from __future__ import annotations

import io
import os
import struct
from pathlib import Path
from typing import Any

from guapo_robosuite.errors import DataFileError, OutputLockedError
from guapo_robosuite.io.lock import OutputLock

MAGIC = b"GUAPO-UNDO-1\n"
#: The unit in which old bytes are saved (each block once per journal).
BLOCK_BYTES = 4096
_HEADER = struct.Struct("<Q")
_RECORD = struct.Struct("<QI")


def journal_path(target: str | os.PathLike[str]) -> Path:
    """``.<name>.journal`` beside ``target``."""
    p = Path(target)
    return p.with_name(f".{p.name}.journal")


def _fsync_folder(folder: Path) -> None:
    try:
        fd = os.open(folder, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)


def roll_back(target: str | os.PathLike[str]) -> bool:
    """Undo the change a dead writer left half done: write the journal's saved blocks back into ``target``, truncate
    it to its old size and delete the journal. Returns whether there was a journal.

    Raises :class:`DataFileError` naming the journal when it is not one of this module's.
    """
    tpath, jpath = Path(target), journal_path(target)
    try:
        raw = jpath.read_bytes()
    except FileNotFoundError:
        return False
    if len(raw) < len(MAGIC) + _HEADER.size:  # killed while the journal was created: nothing was changed yet
        jpath.unlink(missing_ok=True)
        return True
    if not raw.startswith(MAGIC):
        raise DataFileError(f"{str(jpath)!r} is not an undo journal of {str(tpath)!r}; move it away to open the file")
    (base,) = _HEADER.unpack_from(raw, len(MAGIC))
    pos = len(MAGIC) + _HEADER.size
    with open(tpath, "r+b", buffering=0) as f:
        while pos + _RECORD.size <= len(raw):
            offset, length = _RECORD.unpack_from(raw, pos)
            block = raw[pos + _RECORD.size:pos + _RECORD.size + length]
            if len(block) < length:
                break
            f.seek(offset)
            f.write(block)
            pos += _RECORD.size + length
        f.truncate(base)
        os.fsync(f.fileno())
    jpath.unlink()
    _fsync_folder(tpath.parent)
    return True


def recover(target: str | os.PathLike[str], what: str = "file") -> bool:
    """Roll back the change a dead writer left half done in ``target`` (its journal exists), under the target's lock;
    returns whether there was one. A live writer changing it now is :class:`DataFileError` naming its pid."""
    if not journal_path(target).exists():
        return False
    try:
        with OutputLock(target, what):
            return roll_back(target)
    except OutputLockedError as exc:
        raise DataFileError(f"{str(target)!r} cannot be read now: {exc}") from None


class UndoJournal(io.RawIOBase):
    """``target`` opened for reading and writing, every overwrite of its old bytes journalled first (module
    docstring). Close it with :meth:`commit` (keep the change) or :meth:`rollback` (undo it).

    ``failure`` holds the first :class:`OSError` a read or write raised; from then on the change lives in memory
    only and must be rolled back (see the comment on the file-object methods).
    """

    def __init__(self, target: str | os.PathLike[str]) -> None:
        super().__init__()
        self.target = Path(target)
        self.journal = journal_path(target)
        roll_back(self.target)  # a dead writer's half-done change first
        self.failure: OSError | None = None
        self._file = open(self.target, "r+b", buffering=0)  # noqa: SIM115 (closed by commit/rollback)
        self.base = os.fstat(self._file.fileno()).st_size
        self._saved: set[int] = set()
        self._pos = 0
        self._journal: Any = None
        self._overlay: list[tuple[int, bytes]] = []
        self._virtual_size: int | None = None
        try:  # the old size is journalled before anything changes: a rollback truncates appended bytes too
            self._open_journal()
        except BaseException:
            self._file.close()
            raise

    # -- the journal -----------------------------------------------------------------------------
    def _open_journal(self) -> None:
        if self._journal is None:
            handle = open(self.journal, "xb", buffering=0)  # noqa: SIM115
            try:
                handle.write(MAGIC + _HEADER.pack(self.base))
                os.fsync(handle.fileno())
            except BaseException:
                handle.close()
                self.journal.unlink(missing_ok=True)
                raise
            _fsync_folder(self.target.parent)
            self._journal = handle

    def _save_old_bytes(self, start: int, end: int) -> None:
        """Journal the blocks of ``[start, end)`` below the old size that are not saved yet."""
        end = min(end, self.base)
        if start >= end:
            return
        fresh = [b for b in range(start // BLOCK_BYTES, (end - 1) // BLOCK_BYTES + 1) if b not in self._saved]
        if not fresh:
            return
        journal = self._journal
        for b in fresh:
            offset = b * BLOCK_BYTES
            length = min(BLOCK_BYTES, self.base - offset)
            old = os.pread(self._file.fileno(), length, offset)
            journal.write(_RECORD.pack(offset, len(old)) + old)
        os.fsync(journal.fileno())
        self._saved.update(fresh)

    # -- the file object h5py uses ---------------------------------------------------------------
    # An exception raised into h5py's fileobj driver can crash the process (h5py 3.16 recurses in its write
    # callback and segfaults), so a failed write is never raised: it is kept in ``failure`` and this write and
    # every later one go to an in-memory overlay that reads see, which lets h5py finish and close the file in a
    # consistent state; the caller then sees ``failure`` and rolls the target back (the overlay is dropped).
    def readable(self) -> bool:
        return True

    def writable(self) -> bool:
        return True

    def seekable(self) -> bool:
        return True

    def _size(self) -> int:
        if self._virtual_size is not None:
            return self._virtual_size
        return os.fstat(self._file.fileno()).st_size

    def seek(self, offset: int, whence: int = os.SEEK_SET) -> int:
        if whence == os.SEEK_SET:
            self._pos = offset
        elif whence == os.SEEK_CUR:
            self._pos += offset
        else:
            self._pos = self._size() + offset
        return self._pos

    def tell(self) -> int:
        return self._pos

    def readinto(self, buffer: Any) -> int:
        view = memoryview(buffer).cast("B")
        want = len(view)
        try:
            data = os.pread(self._file.fileno(), want, self._pos)
        except OSError as exc:  # (never raised into h5py, see above): zeros, and the change is rolled back
            self.failure = self.failure or exc
            data = bytes(want)
        view[:len(data)] = data
        got = len(data)
        for offset, chunk in self._overlay:  # later writes last, so they win
            lo, hi = max(offset, self._pos), min(offset + len(chunk), self._pos + want)
            if lo < hi:
                if lo - self._pos > got:
                    view[got:lo - self._pos] = bytes(lo - self._pos - got)
                view[lo - self._pos:hi - self._pos] = chunk[lo - offset:hi - offset]
                got = max(got, hi - self._pos)
        self._pos += got
        return got

    def write(self, data: Any) -> int:
        view = memoryview(data).cast("B")
        if self.failure is None:
            try:
                self._save_old_bytes(self._pos, self._pos + len(view))
                written = 0
                while written < len(view):
                    written += os.pwrite(self._file.fileno(), view[written:], self._pos + written)
            except OSError as exc:
                self.failure = exc
                self._virtual_size = os.fstat(self._file.fileno()).st_size
        if self.failure is not None:
            self._overlay.append((self._pos, bytes(view)))
            self._virtual_size = max(self._size(), self._pos + len(view))
        self._pos += len(view)
        return len(view)

    def truncate(self, size: int | None = None) -> int:
        size = self._pos if size is None else size
        if self.failure is None:
            try:
                self._save_old_bytes(size, self.base)
                os.ftruncate(self._file.fileno(), size)
            except OSError as exc:
                self.failure = exc
        if self.failure is not None:
            self._virtual_size = size
        return size

    def flush(self) -> None:
        pass  # every write goes straight to the OS; commit() makes it durable

    # -- the end ---------------------------------------------------------------------------------
    def commit(self) -> None:
        """Make the change durable, then delete the journal (the change can no longer be undone); after a failed
        write, raise it (the caller rolls back)."""
        if self.failure is not None:
            raise self.failure
        try:
            os.fsync(self._file.fileno())
        except OSError as exc:
            self.failure = self.failure or exc
            raise
        self._close_handles()
        self.journal.unlink(missing_ok=True)
        _fsync_folder(self.target.parent)

    def rollback(self) -> None:
        """Undo the change: the target is as it was when this journal was opened."""
        self._close_handles()
        roll_back(self.target)

    def _close_handles(self) -> None:
        for handle in (self._journal, self._file):
            if handle is not None:
                try:
                    handle.close()
                except OSError:
                    pass
        self._journal = None
        super().close()

    def close(self) -> None:
        """Closing without :meth:`commit` rolls the change back."""
        if not self.closed:
            self.rollback()


__all__ = ["BLOCK_BYTES", "MAGIC", "UndoJournal", "journal_path", "recover", "roll_back"]
