"""Where the study's jobs run: a local process pool (default) or a Ray cluster, behind one interface.

An engine runs ``fn(spec)`` for job specs (picklable objects with a ``job_id``) and hands back the result
dicts as jobs finish::

    engine.submit(spec)                  # start one job (at most ``engine.capacity`` at a time make sense)
    engine.wait(timeout_s) -> [(spec, result), ...]   # blocks until at least one job finished (or timeout)
    engine.close()                       # or close(abort=True): stop the running jobs at once

``fn`` is expected to catch its own exceptions and return a failure record; anything that still escapes (a
worker that died, a Ray task error, an unpicklable result) is turned into one here by :func:`failure_result`,
with the traceback text, so one bad job never takes the others down.

* :class:`LocalEngine` uses :class:`concurrent.futures.ProcessPoolExecutor` with the ``forkserver`` start method
  where the platform has it (:data:`DEFAULT_START_METHOD`; else ``spawn``, each worker a fresh interpreter). The
  fork server is a fresh interpreter started once per driver process, with the workers' environment
  (:data:`WORKER_ENV`), that imports the modules named in ``preload`` and nothing else: it never renders, so no
  MuJoCo/EGL context is inherited across a ``fork``, and each worker it forks starts with torch, robosuite and the
  job's code imported (a spawned worker spends about 4–6 s of CPU importing them, per pool). Each worker then takes
  the driver's environment as it was when the pool was made, as a spawned one would. Workers run with one
  OpenMP/torch thread each (``OMP_NUM_THREADS=1``), and die with the driver (``prctl(PR_SET_PDEATHSIG, SIGKILL)``
  on Linux, else a thread polling ``os.getppid()``; a forked worker's parent is the fork server, so it also waits
  on the driver's pidfd), so a SIGKILLed ``guapo reproduce`` leaves no worker behind. Workers ignore SIGINT: Ctrl-C
  in a terminal signals the whole process group, and the driver alone answers it, stopping the workers
  (``close(abort=True)``) instead of each printing its own traceback.
* :class:`RayEngine` sends each job as a Ray task (``num_cpus`` per job, no retries) to the cluster at
  ``address`` (``"auto"``, ``"ray://host:port"``, ``"host:port"``); Ray is imported lazily and is an optional
  extra (``pip install guapo_robosuite[ray]``). If Ray is already initialised in this process (a test's
  ``ray.init(num_cpus=2)``), that instance is used and left running.
"""

from __future__ import annotations

import concurrent.futures as cf
import ctypes
import ctypes.util
import multiprocessing
import os
import select
import signal
import sys
import threading
import time
import traceback
from collections.abc import Callable
from typing import Any, Protocol

from guapo_robosuite.errors import ConfigError

JobFn = Callable[[Any], dict[str, Any]]
#: Environment every worker gets: one thread per job (the machine's cores are shared by the jobs) and EGL.
WORKER_ENV = {"OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1", "MUJOCO_GL": "egl", "PYOPENGL_PLATFORM": "egl"}
#: :class:`LocalEngine`'s start method: ``forkserver`` where the platform has it (Linux, macOS), else ``spawn``.
DEFAULT_START_METHOD = "forkserver" if "forkserver" in multiprocessing.get_all_start_methods() else "spawn"


def failure_result(spec: Any, exc: BaseException, where: str) -> dict[str, Any]:
    """The record of a job that raised ``exc`` outside its own error handling (``where``: which engine)."""
    text = "".join(traceback.format_exception(type(exc), exc, exc.__traceback__))
    return {
        "job_id": getattr(spec, "job_id", "?"),
        "status": "failed",
        "error": f"{type(exc).__name__}: {exc}",
        "traceback": f"[{where}] {text}",
        "result": None,
        "artifacts": {},
    }


class Engine(Protocol):
    """What the study's scheduler needs from an engine."""

    name: str
    capacity: int

    def submit(self, spec: Any) -> None: ...

    def wait(self, timeout_s: float | None = None) -> list[tuple[Any, dict[str, Any]]]: ...

    def pending(self) -> int: ...

    def close(self, abort: bool = False) -> None: ...


