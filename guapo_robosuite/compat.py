"""Every private name of a third-party library the package relies on, behind one function each.

torch, Stable-Baselines3, robosuite and MuJoCo's Python renderer keep these names private, so a new version may rename or remove them
without notice. The rest of the package calls the functions here instead, and ``tests/test_compat.py`` checks
each one against the installed versions (a version where one breaks fails there, naming it) and that no other
module reads the names. Subclass hooks that robosuite and SB3 document for overriding (``_load_model``,
``_setup_references``, ``_reset_internal``, ``_post_action``, ``ReplayBuffer._get_samples``) are their extension
interface, not listed here.

The libraries are imported inside the functions: this module imports nothing at load time but the standard library.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any, NamedTuple

#: The private attribute names wrapped here, by library (what ``tests/test_compat.py`` looks for elsewhere).
PRIVATE_NAMES: dict[str, tuple[str, ...]] = {
    "torch": ("_fused_adam_", "_foreach_add_", "_foreach_mul_", "_set_deterministic_algorithms"),
    "stable_baselines3": ("_n_updates", "_vec_normalize_env", "_update_learning_rate"),
    "robosuite": ("_model", "_data", "_render_context_offscreen", "_ref_joint_pos_indexes", "_ref_joint_vel_indexes",
                  "_ref_actuators_indexes_dict", "_get_observations"),
    "mujoco": ("_gl_context",),
}


# ------------------------------------------------------------------------------------------------
# torch
# ------------------------------------------------------------------------------------------------
def fused_adam_(
    params: Sequence[Any], grads: Sequence[Any], exp_avgs: Sequence[Any], exp_avg_sqs: Sequence[Any],
    steps: Sequence[Any], *, lr: float, beta1: float, beta2: float, weight_decay: float, eps: float,
) -> None:
    """One Adam step (no amsgrad, not maximising) of ``params`` in place by torch's fused kernel
    ``torch._fused_adam_``, on the optimiser's state tensors; ``steps`` must already count this step."""
    import torch

    torch._fused_adam_(
        list(params), list(grads), list(exp_avgs), list(exp_avg_sqs), [], list(steps),
        amsgrad=False, lr=lr, beta1=beta1, beta2=beta2, weight_decay=weight_decay, eps=eps, maximize=False,
        grad_scale=None, found_inf=None,
    )  # fmt: skip


def foreach_add_(tensors: Sequence[Any], other: Any, alpha: float = 1.0) -> None:
    """``t += alpha * o`` for each tensor ``t`` and the matching ``o`` of ``other`` (a list, or one scalar for all),
    in one ``torch._foreach_add_`` call."""
    import torch

    if isinstance(other, int | float):
        torch._foreach_add_(list(tensors), other)
    else:
        torch._foreach_add_(list(tensors), list(other), alpha=alpha)


def foreach_mul_(tensors: Sequence[Any], scalar: float) -> None:
    """``t *= scalar`` for each tensor ``t``, in one ``torch._foreach_mul_`` call."""
    import torch

    torch._foreach_mul_(list(tensors), scalar)


def set_deterministic_kernels(mode: bool) -> None:
    """Turn torch's deterministic kernels on or off through the setter ``torch.use_deterministic_algorithms`` ends in
    (``torch._C._set_deterministic_algorithms``), which does not import TorchInductor (about 2 s); a torch without
    that setter gets the public call."""
    import torch

    setter = getattr(torch._C, "_set_deterministic_algorithms", None)
    if setter is None:
        torch.use_deterministic_algorithms(mode)
    else:
        setter(mode, warn_only=False)


# ------------------------------------------------------------------------------------------------
# Stable-Baselines3
# ------------------------------------------------------------------------------------------------
def n_updates(model: Any) -> int:
    """The gradient updates an SB3 off-policy model has made (``model._n_updates``, logged as train/n_updates)."""
    return int(model._n_updates)


def set_n_updates(model: Any, count: int) -> None:
    """Set the gradient-update count of an SB3 model (its own ``train`` adds its steps to it; a checkpoint restores it)."""
    model._n_updates = int(count)


def vec_normalize_env(model: Any) -> Any:
    """The ``VecNormalize`` wrapper of an SB3 model's env, or None (``model._vec_normalize_env``)."""
    return model._vec_normalize_env


def update_learning_rate(model: Any, optimizers: Sequence[Any]) -> None:
    """Set each optimiser's learning rate from the model's schedule and log it, as SB3's ``train`` does first
    (``model._update_learning_rate``)."""
    model._update_learning_rate(list(optimizers))


# ------------------------------------------------------------------------------------------------
# robosuite
# ------------------------------------------------------------------------------------------------
def mj_model(sim: Any) -> Any:
    """The raw ``mujoco.MjModel`` behind robosuite's ``MjSim`` (``sim.model._model``)."""
    return sim.model._model


def mj_data(sim: Any) -> Any:
    """The raw ``mujoco.MjData`` behind robosuite's ``MjSim`` (``sim.data._data``)."""
    return sim.data._data


def offscreen_render_context(sim: Any) -> Any:
    """robosuite's off-screen render context of ``sim`` (``sim._render_context_offscreen``), or None before one
    is made."""
    return sim._render_context_offscreen


def set_offscreen_render_context(sim: Any, context: Any) -> None:
    """Install ``context`` as ``sim``'s off-screen render context (robosuite renders every camera through it)."""
    sim._render_context_offscreen = context


class ArmIndexes(NamedTuple):
    """Where one robosuite arm's joints and actuators sit in MuJoCo's arrays."""

    joint_pos: list[int]
    """Indices of its joint angles in ``qpos``."""
    joint_vel: list[int]
    """Indices of its joint velocities in ``qvel``."""
    actuators: list[int]
    """Indices of its (right) arm actuators in ``ctrl``."""


def arm_indexes(robot: Any) -> ArmIndexes:
    """The qpos, qvel and ctrl indices of a robosuite robot's (right) arm (its ``_ref_*`` lists)."""
    return ArmIndexes([int(i) for i in robot._ref_joint_pos_indexes], [int(i) for i in robot._ref_joint_vel_indexes],
                      [int(i) for i in robot._ref_actuators_indexes_dict["right"]])


def fresh_observations(env: Any) -> dict[str, Any]:
    """A robosuite env's observations of its current state, recomputed now (``env._get_observations(force_update=
    True)``: after the state was changed outside ``step``, e.g. the box moved)."""
    return dict(env._get_observations(force_update=True))


# ------------------------------------------------------------------------------------------------
# mujoco (its Python renderer)
# ------------------------------------------------------------------------------------------------
def forget_gl_context(renderer: Any) -> None:
    """Drop a ``mujoco.Renderer``'s GL context without freeing it (``renderer._gl_context``, its EGL handle set to
    None): for a context whose EGL display was terminated, which took the context with it; closing the renderer
    then frees only its ``MjrContext``, and neither its ``close`` nor the garbage collector tries the context again."""
    gl = renderer._gl_context
    if gl is not None:
        if hasattr(gl, "_context"):
            gl._context = None  # mujoco.egl.GLContext.free() destroys nothing once this is None
        renderer._gl_context = None


__all__ = [
    "PRIVATE_NAMES", "ArmIndexes", "arm_indexes", "foreach_add_", "foreach_mul_", "fresh_observations",
    "forget_gl_context", "fused_adam_", "mj_data", "mj_model", "n_updates", "offscreen_render_context", "set_deterministic_kernels",
    "set_n_updates", "set_offscreen_render_context", "update_learning_rate", "vec_normalize_env",
]
