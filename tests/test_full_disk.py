"""A full disk (or a read-only, lost file system) loses nothing finished: a failed demo write leaves the file as it
was, a failed checkpoint write keeps the previous checkpoint, each ends with one line naming the path, the cause
and what was kept, and the run resumes once space is freed."""

from __future__ import annotations

import errno
import os
import shutil
import subprocess
import uuid
from collections.abc import Callable, Iterator
from pathlib import Path

import numpy as np
import pytest

from guapo_robosuite.cli import main
from guapo_robosuite.demos import DemoFile
from guapo_robosuite.demos.hdf5_layout import IMAGE_KEY, Demo
from guapo_robosuite.demos.hdf5_writer import DemoWriter
from guapo_robosuite.errors import OutputWriteError
from guapo_robosuite.io.journal import journal_path

ENV_ARGS = {"env_name": "PegInHole", "type": 1, "env_version": "1.5.2", "env_kwargs": {"robots": "Panda"}}


def fake_demo(n: int, seed: int) -> Demo:
    rng = np.random.default_rng(seed)
    obs = {IMAGE_KEY: rng.integers(0, 255, (n, 64, 64, 3), dtype=np.uint8), "robot0_joint_pos": rng.normal(size=(n, 7)),
           "robot0_joint_vel": rng.normal(size=(n, 7)), "robot0_eef_pos": rng.normal(size=(n, 3))}
    return Demo(obs=obs, next_obs={k: v.copy() for k, v in obs.items()}, actions=rng.uniform(-1, 1, (n, 3)),
                rewards=-np.ones(n), dones=np.zeros(n, np.int64), states=rng.normal(size=(n, 15)),
                model_file="<mujoco/>", attrs={"episode_seed": seed})


def failing_after(count: int, code: int = errno.ENOSPC) -> Callable[..., int]:
    """An ``os.pwrite`` that fails with ``code`` from its ``count + 1``-th call on."""
    real, calls = os.pwrite, [0]

    def pwrite(fd: int, data: bytes, offset: int) -> int:
        calls[0] += 1
        if calls[0] > count:
            raise OSError(code, os.strerror(code))
        return real(fd, data, offset)

    return pwrite


def error_line(err: str, command: str) -> str:
    """The one line of a failed command's stderr that says why (progress bars aside); no traceback."""
    lines = [line for line in err.replace("\r", "\n").splitlines() if "error" in line.lower()]
    assert "Traceback" not in err and len(lines) == 1 and lines[0].startswith(f"guapo {command}: error: "), err
    return lines[0]