#: ``prctl`` option of Linux: the signal the calling process gets when its parent (the thread that created it) dies.
PR_SET_PDEATHSIG = 1


def _exit_when_parent_dies(parent_pid: int, poll_s: float = 1.0) -> str:
    """Make this worker die with the driver ``parent_pid`` (a SIGKILLed driver cannot shut its pool down, and its
    workers would block forever on their call queue). Returns how: ``"prctl"`` or ``"poll"``.

    Linux: ``prctl(PR_SET_PDEATHSIG, SIGKILL)`` (the kernel kills the worker when the thread that spawned it
    exits; :class:`LocalEngine` spawns its workers from the thread that submits, the driver's main thread).
    Elsewhere, or if prctl fails: a daemon thread that checks ``os.getppid()`` every ``poll_s`` and calls
    ``os._exit`` once the worker has been re-parented. Either way a driver that died before this call is caught.
    """
    how = "poll"
    if sys.platform.startswith("linux"):
        try:
            libc = ctypes.CDLL(ctypes.util.find_library("c") or "libc.so.6", use_errno=True)
            if libc.prctl(PR_SET_PDEATHSIG, signal.SIGKILL, 0, 0, 0) == 0:
                how = "prctl"
        except (OSError, AttributeError):  # no libc or no prctl: poll instead
            pass
    if os.getppid() != parent_pid:  # the driver died before the death signal was armed
        os._exit(1)
    if how == "poll":
        _exit_once_in_a_thread(lambda: os.getppid() != parent_pid, poll_s, "guapo-parent-watch")
    return how


def _exit_once_in_a_thread(gone: Callable[[], bool], poll_s: float, name: str) -> None:
    """A daemon thread that calls ``os._exit(1)`` once ``gone()`` is true, checked every ``poll_s`` seconds."""
    def watch() -> None:
        while not gone():
            time.sleep(poll_s)
        os._exit(1)

    threading.Thread(target=watch, name=name, daemon=True).start()


def _process_gone(pid: int) -> bool:
    """No process of ours has the id ``pid`` (none at all, or another user's: ours died and its id was reused)."""
    try:
        os.kill(pid, 0)
    except (ProcessLookupError, PermissionError):
        return True
    return False


def _exit_when_driver_dies(driver_pid: int, poll_s: float = 1.0) -> str:
    """Make this forked worker die with the driver ``driver_pid``, which is not its parent: the fork server is, and
    it outlives the driver while any worker it forked is alive (each holds the server's "alive" pipe). Returns how:
    ``"pidfd"`` (Linux: a daemon thread waits on ``os.pidfd_open(driver_pid)``, readable once the driver exits) or
    ``"poll"`` (a daemon thread checks ``os.kill(driver_pid, 0)`` every ``poll_s``)."""
    try:
        fd = os.pidfd_open(driver_pid)
    except ProcessLookupError:  # the driver died before this call
        os._exit(1)
    except (AttributeError, OSError):  # no pidfd here: poll instead
        if _process_gone(driver_pid):
            os._exit(1)
        _exit_once_in_a_thread(lambda: _process_gone(driver_pid), poll_s, "guapo-driver-watch")
        return "poll"
    # select returns once the driver has exited; the first check of the polling thread is that return
    _exit_once_in_a_thread(lambda: bool(select.select([fd], [], [])[0]), poll_s, "guapo-driver-watch")
    return "pidfd"


def _init_worker(parent_pid: int | None = None, environ: dict[str, str] | None = None,
                 driver_pid: int | None = None) -> None:
    """Pool initializer: die with the parent (``parent_pid``, the driver of a ``spawn`` pool; None: whatever
    process forked this one, e.g. the ``forkserver``) and with the driver ``driver_pid`` where it is not the parent
    (a forked worker), take the driver's environment ``environ`` where given (a forked worker has the fork server's),
    one thread, EGL."""
    _exit_when_parent_dies(os.getppid() if parent_pid is None else parent_pid)
    if driver_pid is not None:
        _exit_when_driver_dies(driver_pid)
    if environ is not None:
        os.environ.clear()
        os.environ.update(environ)
    os.environ.update(WORKER_ENV)
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # the driver answers Ctrl-C (module docstring)
    # tqdm's default lock holds a multiprocessing semaphore, made by the first bar (a disabled one too): a worker
    # stopped by close(abort=True) could not release it, and the resource tracker would warn of it at the driver's
    # exit. A worker's bars need only a thread lock.
    from tqdm import tqdm

    tqdm.set_lock(threading.RLock())
    try:
        import torch

        torch.set_num_threads(1)
    except ImportError:  # pragma: no cover - torch is a dependency
        pass


