"""The model-based attractor (paper §III-B, §V-B) and the scripted MB baselines (§VI-A). Pure NumPy, fast."""

from __future__ import annotations

import numpy as np
import pytest
from numpy.typing import NDArray

from guapo_robosuite.controllers.attractor import Attractor, AttractorConfig, box_signed_distance
from guapo_robosuite.controllers.policy import Policy
from guapo_robosuite.controllers.scripted import MBPolicy, mb_perfect, mb_rand_perfect
from guapo_robosuite.errors import ActionError, ConfigError
from guapo_robosuite.geometry.regions import BoxRegion

FloatArray = NDArray[np.float64]

CFG = AttractorConfig()
TARGET = np.array([0.1, 0.0, 0.9])  # a hole opening, world metres


def integrate(attractor: Attractor, start: FloatArray, target: FloatArray, steps: int) -> FloatArray:
    """Kinematic rollout p ← p + Δ(p); returns the (steps + 1, 3) trajectory."""
    traj = [np.asarray(start, dtype=np.float64)]
    for _ in range(steps):
        traj.append(traj[-1] + attractor.displacement_m(traj[-1], target))
    return np.array(traj)


def densify(traj: FloatArray, per_segment: int = 16) -> FloatArray:
    """Points along every straight segment of ``traj`` (so a step cannot tunnel through a wall unseen)."""
    s = np.linspace(0.0, 1.0, per_segment)[None, :, None]  # (1, k, 1)
    dense = traj[:-1, None, :] * (1.0 - s) + traj[1:, None, :] * s  # (n - 1, k, 3)
    return np.asarray(dense, dtype=np.float64).reshape(-1, 3)


# --- config validation -------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("field", "value"),
    [
        ("gain_per_step", 0.0),
        ("gain_per_step", 1.5),
        ("max_step_m", 0.0),
        ("max_step_m", 0.06),  # above action_scale_m = 0.05
        ("approach_height_m", -0.01),
        ("xy_align_tol_m", 0.0),
        ("rise_band_m", -1.0),
        ("barrier_margin_m", 0.0),
        ("barrier_gain", -1e-4),
        ("barrier_min_distance_m", 0.05),  # not below barrier_margin_m
        ("slide_gain", -0.5),
        ("action_scale_m", 0.0),
        ("gain_per_step", float("nan")),
        ("max_step_m", float("inf")),
        ("approach_height_m", True),
        ("xy_align_tol_m", "0.004"),
    ],
)
def test_config_rejects_bad_field_naming_it(field: str, value: object) -> None:
    with pytest.raises(ConfigError, match=field):
        AttractorConfig(**{field: value})  # type: ignore[arg-type]


def test_config_defaults_are_floats_and_ints_accepted() -> None:
    cfg = AttractorConfig(gain_per_step=1, approach_height_m=0)
    assert isinstance(cfg.gain_per_step, float) and cfg.gain_per_step == 1.0
    assert CFG.action_scale_m == 0.05 and CFG.max_step_m == 0.03


def test_attractor_rejects_bad_obstacles_and_margin() -> None:
    wall = BoxRegion(np.zeros(3), np.full(3, 0.1))
    with pytest.raises(ConfigError, match=r"obstacles\[1\]"):
        Attractor(obstacles=[wall, "not a box"])  # type: ignore[list-item]
    with pytest.raises(ConfigError, match="barrier_margin_m"):
        Attractor(AttractorConfig(max_step_m=0.03, barrier_margin_m=0.02, barrier_min_distance_m=0.001), [wall])
    with pytest.raises(ConfigError, match="config"):
        Attractor(config={"gain_per_step": 0.5})  # type: ignore[arg-type]
    Attractor(AttractorConfig(max_step_m=0.03, barrier_margin_m=0.02, barrier_min_distance_m=0.001))  # no obstacles


@pytest.mark.parametrize(
    ("point", "target", "name"),
    [
        (np.zeros(2), TARGET, "point_world"),
        (np.array([0.0, np.nan, 0.0]), TARGET, "point_world"),
        (np.zeros(3), np.zeros((1, 3)), "target_world"),
        (np.zeros(3), np.array([np.inf, 0.0, 0.0]), "target_world"),
        (np.zeros(3), ["a", "b", "c"], "target_world"),
    ],
)
def test_attractor_rejects_bad_inputs_naming_them(point: object, target: object, name: str) -> None:
    with pytest.raises(ActionError, match=name):
        Attractor().action(point, target)  # type: ignore[arg-type]
    with pytest.raises(ActionError, match=name):
        Attractor().displacement_m(point, target)  # type: ignore[arg-type]


