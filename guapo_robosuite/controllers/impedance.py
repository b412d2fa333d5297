"""A compliant Cartesian impedance controller: the stand-in for the paper's "impedance end-effector control" (§IV-B).

The paper drives the arm through RMPs with impedance control at the end effector. robosuite's OSC_POSITION
(:mod:`~guapo_robosuite.controllers.lean_osc`) is an *operational-space* controller: its force is Λ_p (kp e − kd ẋ),
so its Cartesian stiffness is Λ_p kp, whose off-diagonal terms push the tip sideways when it presses down on a
surface. This controller is a *Cartesian impedance* law with a diagonal (decoupled) stiffness: a force along one
world axis is produced only by an error along that axis, so pressing the peg onto the box top does not push it
across the top.

With x the reference-site position, R its orientation, J = [J_p; J_o] its Jacobian, M the joint-space inertia, b the
gravity and Coriolis torques, q0 the start joints and x_goal, R_goal the goal of the current policy step:

    e      = clip(x_goal − x, −c, c)                       (3,)   reference error, clipped per world axis
    F      = K e − D ẋ                                      (3,)   K = diag(stiffness), D = diag(damping)
    τ_ori  = K_o e_R(R_goal, R) − D_o ω                     (3,)   e_R as in robosuite's ``orientation_error``
    u      = k_n (q0 − q) − 2 √k_n q̇,  k_n = 10                     nullspace posture task (as robosuite's OSC)
    τ      = J_pᵀ F + J_oᵀ τ_ori + b(q, q̇) + Nᵀ M u,   N = I − M⁻¹ Jᵀ Λ J,  Λ = (J M⁻¹ Jᵀ)⁻¹

and Nᵀ M u = M u − Jᵀ Λ J u, as in the lean OSC. The clip bounds the static force the controller can exert along
each axis to K c (SERL's clipped reference error, Luo et al. 2024): a peg commanded into a surface presses with at
most K_z c_z, and sideways with at most K_xy c_xy. In free space the clip bounds the speed too, to about K c / D.

:class:`~guapo_robosuite.controllers.lean_impedance.LeanCartesianImpedance` computes these torques from MuJoCo's model
and data directly (the env's fast path);
:class:`~guapo_robosuite.environments.arm_control.CartesianImpedanceController` is the same law as a robosuite part
controller, computed from robosuite's own state, and ``tests/test_impedance.py`` checks that the two agree.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from guapo_robosuite.config import Config, sequences_as_tuples, setting

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class ImpedanceConfig(Config):
    """Gains and limits of the Cartesian impedance law (module docstring), world frame."""

    stiffness_n_per_m: tuple[float, float, float] = setting((3000.0, 3000.0, 3000.0), low=0.0, low_open=True)
    """K: translational stiffness along world x, y, z, newtons per metre (diagonal: decoupled axes)."""
    damping_ns_per_m: tuple[float, float, float] = setting((155.0, 155.0, 155.0), low=0.0)
    """D: translational damping along world x, y, z, newton-seconds per metre. About 2 √(K m) with m ≈ 2 kg, the
    Panda's end-effector mass over the workspace, is critically damped."""
    error_clip_m: tuple[float, float, float] = setting((0.007, 0.007, 0.01), low=0.0, low_open=True)
    """c: the reference error x_goal − x is clipped to [−c, c] per world axis, metres; K c is the largest static
    force along each axis (21 N sideways and 30 N down by default). The vertical bound must exceed μ times the
    sideways one, or a peg pushed against a wall of the hole by a sideways command sticks there by friction. The
    stiffness, not the clip, sets how closely the tip follows a small step against the arm's joint friction (a step
    of 0.3 mm is 0.9 N at the default K)."""
    rot_stiffness_nm_per_rad: float = setting(60.0, low=0.0)
    """K_o: rotational stiffness about every axis, newton-metres per radian (holds the peg upright)."""
    rot_damping_nms_per_rad: float = setting(4.0, low=0.0)
    """D_o: rotational damping, newton-metre-seconds per radian."""

    def __post_init__(self) -> None:
        sequences_as_tuples(self)  # reached by robosuite keyword arguments (``impedance={...}``) and JSON
        super().__post_init__()

    @property
    def max_force_n(self) -> FloatArray:
        """K c: the largest static force along each world axis, newtons, (3,)."""
        return np.asarray(self.stiffness_n_per_m) * np.asarray(self.error_clip_m)


class ImpedanceLaw:
    """The wrench of the module docstring for one :class:`ImpedanceConfig`, its gains held as arrays (built once per
    controller, evaluated at every physics substep)."""

    def __init__(self, config: ImpedanceConfig) -> None:
        self.config = config
        self._k = np.asarray(config.stiffness_n_per_m, dtype=np.float64)
        self._d = np.asarray(config.damping_ns_per_m, dtype=np.float64)
        self._c = np.asarray(config.error_clip_m, dtype=np.float64)
        self._minus_c = -self._c

    def wrench(self, pos_error_world: FloatArray, lin_vel_world: FloatArray, ori_error: FloatArray,
               ang_vel_world: FloatArray) -> tuple[FloatArray, FloatArray]:
        """(F, τ_ori), world frame, (3,) each: K clip(e, −c, c) − D ẋ and K_o e_R − D_o ω, with ``pos_error_world``
        e before the clip."""
        # np.clip's min(max(e, −c), c) without its dispatch (bit for bit the same: c > 0)
        force = self._k * np.minimum(np.maximum(pos_error_world, self._minus_c), self._c) - self._d * lin_vel_world
        cfg = self.config
        return force, cfg.rot_stiffness_nm_per_rad * ori_error - cfg.rot_damping_nms_per_rad * ang_vel_world


__all__ = ["ImpedanceConfig", "ImpedanceLaw"]
