"""A first open of an HDF5 file in a child process, so that damaged metadata that makes libhdf5 crash (a segfault)
or loop forever takes down the child, not the caller: :func:`probe_file`.

The child (forked, :func:`~guapo_robosuite.io.child.run_in_fork`) walks everything a reader of the file will touch
before any bulk data: every group, every attribute's value, every dataset's shape, dtype, filters and chunk index. A
signal, a timeout or an exception in the child becomes one :class:`~guapo_robosuite.errors.DataFileError` naming the
file. A file that passed is remembered (by path, size, inode and modification time) for the rest of the process, so
each state of a file is probed once. A file without HDF5's signature is refused before any child is started.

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
        if handle.read(len(HDF5_SIGNATURE)) != HDF5_SIGNATURE:
            raise DataFileError(f"{str(p)!r} is not a readable HDF5 file (empty, or no HDF5 signature at its start)")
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