@pytest.mark.parametrize("count", [0, 1, 2, 3, 5, 8, 13, 21, 34])
def test_a_failed_demo_write_leaves_the_file_as_it_was(count: int, tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    path = tmp_path / "demos.hdf5"
    with DemoWriter(path, ENV_ARGS) as writer:
        for k in range(3):
            writer.append(fake_demo(40, k))
        before = path.read_bytes()
        monkeypatch.setattr(os, "pwrite", failing_after(count))
        with pytest.raises(OutputWriteError) as info:
            writer.append(fake_demo(400, 3))
        monkeypatch.undo()
        message = str(info.value)
        assert str(path) in message and "No space left on device" in message and "3 finished demos" in message
        assert "\n" not in message
        assert path.read_bytes() == before and not journal_path(path).exists()
        assert writer.append(fake_demo(40, 3)) == "demo_3"  # space again: the next write goes on
    with DemoFile(path) as df:
        assert df.demo_names == ("demo_0", "demo_1", "demo_2", "demo_3")
        df.verify_data()


def test_a_write_killed_mid_demo_is_rolled_back_by_the_next_reader(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """A process killed inside a write leaves the journal; the next open restores the file before reading it."""
    import h5py

    from guapo_robosuite.io.journal import UndoJournal

    path = tmp_path / "demos.hdf5"
    with DemoWriter(path, ENV_ARGS) as writer:
        writer.append(fake_demo(30, 0))
    before = path.read_bytes()
    journal = UndoJournal(path)  # a write as DemoWriter.append does it, stopped before its commit
    f = h5py.File(journal, "r+")
    f["data"].create_group("demo_1").create_dataset("actions", data=np.zeros((500, 3)))
    f["data"].attrs["total"] = 530
    f.close()
    journal._close_handles()  # the process dies here: no commit, no rollback
    assert path.read_bytes() != before and journal_path(path).exists()
    with DemoFile(path) as df:
        assert df.demo_names == ("demo_0",) and df.info.total == 30
    assert path.read_bytes() == before and not journal_path(path).exists()


@pytest.fixture
def small_tmpfs(tmp_path: Path) -> Iterator[Path]:
    """A 1.5 MiB tmpfs mounted at ``tmp_path/disk`` (skipped where ``mount -t tmpfs`` is not allowed)."""
    disk = tmp_path / "disk"
    disk.mkdir()
    if shutil.which("mount") is None or os.geteuid() != 0:
        pytest.skip("mounting a tmpfs needs root and mount(8)")
    res = subprocess.run(["mount", "-t", "tmpfs", "-o", "size=1536k", f"h30-{uuid.uuid4().hex[:8]}", str(disk)],
                         capture_output=True, text=True, check=False)
    if res.returncode != 0:
        pytest.skip(f"mount -t tmpfs is not allowed here: {res.stderr.strip()}")
    try:
        yield disk
    finally:
        subprocess.run(["umount", "-l", str(disk)], check=False)


def test_collect_into_a_full_tmpfs_keeps_the_finished_demos_and_resumes(
        small_tmpfs: Path, small_demo_file: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """A real full disk: ``guapo collect`` stops with one line, the file keeps every finished demo, and ``--resume``
    after space is freed writes the same file as an uninterrupted run (``small_demo_file``: seed 5, horizon 12)."""
    ballast = small_tmpfs / "ballast"
    ballast.write_bytes(b"\0" * (1536 * 1024 - 640 * 1024))  # room for 2 or 3 demos (about 215 KiB each)
    out = small_tmpfs / "demos.hdf5"
    argv = ["collect", "--episodes", "40", "--horizon", "12", "--seed", "5", "--out", str(out)]
    capsys.readouterr()
    assert main(argv) == 1
    err = error_line(capsys.readouterr().err, "collect")
    assert "No space left on device" in err and str(out) in err
    with DemoFile(out) as df:
        kept = df.demo_names
        df.verify_data()
    assert 2 <= len(kept) < 40 and f"its {len(kept)} finished demos" in err
    ballast.unlink()
    resume = ["collect", "--episodes", str(len(kept) + 1), "--horizon", "12", "--out", str(out), "--resume"]
    assert main(resume) == 0  # the seed is the file's
    with DemoFile(out) as df:
        assert len(df.demo_names) == len(kept) + 1
    capsys.readouterr()
    assert main(resume) == 0
    assert "finished already" in capsys.readouterr().out
    with DemoFile(out) as df, DemoFile(small_demo_file) as ref:
        for name in ref.demo_names:
            np.testing.assert_array_equal(df.read(name, "states"), ref.read(name, "states"))
            np.testing.assert_array_equal(df.read(name, f"obs/{IMAGE_KEY}"), ref.read(name, f"obs/{IMAGE_KEY}"))


def test_a_failed_checkpoint_write_keeps_the_previous_one_and_the_run_resumes(
        tmp_path: Path, vae_file: str, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]) -> None:
    """``guapo train`` on a disk that fills during its second iteration's checkpoint: one line naming the file, the
    first checkpoint intact, and ``--resume`` after space is freed finishes the run."""
    import guapo_robosuite.io.atomic as atomic

    out = tmp_path / "run"
    writes: list[str] = []
    real = atomic.create_temp_file

    def create(target: str | os.PathLike[str]) -> tuple[int, Path]:
        writes.append(Path(target).name)
        if Path(target).name == "policy.pt" and writes.count("policy.pt") == 2:
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC), str(target))
        return real(target)

    monkeypatch.setattr(atomic, "create_temp_file", create)
    argv = ["train", "--method", "sac", "--vae", vae_file, "--iterations", "2", "--episodes-per-iteration", "1",
            "--horizon", "6", "--out", str(out)]
    capsys.readouterr()
    assert main(argv) == 1
    err = error_line(capsys.readouterr().err, "train")
    assert "No space left on device" in err and "policy.pt" in err
    monkeypatch.undo()
    assert main([*argv, "--resume"]) == 0, capsys.readouterr().err
    assert "2 iterations" in capsys.readouterr().out


