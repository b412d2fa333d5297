"""The task tiers (environments/tasks.py): the presets through robosuite.make, gymnasium and field overrides, and the
contact physics that must hold at every tier's clearance."""

from __future__ import annotations

from collections.abc import Iterator

import gymnasium
import mujoco
import numpy as np
import pytest
import robosuite

import guapo_robosuite  # noqa: F401  (registers PegInHole)
from guapo_robosuite.controllers.impedance import ImpedanceConfig
from guapo_robosuite.environments import PegInHole, PegInHoleConfig, make_peg_in_hole
from guapo_robosuite.environments.tasks import DEFAULT_TASK, TASK_NAMES, TASKS, task_config, task_name_of
from guapo_robosuite.errors import ConfigError
from tests.conftest import drive_tip_to

#: Deepest penetration allowed into a wall of the hole (a contact whose normal is within 45 degrees of horizontal),
#: metres: a fifth of the tight tier's play per side, so that the play is real.
LATERAL_PENETRATION_TOL_M = 1e-4
#: Deepest penetration allowed into a horizontal face, metres. The peg's bottom edge pressed onto the box top with
#: the impedance law's full 30 N sinks 0.1-0.4 mm into MuJoCo's soft contact (measured on the tight tier).
VERTICAL_PENETRATION_TOL_M = 5e-4
#: The largest contact force an aligned peg may need to enter, newtons ("a moderate force").
MODERATE_FORCE_N = 30.0


def _play_per_side_m(config: PegInHoleConfig) -> float:
    return config.clearance_m / 2


def _peg_contacts(env: PegInHole) -> list[tuple[float, float, bool]]:
    """(penetration distance, normal force, whether the normal is within 45 degrees of vertical) of every contact of
    the peg, metres and newtons."""
    m, d = env.sim.model._model, env.sim.data._data
    out = []
    for i in range(d.ncon):
        c = d.contact[i]
        if env.peg_body_id in (int(m.geom_bodyid[c.geom1]), int(m.geom_bodyid[c.geom2])):
            f = np.zeros(6)
            mujoco.mj_contactForce(m, d, i, f)
            out.append((float(c.dist), abs(float(f[0])), abs(float(c.frame[2])) > np.sqrt(0.5)))
    return out


@pytest.fixture(scope="module", params=TASK_NAMES)
def tier_env(request: pytest.FixtureRequest) -> Iterator[PegInHole]:
    env = make_peg_in_hole(task=request.param, seed=3, use_wrist_camera=False, has_offscreen_renderer=False,
                           init_qpos_noise_rad=0.0, ignore_done=True, horizon=5000)
    yield env
    env.close()


def _above(env: PegInHole, offset_xy: np.ndarray, height_m: float) -> np.ndarray:
    return env.hole_pos_world + env.T_world_box[:3, :3] @ np.array([offset_xy[0], offset_xy[1], height_m])


def _servo(env: PegInHole, target_world: np.ndarray, steps: int, gain: float = 1.0) -> None:
    """Steps of Δx = gain (target − tip), its horizontal and vertical parts each at most 1 mm long with the
    impedance law and 5 mm with OSC (whose force for a 1 mm step, Λ kp · 1 mm, does not overcome the joints'
    friction). Capping them apart keeps the horizontal correction whole while the tip descends: every step's goal
    is the current position plus Δx (robosuite's delta input), so a correction scaled down by the descent would let
    the tip drift."""
    max_step_m = 0.001 if env.config.controller == "impedance" else 0.005
    for _ in range(steps):
        d = gain * (np.asarray(target_world) - env.peg_tip_pos_world)
        n_xy = float(np.linalg.norm(d[:2]))
        if n_xy > max_step_m:
            d[:2] *= max_step_m / n_xy
        d[2] = float(np.clip(d[2], -max_step_m, max_step_m))
        env.step(d / env.config.action_scale_m)


