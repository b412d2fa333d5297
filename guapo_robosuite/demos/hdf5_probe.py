"""A first open of an HDF5 file in a child process, so that damaged metadata that makes libhdf5 crash (a segfault)
or loop forever takes down the child, not the caller: :func:`probe_file`.

The child (this file run as a script, ``python hdf5_probe.py FILE``; it imports only h5py and the standard library,
not the package) walks everything a reader of the file will touch before any bulk data: every group, every
attribute's value, every dataset's shape, dtype, filters and chunk index. A signal, a timeout or an exception in the
child becomes one :class:`~guapo_robosuite.errors.DataFileError` naming the file. A file that passed is remembered
(by path, size, inode and modification time) for the rest of the process, so each state of a file is probed once.

Cost: a Python start with h5py, about 0.3 s, and a walk of the metadata (milliseconds per demo).
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
from pathlib import Path

#: Seconds the child may take: this base plus one second per 20 MB of file (far above a healthy walk's time).
PROBE_BASE_TIMEOUT_S = 10.0
PROBE_BYTES_PER_S = 20e6

_PROBED: set[tuple[str, int, int, int, int]] = set()


def _key(path: Path) -> tuple[str, int, int, int, int]:
    st = os.stat(path)
    return (os.path.realpath(path), st.st_size, st.st_ino, st.st_mtime_ns, st.st_ctime_ns)


def probe_file(path: str | os.PathLike[str]) -> None:
    """Walk ``path``'s metadata in a child process (module docstring); raise DataFileError if that fails."""
    from guapo_robosuite.errors import DataFileError

    p = Path(path)
    key = _key(p)
    if key in _PROBED:
        return
    timeout = PROBE_BASE_TIMEOUT_S + key[1] / PROBE_BYTES_PER_S
    try:
        res = subprocess.run([sys.executable, "-S", __file__, str(p)], capture_output=True, text=True,
                             timeout=timeout, check=False, env=_child_env())
    except subprocess.TimeoutExpired:
        raise DataFileError(f"{str(p)!r} is corrupt: reading its HDF5 metadata did not finish in {timeout:.0f} s "
                            f"(libhdf5 loops on it)") from None
    if res.returncode < 0:
        name = signal.Signals(-res.returncode).name if -res.returncode in signal.valid_signals() else -res.returncode
        raise DataFileError(f"{str(p)!r} is corrupt: reading its HDF5 metadata crashed libhdf5 ({name})")
    if res.returncode != 0:
        why = (res.stderr.strip().splitlines() or ["unknown error"])[-1][:300]
        raise DataFileError(f"{str(p)!r} is not a readable HDF5 file (corrupt or truncated metadata): {why}")
    _PROBED.add(key)


def _child_env() -> dict[str, str]:
    """The caller's environment with its ``sys.path`` (``-S`` skips site, so the venv's packages are passed on)."""
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join(p for p in sys.path if p)
    env["HDF5_USE_FILE_LOCKING"] = "FALSE"  # the caller may hold the file open
    return env


def _walk(path: str) -> None:  # runs in the child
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


if __name__ == "__main__":
    try:
        _walk(sys.argv[1])
    except Exception as exc:  # the parent reports it in one line
        print(f"{type(exc).__name__}: {exc}".replace("\n", " "), file=sys.stderr)
        sys.exit(3)
