"""GUAPO (Guided Uncertainty-Aware Policy Optimization, Lee, Florensa et al., ICRA 2020) for robosuite.

Importing the package registers the ``PegInHole`` environment with robosuite, so that
``robosuite.make("PegInHole", robots="Panda")`` works, and its gymnasium interface with gymnasium, so that
``gymnasium.make("guapo_robosuite/PegInHole-v0")`` works. Where no GL backend was chosen, it picks headless EGL
rendering (PegInHole's cameras render with it even where robosuite or MuJoCo was imported first:
:mod:`guapo_robosuite.environments.gl_backend`), and Mesa's llvmpipe rasterising in the calling thread
(``LP_NUM_THREADS=0``) where ``LP_NUM_THREADS`` is not set. It imports robosuite without its import-time warnings unless
``GUAPO_VERBOSE=1`` (:mod:`guapo_robosuite.verbosity`). It leaves robosuite's process-wide settings alone (``robosuite.macros.IMAGE_CONVENTION`` included):
PegInHole renders its own images, top row first, whatever that setting says, and other robosuite envs in the
process keep theirs.

Registration with robosuite happens when the ``PegInHole`` class is defined (robosuite's env metaclass), that is when
:mod:`guapo_robosuite.environments.peg_in_hole` is imported; registration with gymnasium happens here. Python runs
this file before any module of the package, so no module needs ``import guapo_robosuite`` to make
``robosuite.make("PegInHole", ...)`` work. In the layer order of docs/design.md this file sits just above
:mod:`guapo_robosuite.environments`.
"""

from __future__ import annotations

import os

os.environ.setdefault("MUJOCO_GL", "egl")
if os.environ["MUJOCO_GL"] in ("egl", "osmesa"):
    os.environ.setdefault("PYOPENGL_PLATFORM", os.environ["MUJOCO_GL"])
# llvmpipe (Mesa's CPU GL) rasterises in one thread per core unless told: a 64×64 frame gains nothing from them, and
# two study workers would run four raster threads beside their torch and MuJoCo threads on two cores. Draw in the
# calling thread (the same frames, byte for byte), unless LP_NUM_THREADS is set.
os.environ.setdefault("LP_NUM_THREADS", "0")

from guapo_robosuite.verbosity import quiet_robosuite, set_verbose  # noqa: E402

with quiet_robosuite():  # robosuite's import-time warnings (guapo_robosuite.verbosity), unless GUAPO_VERBOSE=1
    import gymnasium as _gym

    from guapo_robosuite.environments import GYM_ENV_ID, PegInHole, PegInHoleConfig
    from guapo_robosuite.environments.gym_env import GYM_ENTRY_POINT

if GYM_ENV_ID not in _gym.registry:  # gymnasium.make("guapo_robosuite/PegInHole-v0", **robosuite_make_kwargs)
    # no max_episode_steps: the env truncates at its own horizon, which the made env's spec reports (gym_env.py)
    _gym.register(id=GYM_ENV_ID, entry_point=GYM_ENTRY_POINT)

__version__ = "0.1.0"
__all__ = ["PegInHole", "PegInHoleConfig", "__version__", "set_verbose"]
