"""Training of the learned keypoint detector on domain-randomised renders of the PegInHole scene (paper §IV-A).

* :mod:`~guapo_robosuite.perception_training.synthetic`: :class:`PerceptionScene`, the PegInHole env with its
  table, box, lights, camera and distractors randomised, and the renders with their true keypoints.
* :mod:`~guapo_robosuite.perception_training.learned`: ``train_perception`` (the loss,
  the epoch loop, the checkpoint and its sidecar);
* :mod:`~guapo_robosuite.perception_training.targets`: the input window and the target belief maps;
* :mod:`~guapo_robosuite.perception_training.dataset`: batches of renders (``generate_dataset``) and a run's renders
  in chunk files it resumes from;
* :mod:`~guapo_robosuite.perception_training.partial`: the partial state of an unfinished run (its identity, the
  training state after each epoch) and the checks that a resumed run is the same run;
* :mod:`~guapo_robosuite.perception_training.validation`: the figures of a trained network on held-out renders and
  on the real env.

This is the one part of perception that builds the env (it sits above :mod:`guapo_robosuite.environments` in the
layer order of docs/design.md); the inference modules of :mod:`guapo_robosuite.perception` never import it.
"""
