"""Shared fixtures. Env construction costs about a second, so one env serves a module where it can.

The suite runs on two pytest-xdist workers (``addopts`` in pyproject.toml: ``--numprocesses auto``, which
:func:`pytest_xdist_auto_num_workers` turns into 2, or 0 for a command line that names single tests).
Every test works in its own ``tmp_path``; what is expensive to build and only read (the session's tiny study)
is built once per run for all workers (:func:`shared_once`). ``-n 0`` or ``-p no:xdist`` runs it in one process.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess

os.environ.setdefault("MUJOCO_GL", "egl")
# One OpenMP / MKL thread per process (torch's default is one per core): two workers, plus the subprocesses and pool
# workers the tests start (they inherit this), would otherwise each run two threads on a two-core machine.
os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("MKL_NUM_THREADS", "1")

from collections.abc import Callable, Iterator  # noqa: E402
from pathlib import Path  # noqa: E402
from typing import Any  # noqa: E402

import numpy as np  # noqa: E402
import pytest  # noqa: E402

from guapo_robosuite_cli import import_quietly  # noqa: E402
from tests import scheduling  # noqa: E402

# robosuite and guapo_robosuite (which registers PegInHole with robosuite and gymnasium), without robosuite's
# import-time warnings: pytest-xdist's controller would print them after the summary
import_quietly()

from guapo_robosuite.environments import PegInHole, make_peg_in_hole  # noqa: E402


def pytest_addoption(parser: pytest.Parser, pluginmanager: pytest.PytestPluginManager) -> None:
    """``--record-durations PATH`` (:mod:`tests.scheduling`); without pytest-xdist (``-p no:xdist``), accept and
    ignore the ``--numprocesses`` / ``--dist`` / ``--no-loadscope-reorder`` of pyproject's ``addopts``."""
    if not pluginmanager.has_plugin("xdist"):
        parser.addoption("--numprocesses", dest="numprocesses", default=None, help="(pytest-xdist not loaded)")
        parser.addoption("--dist", dest="dist", default="no", help="(pytest-xdist not loaded)")
        parser.addoption("--no-loadscope-reorder", dest="loadscopereorder", action="store_false",
                         help="(pytest-xdist not loaded)")
    scheduling.add_record_option(parser)


@pytest.hookimpl(optionalhook=True)
def pytest_xdist_auto_num_workers(config: pytest.Config) -> int | None:
    """``--numprocesses auto`` (pyproject's ``addopts``): 2 workers, the suite being sized for two cores; none when
    the command line names only single tests (``pytest tests/test_env.py::test_x`` runs in this process, without
    the workers' start-up). ``PYTEST_XDIST_AUTO_NUM_WORKERS`` overrides it."""
    if os.environ.get("PYTEST_XDIST_AUTO_NUM_WORKERS"):
        return None  # xdist's own hook reads it
    if config.args and all("::" in arg for arg in config.args):
        return 0
    return 2


def pytest_configure(config: pytest.Config) -> None:
    scheduling.register_recorder(config)


def pytest_collection_modifyitems(items: list[pytest.Item]) -> None:
    """The order and grouping of :mod:`tests.scheduling`: a module's tests that share a module-scoped fixture on one
    worker, the session's tiny study first (the longest build, :func:`tiny_study_run`), then the longest units."""
    scheduling.group_module_fixture_tests(items)
    shared = {item.nodeid for item in items if "tiny_study_run" in getattr(item, "fixturenames", ())}
    scheduling.longest_units_first(items, scheduling.recorded_durations(), shared)


