"""Names of the observation entries that several layers read: one definition, importable from anywhere.

This module imports nothing, so the controllers (below the environments in the layering), the environments, the
demo files, the learners and the experiments can all take the names from here. The values are robosuite's own
names where robosuite makes the observation (``robot0_*``; the wrist image is ``<camera>_image`` of the camera
``robot0_eye_in_hand``) and PegInHole's for the peg tip.
"""

from __future__ import annotations

#: The peg tip position p, (3,) metres, world frame (PegInHole's observable; π_MB drives it to the hole, §IV-B).
PEG_TIP_KEY = "peg_tip_pos"
#: The arm's joint angles q, (n_joints,) rad.
JOINT_POS_KEY = "robot0_joint_pos"
#: The arm's joint velocities q̇, (n_joints,) rad/s (with the wrist image, the β-VAE's input, §IV-C).
JOINT_VEL_KEY = "robot0_joint_vel"
#: The end-effector position, (3,) metres, world frame.
EEF_POS_KEY = "robot0_eef_pos"
#: The wrist camera's RGB image, (H, W, 3) uint8 (robosuite's ``robot0_eye_in_hand`` camera + ``_image``).
WRIST_IMAGE_KEY = "robot0_eye_in_hand_image"
#: The arm's joint count the β-VAE and π_RL observe (§IV-C: the Panda's 7 joint velocities).
JOINT_VEL_DIM = 7
#: The ``info`` key of ``GuapoEnv.step`` holding the action the replay buffer stores (the agent's parametrisation:
#: executed / rl_action_scale, §III-C).
REPLAY_ACTION_KEY = "replay_action"
