"""Training of the learned keypoint detector on domain-randomised renders of the PegInHole scene (paper §IV-A).

* :mod:`~guapo_robosuite.perception.training.synthetic`: :class:`PerceptionScene`, the PegInHole env with its
  table, box, lights, camera and distractors randomised, and the renders with their true keypoints.
* :mod:`~guapo_robosuite.perception.training.learned`: ``train_perception`` (renders, targets, the loss, crash-safe
  resume) and the validation of a trained network on the real env.

This is the one part of perception that builds the env (it sits above :mod:`guapo_robosuite.environments` in the
layer order of docs/design.md); the inference modules of :mod:`guapo_robosuite.perception` never import it.
"""
