"""SAC for the switched policy of eq. 2 (paper §III-C, §IV-C, §IV-D): its update, its replay and its checkpoints.

* :mod:`~guapo_robosuite.sac.replay`: the replay buffer of π_RL's decision transitions (a π_RL step and the π_MB
  stretch after it form one k-step transition, discount γᵏ), stored with the *executed* action that
  :class:`~guapo_robosuite.guapo.wrapper.GuapoEnv` reports (§III-C).
* :mod:`~guapo_robosuite.sac.fast_sac`: SB3's SAC update with the same maths and fewer Python-level operations.
* :mod:`~guapo_robosuite.sac.batch_views`: the replay buffer as zero-copy torch views and an in-place minibatch, for it.
* :mod:`~guapo_robosuite.sac.checkpoint`: a training run's checkpoints as tensors, arrays and JSON (no pickle).
* :mod:`~guapo_robosuite.sac.logger`: an SB3 logger that writes nothing, for models that are only updated.

It sits above :mod:`guapo_robosuite.guapo` (the replay reads the executed-action key the wrapper writes) and below
:mod:`guapo_robosuite.training`, which runs the loop.
"""
