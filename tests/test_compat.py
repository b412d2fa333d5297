"""The compatibility module (``guapo_robosuite.compat``): each private third-party name it wraps still does what the
package relies on, on the installed torch, Stable-Baselines3 and robosuite; and no other module reads those names.

A library version that renames or changes one of them fails here, on the function that wraps it.
"""

from __future__ import annotations

import ast
from pathlib import Path

import mujoco
import numpy as np
import pytest
import torch

import guapo_robosuite  # noqa: F401  (registers PegInHole)
from guapo_robosuite import compat
from guapo_robosuite.environments.peg_in_hole import PegInHole
from guapo_robosuite.keys import JOINT_POS_KEY, PEG_TIP_KEY
from guapo_robosuite.sac.logger import silent_logger

REPO = Path(__file__).resolve().parents[1]


def private_reads(source: str) -> list[str]:
    """``line: name`` for each attribute in :data:`compat.PRIVATE_NAMES` read off anything but ``self``."""
    names = {n for group in compat.PRIVATE_NAMES.values() for n in group}
    found = []
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.Attribute) and node.attr in names:
            if not (isinstance(node.value, ast.Name) and node.value.id == "self"):
                found.append(f"{node.lineno}: {node.attr}")
    return found


def test_no_module_but_compat_reads_a_wrapped_private_name() -> None:
    found = {}
    for path in sorted((REPO / "guapo_robosuite").rglob("*.py")):
        if path.name != "compat.py" and (reads := private_reads(path.read_text())):
            found[str(path.relative_to(REPO))] = reads
    assert found == {}
    assert private_reads("m = env.sim.model._model\nself._model = None\ntorch._fused_adam_(x)\n") == [
        "1: _model", "3: _fused_adam_"]


def test_fused_adam_and_foreach_match_torchs_reference_adam() -> None:
    torch.manual_seed(0)
    params = [torch.randn(4, 3), torch.randn(3)]
    grads = [torch.randn(4, 3), torch.randn(3)]
    ref = [p.clone().requires_grad_(True) for p in params]
    opt = torch.optim.Adam(ref, lr=1e-2, foreach=False)
    for p, g in zip(ref, grads):
        p.grad = g.clone()
    opt.step()
    mine = [p.clone() for p in params]
    exp_avgs, exp_avg_sqs = [torch.zeros_like(p) for p in mine], [torch.zeros_like(p) for p in mine]
    steps = [torch.tensor(0.0) for _ in mine]
    compat.foreach_add_(steps, 1)
    compat.fused_adam_(mine, grads, exp_avgs, exp_avg_sqs, steps, lr=1e-2, beta1=0.9, beta2=0.999,
                       weight_decay=0.0, eps=1e-8)
    for a, b in zip(mine, ref):
        torch.testing.assert_close(a, b.detach(), rtol=0, atol=1e-7)
    assert [float(s) for s in steps] == [1.0, 1.0]
    target = [torch.ones(2), torch.full((2,), 2.0)]
    compat.foreach_mul_(target, 0.5)
    compat.foreach_add_(target, [torch.ones(2), torch.ones(2)], alpha=2.0)
    torch.testing.assert_close(target, [torch.full((2,), 2.5), torch.full((2,), 3.0)])


def test_deterministic_kernels_toggle_torchs_flag() -> None:
    before = torch.are_deterministic_algorithms_enabled()
    try:
        compat.set_deterministic_kernels(not before)
        assert torch.are_deterministic_algorithms_enabled() is (not before)
    finally:
        compat.set_deterministic_kernels(before)
    assert torch.are_deterministic_algorithms_enabled() is before


def test_sb3_update_count_normaliser_and_learning_rate() -> None:
    from stable_baselines3 import SAC

    model = SAC("MlpPolicy", "Pendulum-v1", learning_rate=lambda progress: 1e-3 * progress, learning_starts=0,
                batch_size=8, seed=0, device="cpu")
    assert compat.n_updates(model) == 0 and compat.vec_normalize_env(model) is None
    model.set_logger(silent_logger())
    model.learn(16)  # SB3's own train counts its updates in the same attribute
    assert compat.n_updates(model) > 0
    compat.set_n_updates(model, 5)
    assert compat.n_updates(model) == 5
    model._current_progress_remaining = 0.5  # noqa: SLF001  (the schedule's input, which learn() sets)
    compat.update_learning_rate(model, [model.actor.optimizer])
    assert model.actor.optimizer.param_groups[0]["lr"] == pytest.approx(5e-4)


def test_robosuite_sim_render_context_arm_indexes_and_observations(env: PegInHole) -> None:
    env.reseed(0)
    env.reset()
    model, data = compat.mj_model(env.sim), compat.mj_data(env.sim)
    assert isinstance(model, mujoco.MjModel) and isinstance(data, mujoco.MjData)
    idx = compat.arm_indexes(env.robots[0])
    assert len(idx.joint_pos) == len(idx.joint_vel) == len(idx.actuators) == env.arm_spec.n_joints
    obs = compat.fresh_observations(env)
    np.testing.assert_allclose(obs[JOINT_POS_KEY], data.qpos[idx.joint_pos])
    np.testing.assert_allclose(obs[PEG_TIP_KEY], env.peg_tip_pos_world)
    context = compat.offscreen_render_context(env.sim)
    try:
        compat.set_offscreen_render_context(env.sim, None)
        assert compat.offscreen_render_context(env.sim) is None
    finally:
        compat.set_offscreen_render_context(env.sim, context)
    assert compat.offscreen_render_context(env.sim) is context


def test_mujoco_renderer_forgets_its_gl_context_and_closes_the_rest() -> None:
    """``forget_gl_context`` finds the GL context where this MuJoCo keeps it: after it the renderer holds none, the
    context's own free destroys nothing, and the renderer still closes (its MjrContext)."""
    from guapo_robosuite.environments.gl_backend import renderer_with_backend

    renderer = renderer_with_backend(mujoco.MjModel.from_xml_string("<mujoco><worldbody/></mujoco>"), 16, 16)
    gl = renderer._gl_context
    assert gl is not None
    handle = getattr(gl, "_context", None)
    compat.forget_gl_context(renderer)
    assert renderer._gl_context is None and getattr(gl, "_context", None) is None
    renderer.close()
    if handle is not None:  # give the context back to its owner, which frees it here rather than leaking it
        gl._context = handle
    gl.free()
