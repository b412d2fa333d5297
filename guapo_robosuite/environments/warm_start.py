"""Importing this module builds, steps and closes one PegInHole env of the default task and arm, without rendering:
a fork server's preload (``experiments/engines.py``), so that the processes it forks start their envs warm.

What a fresh process pays for its first env, and what a process forked after this import inherits instead:

* MuJoCo's in-memory asset cache (``mjCache``): the first compile of a PegInHole model decodes and processes the
  arm's meshes and the scene's textures (about 1.1 s of CPU here); later compiles in the same process, or in a
  child forked after it, reuse them (0.15–0.3 s), for any task tier, since the tiers share their assets;
* robosuite's numba functions (a rotation conversion its observables call), loaded and typed on first use;
* the lazy imports of env construction (robosuite's controllers, the arena, the objects).

Nothing that a child's results depend on is shared: a cached asset is the decoded file, so a model compiled from it
is the model compiled from the file; the env here is seeded apart from every job, and it is closed before the fork.
No renderer is made (``has_offscreen_renderer=False``), so no EGL context crosses a fork.
"""

from __future__ import annotations

import logging

import numpy as np

from guapo_robosuite.environments.make import make_peg_in_hole

#: The env seed of the warm-up env (no job uses it: its env is closed before any fork).
WARM_START_SEED = 0


def warm_start(robots: str = "Panda") -> None:
    """Build ``robots``' PegInHole env of the default task, reset it and take one zero step, then close it."""
    env = make_peg_in_hole(robots=robots, seed=WARM_START_SEED, use_wrist_camera=False, has_offscreen_renderer=False,
                           has_renderer=False, use_camera_obs=False)
    try:
        env.reset()
        env.step(np.zeros(env.action_dim))
    finally:
        env.close()


try:
    warm_start()
except Exception:  # noqa: BLE001 - a warm-up only saves time: a job that needs the env meets the error and reports it
    logging.getLogger(__name__).debug("the warm-up env failed", exc_info=True)
