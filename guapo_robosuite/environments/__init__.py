"""The PegInHole task: robosuite env, its config, its regions and its gymnasium interface."""

from guapo_robosuite.environments.config import PegInHoleConfig
from guapo_robosuite.environments.peg_in_hole import PegInHole
from guapo_robosuite.environments.regions import BoxRegion

__all__ = ["BoxRegion", "PegInHole", "PegInHoleConfig"]