def test_a_failed_vae_resume_file_write_keeps_the_last_epoch_and_resumes_bit_identically(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """``train_vae`` on a disk that fills when epoch 2's resume file is written: an OutputWriteError naming it,
    epoch 1's resume file intact, and the resumed run's weights equal an uninterrupted run's."""
    import torch

    import guapo_robosuite.io.atomic as atomic
    from guapo_robosuite.vae import partial_path, train_vae
    from guapo_robosuite.vae.checkpoint import read_partial
    from tests.test_vae import TINY, _synthetic_demo

    data = tmp_path / "tiny.hdf5"
    rng = np.random.default_rng(0)
    with DemoWriter(data, ENV_ARGS) as writer:
        for _ in range(3):
            writer.append(_synthetic_demo(rng, 24))
    config = TINY.replace(epochs=3)
    reference = tmp_path / "reference.pt"
    train_vae(data, reference, config, progress=False)
    out = tmp_path / "vae.pt"
    real, partial_writes = atomic.create_temp_file, []

    def create(target: str | os.PathLike[str]) -> tuple[int, Path]:
        if Path(target) == partial_path(out):
            partial_writes.append(target)
            if len(partial_writes) == 2:
                raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
        return real(target)

    monkeypatch.setattr(atomic, "create_temp_file", create)
    with pytest.raises(OutputWriteError, match="No space left on device") as info:
        train_vae(data, out, config, progress=False)
    assert str(partial_path(out)) in str(info.value) and "previous version is kept" in str(info.value)
    assert len(read_partial(partial_path(out))["history"]) == 1 and not out.exists()
    monkeypatch.undo()
    train_vae(data, out, config, progress=False, resume=True)
    a, b = (torch.load(p, weights_only=True)["state_dict"] for p in (reference, out))
    assert all(torch.equal(a[k], b[k]) for k in a)


def test_a_failed_job_record_write_in_reproduce_keeps_the_finished_records_and_resumes(
        tiny_study_copy: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]) -> None:
    """``guapo reproduce`` on a disk that fills when it writes a job's record: one line naming the file, every
    other record byte for byte as it was, and a rerun after space is freed writes the missing record and reports."""
    import json

    import guapo_robosuite.io.atomic as atomic

    out = tiny_study_copy
    jobs = out / "jobs"
    lost = sorted(p for p in jobs.glob("mb-perfect*.json"))[0]
    lost.unlink()
    kept = {p.name: p.read_bytes() for p in jobs.iterdir()}
    real = atomic.create_temp_file

    def create(target: str | os.PathLike[str]) -> tuple[int, Path]:
        if Path(target).name == lost.name:
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC), str(target))
        return real(target)

    monkeypatch.setattr(atomic, "create_temp_file", create)
    argv = ["reproduce", "--preset", "tiny", "--seeds", "1", "--out", str(out), "--no-progress"]
    capsys.readouterr()
    assert main(argv) == 1
    err = error_line(capsys.readouterr().err, "reproduce")
    assert "No space left on device" in err and lost.name in err
    assert {p.name: p.read_bytes() for p in jobs.iterdir()} == kept, "no finished record is lost or changed"
    monkeypatch.undo()
    assert main(argv) == 0, capsys.readouterr().err
    assert lost.is_file() and {p.name: p.read_bytes() for p in jobs.iterdir() if p.name in kept} == kept
    manifest = json.loads((out / "manifest.json").read_text())
    assert manifest["driver_runs"][-1]["jobs_run"] == 1
