"""The experiments a user runs (paper §V): evaluation (Table I), the whole study, its reports, videos and probes.

* :mod:`~guapo_robosuite.experiments.evaluation`: a method's trials and the Table I metrics; the scripted methods.
* :mod:`~guapo_robosuite.experiments.learned_methods`: trained GUAPO / SAC / Residual runs as evaluation methods;
  :func:`load_policy` (:mod:`~guapo_robosuite.experiments.trained_policy`) one as a policy for one's own loop.
* :mod:`~guapo_robosuite.experiments.study`, ``engines``, ``rows``, ``reporting``, ``curves``, ``statistics``:
  ``guapo reproduce`` (every job of the study, where they run, the tables and the curves with their intervals).
* ``videos``, ``latent_probe``, ``perception_evaluation``: episode videos, the β-VAE latent probe, and the
  perception figures on the env.
"""

from typing import Any


def __getattr__(name: str) -> Any:
    """``load_policy`` and ``TrainedPolicy``, imported on first use (they bring in SB3 and torch, which the
    command line's parsers do not need)."""
    if name in ("load_policy", "TrainedPolicy"):
        from guapo_robosuite.experiments import trained_policy

        return getattr(trained_policy, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


__all__ = ["TrainedPolicy", "load_policy"]
