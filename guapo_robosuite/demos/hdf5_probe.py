"""A first open of an HDF5 file in a child process, so that damaged metadata that makes libhdf5 crash (a segfault)
or loop forever takes down the child, not the caller: :func:`probe_file`.

The child (forked, :func:`~guapo_robosuite.io.child.run_in_fork`) walks everything a reader of the file will touch
before any bulk data: every group, every attribute's value, every dataset's shape, dtype, filters and chunk index. A
signal, a timeout or an exception in the child becomes one :class:`~guapo_robosuite.errors.DataFileError` naming the
file. A file that passed is remembered (by path, size, inode and modification time) for the rest of the process, so
each state of a file is probed once. A file without HDF5's signature, or shorter than its superblock or than the
end-of-file address its superblock records (a truncated file, which libhdf5 refuses too: ``H5F__super_read``), is
refused before any child is started (:func:`superblock_eof`).

Cost: a fork and a walk of the metadata (milliseconds per demo).
"""

from __future__ import annotations

import os
from pathlib import Path

from guapo_robosuite.errors import DataFileError
from guapo_robosuite.io.child import run_in_fork

#: The first 8 bytes of every HDF5 file (its superblock at offset 0, as h5py writes it).
HDF5_SIGNATURE = b"\x89HDF\r\n\x1a\n"

#: Seconds the child may take: this base plus one second per 20 MB of file (far above a healthy walk's time).
PROBE_BASE_TIMEOUT_S = 10.0
PROBE_BYTES_PER_S = 20e6

_PROBED: set[tuple[str, int, int, int, int]] = set()
#: Bytes read from the start of a file for its superblock (the largest, version 0 with 16-byte offsets, is 120).
SUPERBLOCK_HEAD_BYTES = 128


def superblock_eof(head: bytes) -> tuple[int, int] | str:
    """``(base address, end-of-file address)`` from the superblock at the start of ``head`` (the first
    :data:`SUPERBLOCK_HEAD_BYTES` of a file that starts with :data:`HDF5_SIGNATURE`), or why it holds none that
    libhdf5 reads. Layout (HDF5 file format specification 3.0, §II.A): after the signature, the version byte; for
    versions 0 and 1, the versions of three other structures, a reserved byte, the sizes of offsets and lengths,
    and flags, then (version 1: after two more fields of 2 bytes) the base, free-space, end-of-file and driver
    addresses; for versions 2 and 3, the sizes of offsets and lengths and a flags byte, then the base, extension,
    end-of-file and root addresses. Addresses are little-endian, of the size of offsets (2, 4, 8 or 16 bytes)."""
    sig = len(HDF5_SIGNATURE)
    if len(head) < sig + 1:
        return "shorter than its superblock"
    version = head[sig]
    if version in (0, 1):
        size_at, first = sig + 5, sig + 16 + (4 if version == 1 else 0)
    elif version in (2, 3):
        size_at, first = sig + 1, sig + 4
    else:
        return f"superblock version {version}, which no HDF5 library writes"
    if len(head) <= size_at:
        return "shorter than its superblock"
    size = head[size_at]
    if size not in (2, 4, 8, 16):
        return f"superblock offsets of {size} bytes (HDF5 uses 2, 4, 8 or 16)"
    if len(head) < first + 3 * size:
        return "shorter than its superblock"
    base = int.from_bytes(head[first:first + size], "little")
    eof = int.from_bytes(head[first + 2 * size:first + 3 * size], "little")
    return base, eof


def _key(path: Path) -> tuple[str, int, int, int, int]:
    st = os.stat(path)
    return (os.path.realpath(path), st.st_size, st.st_ino, st.st_mtime_ns, st.st_ctime_ns)


def probe_file(path: str | os.PathLike[str]) -> None:
    """Walk ``path``'s metadata in a child process (module docstring); raise DataFileError if that fails."""
    p = Path(path)
    key = _key(p)
    if key in _PROBED:
        return
    with open(p, "rb") as handle:
        head = handle.read(SUPERBLOCK_HEAD_BYTES)
    if head[:len(HDF5_SIGNATURE)] != HDF5_SIGNATURE:
        raise DataFileError(f"{str(p)!r} is not a readable HDF5 file (empty, or no HDF5 signature at its start)")
    addresses = superblock_eof(head)
    if isinstance(addresses, str):
        raise DataFileError(f"{str(p)!r} is not a readable HDF5 file: {addresses}")
    base, eof = addresses
    if key[1] + base < eof:  # libhdf5's own test (H5F__super_read): the file ends before its recorded end
        raise DataFileError(f"{str(p)!r} is a truncated HDF5 file: {key[1]} bytes, its superblock records {eof}")
    timeout = PROBE_BASE_TIMEOUT_S + key[1] / PROBE_BYTES_PER_S
    outcome, text = run_in_fork(lambda: _walk(str(p)), timeout)
    if outcome == "hang":
        raise DataFileError(f"{str(p)!r} is corrupt: reading its HDF5 metadata did not finish in {timeout:.0f} s "
                            f"(libhdf5 loops on it)")
    if outcome == "crash":
        raise DataFileError(f"{str(p)!r} is corrupt: reading its HDF5 metadata crashed libhdf5 ({text})")
    if outcome == "error":
        raise DataFileError(f"{str(p)!r} is not a readable HDF5 file (corrupt or truncated metadata): {text[:300]}")
    _PROBED.add(key)


def _walk(path: str) -> str:  # runs in the child
    import h5py

    def visit_attrs(obj: h5py.HLObject) -> None:
        for name in obj.attrs:
            obj.attrs[name]  # noqa: B018 (reading the value is the check)

    def visit(name: str, obj: h5py.HLObject) -> None:
        visit_attrs(obj)
        if isinstance(obj, h5py.Dataset):
            obj.shape, obj.dtype, obj.chunks, obj.compression  # noqa: B018
            if obj.chunks is not None:
                for i in range(obj.id.get_num_chunks()):
                    obj.id.get_chunk_info(i)

    with h5py.File(path, "r") as f:
        visit_attrs(f)
        f.visititems(visit)
    return "walked"