def shared_once(tmp_path_factory: pytest.TempPathFactory, name: str, build: Callable[[Path], Any]) -> tuple[Path, Any]:
    """``(DIR, build(DIR))`` made once per pytest run; ``build``'s result must be JSON (it is handed over as JSON).

    In one process, DIR is a new temporary folder. Under pytest-xdist, the first worker that asks builds it in the
    run's temporary root, shared by all workers, under a file lock; the others wait for it and read its result.
    Users only read DIR (a test that changes it works on a copy).
    """
    if "PYTEST_XDIST_WORKER" not in os.environ:
        out = tmp_path_factory.mktemp(name)
        return out, json.loads(json.dumps(build(out)))
    from filelock import FileLock

    out = tmp_path_factory.getbasetemp().parent / f"shared-{name}"
    result = out.with_name(out.name + ".json")
    with FileLock(str(out) + ".lock"):
        if not result.is_file():
            if out.exists():  # left by a worker whose build failed
                shutil.rmtree(out)
            out.mkdir()
            result.write_text(json.dumps(build(out)))
    return out, json.loads(result.read_text())


def drive_tip_to(env: PegInHole, target_world: np.ndarray, steps: int, gain: float = 0.8) -> dict:
    """Proportional Δx toward a peg-tip target, saturated at 3 cm per step; returns the last info."""
    info: dict = {}
    for _ in range(steps):
        d = (np.asarray(target_world) - env.peg_tip_pos_world) * gain
        n = np.linalg.norm(d)
        if n > 0.03:
            d *= 0.03 / n
        _, _, done, info = env.step(np.clip(d / env.config.action_scale_m, -1, 1))
        if done:
            break
    return info


#: ``guapo(*args)``: the :func:`guapo` fixture.
Guapo = Callable[..., subprocess.CompletedProcess]


@pytest.fixture
def guapo(capsys: pytest.CaptureFixture[str]) -> Guapo:
    """``guapo ARGS``, run by the console script's ``main`` (``guapo_robosuite_cli:main``) in this process: its exit
    status (argparse's usage errors included) and what it printed, as a CompletedProcess. The launcher itself, as a
    new process, is tested by test_cli.py's ``test_the_console_script_prints_no_robosuite_warnings``; a new
    interpreter per command would add its imports (about 5 s) to every call."""
    import guapo_robosuite_cli

    def run(*args: str) -> subprocess.CompletedProcess[str]:
        capsys.readouterr()
        try:
            status = guapo_robosuite_cli.main(list(args))
        except SystemExit as exc:  # argparse: usage errors (2) and --help (0)
            status = exc.code if isinstance(exc.code, int) else 1
        captured = capsys.readouterr()
        return subprocess.CompletedProcess(["guapo", *args], status, captured.out, captured.err)

    return run


@pytest.fixture(scope="module")
def env() -> Iterator[PegInHole]:
    e = make_peg_in_hole(seed=0)
    yield e
    e.close_renderers()
    e.close()


@pytest.fixture(scope="module")
def env_no_camera() -> Iterator[PegInHole]:
    e = make_peg_in_hole(seed=0, use_wrist_camera=False)
    yield e
    e.close()


@pytest.fixture(scope="module")
def vae_file(tmp_path_factory: pytest.TempPathFactory) -> str:
    """A β-VAE checkpoint with random weights in train_vae's file format; enough to exercise training."""
    import torch

    from guapo_robosuite.io.content_hash import with_hash
    from guapo_robosuite.vae import BetaVAE, VAETrainingConfig
    from guapo_robosuite.vae.checkpoint import CHECKPOINT_FORMAT, CHECKPOINT_VERSION

    torch.manual_seed(0)
    cfg = VAETrainingConfig.preset("cpu")
    model = BetaVAE.from_config(cfg)
    path = tmp_path_factory.mktemp("vae") / "vae.pt"
    torch.save(with_hash({"format": CHECKPOINT_FORMAT, "format_version": CHECKPOINT_VERSION,
                          "state_dict": model.state_dict(), "metadata": {"config": cfg.to_dict()}}), path)
    return str(path)