# --- saturation, normalisation, approach from above ---------------------------------------------


def cone_height(e_xy: np.ndarray) -> np.ndarray:
    """The approach cone h(e) of the attractor's docstring."""
    return np.minimum(CFG.approach_height_m, CFG.funnel_slope * np.maximum(0.0, e_xy - CFG.xy_align_tol_m))


def test_far_step_is_saturated_and_action_is_displacement_over_scale() -> None:
    a = Attractor()
    p = TARGET + np.array([0.4, 0.0, CFG.approach_height_m])  # at the safe height: travels horizontally
    delta = a.displacement_m(p, TARGET)
    assert np.linalg.norm(delta) == pytest.approx(CFG.max_step_m, rel=1e-12)
    np.testing.assert_allclose(delta, [-CFG.max_step_m, 0.0, 0.0], atol=1e-15)
    action = a.action(p, TARGET)
    assert action.shape == (3,) and action.dtype == np.float64
    np.testing.assert_allclose(action, delta / CFG.action_scale_m, rtol=0, atol=1e-15)
    assert np.all(np.abs(action) <= 1.0)


def test_near_aligned_step_is_proportional() -> None:
    a = Attractor()
    p = TARGET + np.array([0.002, -0.001, 0.01])  # xy error 2.2 mm < 4 mm: aim at the target itself
    np.testing.assert_allclose(a.displacement_m(p, TARGET), CFG.gain_per_step * (TARGET - p), atol=1e-15)
    np.testing.assert_allclose(a.waypoint(p, TARGET), TARGET)
    # not aligned (5 mm): aim at the approach cone above the target, whatever the current height
    q = TARGET + np.array([0.005, 0.0, 0.1])
    cone = CFG.funnel_slope * (0.005 - CFG.xy_align_tol_m)
    np.testing.assert_allclose(a.waypoint(q, TARGET), TARGET + [0.0, 0.0, cone])
    r = TARGET + np.array([0.005, 0.0, 0.0])
    np.testing.assert_allclose(a.waypoint(r, TARGET), TARGET + [0.0, 0.0, cone])
    # far away the cone is capped at the safe height
    f = TARGET + np.array([0.2, 0.0, 0.0])
    np.testing.assert_allclose(a.waypoint(f, TARGET), TARGET + [0.0, 0.0, CFG.approach_height_m])


def test_approach_from_above_travels_high_then_descends_and_converges() -> None:
    a = Attractor()
    start = TARGET + np.array([0.3, -0.25, 0.1])  # 40 cm away
    assert np.linalg.norm(start - TARGET) == pytest.approx(0.40, abs=0.005)
    traj = integrate(a, start, TARGET, 80)
    e_xy = np.linalg.norm(traj[:, :2] - TARGET[:2], axis=1)
    far = e_xy > 0.02
    assert far.sum() > 5
    assert np.all(traj[far, 2] >= TARGET[2] + CFG.approach_height_m - 1e-3)
    # while not aligned the peg stays above the approach cone (nothing slides across the box top)
    not_aligned = e_xy > CFG.xy_align_tol_m
    assert np.all(traj[not_aligned, 2] >= TARGET[2] + cone_height(e_xy[not_aligned]) - 1e-9)
    # the descent is vertical: it starts once aligned
    assert np.linalg.norm(traj[-1] - TARGET) < 1e-3
    steps = np.linalg.norm(np.diff(traj, axis=0), axis=1)
    assert np.all(steps <= CFG.max_step_m + 1e-12)


def test_low_start_rises_before_moving_horizontally() -> None:
    a = Attractor()
    start = TARGET + np.array([-0.3, 0.1, -0.08])  # beside the box, below its top
    traj = integrate(a, start, TARGET, 120)
    steps = np.diff(traj, axis=0)
    below_top = traj[:-1, 2] < TARGET[2]  # below the opening height: any xy motion could hit the box
    assert below_top.sum() >= 2
    np.testing.assert_allclose(steps[below_top, :2], 0.0, atol=1e-15)
    assert np.all(steps[below_top, 2] > 0.0)
    assert np.linalg.norm(traj[-1] - TARGET) < 1e-3


# --- barriers -------------------------------------------------------------------------------------


