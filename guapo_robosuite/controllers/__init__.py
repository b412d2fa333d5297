"""Controllers and policies: the Policy interface, the model-based attractor and the scripted baselines.

Pure NumPy: importing this package imports neither robosuite nor MuJoCo (``lean_osc`` does, and is
imported on its own).
"""

from guapo_robosuite.controllers.attractor import Attractor, AttractorConfig, box_signed_distance
from guapo_robosuite.controllers.policy import Observation, Policy
from guapo_robosuite.controllers.scripted import MBPolicy, mb_perfect, mb_rand_perfect

__all__ = [
    "Attractor",
    "AttractorConfig",
    "MBPolicy",
    "Observation",
    "Policy",
    "box_signed_distance",
    "mb_perfect",
    "mb_rand_perfect",
]
