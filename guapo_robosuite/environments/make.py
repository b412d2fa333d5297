"""The package's one constructor of the PegInHole env: :func:`make_peg_in_hole`.

Every place in the package that builds the task env calls it, so the package's standard choices live here once:
the env is robosuite's registered ``"PegInHole"`` (the class registers itself with robosuite when
``guapo_robosuite`` is imported, which importing this module does), the paper's arm (``robots="Panda"``, §IV) unless
the caller names another, and everything else at PegInHole's defaults (wrist camera on, offscreen renderer only,
lean controller and renderer: see :class:`~guapo_robosuite.environments.peg_in_hole.PegInHole`). A call site states
only what it changes (seed, horizon, camera, box placement, ...).

Users keep ``robosuite.make("PegInHole", robots="Panda", ...)``; ``make_peg_in_hole(config, **kwargs)`` is that
same call, ``robosuite.make("PegInHole", robots=robots, task_config=config, seed=seed, **kwargs)``, and returns the
same env.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from guapo_robosuite.environments.config import PegInHoleConfig
from guapo_robosuite.environments.peg_in_hole import PegInHole
from guapo_robosuite.errors import ConfigError

#: robosuite's registered name of the task env.
ENV_NAME = "PegInHole"
#: The paper's arm (§IV: a Franka Panda).
DEFAULT_ROBOT = "Panda"


def make_peg_in_hole(
    config: PegInHoleConfig | Mapping[str, Any] | None = None,
    *,
    robots: str | list[str] = DEFAULT_ROBOT,
    seed: int | None = None,
    **robosuite_kwargs: Any,
) -> PegInHole:
    """``robosuite.make("PegInHole", robots=robots, task_config=config, seed=seed, **robosuite_kwargs)``.

    Args:
        config: the task settings (a :class:`PegInHoleConfig` or a mapping of its fields); None: the defaults.
            Keyword arguments that name config fields (``horizon=``, ``box_placement=``, ...) override it, as for
            ``robosuite.make``.
        robots: the arm (default the paper's Panda; see :data:`~guapo_robosuite.environments.robots.SUPPORTED_ROBOTS`).
        seed: the env seed (box placement, start-pose noise, simulated perception); None: unseeded.
        **robosuite_kwargs: config field overrides and robosuite's own arguments (camera, renderer and observation
            flags, ``ignore_done``, ...), passed on unchanged.

    Returns:
        the :class:`PegInHole` env (the caller closes it: ``close_renderers()`` then ``close()``).

    Raises:
        ConfigError: ``task_config`` given as a keyword (the config is ``config``), or any setting PegInHole refuses.
    """
    if "task_config" in robosuite_kwargs:
        raise ConfigError("make_peg_in_hole takes the task config as its first argument `config`, not task_config=")
    import robosuite

    env = robosuite.make(ENV_NAME, robots=robots, task_config=config, seed=seed, **robosuite_kwargs)
    assert isinstance(env, PegInHole)  # robosuite's registry maps ENV_NAME to the class imported above
    return env
