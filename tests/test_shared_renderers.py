"""The camera renderers of one process share a render context per model's render assets and image size
(guapo_robosuite/environments/shared_renderers.py): real PegInHole envs, real EGL frames."""

from __future__ import annotations

import copy
import os
from collections.abc import Iterator

import numpy as np
import pytest

from guapo_robosuite.compat import mj_model
from guapo_robosuite.environments import rendering
from guapo_robosuite.environments.make import make_peg_in_hole
from guapo_robosuite.environments.shared_renderers import SharedRenderers, render_assets_key
from guapo_robosuite.environments.tasks import task_config


@pytest.fixture
def pool(monkeypatch: pytest.MonkeyPatch) -> Iterator[SharedRenderers]:
    """A private pool in place of the process's, closed after the test."""
    private = SharedRenderers()
    monkeypatch.setattr(rendering, "SHARED", private)
    yield private
    private.close_all()


def _frames(env) -> tuple[np.ndarray, np.ndarray]:
    return env.render_wrist().copy(), env.render_global().copy()


def test_envs_of_one_task_share_a_context_and_draw_what_a_fresh_context_draws(pool: SharedRenderers) -> None:
    """Two envs of one task, their boxes at different poses, make one context per view (wrist, lean; global, full);
    each env's frames through the shared context equal those of a context made for it alone."""
    first, second = (make_peg_in_hole(seed=s, box_placement="random") for s in (1, 2))
    try:
        first.reset(), second.reset()
        assert not np.allclose(first.box_pos_world, second.box_pos_world, atol=1e-3)  # two different scenes
        wrist_a, global_a = _frames(first)
        wrist_b, global_b = _frames(second)
        assert pool.made == 2  # one lean wrist context and one full global context for both envs
        assert not np.array_equal(wrist_a, wrist_b) and not np.array_equal(global_a, global_b)
        alone = SharedRenderers()
        rendering.SHARED = alone  # restored by the fixture's monkeypatch
        second.close_renderers()
        assert np.array_equal(second.render_wrist(), wrist_b) and np.array_equal(second.render_global(), global_b)
        assert alone.made == 2
        alone.close_all()
        rendering.SHARED = pool
        assert np.array_equal(first.render_wrist(), wrist_a)  # the first env still draws its own scene
    finally:
        first.close(), second.close()


def test_a_closed_env_leaves_its_context_for_the_next_and_the_pool_keeps_only_a_few(pool: SharedRenderers) -> None:
    env = make_peg_in_hole(seed=3)
    env.reset()
    env.render_wrist()
    env.close()
    again = make_peg_in_hole(seed=4)
    try:
        again.reset()
        again.render_wrist()
        assert pool.made == 1  # the closed env's context drew the new env's frame
        for size in (16, 24, 32, 40):  # four sizes, four contexts; once unleased, only idle_limit of them stay
            key, _ = pool.acquire(mj_model(again.sim), size, size, lean=True)
            pool.release(key)
        assert pool.made == 5 and pool.held() == 1 + pool.idle_limit  # the env's own lease, and the idle ones
    finally:
        again.close()
    assert pool.held() == pool.idle_limit


def test_the_key_changes_with_every_render_asset_and_not_with_the_pose() -> None:
    env = make_peg_in_hole(seed=5, box_placement="random")
    try:
        env.reset()
        model = mj_model(env.sim)
        key = render_assets_key(model)
        moved = copy.copy(model)
        moved.body_pos[:] += 0.01  # a pose: drawn from MjData, not held by the context
        assert render_assets_key(moved) == key
        for change in (lambda m: m.tex_data.__setitem__(0, m.tex_data[0] ^ 1),
                       lambda m: m.mesh_vert.__setitem__((0, 0), m.mesh_vert[0, 0] + 1e-3),
                       lambda m: setattr(m.vis.global_, "offwidth", m.vis.global_.offwidth + 1),
                       lambda m: setattr(m.vis.quality, "shadowsize", 512),
                       lambda m: m.geom_size.__setitem__((0, 0), m.geom_size[0, 0] + 1.0)):
            changed = copy.copy(model)
            change(changed)
            assert render_assets_key(changed) != key
        other_task = make_peg_in_hole(task_config("tight"), seed=5)
        try:
            other_task.reset()
            assert render_assets_key(mj_model(other_task.sim)) != key  # another hole: other meshes or sizes
        finally:
            other_task.close()
    finally:
        env.close()


def test_a_forked_child_forgets_the_parents_contexts_without_closing_them(pool: SharedRenderers) -> None:
    """In a child forked after the parent rendered, the pool starts empty and keeps the parent's renderers referenced
    (their destructors would free the parent's EGL contexts from the child); the parent's still draw after."""
    env = make_peg_in_hole(seed=6)
    try:
        env.reset()
        frame = env.render_wrist().copy()
        pid = os.fork()
        if pid == 0:  # the child: no EGL call at all, only the pool's bookkeeping
            pool.close_all()
            os._exit(0 if pool.held() == 0 and len(pool._inherited) == 1 else 1)
        _, status = os.waitpid(pid, 0)
        assert os.waitstatus_to_exitcode(status) == 0
        assert pool.held() == 1 and np.array_equal(env.render_wrist(), frame)
    finally:
        env.close()
