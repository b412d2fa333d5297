"""GUAPO (Guided Uncertainty-Aware Policy Optimization, Lee, Florensa et al., ICRA 2020) for robosuite.

Importing the package registers the ``PegInHole`` environment with robosuite, so that
``robosuite.make("PegInHole", robots="Panda")`` works, and its gymnasium interface with gymnasium, so that
``gymnasium.make("guapo_robosuite/PegInHole-v0")`` works. It also sets robosuite's image convention
to OpenCV's (top row first) and, where no GL backend was chosen, picks headless EGL rendering.
"""

from __future__ import annotations

import os

os.environ.setdefault("MUJOCO_GL", "egl")
if os.environ["MUJOCO_GL"] in ("egl", "osmesa"):
    os.environ.setdefault("PYOPENGL_PLATFORM", os.environ["MUJOCO_GL"])

import robosuite.macros as _macros  # noqa: E402

_macros.IMAGE_CONVENTION = "opencv"

import gymnasium as _gym  # noqa: E402

from guapo_robosuite.environments import GYM_ENV_ID, PegInHole, PegInHoleConfig  # noqa: E402

if GYM_ENV_ID not in _gym.registry:  # gymnasium.make("guapo_robosuite/PegInHole-v0", **robosuite_make_kwargs)
    _gym.register(id=GYM_ENV_ID, entry_point="guapo_robosuite.environments.gym_env:PegInHoleGymEnv")

__version__ = "0.1.0"
__all__ = ["PegInHole", "PegInHoleConfig", "__version__"]
