"""The PegInHole task: robosuite env, its config, its regions and its gymnasium interface."""

from guapo_robosuite.environments.config import PegInHoleConfig
from guapo_robosuite.environments.estimates import HOLE_POS_ESTIMATE_KEY, HOLE_POS_STD_KEY
from guapo_robosuite.environments.gym_env import DEFAULT_OBS_KEYS, GYM_ENV_ID, WRIST_IMAGE_KEY, PegInHoleGymEnv
from guapo_robosuite.environments.make import make_peg_in_hole
from guapo_robosuite.environments.peg_in_hole import PegInHole
from guapo_robosuite.environments.regions import BoxRegion

__all__ = ["DEFAULT_OBS_KEYS", "GYM_ENV_ID", "HOLE_POS_ESTIMATE_KEY", "HOLE_POS_STD_KEY", "WRIST_IMAGE_KEY",
           "BoxRegion", "PegInHole", "PegInHoleConfig", "PegInHoleGymEnv", "make_peg_in_hole"]