@pytest.fixture(scope="session")
def small_demo_file(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A real demo file of ``guapo collect``: 2 episodes of at most 12 steps, seed 5 (read only; copy it to change it)."""
    from guapo_robosuite.demos.collection import collect

    out = tmp_path_factory.mktemp("small_demos") / "demos.hdf5"
    collect(2, out, seed=5, progress=False, env_kwargs={"horizon": 12})
    return out


@pytest.fixture(scope="module")
def sac_run(vae_file: str, tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A SAC run folder with a whole checkpoint (policy, optimisers, replay buffer): one iteration of one 6-step
    episode with :func:`vae_file` (read only; copy it to change it)."""
    from guapo_robosuite.cli import main

    out = tmp_path_factory.mktemp("sac_run") / "run"
    assert main(["train", "--method", "sac", "--vae", vae_file, "--iterations", "1", "--episodes-per-iteration", "1",
                 "--horizon", "6", "--out", str(out)]) == 0
    return out


#: The tiny study of :func:`tiny_study`: one seed (the ``tiny`` preset of experiments/study/preset.py).
TINY_STUDY_SEEDS = 1


#: The command line of the session's tiny study.
TINY_STUDY_ARGS = ("reproduce", "--preset", "tiny", "--seeds", str(TINY_STUDY_SEEDS), "--no-progress")


def _run_tiny_study(root: Path) -> dict[str, Any]:
    """``guapo reproduce --preset tiny --seeds 1 --out ROOT/study --no-progress`` through the console script's
    ``main`` in this process, with the API's return value kept: its exit status, stdout and ``reproduce``'s dict."""
    import contextlib
    import io

    import guapo_robosuite.experiments.study as study
    import guapo_robosuite_cli

    returned: list[dict[str, Any]] = []
    real = study.reproduce

    def spy(*args: Any, **kwargs: Any) -> dict[str, Any]:
        returned.append(real(*args, **kwargs))
        return returned[-1]

    stdout = io.StringIO()
    with pytest.MonkeyPatch.context() as mp, contextlib.redirect_stdout(stdout):
        mp.setattr(study, "reproduce", spy)  # cmd_reproduce imports it from the package when it runs
        status = guapo_robosuite_cli.main([*TINY_STUDY_ARGS, "--out", str(root / "study")])
    assert len(returned) == 1, "guapo reproduce did not call experiments.study.reproduce once"
    return {"exit_status": status, "stdout": stdout.getvalue(), "result": returned[0]}


@pytest.fixture(scope="session")
def tiny_study_run(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, dict[str, Any]]:
    """The session's tiny study, ``guapo reproduce --preset tiny --seeds 1`` (workers=2, the CLI's default), run
    once per pytest run for all xdist workers (:func:`shared_once`; about 80 s on two idle cores): (DIR, {exit_status,
    stdout, result}), ``result`` being what ``experiments.study.reproduce`` returned to the CLI.

    One run serves the CLI's end-to-end check (test_cli.py) and the API's (:func:`tiny_study`). Tests only read DIR;
    a test that changes a study works on :func:`tiny_study_copy`.
    """
    root, record = shared_once(tmp_path_factory, "tiny-study", _run_tiny_study)
    return root / "study", record


@pytest.fixture(scope="session")
def tiny_study(tiny_study_run: tuple[Path, dict[str, Any]]) -> tuple[Path, dict[str, Any]]:
    """``reproduce("tiny", 1, DIR, workers=2)`` of the session (:func:`tiny_study_run`): (DIR, its result dict).

    Shared by the end-to-end, CLI, Ray and fault tests."""
    out, record = tiny_study_run
    return out, record["result"]


@pytest.fixture
def tiny_study_copy(tiny_study: tuple[Path, dict[str, Any]], tmp_path: Path) -> Path:
    """A private copy of the finished :func:`tiny_study` folder (``tmp_path/study``), for a test to change."""
    dst = tmp_path / "study"
    shutil.copytree(tiny_study[0], dst)
    return dst
