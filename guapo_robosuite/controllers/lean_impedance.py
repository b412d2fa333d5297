"""The lean path of the Cartesian impedance law (:mod:`guapo_robosuite.controllers.impedance`): its torques from
MuJoCo's model and data directly, with the goal handling of :class:`~guapo_robosuite.controllers.lean_osc.LeanOSCPosition`.
"""

from __future__ import annotations

from typing import Any

import mujoco
import numpy as np
from numpy.typing import NDArray

from guapo_robosuite.controllers.impedance import ImpedanceConfig, ImpedanceLaw
from guapo_robosuite.controllers.lean_osc import LeanOSCPosition, orientation_error

FloatArray = NDArray[np.float64]


class LeanCartesianImpedance(LeanOSCPosition):
    """The impedance law of the module docstring from MuJoCo's model and data.

    It reads the goal handling (delta input, scaling, held orientation) from the same robosuite OSC_POSITION
    controller config as :class:`LeanOSCPosition`, whose goal it shares; only the torque law differs.

    Args:
        model, data, controller, actuator_ids, held_ori_world, hold_dynamics: as for :class:`LeanOSCPosition`.
        impedance: the gains and limits (:class:`ImpedanceConfig`).
    """

    def __init__(self, model: mujoco.MjModel, data: mujoco.MjData, controller: Any,
                 actuator_ids: NDArray[np.int_], held_ori_world: FloatArray | None = None,
                 impedance: ImpedanceConfig | None = None, hold_dynamics: bool = False):
        super().__init__(model, data, controller, actuator_ids, held_ori_world, hold_dynamics)
        self.impedance = ImpedanceConfig() if impedance is None else impedance
        self._law = ImpedanceLaw(self.impedance)

    def compute_torques(self) -> FloatArray:
        """Joint torques for the current state (after ``mj_step1``), clipped to the actuator range, shape (n,)."""
        model, data, jac, qvel = self.model, self.data, self._jac, self._qvel
        mujoco.mj_jacSite(model, data, self._jac_pos, self._jac_ori, self.site_id)
        twist = jac @ qvel
        force, torque = self._law.wrench(self.goal_pos_world - self._site_pos, twist[:3],
                                         orientation_error(self.goal_ori_world, self._site_mat), twist[3:])
        lam_inv, u = self._operational_inverse_and_posture(jac, qvel)
        f_null = self._spd_solve(lam_inv.copy(), jac @ u)  # Λ J u
        tau = self._jac_pos_t @ force + self._jac_ori_t @ torque + self._bias + self._mu - self._jac_t @ f_null
        return self._clip_to_actuators(tau)

    def task_maps(self, jac: FloatArray, lam_inv: FloatArray) -> tuple[FloatArray, FloatArray]:
        """(J_pᵀ, J_oᵀ): the impedance law's wrench acts through the Jacobian alone."""
        return jac[:3].T.copy(), jac[3:].T.copy()

    def wrench(self, pos_err: FloatArray, vel: FloatArray, ori_err: FloatArray,
               ang_vel: FloatArray) -> tuple[FloatArray, FloatArray]:
        """(F, τ_ori) of the impedance law (:class:`ImpedanceLaw`)."""
        return self._law.wrench(pos_err, vel, ori_err, ang_vel)  # type: ignore[no-any-return]
