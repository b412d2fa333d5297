"""Controllers and policies: the Policy interface, the model-based attractor and the scripted baselines.

Its modules, except ``lean_osc``, import neither robosuite nor MuJoCo at module level (test_attractor.py checks
this layering rule). Importing the package still imports robosuite, through ``guapo_robosuite/__init__``, which
registers PegInHole.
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