def _start_forkserver(preload: tuple[str, ...]) -> None:
    """Start this process's fork server, if it is not running yet, importing ``preload`` with :data:`WORKER_ENV` set
    (the modules read ``MUJOCO_GL`` and the thread counts when imported); a running one is left as it is."""
    from multiprocessing import forkserver

    multiprocessing.get_context("forkserver").set_forkserver_preload(list(preload))
    saved = {k: os.environ.get(k) for k in WORKER_ENV}
    os.environ.update(WORKER_ENV)
    try:
        forkserver.ensure_running()
    finally:
        for key, value in saved.items():
            if value is None:
                os.environ.pop(key, None)
            else:
                os.environ[key] = value


class LocalEngine:
    """A process pool of ``workers`` processes on this machine (``forkserver`` or ``spawn``: module docstring);
    ``preload``: the modules the fork server imports for its workers (ignored by ``spawn``)."""

    name = "local"

    def __init__(self, fn: JobFn, workers: int = 2, start_method: str = DEFAULT_START_METHOD,
                 preload: tuple[str, ...] = ()) -> None:
        if isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
            raise ConfigError(f"workers must be a positive integer, got {workers!r}")
        if start_method not in ("spawn", "forkserver"):
            raise ConfigError(f"start_method must be 'spawn' or 'forkserver' (rendering contexts), got {start_method!r}")
        if start_method not in multiprocessing.get_all_start_methods():
            raise ConfigError(f"start_method {start_method!r} is not available on this platform; use 'spawn'")
        self.fn = fn
        self.capacity = workers
        self.start_method = start_method
        self._ctx = multiprocessing.get_context(start_method)
        self._older_children = set(multiprocessing.active_children())  # not this pool's, whatever happens
        if start_method == "forkserver":
            _start_forkserver(tuple(preload))
        self._pool = self._new_pool()
        self._futures: dict[cf.Future[dict[str, Any]], Any] = {}

    def _new_pool(self) -> cf.ProcessPoolExecutor:
        if self.start_method == "spawn":
            initargs: tuple[Any, ...] = (os.getpid(),)
        else:  # forked by the fork server: the driver's environment as it is now, and the driver to die with
            initargs = (None, dict(os.environ), os.getpid())
        return cf.ProcessPoolExecutor(max_workers=self.capacity, mp_context=self._ctx, initializer=_init_worker,
                                      initargs=initargs)

    def submit(self, spec: Any) -> None:
        """Start ``fn(spec)`` in a worker (queued if all workers are busy)."""
        try:
            fut = self._pool.submit(self.fn, spec)
        except cf.process.BrokenProcessPool:
            self._pool.shutdown(wait=False, cancel_futures=True)
            self._pool = self._new_pool()
            fut = self._pool.submit(self.fn, spec)
        self._futures[fut] = spec

    def pending(self) -> int:
        return len(self._futures)

    def wait(self, timeout_s: float | None = None) -> list[tuple[Any, dict[str, Any]]]:
        """The jobs that finished (at least one unless ``timeout_s`` passed); a crashed worker fails its job."""
        if not self._futures:
            return []
        done, _ = cf.wait(list(self._futures), timeout=timeout_s, return_when=cf.FIRST_COMPLETED)
        out: list[tuple[Any, dict[str, Any]]] = []
        broken = False
        for fut in done:
            spec = self._futures.pop(fut)
            try:
                out.append((spec, fut.result()))
            except cf.process.BrokenProcessPool as exc:
                broken = True
                out.append((spec, failure_result(spec, exc, "local process pool: a worker died")))
            except BaseException as exc:  # noqa: BLE001 - reported in the job's record
                out.append((spec, failure_result(spec, exc, "local process pool")))
        if broken:  # every other future of the dead pool fails too; later submissions get a fresh pool
            self._pool.shutdown(wait=False, cancel_futures=True)
            self._pool = self._new_pool()
        return out

    def close(self, abort: bool = False) -> None:
        """Shut the pool down once its running jobs finish, or with ``abort`` (the driver was interrupted or failed)
        stop them at once: SIGTERM to each worker of this engine. A stopped job keeps what it wrote whole (its
        training's last checkpoint) and is run again, from there, by the next run of the study."""
        if abort:
            for worker in set(multiprocessing.active_children()) - self._older_children:
                worker.terminate()
        self._pool.shutdown(wait=True, cancel_futures=True)  # (quick after an abort: no worker is left)
        self._futures.clear()


