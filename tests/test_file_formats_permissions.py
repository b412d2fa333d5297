"""Files the package writes get the usual permissions (``0o666`` less the umask, as ``open(path, "w")``), not the
``0o600`` of :func:`tempfile.mkstemp`; and the ``.<name>.<random>.tmp`` leftovers of a killed atomic write are
removed by :func:`guapo_robosuite.io.atomic.remove_stale_temp_files` (train, train-vae, the perception trainer and
``guapo reproduce`` call it when they resume)."""

from __future__ import annotations

import glob
import os
import stat
from collections.abc import Iterator
from pathlib import Path

import pytest

from guapo_robosuite.demos import DemoWriter
from guapo_robosuite.io.atomic import atomic_write_bytes, atomic_write_json, create_temp_file, remove_stale_temp_files

ENV_ARGS = {"env_name": "PegInHole", "type": 1, "env_version": "1.5.2", "env_kwargs": {"robots": "Panda"}}


@pytest.fixture
def umask_022() -> Iterator[None]:
    old = os.umask(0o022)
    try:
        yield
    finally:
        os.umask(old)


def _mode(path: Path) -> int:
    return stat.S_IMODE(path.stat().st_mode)


def test_atomic_writes_get_mode_0644_under_umask_022(tmp_path: Path, umask_022: None) -> None:
    assert _mode(atomic_write_bytes(tmp_path / "a.bin", b"x")) == 0o644
    assert _mode(atomic_write_json(tmp_path / "sub" / "b.json", {"k": 1})) == 0o644
    target = tmp_path / "c.txt"
    target.write_bytes(b"old")
    target.chmod(0o600)
    assert _mode(atomic_write_bytes(target, b"new")) == 0o644 and target.read_bytes() == b"new"  # a new file
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.bin", "c.txt", "sub"]  # no temp file left


def test_the_umask_in_force_at_the_write_is_the_one_applied(tmp_path: Path) -> None:
    """The umask is applied by the kernel at creation (no value cached at import)."""
    old = os.umask(0o077)
    try:
        assert _mode(atomic_write_bytes(tmp_path / "private", b"x")) == 0o600
        os.umask(0o002)
        assert _mode(atomic_write_bytes(tmp_path / "group", b"x")) == 0o664
    finally:
        os.umask(old)


def test_a_new_demo_file_gets_mode_0644_under_umask_022(tmp_path: Path, umask_022: None) -> None:
    path = tmp_path / "demos.hdf5"
    DemoWriter(path, ENV_ARGS)
    assert _mode(path) == 0o644
    assert [p.name for p in tmp_path.iterdir()] == ["demos.hdf5"]


def test_temp_file_names_are_those_the_stale_file_cleanup_removes(tmp_path: Path, umask_022: None) -> None:
    fd, tmp = create_temp_file(tmp_path / "out[1].json")
    os.close(fd)
    assert tmp.parent == tmp_path and tmp.name.startswith(".out[1].json.") and tmp.name.endswith(".tmp")
    assert _mode(tmp) == 0o644
    assert remove_stale_temp_files(tmp_path, glob.escape("out[1].json")) == [tmp] and not tmp.exists()


def test_remove_stale_temp_files_removes_only_temp_files_of_the_named_targets(tmp_path: Path) -> None:
    strays = [tmp_path / ".progress.csv.k1ll3d.tmp", tmp_path / ".latest.json.ab_12cd.tmp"]
    other = tmp_path / ".vae.pt.x1y2z3w4.tmp"
    kept = [tmp_path / "progress.csv", tmp_path / "notes.tmp", tmp_path / ".hidden", tmp_path / ".x.tmp"]
    folder = tmp_path / ".dir.abc.tmp"  # a folder with a temp-like name is not a file: left alone
    folder.mkdir()
    (tmp_path / "sub").mkdir()
    nested = tmp_path / "sub" / ".a.json.q.tmp"  # not searched: sub-folders are cleaned by their owners
    for path in (*strays, other, *kept, nested):
        path.write_text("x")
    assert remove_stale_temp_files(tmp_path, "*.csv") == [strays[0]]
    assert remove_stale_temp_files(tmp_path, glob.escape("latest.json")) == [strays[1]]
    assert remove_stale_temp_files(tmp_path) == [other]
    assert all(p.exists() for p in (*kept, nested, folder))
    assert remove_stale_temp_files(tmp_path / "missing") == []


def test_reproduce_rerun_removes_stale_temp_files_outside_scratch(tmp_path: Path,
                                                                   monkeypatch: pytest.MonkeyPatch) -> None:
    from guapo_robosuite.experiments.study import driver as study

    out = tmp_path / "study"
    monkeypatch.setattr(study, "plan_jobs", lambda *args: [])  # no job: only the driver's own files are written
    study.reproduce("tiny", 1, out, progress=False)
    strays = [out / ".table.json.k1ll3d.tmp", out / "jobs" / ".vae.json.abc.tmp",
              out / "runs" / "guapo-seed0" / "run" / ".progress.csv.x.tmp"]
    scratch = out / "scratch" / "guapo-seed0" / ".progress.csv.y.tmp"  # the job's own, cleaned by its resume
    for path in (*strays, scratch):
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text("partial")
    study.reproduce("tiny", 1, out, progress=False)
    assert [p for p in strays if p.exists()] == [] and scratch.exists()