def test_box_signed_distance_and_normal() -> None:
    box = BoxRegion(np.array([1.0, 2.0, 3.0]), np.array([0.1, 0.2, 0.3]))
    d, n = box_signed_distance(box, [1.25, 2.0, 3.0])  # off the +x face
    assert d == pytest.approx(0.15) and np.allclose(n, [1, 0, 0])
    d, n = box_signed_distance(box, [1.0 - 0.13, 2.0 + 0.24, 3.0])  # off the (−x, +y) edge
    assert d == pytest.approx(0.05) and np.allclose(n, [-0.6, 0.8, 0.0])
    d, n = box_signed_distance(box, [1.0, 2.0, 3.25])  # inside, nearest the +z face
    assert d == pytest.approx(-0.05) and np.allclose(n, [0, 0, 1])
    # yawed box: n is the gradient of d (central differences), and d = 0 on the surface
    yawed = BoxRegion(np.array([0.2, -0.1, 0.5]), np.array([0.05, 0.15, 0.1]), yaw_rad=0.7)
    rng = np.random.default_rng(3)
    for p in yawed.center_world + rng.uniform(-0.3, 0.3, size=(30, 3)):
        d, n = box_signed_distance(yawed, p)
        assert (d <= 0.0) == yawed.contains(p)
        eps = 1e-6
        grad = np.array(
            [
                (box_signed_distance(yawed, p + eps * e)[0] - box_signed_distance(yawed, p - eps * e)[0]) / (2 * eps)
                for e in np.eye(3)
            ]
        )
        np.testing.assert_allclose(n, grad, atol=1e-5)
        assert np.linalg.norm(n) == pytest.approx(1.0)


def test_barrier_never_decreases_distance_within_margin() -> None:
    """The safety property: within the margin d(p + Δ) ≥ d(p) for any target (convexity + projection)."""
    box = BoxRegion(np.array([0.0, 0.0, 0.9]), np.array([0.03, 0.2, 0.1]), yaw_rad=0.3)
    a = Attractor(obstacles=[box])
    rng = np.random.default_rng(0)
    checked = 0
    for _ in range(400):
        p = box.center_world + rng.uniform(-0.12, 0.12, size=3)
        d, _ = box_signed_distance(box, p)
        if not 0.0 < d < CFG.barrier_margin_m:
            continue
        target = rng.uniform(-0.5, 0.5, size=3) + box.center_world
        d_next, _ = box_signed_distance(box, p + a.displacement_m(p, target))
        assert d_next >= d - 1e-12
        checked += 1
    assert checked > 50


def test_wall_between_start_and_target_is_avoided() -> None:
    wall = BoxRegion(np.array([0.0, 0.0, 0.95]), np.array([0.02, 0.3, 0.15]), name="wall")  # top at z = 1.10
    start, target = np.array([-0.2, 0.05, 0.95]), np.array([0.2, 0.0, 0.9])
    straight = densify(np.array([start, target]), 200)
    assert np.any(wall.contains(straight))  # the straight line crosses the wall
    plain = integrate(Attractor(), start, target, 100)
    assert np.any(wall.contains(densify(plain)))  # and so does the attractor without barriers
    traj = integrate(Attractor(obstacles=[wall]), start, target, 200)
    assert not np.any(wall.contains(densify(traj)))
    assert traj[:, 2].max() > 1.10  # it went over the top
    assert np.linalg.norm(traj[-1] - target) < 1e-3


def test_head_on_slides_up_and_over() -> None:
    wall = BoxRegion(np.array([0.0, 0.0, 0.9]), np.array([0.02, 0.3, 0.1]))  # top at z = 1.0
    a = Attractor(obstacles=[wall])
    p = np.array([-0.04, 0.0, 1.1 - 0.15])  # 2 cm in front of the −x face
    target = np.array([0.3, 0.0, 0.95 - CFG.approach_height_m])  # aim at p's height: motion exactly +x
    np.testing.assert_allclose(a.waypoint(p, target), [0.3, 0.0, p[2]])
    delta = a.displacement_m(p, target)
    assert delta[0] <= 0.0  # nothing into the wall (the repulsion pushes back)
    assert delta[2] > 0.5 * CFG.max_step_m  # the tie-break climbs
    assert abs(delta[1]) < 1e-15
    # without the tie-break the head-on case is a dead end
    stuck = Attractor(AttractorConfig(slide_gain=0.0), obstacles=[wall])
    stuck_traj = integrate(stuck, p, target, 100)
    assert np.linalg.norm(stuck_traj[-1] - target) > 0.2
    traj = integrate(a, p, target, 200)
    assert not np.any(wall.contains(densify(traj)))
    assert np.linalg.norm(traj[-1] - target) < 1e-3