def import_ray() -> Any:
    """``import ray``, or :class:`ConfigError` saying how to install the optional extra."""
    try:
        import ray
    except ImportError as exc:
        raise ConfigError(
            "the Ray engine needs the optional extra: pip install 'guapo_robosuite[ray]' (ray[default])"
        ) from exc
    return ray


class RayEngine:
    """Each job is a Ray task returning its result dict (artifacts included, as bytes)."""

    name = "ray"

    def __init__(self, fn: JobFn, address: str | None = "auto", cpus_per_job: float = 1.0) -> None:
        ray = import_ray()
        self._ray = ray
        self._owns = not ray.is_initialized()
        if self._owns:
            try:
                ray.init(address=address, log_to_driver=False, runtime_env={"env_vars": dict(WORKER_ENV)})
            except ConnectionError as exc:
                raise ConfigError(f"no Ray cluster at {address!r} ({exc}); start one with `ray start --head` "
                                  "or pass its address") from exc
        self._remote = ray.remote(num_cpus=cpus_per_job, max_retries=0)(fn)
        cpus = float(ray.cluster_resources().get("CPU", 1.0))
        self.capacity = max(1, int(cpus // cpus_per_job))
        self._refs: dict[Any, Any] = {}
        self.address = address

    def submit(self, spec: Any) -> None:
        self._refs[self._remote.remote(spec)] = spec

    def pending(self) -> int:
        return len(self._refs)

    def wait(self, timeout_s: float | None = None) -> list[tuple[Any, dict[str, Any]]]:
        if not self._refs:
            return []
        ready, _ = self._ray.wait(list(self._refs), num_returns=1, timeout=timeout_s)
        out: list[tuple[Any, dict[str, Any]]] = []
        for ref in ready:
            spec = self._refs.pop(ref)
            try:
                out.append((spec, self._ray.get(ref)))
            except BaseException as exc:  # noqa: BLE001 - RayTaskError, worker crash: reported in the record
                out.append((spec, failure_result(spec, exc, "ray task")))
        return out

    def cluster(self) -> dict[str, Any]:
        """Nodes and resources of the cluster (for the manifest)."""
        nodes = [
            {"node_ip": n.get("NodeManagerAddress"), "alive": n.get("Alive"), "resources": n.get("Resources", {})}
            for n in self._ray.nodes()
        ]
        return {"ray_version": self._ray.__version__, "resources": dict(self._ray.cluster_resources()), "nodes": nodes}

    def close(self, abort: bool = False) -> None:
        """Cancel the jobs still running (``abort`` or not: their results would not be collected) and stop the Ray
        instance this engine started."""
        for ref in list(self._refs):
            self._ray.cancel(ref, force=True)
        self._refs.clear()
        if self._owns:
            self._ray.shutdown()


def make_engine(fn: JobFn, ray_address: str | None = None, workers: int = 2,
                preload: tuple[str, ...] = ()) -> LocalEngine | RayEngine:
    """:class:`RayEngine` at ``ray_address`` if given, else a :class:`LocalEngine` of ``workers`` processes whose
    fork server imports ``preload``."""
    if ray_address is not None:
        if not isinstance(ray_address, str) or not ray_address:
            raise ConfigError(f"ray_address must be a non-empty string ('auto' or host:port), got {ray_address!r}")
        return RayEngine(fn, ray_address)
    return LocalEngine(fn, workers, preload=preload)
