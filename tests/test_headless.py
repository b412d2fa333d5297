"""A new user's headless machine: no GL variable set, any import order, vector envs, and nothing printed unasked.

Each process-level behaviour runs in a fresh interpreter with ``MUJOCO_GL`` and ``PYOPENGL_PLATFORM`` removed from
its environment (the suite sets them, and so would hide the failure); the in-process tests change the environment
only through ``monkeypatch``. Real MuJoCo, real EGL rendering.
"""

from __future__ import annotations

import logging
import os
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import gymnasium
import numpy as np
import pytest
import robosuite

from guapo_robosuite.environments import GYM_ENV_ID
from guapo_robosuite.errors import EnvStateError
from guapo_robosuite.verbosity import ROBOSUITE_LOGGER, VERBOSE_ENV, is_verbose, verbosity

GUAPO = Path(sys.executable).parent / "guapo"  # the installed console script
#: robosuite's import-time warnings and MuJoCo's EGL noise at exit, none of which a default run may print
NOISE = ("[robosuite", "EGL_NOT_INITIALIZED", "Exception ignored", "Traceback")


def _bare_env(**extra: str) -> dict[str, str]:
    """This process's environment without any GL variable (and without GUAPO_VERBOSE), plus ``extra``."""
    env = {k: v for k, v in os.environ.items() if k not in ("MUJOCO_GL", "PYOPENGL_PLATFORM", VERBOSE_ENV)}
    return {**env, **extra}


def run_bare(command: list[str], timeout: int = 300, **extra: str) -> subprocess.CompletedProcess[str]:
    """``command`` in this process's environment without its GL variables (:func:`_bare_env`), as a user's shell runs it."""
    return subprocess.run(command, capture_output=True, text=True, timeout=timeout, env=_bare_env(**extra))


def test_the_installed_guapo_renders_headless_with_no_gl_variable_and_prints_only_its_result(tmp_path: Path) -> None:
    proc = run_bare([str(GUAPO), "evaluate", "--method", "mb-perfect", "--trials", "1", "--horizon", "200"])
    assert proc.returncode == 0, proc.stderr
    assert proc.stderr == "", proc.stderr  # no warnings, no progress bar off a terminal, no EGL noise at exit
    assert proc.stdout.splitlines()[0].split() == ["mb-perfect"] and "Success rate" in proc.stdout
    demos = tmp_path / "d.hdf5"  # collect renders the wrist camera at every step
    proc = run_bare([str(GUAPO), "collect", "--episodes", "1", "--horizon", "5", "--out", str(demos)])
    assert proc.returncode == 0, proc.stderr
    assert demos.is_file() and not any(n in proc.stderr for n in NOISE), proc.stderr
    import h5py

    with h5py.File(demos) as f:
        frames = f["data/demo_0/obs/robot0_eye_in_hand_image"][()]
    assert frames.shape[1:] == (64, 64, 3) and frames.std() > 1.0  # real frames, not black ones


def test_verbose_restores_robosuites_messages() -> None:
    quiet = run_bare([sys.executable, "-c", "import guapo_robosuite"], timeout=120)
    assert quiet.returncode == 0 and quiet.stderr == "" and quiet.stdout == "", quiet.stderr
    loud = run_bare([str(GUAPO), "--verbose", "--help"], timeout=120)
    assert loud.returncode == 0 and "usage: guapo" in loud.stdout
    assert "[robosuite WARNING]" in loud.stderr and "private macro file" in loud.stderr


def test_robosuite_imported_first_leaves_every_peg_in_hole_camera_rendering_and_exits_quietly() -> None:
    code = textwrap.dedent("""
        import robosuite
        import guapo_robosuite
        for seed in range(3):  # envs left to the garbage collector: their EGL contexts close before exit
            env = robosuite.make("PegInHole", robots="Panda", seed=seed, camera_names=["robot0_eye_in_hand", "agentview"],
                                 camera_heights=[64, 32], camera_widths=[64, 32])
            obs = env.reset()
            print("STD", obs["robot0_eye_in_hand_image"].std(), obs["agentview_image"].std())
        # robosuite's own EGL context, first made after PegInHole's renderers (its exit hook is registered later)
        frame = env.sim.render(width=32, height=32, camera_name="frontview")
        print("STD", frame.std(), frame.std())
    """)
    proc = run_bare([sys.executable, "-c", code])
    assert proc.returncode == 0, proc.stderr
    stds = [[float(x) for x in line.split()[1:]] for line in proc.stdout.splitlines() if line.startswith("STD")]
    assert len(stds) == 4 and min(min(s) for s in stds) > 1.0, stds
    assert "EGL_NOT_INITIALIZED" not in proc.stderr and "Exception ignored" not in proc.stderr, proc.stderr


@pytest.mark.parametrize("backend, fragment", [("glx", "MUJOCO_GL=glx needs a display"),
                                               ("glfw", "MUJOCO_GL=glfw needs a display"),
                                               ("disable", "MUJOCO_GL=disable turns rendering off")])
