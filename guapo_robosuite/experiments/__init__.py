"""The experiments a user runs (paper §V): evaluation (Table I), the whole study, its reports, videos and probes.

* :mod:`~guapo_robosuite.experiments.evaluation`: a method's trials and the Table I metrics; the scripted methods.
* :mod:`~guapo_robosuite.experiments.learned_methods`: trained GUAPO / SAC / Residual runs as evaluation methods.
* :mod:`~guapo_robosuite.experiments.study`, ``engines``, ``rows``, ``reporting``, ``curves``, ``statistics``:
  ``guapo reproduce`` (every job of the study, where they run, the tables and the curves with their intervals).
* ``videos``, ``latent_probe``, ``perception_evaluation``: episode videos, the β-VAE latent probe, and the
  perception figures on the env.
"""