def test_two_obstacles_and_a_yawed_one() -> None:
    boxes = [
        BoxRegion(np.array([0.0, 0.0, 0.9]), np.array([0.02, 0.3, 0.12]), yaw_rad=0.4),
        BoxRegion(np.array([0.15, 0.0, 0.9]), np.array([0.02, 0.3, 0.08])),
    ]
    start, target = np.array([-0.25, 0.0, 0.95]), np.array([0.35, 0.02, 0.9])
    traj = integrate(Attractor(obstacles=boxes), start, target, 300)
    dense = densify(traj)
    for box in boxes:
        assert not np.any(box.contains(dense))
    assert np.linalg.norm(traj[-1] - target) < 1e-3


# --- MBPolicy ------------------------------------------------------------------------------------


def rollout(policy: MBPolicy, start: FloatArray, steps: int) -> FloatArray:
    traj = [np.asarray(start, dtype=np.float64)]
    for _ in range(steps):
        action = policy.predict({"peg_tip_pos": traj[-1], "other": np.zeros(2)})
        assert action.shape == (3,) and action.dtype == np.float64 and np.all(np.abs(action) <= 1.0)
        traj.append(traj[-1] + action * CFG.action_scale_m)
    return np.array(traj)


def test_mb_perfect_inserts_through_the_opening() -> None:
    policy = mb_perfect(TARGET)
    assert isinstance(policy, Policy)
    assert policy.noise_std_m == 0.0
    policy.reset()
    traj = rollout(policy, TARGET + np.array([0.25, 0.3, 0.15]), 100)
    goal = TARGET - np.array([0.0, 0.0, 0.04])
    np.testing.assert_allclose(policy.insertion_goal(), goal)
    assert np.linalg.norm(traj[-1] - goal) < 1e-3
    e_xy = np.linalg.norm(traj[:, :2] - TARGET[:2], axis=1)
    # below the opening's level the peg is always aligned within the tolerance
    assert np.all(e_xy[traj[:, 2] < TARGET[2] - 1e-9] <= CFG.xy_align_tol_m)
    not_aligned = e_xy > CFG.xy_align_tol_m
    assert np.all(traj[not_aligned, 2] >= TARGET[2] + cone_height(e_xy[not_aligned]) - 1e-9)
    # a new target per episode
    new_hole = TARGET + np.array([-0.1, 0.05, 0.0])
    policy.set_target(new_hole)
    np.testing.assert_allclose(policy.target_world, new_hole)
    traj = rollout(policy, traj[-1] + [0.0, 0.0, 0.1], 100)
    assert np.linalg.norm(traj[-1] - (new_hole - [0.0, 0.0, 0.04])) < 1e-3


def test_noise_statistics() -> None:
    sigma = 0.01  # small enough that clipping at ±1 (5σ) is negligible
    policy = MBPolicy(TARGET, noise_std_m=sigma, seed=123)
    attractor = policy.attractor
    tip = TARGET + np.array([0.01, -0.02, 0.07])
    clean = attractor.displacement_m(tip, policy.current_target(tip))
    assert np.linalg.norm(clean) > 0.005
    noise = np.array([policy.predict({"peg_tip_pos": tip}) * CFG.action_scale_m - clean for _ in range(6000)])
    assert noise.shape == (6000, 3)
    np.testing.assert_allclose(noise.std(axis=0), sigma, rtol=0.05)
    assert np.all(np.abs(noise.mean(axis=0)) < 4 * sigma / np.sqrt(6000))
    corr = np.corrcoef(noise.T)
    assert np.all(np.abs(corr[np.triu_indices(3, 1)]) < 0.06)
    assert mb_rand_perfect(TARGET).noise_std_m == 0.025


def test_noise_determinism_reset_and_reseed() -> None:
    obs = {"peg_tip_pos": TARGET + np.array([0.0, 0.0, 0.02])}

    def draw(policy: MBPolicy, n: int) -> FloatArray:
        return np.array([policy.predict(obs) for _ in range(n)])

    a, b = mb_rand_perfect(TARGET, seed=7), mb_rand_perfect(TARGET, seed=7)
    first = draw(a, 10)
    np.testing.assert_array_equal(first, draw(b, 10))
    assert not np.array_equal(first, draw(mb_rand_perfect(TARGET, seed=8), 10))
    # reset() continues the stream
    continuous = draw(mb_rand_perfect(TARGET, seed=7), 20)
    a.reset()
    np.testing.assert_array_equal(draw(a, 10), continuous[10:])
    # seed(s) restarts it
    a.seed(7)
    np.testing.assert_array_equal(draw(a, 10), first)
    # no noise: the deterministic attractor action
    np.testing.assert_array_equal(draw(mb_perfect(TARGET), 3)[0], draw(mb_perfect(TARGET), 3)[2])


