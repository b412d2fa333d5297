"""The HDF5 reader's first open (guapo_robosuite/demos/hdf5_probe.py): a file that libhdf5 would refuse for its
superblock alone (truncated before its recorded end, a superblock cut short or of no known version) is refused in
the caller, naming the file, without the child process; a whole file is walked in the child, as before."""

from __future__ import annotations

from pathlib import Path

import h5py
import numpy as np
import pytest

from guapo_robosuite.demos import hdf5_probe
from guapo_robosuite.errors import DataFileError


@pytest.fixture(params=["earliest", "latest"])
def h5_file(request: pytest.FixtureRequest, tmp_path: Path) -> Path:
    """A small HDF5 file with superblock version 0 (``libver="earliest"``, h5py's default) or 3 (``"latest"``)."""
    path = tmp_path / f"{request.param}.hdf5"
    with h5py.File(path, "w", libver=request.param) as f:
        f.create_dataset("x", data=np.arange(2000))
        f.attrs["note"] = "whole"
    return path


@pytest.fixture
def forks(monkeypatch: pytest.MonkeyPatch) -> list[str]:
    """The paths the probe walked in a child process (the real child still runs)."""
    seen: list[str] = []
    real = hdf5_probe.run_in_fork

    def counting(call, timeout_s):  # type: ignore[no-untyped-def]
        seen.append("fork")
        return real(call, timeout_s)

    monkeypatch.setattr(hdf5_probe, "run_in_fork", counting)
    return seen


def test_the_superblock_gives_the_files_size_as_its_end(h5_file: Path) -> None:
    head = h5_file.read_bytes()[: hdf5_probe.SUPERBLOCK_HEAD_BYTES]
    assert hdf5_probe.superblock_eof(head) == (0, h5_file.stat().st_size)


def test_a_whole_file_is_walked_in_the_child(h5_file: Path, forks: list[str]) -> None:
    hdf5_probe.probe_file(h5_file)
    assert forks == ["fork"]


@pytest.mark.parametrize("keep", [7, 9, 30, 200, -1], ids=["in-signature", "in-superblock", "short-superblock",
                                                          "after-superblock", "last-byte"])
def test_a_truncated_file_is_refused_naming_it_without_a_child(h5_file: Path, tmp_path: Path, forks: list[str],
                                                               keep: int) -> None:
    data = h5_file.read_bytes()
    cut = tmp_path / "cut.hdf5"
    cut.write_bytes(data[:keep])
    with pytest.raises(DataFileError, match=str(cut)):
        hdf5_probe.probe_file(cut)
    assert forks == []
    with pytest.raises(OSError):  # libhdf5 refuses it too
        h5py.File(cut, "r")


def test_an_unknown_superblock_version_or_offset_size_is_refused_without_a_child(h5_file: Path, tmp_path: Path,
                                                                                forks: list[str]) -> None:
    data = bytearray(h5_file.read_bytes())
    version = data[8]
    bad_version, bad_size = bytearray(data), bytearray(data)
    bad_version[8] = 9
    bad_size[13 if version in (0, 1) else 9] = 3
    for name, content, why in [("version.hdf5", bad_version, "superblock version 9"),
                               ("size.hdf5", bad_size, "offsets of 3 bytes")]:
        path = tmp_path / name
        path.write_bytes(bytes(content))
        with pytest.raises(DataFileError, match=why):
            hdf5_probe.probe_file(path)
    assert forks == []


def test_trailing_bytes_after_the_recorded_end_still_go_to_the_child(h5_file: Path, tmp_path: Path,
                                                                     forks: list[str]) -> None:
    longer = tmp_path / "longer.hdf5"
    longer.write_bytes(h5_file.read_bytes() + b"\0" * 64)  # libhdf5 opens it: the end it records is inside the file
    hdf5_probe.probe_file(longer)
    assert forks == ["fork"]
