"""Simulation instability ends the episode and is flagged in info (non-finite state, penetration)."""

from __future__ import annotations

import numpy as np

from guapo_robosuite.environments import PegInHole, make_peg_in_hole


def _env() -> PegInHole:
    return make_peg_in_hole(use_wrist_camera=False, seed=0)


def test_a_normal_step_is_not_flagged() -> None:
    env = _env()
    env.reset()
    _, _, done, info = env.step(np.zeros(3))
    assert info["sim_unstable"] is None and not done
    env.close()


def test_non_finite_velocities_end_the_episode_and_are_flagged() -> None:
    env = _env()
    env.reset()
    env.sim.data._data.qvel[2] = np.nan
    _, _, done, info = env.step(np.zeros(3))
    assert done
    assert info["sim_unstable"] is not None
    assert "non-finite" in info["sim_unstable"] or "MuJoCo" in info["sim_unstable"]
    env.reset()  # the next episode starts clean
    _, _, done, info = env.step(np.zeros(3))
    assert info["sim_unstable"] is None and not done
    env.close()


def test_a_peg_through_the_floor_of_the_hole_is_penetration() -> None:
    env = _env()
    env.reset()
    tip = env.peg_tip_pos_world
    # put the box so that its hole floor sits 3 cm above the peg tip, with the tip inside the footprint
    floor_above_tip = 0.03
    box_z = tip[2] + floor_above_tip + env.config.hole_depth_m - env.config.box_height_m / 2
    env.set_box_pose(np.array([tip[0], tip[1], box_z]), 0.0)
    reason = env.instability()
    assert reason is not None and "penetration" in reason
    env.close()
