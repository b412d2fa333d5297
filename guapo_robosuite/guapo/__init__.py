"""GUAPO itself (paper §III, Algorithm 1): the switch between π_MB and π_RL, and the wrapper that trains π_RL.

Where each part of the method lives:

* **Eq. 2, the switch** a_t = (1 − α(s_t)) π_MB(s_t) + α(s_t) π_RL(o^l_t), α(s) = 1[peg tip ∈ Ŝ_u] (§III-A,
  §III-C): :class:`~guapo_robosuite.guapo.switch.HybridController` in :mod:`~guapo_robosuite.guapo.switch`, which also
  runs the SAC and Residual baselines of §V-A as modes of the same controller, with its settings
  (:class:`~guapo_robosuite.guapo.switch.HybridEnvConfig`) and π_RL's local observation o^l = [z, q̇] (§III-C).
* **§III-A / §III-D, the belief Ŝ_u**: :class:`~guapo_robosuite.guapo.switch.Localization`, formed from perception
  (:func:`~guapo_robosuite.guapo.switch.localization_from_estimate`) or, after a success, by the loop closure
  Ŝ_u ← S_u(ĥ) (:func:`~guapo_robosuite.guapo.switch.localization_from_success`).
* **Algorithm 1, one episode** ("Run perception" → Ŝ_u; act with eq. 2; store π_RL's transitions; after a success,
  close the loop Ŝ_u ← S_u(ĥ), §III-D): :class:`~guapo_robosuite.guapo.wrapper.GuapoEnv` in :mod:`~guapo_robosuite.guapo.wrapper`, the gymnasium
  env SAC trains on, with the :class:`~guapo_robosuite.guapo.switch.Localization` carried across episodes and the
  executed action it reports for the replay (``REPLAY_ACTION_KEY``).
* The parts it uses, from the layers below: π_MB is the attractor of :mod:`guapo_robosuite.controllers.attractor`
  (§IV-B); "Run perception" is :class:`~guapo_robosuite.environments.perception.EnvPerception` on the pipeline of
  :mod:`guapo_robosuite.perception` (§III-A, §IV-A); π_RL's local observation o^l is the frozen β-VAE latent of
  :mod:`guapo_robosuite.vae` (§III-C, §IV-C).
* The parts above it: SAC's update and its replay of π_RL's decision transitions with the executed actions
  (§III-C) are :mod:`guapo_robosuite.sac`; Algorithm 1's outer loop over iterations and episodes, with checkpoints
  and resume (§IV-D), is :mod:`guapo_robosuite.training`.
"""
