"""The study's local engine (guapo_robosuite/experiments/engines.py): its ``forkserver`` workers take the driver's
environment and die with the driver, which is not their parent; ``spawn`` stays available. Real processes, real
signals: the workers here run a module-level function of this file (importable by the fork server's children)."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest

from guapo_robosuite.errors import ConfigError
from guapo_robosuite.experiments.engines import DEFAULT_START_METHOD, WORKER_ENV, LocalEngine

REPO = Path(__file__).resolve().parents[1]


def worker_view(names: tuple[str, ...]) -> dict[str, object]:
    """What a worker sees: the named environment variables, its pid and its parent's."""
    return {"env": {n: os.environ.get(n) for n in names}, "pid": os.getpid(), "ppid": os.getppid()}


def sleep_then_view(seconds: float) -> dict[str, object]:
    """A job that takes ``seconds`` and then says what its worker sees (its SIGINT disposition included)."""
    time.sleep(seconds)
    return {"pid": os.getpid(), "sigint_ignored": signal.getsignal(signal.SIGINT) is signal.SIG_IGN}


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="the fork server is the default on Linux")
def test_the_default_engine_forks_its_workers_from_a_fork_server() -> None:
    assert DEFAULT_START_METHOD == "forkserver"
    engine = LocalEngine(worker_view, workers=1)
    try:
        engine.submit(())
        ((_, seen),) = engine.wait(timeout_s=120)
    finally:
        engine.close()
    assert engine.start_method == "forkserver" and seen["ppid"] != os.getpid() and seen["pid"] != os.getpid()
    with pytest.raises(ConfigError, match="start_method must be 'spawn' or 'forkserver'"):
        LocalEngine(worker_view, start_method="fork")


@pytest.mark.parametrize("start_method", ["forkserver", "spawn"])
def test_a_worker_sees_the_drivers_environment_of_when_the_pool_was_made(start_method: str,
                                                                          monkeypatch: pytest.MonkeyPatch) -> None:
    """A forked worker starts with the fork server's environment (made once per process); it takes the driver's,
    as a spawned worker inherits it, with :data:`WORKER_ENV` on top."""
    if start_method == "forkserver":
        LocalEngine(worker_view, workers=1).close()  # the fork server runs from now on, without the variable below
    monkeypatch.setenv("GUAPO_TEST_ENGINE_VAR", start_method)
    monkeypatch.setenv("OMP_NUM_THREADS", "7")  # the engine's own value wins
    engine = LocalEngine(worker_view, workers=1, start_method=start_method)
    try:
        engine.submit(("GUAPO_TEST_ENGINE_VAR", "OMP_NUM_THREADS", "MUJOCO_GL"))
        ((_, seen),) = engine.wait(timeout_s=120)
    finally:
        engine.close()
    assert seen["env"] == {"GUAPO_TEST_ENGINE_VAR": start_method, "OMP_NUM_THREADS": WORKER_ENV["OMP_NUM_THREADS"],
                           "MUJOCO_GL": WORKER_ENV["MUJOCO_GL"]}
    if start_method == "forkserver":
        assert seen["ppid"] != os.getpid()  # forked by the server, not by this process
    else:
        assert seen["ppid"] == os.getpid()


@pytest.mark.parametrize("pidfd", [True, False], ids=["pidfd", "poll"])
def test_a_forked_worker_dies_with_the_driver_that_is_not_its_parent(pidfd: bool) -> None:
    """engines._exit_when_driver_dies on its own: a driver starts a stand-in fork server, which starts a worker
    that arms the hook on the driver's pid (with pidfd, or polling where os.pidfd_open is absent); the driver is
    SIGKILLed while the server lives on; the worker must go."""
    worker = textwrap.dedent(f"""
        import os, sys, time
        if not {pidfd!r}:
            del os.pidfd_open
        from guapo_robosuite.experiments.engines import _exit_when_driver_dies
        print(_exit_when_driver_dies(int(sys.argv[1]), poll_s=0.2), flush=True)
        time.sleep(60)
    """)
    server = textwrap.dedent("""
        import subprocess, sys, time
        proc = subprocess.Popen([sys.executable, "-c", sys.argv[1], sys.argv[2]], stdout=subprocess.PIPE, text=True)
        print(proc.pid, proc.stdout.readline().strip(), flush=True)
        time.sleep(60)
    """)
    driver = textwrap.dedent("""
        import os, subprocess, sys, time
        proc = subprocess.Popen([sys.executable, "-c", sys.argv[1], sys.argv[2], str(os.getpid())],
                                stdout=subprocess.PIPE, text=True, start_new_session=True)
        print(proc.pid, proc.stdout.readline().strip(), flush=True)
        time.sleep(60)
    """)
    proc = subprocess.Popen([sys.executable, "-c", driver, server, worker], cwd=REPO, stdout=subprocess.PIPE,
                            text=True, env={**os.environ, "PYTHONPATH": str(REPO)})
    server_pid = None
    try:
        assert proc.stdout is not None
        server_pid_text, worker_pid_text, how = proc.stdout.readline().split()
        server_pid, worker_pid = int(server_pid_text), int(worker_pid_text)
        assert how == ("pidfd" if pidfd else "poll")
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait(timeout=10)
        deadline = time.monotonic() + 10
        while time.monotonic() < deadline and _alive(worker_pid):
            time.sleep(0.05)
        assert not _alive(worker_pid), "the worker outlived its SIGKILLed driver"
        assert _alive(server_pid), "the stand-in server should still run (the worker's own parent)"
    finally:
        if proc.poll() is None:
            proc.kill()
        if server_pid is not None:
            os.killpg(server_pid, signal.SIGKILL)


def _alive(pid: int) -> bool:
    """``pid`` runs (a zombie, dead but not yet reaped by its parent, counts as gone)."""
    try:
        with open(f"/proc/{pid}/stat") as f:
            return f.read().rsplit(")", 1)[1].split()[0] != "Z"
    except FileNotFoundError:
        return False


def test_close_with_abort_stops_the_running_jobs_at_once() -> None:
    """A driver that stops (Ctrl-C, an error) does not wait for its running jobs: ``close(abort=True)`` terminates
    the engine's workers and leaves other children of the process alone. The workers ignore SIGINT, which the
    driver alone answers."""
    other = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(60)"])
    engine = LocalEngine(sleep_then_view, workers=1)
    try:
        engine.submit(0.0)
        ((_, seen),) = engine.wait(timeout_s=120)
        assert seen["sigint_ignored"] is True
        engine.submit(60.0)
        time.sleep(0.5)
        t0 = time.monotonic()
        engine.close(abort=True)
        assert time.monotonic() - t0 < 20.0 and not _alive(int(seen["pid"]))  # type: ignore[call-overload]
        assert other.poll() is None, "close(abort=True) stopped a process that is not the engine's"
    finally:
        other.kill()
        other.wait()
