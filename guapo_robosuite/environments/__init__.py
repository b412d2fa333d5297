"""The PegInHole task: the robosuite env, its config and parts, perception run on it, and its gymnasium interface.

* :mod:`~guapo_robosuite.environments.peg_in_hole`: the env (§IV), which wires robosuite's hooks to its parts: its
  config :mod:`~.config` and constructor arguments :mod:`~.arguments`; the scene :mod:`~.scene` and its models
  (:mod:`~.objects`, :mod:`~.robots`); the reset's start pose and box placement :mod:`~.reset`; the task's sets and
  reward :mod:`~.task` and the stability check :mod:`~.stability`; cameras and renderers (:mod:`~.cameras`,
  :mod:`~.rendering`, :mod:`~.views`).
* :mod:`~guapo_robosuite.environments.perception`: :class:`EnvPerception`, the perception pipeline run on the env's
  workspace camera (Algorithm 1's "Run perception", §III-A); :mod:`~.estimates`: the env's Ŝ_u, μ̂_hole and σ.
* :mod:`~guapo_robosuite.environments.gym_env`: the gymnasium interface.

The task's regions are :class:`~guapo_robosuite.geometry.regions.BoxRegion` objects (a layer below).
"""

from guapo_robosuite.environments.config import PegInHoleConfig
from guapo_robosuite.environments.estimates import HOLE_POS_ESTIMATE_KEY, HOLE_POS_STD_KEY
from guapo_robosuite.environments.gym_env import DEFAULT_OBS_KEYS, GYM_ENV_ID, WRIST_IMAGE_KEY, PegInHoleGymEnv
from guapo_robosuite.environments.make import make_peg_in_hole
from guapo_robosuite.environments.peg_in_hole import PegInHole

__all__ = ["DEFAULT_OBS_KEYS", "GYM_ENV_ID", "HOLE_POS_ESTIMATE_KEY", "HOLE_POS_STD_KEY", "WRIST_IMAGE_KEY",
           "PegInHole", "PegInHoleConfig", "PegInHoleGymEnv", "make_peg_in_hole"]