@pytest.mark.parametrize(
    ("kwargs", "name"),
    [
        ({"noise_std_m": -0.01}, "noise_std_m"),
        ({"noise_std_m": float("nan")}, "noise_std_m"),
        ({"insertion_depth_m": -0.01}, "insertion_depth_m"),
        ({"seed": -1}, "seed"),
        ({"seed": 1.5}, "seed"),
        ({"attractor": "attractor"}, "attractor"),
        ({"target_world": np.zeros(4)}, "target_world"),
        ({"target_world": [0.0, np.nan, 0.0]}, "target_world"),
    ],
)
def test_mb_policy_rejects_bad_arguments(kwargs: dict[str, object], name: str) -> None:
    args: dict[str, object] = {"target_world": TARGET, **kwargs}
    with pytest.raises(ConfigError, match=name):
        MBPolicy(**args)  # type: ignore[arg-type]


def test_mb_policy_rejects_bad_observations_and_targets() -> None:
    policy = mb_perfect(TARGET)
    with pytest.raises(ActionError, match="peg_tip_pos"):
        policy.predict({"eef_pos": np.zeros(3)})
    with pytest.raises(ActionError, match="peg_tip_pos"):
        policy.predict({"peg_tip_pos": np.array([0.0, np.nan, 0.0])})
    with pytest.raises(ActionError, match="peg_tip_pos"):
        policy.predict({"peg_tip_pos": np.zeros(2)})
    with pytest.raises(ConfigError, match="target_world"):
        policy.set_target(np.zeros(2))
    with pytest.raises(ConfigError, match="noise_std_m"):
        mb_rand_perfect(TARGET, noise_std_m=-1.0)
    with pytest.raises(ConfigError, match="seed"):
        policy.seed(-3)


def test_repulsion_follows_the_barrier_formula() -> None:
    wall = BoxRegion(np.array([0.0, 0.0, 0.9]), np.array([0.02, 0.3, 0.1]))
    a = Attractor(obstacles=[wall])
    for d in (0.004, 0.01, 0.03):
        p = np.array([0.02 + d, 0.0, 0.9])  # d off the +x face; target = p: no attraction
        expected = CFG.barrier_gain * (1.0 / d - 1.0 / CFG.barrier_margin_m)
        np.testing.assert_allclose(a.displacement_m(p, p), [min(expected, CFG.max_step_m), 0.0, 0.0], atol=1e-15)
    p = np.array([0.02 + 0.06, 0.0, 0.9])  # outside the margin: no barrier
    np.testing.assert_allclose(a.displacement_m(p, p), 0.0, atol=1e-15)
    p = np.array([0.01, 0.0, 0.9])  # inside the box: pushed out along the nearest face with d clamped to d_min
    expected = CFG.barrier_gain * (1.0 / CFG.barrier_min_distance_m - 1.0 / CFG.barrier_margin_m)
    np.testing.assert_allclose(a.displacement_m(p, p), [min(expected, CFG.max_step_m), 0.0, 0.0], atol=1e-15)


def test_corner_of_two_obstacles_respects_both_barriers() -> None:
    """A wall ahead and a ceiling above: sliding up the wall must not drive into the ceiling."""
    ceiling = BoxRegion(np.array([0.0, 0.0, 1.05]), np.array([0.3, 0.3, 0.02]))  # bottom at z = 1.03
    wall = BoxRegion(np.array([0.05, 0.0, 0.9]), np.array([0.02, 0.3, 0.2]))  # −x face at x = 0.03
    a = Attractor(obstacles=[ceiling, wall])
    p = np.array([0.01, 0.0, 1.01])  # 2 cm from both
    delta = a.displacement_m(p, np.array([0.5, 0.0, 0.9]))
    for box in (ceiling, wall):
        d, n = box_signed_distance(box, p)
        assert d == pytest.approx(0.02)
        assert float(delta @ n) >= -1e-12
        d_next, _ = box_signed_distance(box, p + delta)
        assert d_next >= d - 1e-12
