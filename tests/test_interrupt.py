"""Ctrl-C in a long command: the installed ``guapo``, in a user's environment (no GL variable), gets SIGINT in its
whole process group, as a terminal sends it. It stops with exit status 130 and one line that names what it kept
and how to go on, no traceback, and leaves no lock behind.

SIGKILL and the files a killed run leaves are tested in test_fault_train.py; this module is the user's own stop.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import pytest

from guapo_robosuite.io.lock import holder_pid, lock_path
from guapo_robosuite.sac.checkpoint import latest_iteration
from tests.test_fault_train import KILLED_JOBS, REPORT_FILES, _group_alive, _job_files, _wait_group_gone
from tests.test_headless import GUAPO, NOISE, _bare_env

#: Runs ``argv[1:]`` with SIGINT at its default action, as a terminal's foreground command has it: a test run
#: started in the background of a shell without job control (``pytest &``) ignores SIGINT, and exec keeps that.
FOREGROUND = ("import os, signal, sys; signal.signal(signal.SIGINT, signal.SIG_DFL); "
              "os.execv(sys.argv[1], sys.argv[1:])")


def _interrupt_when(command: list[str], ready: Callable[[], bool], timeout_s: float = 300) -> tuple[int, str]:
    """Run ``command`` in its own process group (exec'd with SIGINT at its default, :data:`FOREGROUND`), send the
    group SIGINT once ``ready()`` holds, and return the exit status and stderr; the group must be gone within 30 s
    of the signal."""
    proc = subprocess.Popen([sys.executable, "-c", FOREGROUND, *command], env=_bare_env(), stdout=subprocess.DEVNULL,
                            stderr=subprocess.PIPE, text=True, start_new_session=True)
    try:
        deadline = time.monotonic() + timeout_s
        while not ready() and proc.poll() is None and time.monotonic() < deadline:
            time.sleep(0.05)
        assert proc.poll() is None, f"{command[1]} ended before the interruption: {proc.stderr.read()[-2000:]}"
        assert ready(), f"{command[1]} did not get ready in {timeout_s} s"
        os.killpg(proc.pid, signal.SIGINT)  # Ctrl-C: the terminal signals the foreground process group
        _, stderr = proc.communicate(timeout=60)
        assert _wait_group_gone(proc.pid, 30), "a worker outlived the interrupted command"
    finally:
        if _group_alive(proc.pid):
            os.killpg(proc.pid, signal.SIGKILL)
    return proc.returncode, stderr


def test_ctrl_c_stops_training_naming_its_last_checkpoint(vae_file: str, tmp_path: Path) -> None:
    run = tmp_path / "run"
    command = [str(GUAPO), "train", "--method", "guapo", "--vae", vae_file, "--detector", "simulated",
               "--iterations", "500", "--episodes-per-iteration", "1", "--horizon", "15", "--seed", "3",
               "--out", str(run), "--no-progress"]
    status, stderr = _interrupt_when(command, lambda: (latest_iteration(run) or 0) >= 1)
    iteration = latest_iteration(run) or 0
    assert status == 130, stderr
    assert stderr.strip().splitlines() == [
        f"guapo train: interrupted; {run} keeps the checkpoint of iteration {iteration} (rerun with --resume to continue)"]
    assert 1 <= iteration < 500 and not any(n in stderr for n in NOISE)
    assert holder_pid(run) is None and not lock_path(run).exists()


def test_ctrl_c_stops_a_study_keeping_its_finished_records(tiny_study_copy: Path) -> None:
    """A copy of the session's tiny study, put back to where it stands while GUAPO trains; ``guapo reproduce``
    reruns the three unfinished jobs and is interrupted once GUAPO's job is stored, its two dependents in flight.
    It writes the tables of the finished jobs, as a study that ends with failed jobs does."""
    out = tiny_study_copy
    for job in KILLED_JOBS:
        (out / "jobs" / f"{job}.json").unlink()
    for name in REPORT_FILES:
        (out / name).unlink()
    command = [str(GUAPO), "reproduce", "--preset", "tiny", "--seeds", "1", "--out", str(out), "--no-progress"]
    status, stderr = _interrupt_when(command, lambda: f"{KILLED_JOBS[0]}.json" in _job_files(out))
    records: dict[str, Any] = {name: json.loads(data) for name, (data, _) in _job_files(out).items()}
    assert status == 130, stderr
    assert stderr.strip().splitlines() == [
        f"guapo reproduce: interrupted; {out} keeps the records of its {len(records)} finished jobs and their tables "
        "(rerun the same command to resume: each unfinished training continues from its last checkpoint)"]
    assert f"{KILLED_JOBS[0]}.json" in records and {f"{j}.json" for j in KILLED_JOBS[1:]} - set(records)
    assert (out / "table.json").is_file()  # the tables of the jobs finished so far
    assert all(r.get("status", "ok") == "ok" for r in records.values()), "an interrupted job was stored as a result"
    assert holder_pid(out) is None and not lock_path(out).exists()


@pytest.fixture
def foreground_sigint() -> Iterator[None]:
    """SIGINT at Python's own handler for the test, as in a foreground run (:data:`FOREGROUND`), then as it was."""
    previous = signal.signal(signal.SIGINT, signal.default_int_handler)
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, previous)


class _SignalsInFinalizer:
    """An object whose finalizer receives SIGINT, as a garbage-collected object's does when Ctrl-C lands there."""

    def __del__(self) -> None:
        signal.raise_signal(signal.SIGINT)


@pytest.mark.usefixtures("foreground_sigint")
def test_a_ctrl_c_that_lands_in_a_finalizer_still_stops_the_driver(monkeypatch: pytest.MonkeyPatch) -> None:
    """Python drops a KeyboardInterrupt raised in a ``__del__`` ("Exception ignored"); the driver's handler only
    records the request, so the loop's next check stops it. A second Ctrl-C stops at once; an ignored SIGINT stays
    ignored."""
    import gc

    from guapo_robosuite.experiments.study.stop import StopRequest

    dropped: list[type[BaseException] | None] = []
    monkeypatch.setattr(sys, "unraisablehook", lambda u: dropped.append(u.exc_type))
    _SignalsInFinalizer()  # without the driver's handler, the interrupt is dropped
    gc.collect()
    assert dropped == [KeyboardInterrupt]
    with StopRequest() as stop:
        _SignalsInFinalizer()
        gc.collect()
        assert stop.requested
        try:
            stop.check()
        except KeyboardInterrupt:
            pass
        else:
            raise AssertionError("check() did not raise after Ctrl-C")
        try:
            signal.raise_signal(signal.SIGINT)
        except KeyboardInterrupt:
            pass
        else:
            raise AssertionError("a second Ctrl-C did not stop at once")
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler and dropped == [KeyboardInterrupt]
    previous = signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        with StopRequest() as stop:
            signal.raise_signal(signal.SIGINT)
        assert not stop.requested and signal.getsignal(signal.SIGINT) is signal.SIG_IGN
    finally:
        signal.signal(signal.SIGINT, previous)
