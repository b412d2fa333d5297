"""A lean evaluation of robosuite's OSC_POSITION torques.

robosuite's ``OperationalSpaceController`` runs at every physics substep through a chain of Python
property look-ups and generic helpers (``update``, ``opspace_matrices``, ``nullspace_torques``), which
costs several milliseconds per 20 Hz policy step. :class:`LeanOSCPosition` computes the same torques
from the same controller configuration with a handful of NumPy calls. robosuite's controller config
stays the interface: this class reads every gain and limit from a constructed robosuite controller.

The maths (Khatib 1987, as robosuite implements it with ``uncouple_pos_ori=True``), with
M the joint-space inertia, J = [J_p; J_o] the reference-site Jacobian, q0 the initial joints:

    F      = kp_p (x_goal - x) - kd_p ẋ                         (3,)
    τ_ori  = kp_o e_R(R_goal, R) - kd_o ω                        (3,)
    Λ_p    = (J_p M⁻¹ J_pᵀ)⁻¹,  Λ_o = (J_o M⁻¹ J_oᵀ)⁻¹,  Λ = (J M⁻¹ Jᵀ)⁻¹
    u      = k_n (q0 - q) - 2 √k_n q̇,  k_n = 10                   (nullspace posture task)
    τ      = J_pᵀ Λ_p F + J_oᵀ Λ_o τ_ori + b(q, q̇) + N ᵀ M u,   N = I - M⁻¹ Jᵀ Λ J

and Nᵀ M u simplifies to M u - Jᵀ Λ J u (because Λ J M⁻¹ M u = Λ J u), which saves an n×n product.
Nothing here is specific to one arm: n is the arm's joint count (7, or 6 on the UR5e; for a 6-joint arm J is
square, N = 0 and the posture task drops out, as in robosuite).
Cholesky solves with the well-conditioned 3×3 and 6×6 operational-space matrices replace robosuite's
pseudo-inverses; away from kinematic singularities they agree to floating-point precision
(``tests/test_physics.py`` and ``tests/test_robots.py`` check the torques against robosuite's controller
over random states, on every supported arm).
"""

from __future__ import annotations

import time
from typing import Any

import mujoco
import numpy as np
from numpy.typing import NDArray

from guapo_robosuite.controllers.step_clock import StepClock
from guapo_robosuite.errors import ConfigError

FloatArray = NDArray[np.float64]

#: Proportional gain of robosuite's nullspace posture task (``control_utils.nullspace_torques``).
NULLSPACE_KP = 10.0


def orientation_error(desired: FloatArray, current: FloatArray) -> FloatArray:
    """Axis-angle-like error e_R = ½ Σ_i c_i × d_i between rotation matrices (robosuite's convention).

    With C = current and D = desired, Σ_i c_i × d_i = vee(D Cᵀ − C Dᵀ), where vee(W) = (W₂₁, W₀₂, W₁₀)
    for a skew-symmetric W; one 3×3 product replaces three ``np.cross`` calls.
    """
    w = desired @ current.T
    return 0.5 * np.array([w[2, 1] - w[1, 2], w[0, 2] - w[2, 0], w[1, 0] - w[0, 1]])


