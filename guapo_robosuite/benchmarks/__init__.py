"""Developer tools behind ``guapo dev ...``: how fast the env and training run, and how π_RL's exploration fares.

* :mod:`~guapo_robosuite.benchmarks.env_benchmark`: ``guapo dev bench env``, env steps per second.
* :mod:`~guapo_robosuite.benchmarks.train_benchmark`: ``guapo dev bench train``, where a training step's time goes, against
  the naive pipeline (:mod:`~guapo_robosuite.benchmarks.naive_pipeline`), with the SAC update micro-benchmark
  (:mod:`~guapo_robosuite.benchmarks.update_benchmark`).
* :mod:`~guapo_robosuite.benchmarks.exploration`: ``guapo dev explore``, how often random π_RL actions reach the
  hole opening for a given S_u and π_MB funnel.

They measure the package; nothing else in it imports them (they sit just below the command line).
"""
