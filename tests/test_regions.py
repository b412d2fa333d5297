"""Region maths: S_g, S_u and Ŝ_u as boxes with contains()."""

from __future__ import annotations

import numpy as np
import pytest

from guapo_robosuite.errors import ConfigError
from guapo_robosuite.geometry.regions import BoxRegion


def test_contains_point_and_batch() -> None:
    r = BoxRegion(np.array([1.0, 2.0, 3.0]), np.array([0.1, 0.2, 0.3]))
    assert r.contains([1.0, 2.0, 3.0])
    assert r.contains([1.0999, 2.1999, 3.2999])
    assert not r.contains([1.11, 2.0, 3.0])
    mask = r.contains(np.array([[1.0, 2.0, 3.0], [0.0, 0.0, 0.0], [1.05, 1.85, 2.75]]))
    assert mask.tolist() == [True, False, True]


def test_yaw_rotates_the_box() -> None:
    r = BoxRegion(np.zeros(3), np.array([0.2, 0.01, 0.01]), yaw_rad=np.pi / 2)
    assert r.contains([0.0, 0.15, 0.0])
    assert not r.contains([0.15, 0.0, 0.0])
    corners = r.corners_world()
    assert corners.shape == (8, 3)
    assert np.all(r.contains(corners))


def test_widened_volume_and_containment() -> None:
    s_u = BoxRegion(np.zeros(3), np.array([0.03, 0.03, 0.05]), name="S_u")
    hat = s_u.moved_to([0.01, -0.02, 0.0]).widened([0.02, 0.025, 0.0])
    assert hat.volume_m3 == pytest.approx(8 * 0.05 * 0.055 * 0.05)
    assert hat.contains_region(s_u)
    assert not s_u.moved_to([0.05, 0.0, 0.0]).widened(0.01).contains_region(s_u)
    assert s_u.volume_m3 == pytest.approx(8 * 0.03 * 0.03 * 0.05)


@pytest.mark.parametrize(
    "center, half, message",
    [
        ([0, 0], [1, 1, 1], "center_world"),
        ([0, 0, np.nan], [1, 1, 1], "center_world"),
        ([0, 0, 0], [1, -1, 1], "half_extents_m"),
        ([0, 0, 0], [1, 0, 1], "half_extents_m"),
    ],
)
def test_bad_regions_name_the_argument(center: list, half: list, message: str) -> None:
    with pytest.raises(ConfigError, match=message):
        BoxRegion(np.asarray(center, dtype=float), np.asarray(half, dtype=float))


def test_env_regions_nest(env_no_camera) -> None:  # type: ignore[no-untyped-def]
    env = env_no_camera
    env.reset()
    s_g, s_u = env.S_g, env.S_u
    # S_u holds every tip position inside the hole (the peg's lateral play about the axis, at any yaw) down to
    # 1 cm past the goal depth, where success is registered; the opening itself is in S_u but not in S_g
    c = env.config
    play = c.hole_width_m / 2 - c.peg_radius_m
    entry = BoxRegion(
        env.hole_pos_world - np.array([0.0, 0.0, c.goal_depth_m / 2 + 0.0045]),
        np.array([play, play, c.goal_depth_m / 2 + 0.0045]), env.box_yaw_rad,
    )
    assert s_u.contains_region(entry)
    assert s_u.contains(env.hole_pos_world)
    assert not s_g.contains(env.hole_pos_world)
    assert s_g.contains(env.hole_pos_world - np.array([0.0, 0.0, env.config.goal_depth_m + 0.005]))
    assert env.prior_region.contains_region(s_u)
