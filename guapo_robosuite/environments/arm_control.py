"""The arm's torque law as PegInHole runs it: robosuite's OSC_POSITION or the Cartesian impedance law
(``PegInHoleConfig.controller``), on robosuite's side or on the lean path.

* :class:`CartesianImpedanceController` is the impedance law of :mod:`guapo_robosuite.controllers.impedance` as a
  robosuite part controller: an ``OperationalSpaceController`` (so robosuite's goal handling, action scaling and
  delta input stay as they are) whose ``run_controller`` computes τ = J_pᵀ F + J_oᵀ τ_ori + b + Nᵀ M u from
  robosuite's own state (its Jacobians, mass matrix and gravity compensation, and robosuite's ``nullspace_torques``).
  With ``lean_control=False`` PegInHole puts it in the place of the arm's OSC_POSITION controller at every reset.
* :func:`lean_controller` builds the lean path's controller of the same law, which ``tests/test_impedance.py``
  checks against this class over random states.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray
from robosuite.controllers.parts.arm.osc import OperationalSpaceController
from robosuite.controllers.parts.controller import Controller
from robosuite.utils.control_utils import nullspace_torques, opspace_matrices, orientation_error

from guapo_robosuite.controllers.impedance import ImpedanceConfig, ImpedanceLaw
from guapo_robosuite.controllers.lean_impedance import LeanCartesianImpedance
from guapo_robosuite.controllers.lean_osc import LeanOSCPosition
from guapo_robosuite.environments.config import PegInHoleConfig

FloatArray = NDArray[np.float64]


class CartesianImpedanceController(OperationalSpaceController):  # type: ignore[misc]
    """robosuite's OSC_POSITION controller with the decoupled impedance torque law (module docstring).

    Build it from a constructed OSC_POSITION controller with :meth:`from_osc`; it keeps that controller's goal,
    limits, reference site and joints, and replaces only the torques.
    """

    impedance: ImpedanceConfig
    law: ImpedanceLaw

    @classmethod
    def from_osc(cls, osc: OperationalSpaceController, impedance: ImpedanceConfig) -> CartesianImpedanceController:
        """A controller with ``osc``'s state (goal, gains of the goal handling, joints) and the law of ``impedance``."""
        out = cls.__new__(cls)
        out.__dict__.update(osc.__dict__)
        out.impedance = impedance
        out.law = ImpedanceLaw(impedance)
        return out

    @property
    def name(self) -> str:
        """robosuite's controller name."""
        return "CARTESIAN_IMPEDANCE"

    def run_controller(self) -> FloatArray:
        """The joint torques of the impedance law for robosuite's current state (gravity compensated), (n,)."""
        self.update()
        if self.input_ref_frame == "base":
            goal_pos = self.origin_pos + self.origin_ori @ self.goal_pos
            goal_ori = self.origin_ori @ self.goal_ori
        else:
            goal_pos, goal_ori = self.goal_pos, self.goal_ori
        base_vel = np.array(self.sim.data.get_site_xvelp(f"{self.naming_prefix}{self.part_name}_center"))
        base_ang = np.array(self.sim.data.get_site_xvelr(f"{self.naming_prefix}{self.part_name}_center"))
        force, torque = self.law.wrench(goal_pos - self.ref_pos, self.ref_pos_vel - base_vel,
                                        orientation_error(goal_ori, self.ref_ori_mat), self.ref_ori_vel - base_ang)
        _, _, _, nullspace = opspace_matrices(self.mass_matrix, self.J_full, self.J_pos, self.J_ori)
        self.torques = self.J_pos.T @ force + self.J_ori.T @ torque + self.torque_compensation
        self.torques += nullspace_torques(self.mass_matrix, nullspace, self.initial_joint, self.joint_pos,
                                          self.joint_vel)
        Controller.run_controller(self)
        return self.torques  # type: ignore[no-any-return]


def install_arm_controller(robot: Any, config: PegInHoleConfig) -> Any:
    """Put the controller of ``config.controller`` in the place of the arm's part controller (robosuite's side;
    OSC_POSITION is robosuite's own and stays); returns the arm's controller."""
    arm = robot.part_controllers["right"]
    if config.controller == "impedance" and not isinstance(arm, CartesianImpedanceController):
        arm = CartesianImpedanceController.from_osc(arm, config.impedance)
        robot.composite_controller.part_controllers["right"] = arm
    return arm


def lean_controller(config: PegInHoleConfig, model: Any, data: Any, arm: Any, actuator_ids: NDArray[np.int_],
                    held_ori_world: FloatArray | None) -> LeanOSCPosition:
    """The lean path's controller of ``config.controller`` for the arm controller ``arm`` (its dynamics once per policy
    step with ``config.controller_dynamics='control_step'``)."""
    hold = config.controller_dynamics == "control_step"
    if config.controller == "impedance":
        return LeanCartesianImpedance(model, data, arm, actuator_ids, held_ori_world, config.impedance, hold)
    return LeanOSCPosition(model, data, arm, actuator_ids, held_ori_world, hold)