class LeanOSCPosition:
    """OSC_POSITION torques computed directly from MuJoCo's model and data.

    Args:
        model, data: the raw ``mujoco.MjModel`` / ``mujoco.MjData`` the controller acts on.
        controller: a constructed robosuite ``OperationalSpaceController`` (OSC_POSITION, fixed
            impedance, delta input, no interpolation); its gains, limits, reference site, joint
            indices and initial joints are read from it.
        actuator_ids: the indices into ``data.ctrl`` of the arm's torque actuators, shape (n,), n the arm's joints.
        held_ori_world: if given, the orientation goal stays this rotation matrix (3, 3) instead of
            being re-based on the current orientation at each policy step (see
            :attr:`PegInHoleConfig.hold_orientation`).
        hold_dynamics: compute the arm's dynamics (J, the task maps, the nullspace map) once per policy step, at its
            first substep, and only the errors, velocities and bias torques at every substep
            (:meth:`hold`, :meth:`held_torques`; ``PegInHoleConfig.controller_dynamics='control_step'``).
    """

    def __init__(
        self,
        model: mujoco.MjModel,
        data: mujoco.MjData,
        controller: Any,
        actuator_ids: NDArray[np.int_],
        held_ori_world: FloatArray | None = None,
        hold_dynamics: bool = False,
    ):
        problems = []
        if getattr(controller, "use_ori", True):
            problems.append("control_ori must be False (OSC_POSITION)")
        if controller.impedance_mode != "fixed":
            problems.append(f"impedance_mode must be 'fixed', got {controller.impedance_mode!r}")
        if controller.input_type != "delta":
            problems.append(f"input_type must be 'delta', got {controller.input_type!r}")
        if controller.interpolator_pos is not None or controller.interpolator_ori is not None:
            problems.append("interpolation must be None")
        if controller.position_limits is not None:
            problems.append("position_limits must be None")
        if not controller.uncoupling:
            problems.append("uncouple_pos_ori must be True")
        if controller.input_ref_frame not in ("base", "world"):
            problems.append(f"input_ref_frame must be 'base' or 'world', got {controller.input_ref_frame!r}")
        if problems:
            raise ConfigError("lean_control cannot reproduce this controller config: " + "; ".join(problems))
        self.model = model
        self.data = data
        self.site_id = int(mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, controller.ref_name))
        self.qpos_index = np.asarray(controller.qpos_index, dtype=np.int64)
        self.qvel_index = np.asarray(controller.qvel_index, dtype=np.int64)
        self.actuator_ids = np.asarray(actuator_ids, dtype=np.int64)
        self.ctrl_low = np.array(model.actuator_ctrlrange[self.actuator_ids, 0])
        self.ctrl_high = np.array(model.actuator_ctrlrange[self.actuator_ids, 1])
        self.kp = np.array(controller.kp, dtype=np.float64)  # (6,)
        self.kd = np.array(controller.kd, dtype=np.float64)  # (6,)
        self.input_min = np.array(controller.input_min, dtype=np.float64)  # (3,)
        self.input_max = np.array(controller.input_max, dtype=np.float64)
        self.action_scale = np.abs(controller.output_max - controller.output_min) / np.abs(self.input_max - self.input_min)
        self.action_output_transform = (controller.output_max + controller.output_min) / 2.0
        self.action_input_transform = (self.input_max + self.input_min) / 2.0
        self.input_ref_frame = controller.input_ref_frame
        self.origin_ori = np.array(controller.origin_ori if controller.origin_ori is not None else np.eye(3))
        self.initial_joint = np.array(controller.initial_joint, dtype=np.float64)  # (n,)
        nv = model.nv
        arm_dofs = np.arange(nv)
        if (nv != len(self.qvel_index) or not np.array_equal(self.qvel_index, arm_dofs)
                or not np.array_equal(self.qpos_index, arm_dofs) or len(self.actuator_ids) != nv):
            raise ConfigError(
                f"lean_control needs the arm's joints to be the model's only degrees of freedom, each with one "
                f"actuator (qpos_index and qvel_index 0..{nv - 1}), got qpos_index={self.qpos_index.tolist()}, "
                f"qvel_index={self.qvel_index.tolist()} and {len(self.actuator_ids)} actuators with nv={nv}"
            )
        self._n = nv
        self._jac = np.zeros((6, nv))
        self._minv_jt_rows = np.zeros((6, nv))
        self._mu = np.zeros(nv)
        # Views made once, used at every substep: each `data.qvel` or `data.site_xpos[i]` look-up, and each slice,
        # builds a new NumPy array object (MjData's buffers stay where they are for the data's lifetime).
        self._jac_pos, self._jac_ori = self._jac[:3], self._jac[3:]
        self._jac_pos_t, self._jac_ori_t, self._jac_t = self._jac_pos.T, self._jac_ori.T, self._jac.T
        self._minv_jt = self._minv_jt_rows.T  # (n, 6) M⁻¹ Jᵀ
        self._qpos, self._qvel, self._bias = data.qpos[:nv], data.qvel, data.qfrc_bias
        self._site_pos = data.site_xpos[self.site_id]
        self._site_mat = data.site_xmat[self.site_id].reshape(3, 3)
        self._kp_pos, self._kp_ori = self.kp[:3].copy(), self.kp[3:].copy()
        self._kd_pos, self._kd_ori = self.kd[:3].copy(), self.kd[3:].copy()
        self._kn = NULLSPACE_KP
        self._kvn = 2.0 * np.sqrt(NULLSPACE_KP)
        self.held_ori_world = None if held_ori_world is None else np.array(held_ori_world, dtype=np.float64)
        self.goal_pos_world = np.array(data.site_xpos[self.site_id])
        self.goal_ori_world = np.array(data.site_xmat[self.site_id]).reshape(3, 3)
        #: Where :meth:`control_step` adds its ``control`` and ``physics`` seconds (the env hands it its own).
        self.clock = StepClock()
        self.hold_dynamics = bool(hold_dynamics)
        self._held: tuple[FloatArray, FloatArray, FloatArray, FloatArray] | None = None

    def scale_action(self, action: FloatArray) -> FloatArray:
        """Clip to [input_min, input_max] and map linearly onto [output_min, output_max] (metres)."""
        clipped = np.clip(action, self.input_min, self.input_max)
        return (clipped - self.action_input_transform) * self.action_scale + self.action_output_transform  # type: ignore[no-any-return]

    def set_goal(self, action: FloatArray) -> None:
        """Policy step: goal = current reference position + scaled Δx; the goal orientation is the current one
        (robosuite's behaviour), or the held orientation if one was given.

        With ``input_ref_frame='base'`` the delta is expressed in the robot base frame, so the world
        goal is x + R_base Δx (robosuite's ``compute_goal_pos`` in 'achieved' mode).
        """
        delta = self.scale_action(np.asarray(action, dtype=np.float64))
        ref_pos = self.data.site_xpos[self.site_id]
        if self.input_ref_frame == "base":
            delta = self.origin_ori @ delta
        self.goal_pos_world = ref_pos + delta
        if self.held_ori_world is not None:
            self.goal_ori_world = self.held_ori_world
        else:
            self.goal_ori_world = np.array(self.data.site_xmat[self.site_id]).reshape(3, 3)

    def compute_torques(self) -> FloatArray:
        """Joint torques for the current state (after ``mj_step1``), clipped to the actuator range, shape (n,).

        M⁻¹ Jᵀ and M u use MuJoCo's own factorisation of M (``mj_solveM``, ``mj_mulM``), and the
        operational-space systems are solved by Cholesky (``mju_cholFactor``/``mju_cholSolve``):
        each is one C call instead of a NumPy ``inv``/``pinv``.
        """
        model, data, jac, qvel = self.model, self.data, self._jac, self._qvel
        mujoco.mj_jacSite(model, data, self._jac_pos, self._jac_ori, self.site_id)  # jac (6, n) = [J_p; J_o]
        twist = jac @ qvel  # (6,) site linear and angular velocity
        force = self._kp_pos * (self.goal_pos_world - self._site_pos) - self._kd_pos * twist[:3]
        torque = self._kp_ori * orientation_error(self.goal_ori_world, self._site_mat) - self._kd_ori * twist[3:]
        lam_inv, u = self._operational_inverse_and_posture(jac, qvel)
        f_pos = self._spd_solve(lam_inv[:3, :3].copy(), force)  # Λ_p F
        f_ori = self._spd_solve(lam_inv[3:, 3:].copy(), torque)  # Λ_o τ_ori
        f_null = self._spd_solve(lam_inv.copy(), jac @ u)  # Λ J u
        tau = self._jac_pos_t @ f_pos + self._jac_ori_t @ f_ori + self._bias + self._mu - self._jac_t @ f_null
        return self._clip_to_actuators(tau)

    def _operational_inverse_and_posture(self, jac: FloatArray, qvel: FloatArray) -> tuple[FloatArray, FloatArray]:
        """J M⁻¹ Jᵀ (6, 6) of the Jacobian ``jac`` (in ``self._jac``), and the posture task's u (n,), whose M u it
        leaves in ``self._mu``."""
        model, data = self.model, self.data
        mujoco.mj_solveM(model, data, self._minv_jt_rows, jac)  # rows: (M⁻¹ Jᵀ)ᵀ, (6, n)
        lam_inv = jac @ self._minv_jt  # (6, 6) J M⁻¹ Jᵀ
        u = self._kn * (self.initial_joint - self._qpos) - self._kvn * qvel  # (n,)
        mujoco.mj_mulM(model, data, self._mu, u)  # M u, (n,)
        return lam_inv, u

    def _clip_to_actuators(self, tau: FloatArray) -> FloatArray:
        """``tau`` clipped in place to the actuators' range, (n,): ``np.clip``'s min(max(τ, low), high) without its
        dispatch (bit for bit the same for the ranges' nonzero bounds)."""
        np.maximum(tau, self.ctrl_low, out=tau)
        return np.minimum(tau, self.ctrl_high, out=tau)

    @staticmethod
    def _spd_solve(mat: FloatArray, vec: FloatArray) -> FloatArray:
        """x with mat x = vec for a symmetric positive-definite ``mat`` (overwritten by its factor)."""
        mujoco.mju_cholFactor(mat, 0.0)
        out = np.empty_like(vec)
        mujoco.mju_cholSolve(out, mat, vec)
        return out

    def apply(self) -> None:
        """Write the clipped torques into ``data.ctrl``."""
        self.data.ctrl[self.actuator_ids] = self.compute_torques()

    def task_maps(self, jac: FloatArray, lam_inv: FloatArray) -> tuple[FloatArray, FloatArray]:
        """(A_p, A_o), (n, 3) each: the joint torques of a unit task force and of a unit task moment, J_pᵀ Λ_p and
        J_oᵀ Λ_o for OSC."""
        return jac[:3].T @ np.linalg.inv(lam_inv[:3, :3]), jac[3:].T @ np.linalg.inv(lam_inv[3:, 3:])

    def wrench(self, pos_err: FloatArray, vel: FloatArray, ori_err: FloatArray,
               ang_vel: FloatArray) -> tuple[FloatArray, FloatArray]:
        """(F, τ_ori) of the errors and the site's velocities: OSC's kp_p e - kd_p ẋ and kp_o e_R - kd_o ω."""
        return self._kp_pos * pos_err - self._kd_pos * vel, self._kp_ori * ori_err - self._kd_ori * ang_vel

    def hold(self) -> None:
        """Keep the dynamics of the current state (after ``mj_step1``) for the policy step: J (6, n), the task maps
        (:meth:`task_maps`) and the nullspace map P = M − Jᵀ Λ J (n, n), so that Nᵀ M u = P u."""
        model, data = self.model, self.data
        jac = np.zeros((6, self._n))
        mujoco.mj_jacSite(model, data, jac[:3], jac[3:], self.site_id)
        mujoco.mj_solveM(model, data, self._minv_jt_rows, jac)
        lam_inv = jac @ self._minv_jt_rows.T  # (6, 6) J M⁻¹ Jᵀ
        mass = np.zeros((self._n, self._n))
        mujoco.mj_fullM(model, mass, data.qM)
        a_p, a_o = self.task_maps(jac, lam_inv)
        self._held = (jac, a_p, a_o, mass - jac.T @ np.linalg.solve(lam_inv, jac))

    def held_torques(self) -> FloatArray:
        """The torques of the current errors, velocities and bias torques through the dynamics :meth:`hold` kept:
        τ = A_p F + A_o τ_ori + b(q, q̇) + P u, clipped to the actuator range, (n,)."""
        assert self._held is not None, "hold() first"
        jac, a_p, a_o, null = self._held
        qvel = self._qvel
        twist = jac @ qvel
        force, torque = self.wrench(self.goal_pos_world - self._site_pos, twist[:3],
                                    orientation_error(self.goal_ori_world, self._site_mat), twist[3:])
        u = self._kn * (self.initial_joint - self._qpos) - self._kvn * qvel
        tau = a_p @ force + a_o @ torque + self._bias + null @ u
        return self._clip_to_actuators(tau)

    def control_step(self, action: FloatArray, n_substeps: int) -> None:
        """One policy step of ``n_substeps`` physics substeps, as robosuite's controller runs them: ``mj_step1``, the
        goal from ``action`` (:meth:`set_goal`), then at every substep the torques of its state (after ``mj_step1``)
        and ``mj_step2`` (with ``hold_dynamics``, the dynamics of the first substep for all of them); the torques' time
        goes to ``clock.control``, the rest to ``clock.physics``."""
        model, data, clock = self.model, self.data, time.perf_counter
        start = clock()
        mujoco.mj_step1(model, data)
        self.set_goal(action)
        control = 0.0
        for i in range(n_substeps):
            if i > 0:
                mujoco.mj_step1(model, data)
            t = clock()
            if not self.hold_dynamics:
                self.apply()
            else:  # the dynamics of the policy step's first substep, the errors of this one
                if i == 0:
                    self.hold()
                data.ctrl[self.actuator_ids] = self.held_torques()
            control += clock() - t
            mujoco.mj_step2(model, data)
        self.clock.control += control
        self.clock.physics += clock() - start - control
