"""Cheaper per-step work (issue 32), each the same result or a named option: the wrist camera's task view
(``wrist_view_geoms``), perception without the workspace frame for the simulated detector, and the controller's
dynamics once per policy step (``controller_dynamics``), with how far it drifts from robosuite's controller."""

from __future__ import annotations

import os
import subprocess
import sys

import mujoco
import numpy as np
import pytest

from guapo_robosuite.environments import make_peg_in_hole
from guapo_robosuite.environments.cameras import WRIST_CAMERA
from guapo_robosuite.environments.config import PegInHoleConfig
from guapo_robosuite.environments.perception import EnvPerception
from guapo_robosuite.errors import ConfigError


def _geom(env, name: str) -> int:
    return int(mujoco.mj_name2id(env.sim.model._model, mujoco.mjtObj.mjOBJ_GEOM, name))


def test_the_task_view_draws_only_the_peg_box_table_top_and_floor_and_changes_few_pixels() -> None:
    # the loose tier's start: the frames the shipped β-VAE was trained on
    scene, task = make_peg_in_hole(seed=0, task="loose"), make_peg_in_hole(seed=0, task="loose", wrist_view_geoms="task")
    try:
        scene.reset(), task.reset()
        renderer = task._renderer(WRIST_CAMERA, 64, 64)
        hidden = set(renderer.hidden_geoms.tolist())
        assert _geom(task, "fixed_mount0_pedestal_vis") in hidden and _geom(task, "table_leg1_visual") in hidden
        model = task.sim.model._model
        kept = {g for g in range(model.ngeom) if int(model.geom_bodyid[g]) in (task.box_body_id, task.peg_body_id)}
        assert kept and not kept & hidden and _geom(task, "table_visual") not in hidden and _geom(task, "floor") not in hidden
        groups = model.geom_group.copy()
        rng = np.random.default_rng(1)
        differing = []
        for _ in range(40):
            a = rng.uniform(-1, 1, 3)
            scene.step(a), task.step(a)
            s, t = scene.render_wrist(), task.render_wrist()
            differing.append(np.mean(np.any(s != t, axis=2)))
        np.testing.assert_array_equal(model.geom_group, groups)  # the hidden geoms' groups are put back
        assert np.mean(differing) < 0.02, differing  # the same view but for the mount's and legs' few pixels
        np.testing.assert_array_equal(scene.peg_tip_pos_world, task.peg_tip_pos_world)  # the physics is the same
    finally:
        for e in (scene, task):
            e.close_renderers()
            e.close()
    with pytest.raises(ConfigError, match="wrist_view_geoms"):
        PegInHoleConfig(wrist_view_geoms="robot")


def test_simulated_perception_reads_no_pixel_so_the_workspace_frame_is_not_drawn(env) -> None:
    env.reset()
    estimates = []
    for render in (False, True):
        perception = EnvPerception(env, "simulated", seed=4)
        view = None if not render else env.global_view()  # the rendered frame, as before
        estimates.append(perception.estimate(env, view))
        if not render:
            assert env._global_renderer is None  # nothing drew the workspace camera
    a, b = estimates
    np.testing.assert_array_equal(a.hole_samples_world, b.hole_samples_world)
    np.testing.assert_array_equal(a.mu_hole_world, b.mu_hole_world)


def _one_step_tip_error_mm(controller: str, dynamics: str, steps: int = 40) -> np.ndarray:
    """From robosuite's own controller's states along a random rollout, one policy step of the lean path with
    ``dynamics``: its tip's distance to robosuite's tip after the same action, mm, per step."""
    ref = make_peg_in_hole(seed=0, use_wrist_camera=False, controller=controller, lean_control=False)
    lean = make_peg_in_hole(seed=0, use_wrist_camera=False, controller=controller, controller_dynamics=dynamics)
    try:
        ref.reset(), lean.reset()
        rng = np.random.default_rng(2)
        errors = []
        for _ in range(steps):
            a = rng.uniform(-1, 1, 3)
            lean.sim.set_state_from_flattened(ref.sim.get_state().flatten())
            lean.sim.forward()
            ref.step(a), lean.step(a)
            errors.append(1e3 * np.linalg.norm(lean.peg_tip_pos_world - ref.peg_tip_pos_world))
            if ref.done or lean.done:
                break
        return np.array(errors)
    finally:
        ref.close(), lean.close()


@pytest.mark.parametrize("controller", ["osc", "impedance"])
def test_dynamics_once_per_control_step_drifts_little_from_robosuites_controller(controller: str) -> None:
    exact = _one_step_tip_error_mm(controller, "substep")
    held = _one_step_tip_error_mm(controller, "control_step")
    assert len(held) == len(exact) >= 20
    # the dynamics of the step's first substep for its 25: the tip ends within 0.05 mm of robosuite's in most steps
    # (seen: median 0.02 mm for OSC, 0.007 mm for impedance) and never much further than the exact lean path's
    assert np.median(held) < 0.05 and np.median(exact) < 1e-3, (np.median(held), np.median(exact))
    assert np.max(held) <= np.max(exact) + 0.1, (np.max(held), np.max(exact))
    assert np.max(held) > 1e-6  # it is an approximation: not the same torques
    with pytest.raises(ConfigError, match="controller_dynamics"):
        PegInHoleConfig(controller_dynamics="never")


def test_the_package_has_llvmpipe_draw_in_the_calling_thread_unless_told() -> None:
    """Two study workers would otherwise run a raster thread per core each, beside torch and MuJoCo."""
    env = {k: v for k, v in os.environ.items() if k != "LP_NUM_THREADS"}
    code = "import os, guapo_robosuite; print(os.environ['LP_NUM_THREADS'])"
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, check=True).stdout
    assert out.strip() == "0"
    told = subprocess.run([sys.executable, "-c", code], env={**env, "LP_NUM_THREADS": "2"}, capture_output=True,
                          text=True, check=True).stdout
    assert told.strip() == "2"
