"""Controllers and policies: the Policy interface, the model-based attractor and the scripted baselines.

Also ``lean_osc``, the fast OSC_POSITION torques the env runs (not imported here). The modules know the task only
through :class:`~guapo_robosuite.geometry.regions.BoxRegion` (they do not import the env), and none but
``lean_osc`` (MuJoCo) imports robosuite or MuJoCo, anywhere: tests/test_architecture.py checks both, the second
also in a fresh interpreter that loads them without the package's ``__init__``. Importing them as part of the
package still imports robosuite, through ``guapo_robosuite/__init__``, which registers PegInHole.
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
