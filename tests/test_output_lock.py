"""One writer per output: a second writer of the same demo file, run folder or β-VAE checkpoint is refused with one
line naming the holder's pid, and the lock of a killed writer is taken over."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import textwrap
from collections.abc import Iterator
from pathlib import Path

import pytest

from guapo_robosuite.cli import main
from guapo_robosuite.errors import OutputLockedError, OutputWriteError
from guapo_robosuite.io.lock import OutputLock, holder_pid, lock_path

REPO = Path(__file__).resolve().parents[1]
ENV_ARGS = {"env_name": "PegInHole", "type": 1, "env_version": "1.5.2", "env_kwargs": {"robots": "Panda"}}


@pytest.fixture
def holder() -> Iterator[object]:
    """``holder(target)``: a second process that holds ``target``'s lock until killed; yields the starter."""
    procs: list[subprocess.Popen[str]] = []

    def start(target: Path) -> subprocess.Popen[str]:
        script = textwrap.dedent(f"""
            import sys, time
            from guapo_robosuite.io.lock import OutputLock
            lock = OutputLock({str(target)!r}).acquire()
            print("HELD", flush=True)
            time.sleep(600)
        """)
        proc = subprocess.Popen([sys.executable, "-c", script], cwd=REPO, stdout=subprocess.PIPE, text=True)
        procs.append(proc)
        assert proc.stdout is not None and proc.stdout.readline().strip() == "HELD"
        return proc

    yield start
    for proc in procs:
        if proc.poll() is None:
            proc.kill()
        proc.wait(timeout=10)


@pytest.mark.parametrize("argv, target", [
    (["collect", "--episodes", "1", "--horizon", "5", "--out", "{tmp}/demos.hdf5", "--resume"], "demos.hdf5"),
    (["train", "--method", "sac", "--iterations", "1", "--horizon", "5", "--out", "{tmp}/run"], "run"),
    (["train-vae", "--dataset", "{demos}", "--out", "{tmp}/vae.pt"], "vae.pt"),
    (["reproduce", "--preset", "tiny", "--out", "{tmp}/study", "--no-progress"], "study"),
])
def test_a_second_writer_is_refused_naming_the_holder_and_takes_over_a_killed_ones_lock(
        argv: list[str], target: str, holder, small_demo_file: Path, tmp_path: Path,  # type: ignore[no-untyped-def]
        capsys: pytest.CaptureFixture[str]) -> None:
    proc = holder(tmp_path / target)
    assert holder_pid(tmp_path / target) == proc.pid
    capsys.readouterr()
    assert main([a.format(tmp=tmp_path, demos=small_demo_file) for a in argv]) == 2
    err = capsys.readouterr().err
    lines = [line for line in err.replace("\r", "\n").splitlines() if "error" in line]
    assert len(lines) == 1 and f"being written by process {proc.pid}" in lines[0] and "Traceback" not in err, err
    written = tmp_path / target
    assert not written.exists() or (written.is_dir() and not any(written.iterdir()))  # nothing was written
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait(timeout=10)
    assert lock_path(tmp_path / target).exists()  # the killed holder's lock file is left behind ...
    assert holder_pid(tmp_path / target) is None  # ... but nobody holds it
    with OutputLock(tmp_path / target) as lock:  # a new writer takes it over
        assert lock.held and lock.path.read_text().strip() == str(os.getpid())
    assert not lock_path(tmp_path / target).exists()


def test_two_writers_in_one_process_exclude_each_other(tmp_path: Path) -> None:
    from guapo_robosuite.demos.hdf5_writer import DemoWriter

    path = tmp_path / "demos.hdf5"
    with DemoWriter(path, ENV_ARGS):
        with pytest.raises(OutputLockedError, match=f"process {os.getpid()}"):
            DemoWriter(path, ENV_ARGS, resume=True)
    with DemoWriter(path, ENV_ARGS, resume=True) as writer:  # released: the next one opens it
        assert writer.num_demos == 0


def test_a_lock_that_cannot_be_made_is_the_outputs_write_error(tmp_path: Path) -> None:
    """A folder that cannot hold the lock file (here: the output's folder is a file) is refused as the output's own
    write error, naming the output and the cause, still an OSError for callers that catch those."""
    blocker = tmp_path / "not_a_folder"
    blocker.write_text("x")
    with pytest.raises(OutputWriteError, match=r"cannot write '.*not_a_folder/demos.hdf5': .*nothing was written"):
        OutputLock(blocker / "demos.hdf5", "demo file").acquire()
    assert issubclass(OutputWriteError, OSError)