def test_a_gl_backend_that_cannot_render_here_is_a_one_line_error(
        monkeypatch: pytest.MonkeyPatch, backend: str, fragment: str) -> None:
    if not sys.platform.startswith("linux"):
        pytest.skip("the display rule is Linux's")
    monkeypatch.setenv("MUJOCO_GL", backend)
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    with pytest.raises(EnvStateError, match=f"{fragment}.*set MUJOCO_GL=egl") as info:
        robosuite.make("PegInHole", robots="Panda")
    assert "\n" not in str(info.value)
    env = robosuite.make("PegInHole", robots="Panda", horizon=2, has_offscreen_renderer=False, use_camera_obs=False)
    env.reset()  # an env that renders nothing needs no backend
    env.close()


def test_the_controller_config_logs_nothing_unless_verbose(monkeypatch: pytest.MonkeyPatch) -> None:
    records: list[logging.LogRecord] = []
    handler = logging.Handler()
    handler.emit = records.append  # type: ignore[method-assign]
    logger = logging.getLogger(ROBOSUITE_LOGGER)
    logger.addHandler(handler)
    try:
        monkeypatch.delenv(VERBOSE_ENV, raising=False)
        robosuite.make("PegInHole", robots="Panda", use_camera_obs=False).close()
        assert not [r for r in records if "basic.json" in r.getMessage()]
        monkeypatch.setenv(VERBOSE_ENV, "1")
        robosuite.make("PegInHole", robots="Panda", use_camera_obs=False).close()
        assert [r for r in records if "basic.json" in r.getMessage()]
    finally:
        logger.removeHandler(handler)


def test_a_command_hides_robosuites_messages_unless_verbose_and_restores_the_logger_after(
        monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.delenv(VERBOSE_ENV, raising=False)
    logger = logging.getLogger(ROBOSUITE_LOGGER)
    before = logger.level
    with verbosity(False):  # a guapo command without --verbose: robosuite's own envs' warnings hidden too
        assert not logger.isEnabledFor(logging.WARNING) and logger.isEnabledFor(logging.ERROR) and not is_verbose()
    with verbosity(True):  # --verbose: robosuite's INFO lines, here and in the workers (the variable)
        assert logger.isEnabledFor(logging.INFO) and os.environ[VERBOSE_ENV] == "1"
    assert logger.level == before and VERBOSE_ENV not in os.environ


VECTOR_SCRIPT = textwrap.dedent("""
    import time, gymnasium, guapo_robosuite
    make = lambda: gymnasium.make("guapo_robosuite/PegInHole-v0", horizon=50)
    start = time.monotonic()
    venv = gymnasium.vector.AsyncVectorEnv([make, make])  # the default context: fork on Linux
    obs, _ = venv.reset(seed=0)
    first = obs["robot0_eye_in_hand_image"].copy()
    for _ in range(10):
        obs, *_ = venv.step(venv.action_space.sample())
    venv.close()
    print("SHAPE", obs["robot0_eye_in_hand_image"].shape, "STD", first.std(), "SECONDS", time.monotonic() - start)
""")


def test_async_vector_env_with_wrist_cameras_steps_under_fork() -> None:
    proc = run_bare([sys.executable, "-c", VECTOR_SCRIPT], timeout=120)
    assert proc.returncode == 0, proc.stderr
    (line,) = [ln for ln in proc.stdout.splitlines() if ln.startswith("SHAPE")]
    assert "(2, 64, 64, 3)" in line
    assert float(line.split("STD")[1].split()[0]) > 1.0  # the workers rendered real frames
    assert float(line.split("SECONDS")[1]) < 60


def test_forking_after_rendering_with_egl_is_a_one_line_error_within_seconds() -> None:
    make = lambda: gymnasium.make(GYM_ENV_ID, horizon=5)  # noqa: E731
    env = make()
    env.reset(seed=0)  # this process renders with EGL: a forked worker could not
    assert np.asarray(env.unwrapped.raw_obs["robot0_eye_in_hand_image"]).std() > 1.0
    start = time.monotonic()
    venv = gymnasium.vector.AsyncVectorEnv([make, make], context="fork")
    try:
        with pytest.raises(EnvStateError, match="forked from one that had already rendered with EGL.*context='spawn'"):
            venv.reset(seed=0)
    finally:
        venv.close(terminate=True)
        env.close()
    assert time.monotonic() - start < 30


def test_the_studys_worker_processes_print_nothing(tmp_path: Path) -> None:
    """``guapo reproduce``'s local engine (a fork-server pool, the default): its workers print nothing."""
    script = tmp_path / "workers.py"
    script.write_text(textwrap.dedent("""
        import functools
        from guapo_robosuite.experiments.engines import LocalEngine
        from guapo_robosuite.experiments.evaluation import evaluate
        if __name__ == "__main__":
            engine = LocalEngine(functools.partial(evaluate, trials=1, progress=False, env_kwargs={"horizon": 10}),
                                 workers=1)
            engine.submit("mb-perfect")
            ((_, result),) = engine.wait()
            engine.close()
            print("TRIALS", result["trials"])
    """))
    proc = run_bare([sys.executable, str(script)])
    assert proc.returncode == 0, proc.stderr
    assert "TRIALS 1" in proc.stdout and proc.stderr == "", proc.stderr