def _hover(env: PegInHole, offset_xy: np.ndarray, tolerance_m: float | None = None) -> None:
    """Reset, then hold the tip 5 mm above the opening at ``offset_xy`` (box frame), to within ``tolerance_m``
    horizontally (default 0.3 of the play). The env is reseeded first, so that the box pose does not depend on which
    tests ran before on this worker."""
    env.reseed(3)
    env.reset()
    drive_tip_to(env, _above(env, offset_xy, 0.05), steps=200, gain=0.5)
    target = _above(env, offset_xy, 0.005)
    for _ in range(10):
        _servo(env, target, steps=20)
        if np.linalg.norm(env.peg_tip_pos_world[:2] - target[:2]) < (tolerance_m or 0.3 * _play_per_side_m(env.config)):
            return
    raise AssertionError(f"could not hover at {offset_xy}: tip {env.peg_tip_pos_world - target}")


def test_contact_margins_are_below_the_play(tier_env: PegInHole) -> None:
    m = tier_env.sim.model._model
    play = _play_per_side_m(tier_env.config)
    for g in range(m.ngeom):
        if m.geom_contype[g] or m.geom_conaffinity[g]:
            body = int(m.geom_bodyid[g])
            if body in (tier_env.peg_body_id, tier_env.box_body_id):
                assert m.geom_margin[g] < 0.5 * play, (mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_GEOM, g), play)


def test_a_peg_offset_by_twice_the_play_cannot_enter(tier_env: PegInHole) -> None:
    env = tier_env
    capture = _play_per_side_m(env.config) + env.config.chamfer_m  # the widest offset the rim lets in
    offset = np.array([2 * capture, 0.0])
    _hover(env, offset)
    _servo(env, _above(env, offset, -0.03), steps=100)
    assert env.peg_tip_pos_world[2] > env.hole_pos_world[2] - 0.001, "the peg must rest on the rim"
    assert not env._check_success()


def test_an_aligned_upright_peg_enters_under_a_moderate_force(tier_env: PegInHole) -> None:
    env = tier_env
    _hover(env, np.zeros(2))
    worst_force = 0.0
    for _ in range(200):
        _servo(env, _above(env, np.zeros(2), -0.05), steps=1)
        worst_force = max([worst_force] + [f for _, f, _ in _peg_contacts(env)])
        if env._check_success():
            break
    assert env._check_success(), f"tip {env.peg_tip_pos_world - env.hole_pos_world} after 200 steps"
    assert worst_force < MODERATE_FORCE_N


def test_pressing_for_1000_steps_neither_penetrates_nor_explodes(tier_env: PegInHole) -> None:
    """Pressed down full scale beside the hole and then in it for 1000 steps in all: no wall contact deeper than
    :data:`LATERAL_PENETRATION_TOL_M`, no face contact deeper than :data:`VERTICAL_PENETRATION_TOL_M`, a finite state
    and no instability flag."""
    env = tier_env
    deepest = {True: 0.0, False: 0.0}  # vertical normal: deepest distance
    for offset, steps in ((np.array([0.045, 0.0]), 500), (np.zeros(2), 500)):
        _hover(env, offset, tolerance_m=None if np.linalg.norm(offset) == 0.0 else 0.002)
        for _ in range(steps):
            if np.linalg.norm(offset) == 0.0:
                _servo(env, _above(env, offset, -0.07), steps=1)
            else:
                env.step(np.array([0.0, 0.0, -1.0]))
            assert env.instability() is None
            for dist, _, vertical in _peg_contacts(env):
                deepest[vertical] = min(deepest[vertical], dist)
        assert np.all(np.isfinite(env.sim.data.qpos)) and np.all(np.isfinite(env.sim.data.qvel))
    assert deepest[False] > -LATERAL_PENETRATION_TOL_M, f"into a wall {-deepest[False] * 1e3:.3f} mm"
    assert deepest[True] > -VERTICAL_PENETRATION_TOL_M, f"into a face {-deepest[True] * 1e3:.3f} mm"


def test_tiers_through_robosuite_make_gymnasium_and_field_overrides() -> None:
    env = robosuite.make("PegInHole", task="tight", has_offscreen_renderer=False, use_wrist_camera=False)
    try:
        assert env.config == task_config("tight", use_wrist_camera=False)
        assert task_name_of(env.config) == "tight"
        assert env.config.clearance_m == pytest.approx(0.001)
    finally:
        env.close()
    env = robosuite.make("PegInHole", task="snug", contact_friction=0.5, has_offscreen_renderer=False,
                         use_wrist_camera=False)
    try:
        assert env.config == task_config("snug", contact_friction=0.5, use_wrist_camera=False)
        assert task_name_of(env.config) == "custom"
    finally:
        env.close()
    genv = gymnasium.make("guapo_robosuite/PegInHole-v0", task="paper", has_offscreen_renderer=False, render_mode=None,
                          use_wrist_camera=False, horizon=5)
    try:
        config = genv.unwrapped.env.config
        assert task_name_of(config) == "paper" and config.horizon == 5
    finally:
        genv.close()
    assert task_name_of(PegInHoleConfig()) == DEFAULT_TASK
    assert task_name_of(PegInHoleConfig(horizon=7)) == DEFAULT_TASK, "a horizon does not change the task"


def test_a_nested_change_applies_to_the_tiers_own_nested_config() -> None:
    """``impedance={...}`` on a tier changes the named gains of the tier's impedance, not of the defaults' (tight's
    vertical clip stays 6 mm), through task_config and robosuite.make alike."""
    stiffer = {"stiffness_n_per_m": (6000.0, 6000.0, 3000.0)}
    expected = task_config("tight").impedance.replace(**stiffer)
    assert expected.error_clip_m == (0.007, 0.007, 0.006) != PegInHoleConfig().impedance.error_clip_m
    assert task_config("tight", impedance=stiffer).impedance == expected
    env = robosuite.make("PegInHole", task="tight", impedance=stiffer, has_offscreen_renderer=False,
                         use_wrist_camera=False)
    try:
        assert env.config.impedance == expected and task_name_of(env.config) == "custom"
    finally:
        env.close()


def test_unknown_or_doubled_tiers_are_refused_by_name() -> None:
    with pytest.raises(ConfigError, match=r"unknown task 'tighter'; choose one of \['loose', 'paper', 'snug', 'tight'\]"):
        robosuite.make("PegInHole", task="tighter")
    with pytest.raises(ConfigError, match="task='tight' and task_config both give the task"):
        robosuite.make("PegInHole", task="tight", task_config=PegInHoleConfig())


def test_the_paper_tier_is_the_default_and_the_loose_tier_is_the_committed_studies_task() -> None:
    assert DEFAULT_TASK == "paper" and TASKS["paper"].config() == PegInHoleConfig()
    assert dict(TASKS["paper"].fields) == {}, "the defaults are declared once, in PegInHoleConfig"
    loose = TASKS["loose"].config()  # the task every committed study and every record without a task ran on
    assert (loose.hole_width_m, loose.chamfer_m, loose.contact_friction, loose.peg_contact_margin_m) == (
        0.030, 0.0025, 0.3, 0.001)
    assert (loose.controller, loose.attractor_xy_align_tol_m, loose.attractor_xy_release_tol_m) == ("osc", 0.004, None)
    assert (loose.scripted_noise_std_m, loose.start_hand_pos_world, loose.impedance) == (0.025, None, ImpedanceConfig())
    for name in ("snug", "tight"):  # they keep loose's friction and random actions where the defaults changed
        tier = task_config(name)
        assert (tier.contact_friction, tier.scripted_noise_std_m, tier.controller) == (0.3, 0.025, "impedance")
        assert tier.start_hand_pos_world == PegInHoleConfig().start_hand_pos_world  # the far start
    assert task_config("snug").impedance == ImpedanceConfig()


def test_every_tier_names_its_play() -> None:
    plays = [round(_play_per_side_m(task_config(n)) * 1e3, 3) for n in TASK_NAMES]
    assert plays == [3.0, 2.0, 1.0, 0.5]
    for name in TASK_NAMES:
        assert f"{plays[TASK_NAMES.index(name)]:g} mm of play per side" in TASKS[name].summary
