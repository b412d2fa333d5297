"""The method registry (``guapo_robosuite.methods``): every method acts, trains and is reported as its entry says.

Each test is parametrised over :data:`~guapo_robosuite.methods.REGISTRY` (as SB3's tests are over its model list),
so that a new entry is tested without a new test. Algorithm 1's start of an episode (``start_episode``) is tested
here too: training and evaluation both call it.
"""

from __future__ import annotations

import ast
import typing
from pathlib import Path

import numpy as np
import pytest
import torch

import guapo_robosuite  # noqa: F401  (registers PegInHole)
from guapo_robosuite.controllers.attractor import Attractor
from guapo_robosuite.controllers.scripted import MBPolicy
from guapo_robosuite.environments import make_peg_in_hole
from guapo_robosuite.environments.peg_in_hole import PegInHole
from guapo_robosuite.environments.perception import EnvPerception
from guapo_robosuite.errors import ConfigError
from guapo_robosuite.experiments.evaluation import make_method
from guapo_robosuite.geometry.regions import BoxRegion
from guapo_robosuite.guapo.switch import (
    HybridController,
    HybridEnvConfig,
    Localization,
    box_pose_of,
    observation_dim,
    start_episode,
)
from guapo_robosuite.guapo.wrapper import GuapoEnv
from guapo_robosuite.keys import PEG_TIP_KEY
from guapo_robosuite.methods import (
    ALL_METHODS,
    LEARNED_METHODS,
    METHOD_SPECS,
    REGISTRY,
    SCRIPTED_METHODS,
    LearnedName,
    MethodSpec,
    method_spec,
)
from guapo_robosuite.vae import BetaVAE, FrozenEncoder

REPO = Path(__file__).resolve().parents[1]
LEARNED = [m for m in REGISTRY if m.learned]
SCRIPTED = [m for m in REGISTRY if not m.learned]


def ids(specs: list[MethodSpec]) -> list[str]:
    return [s.name for s in specs]


def test_names_are_unique_and_split_into_scripted_and_learned() -> None:
    assert len(set(ALL_METHODS)) == len(REGISTRY) == len(METHOD_SPECS)
    assert set(LEARNED_METHODS) | set(SCRIPTED_METHODS) == set(ALL_METHODS)
    assert not set(LEARNED_METHODS) & set(SCRIPTED_METHODS)
    assert typing.get_args(LearnedName) == LEARNED_METHODS  # the modes HybridEnvConfig and TrainConfig accept
    with pytest.raises(ConfigError, match="unknown method 'nope'"):
        method_spec("nope")
    with pytest.raises(ConfigError, match="choose one of"):
        method_spec(SCRIPTED_METHODS[0], learned=True)


@pytest.mark.parametrize("spec", REGISTRY, ids=ids(list(REGISTRY)))
def test_entry_is_consistent(spec: MethodSpec) -> None:
    """A learned entry names its training reward and acts with π_RL; a scripted one trains nothing and acts with
    π_MB alone; only the switch closes the loop; each names the four metrics of Table I."""
    assert set(spec.paper_row) == {"success_rate", "avg_steps_to_success", "entered_S_u", "entered_S_u_hat"}
    assert (spec.reward_mode is not None) == spec.learned
    assert not spec.loop_closure or spec.acts == "switch"
    assert not spec.random_actions or not spec.learned
    if spec.learned:
        assert spec.line_color is not None and spec.perceives


@pytest.mark.parametrize("spec", LEARNED, ids=ids(LEARNED))
def test_learned_method_acts_as_its_entry_says(spec: MethodSpec) -> None:
    """Outside Ŝ_u the switch hands over to π_MB (eq. 2), SAC's π_RL acts everywhere, Residual adds π_RL to
    MB-DOPE's π_MB; inside Ŝ_u π_RL acts in every learned method."""
    region = BoxRegion(np.array([0.0, -0.1, 0.9]), np.array([0.04, 0.04, 0.08]), 0.0, "S_u_hat")
    k = 0.5
    ctrl = HybridController(HybridEnvConfig(mode=spec.name, rl_action_scale=k))  # type: ignore[arg-type]
    ctrl.set_localization(Localization(region, region.center_world.copy(), np.zeros(3), False, "test", None))
    a = np.array([0.9, -0.5, 0.8])
    outside = np.array([0.3, 0.2, 1.1])
    executed, _, rl = ctrl.act(outside, a)
    if spec.acts == "switch":
        assert not rl
        np.testing.assert_allclose(executed, Attractor().action(outside, region.center_world))
    elif spec.acts == "everywhere":
        assert rl
        np.testing.assert_allclose(executed, k * a)
    else:
        assert spec.acts == "mb-plus-rl" and rl
        a_mb = MBPolicy(region.center_world, insertion_depth_m=HybridEnvConfig().residual_insertion_depth_m).predict(
            {PEG_TIP_KEY: outside})
        np.testing.assert_allclose(executed, np.clip(a_mb + k * a, -1, 1))
    inside = region.center_world + np.array([0.01, 0.0, 0.0])
    executed, _, rl = ctrl.act(inside, a)
    assert rl
    if spec.acts != "mb-plus-rl":
        np.testing.assert_allclose(executed, k * a)


@pytest.mark.parametrize("spec", LEARNED, ids=ids(LEARNED))
def test_learned_method_observes_and_trains_as_its_entry_says(spec: MethodSpec) -> None:
    """GuapoEnv refuses the reward the entry does not name, and observes o^l plus the entry's extra observations."""
    torch.manual_seed(0)
    other = "shaped" if spec.reward_mode == "sparse" else "sparse"
    env = make_peg_in_hole(seed=0, reward_mode=other, horizon=5)
    try:
        with pytest.raises(ConfigError, match=f"reward_mode must be {spec.reward_mode!r} for mode {spec.name!r}"):
            GuapoEnv(env, FrozenEncoder(BetaVAE()), EnvPerception(env, "simulated"), HybridEnvConfig(mode=spec.name))  # type: ignore[arg-type]
    finally:
        env.close_renderers()
        env.close()
    assert observation_dim(spec.name, 64) == 64 + 7 + 3 * len(spec.extra_observations)


@pytest.mark.parametrize("spec", SCRIPTED, ids=ids(SCRIPTED))
def test_scripted_method_aims_and_shakes_as_its_entry_says(spec: MethodSpec, env: PegInHole) -> None:
    """A perceiving method aims at perception's μ̂_hole, the others at the true hole; MB-Rand-* add random actions,
    so two predictions from the same state differ."""
    method = make_method(spec.name, env)
    env.reseed(3)
    env.reset()
    method.policy.reset()
    method.setup(env, 7)
    assert (method.perception is not None) == spec.perceives
    policy = method.policy
    assert isinstance(policy, MBPolicy)
    if spec.perceives:
        assert method.last_estimate is not None
        np.testing.assert_array_equal(policy.target_world, method.last_estimate.mu_hole_world)
        assert not np.allclose(policy.target_world, env.hole_pos_world, atol=1e-4)
    else:
        np.testing.assert_array_equal(policy.target_world, env.hole_pos_world)
    obs = {PEG_TIP_KEY: env.peg_tip_pos_world}
    first, second = policy.predict(obs), policy.predict(obs)
    assert np.array_equal(first, second) != spec.random_actions


def test_start_episode_perceives_unless_localised_and_forgets_a_moved_box(env: PegInHole) -> None:
    """Algorithm 1: a fresh belief perceives; a localised one at the same box pose is kept without perception; a
    localised one formed at another box pose is forgotten, and perception runs."""
    perception = EnvPerception(env, "simulated", seed=0)
    env.reseed(4)
    env.reset()
    fresh, estimate = start_episode(env, Localization(), perception, perception_seed=1)
    assert estimate is not None and fresh.source.startswith("perception") and env.S_u_hat == fresh.S_u_hat
    region = env.S_u.widened(0.0, name="S_u_hat")
    localised = Localization(region, env.hole_pos_world.copy(), np.zeros(3), True, "success", box_pose_of(env))
    kept, estimate = start_episode(env, localised, perception)
    assert estimate is None and kept is localised and env.S_u_hat == region
    moved = Localization(region, env.hole_pos_world.copy(), np.zeros(3), True, "success", (9.0, 9.0, 9.0, 0.0))
    forgotten, estimate = start_episode(env, moved, perception)
    assert estimate is not None and not forgotten.goal_localized and forgotten.box_pose == box_pose_of(env)


def method_name_comparisons(tree: ast.AST) -> list[int]:
    """Lines of ``x == "name"``, ``x != "name"`` and ``x in ("name", ...)`` with a method's name."""
    lines = []
    for node in ast.walk(tree):
        if not isinstance(node, ast.Compare):
            continue
        for op, right in zip(node.ops, node.comparators):
            values = right.elts if isinstance(right, ast.Tuple | ast.List | ast.Set) else [right]
            if isinstance(op, ast.Eq | ast.NotEq | ast.In | ast.NotIn) and any(
                    isinstance(v, ast.Constant) and v.value in METHOD_SPECS for v in values):
                lines.append(node.lineno)
    return lines


def test_no_branch_names_a_method_outside_the_registry() -> None:
    """Every branch on a method reads its entry: no module compares a value with a method's name."""
    found = {}
    for path in sorted((REPO / "guapo_robosuite").rglob("*.py")):
        lines = method_name_comparisons(ast.parse(path.read_text(), str(path)))
        if lines and path.name != "methods.py":
            found[str(path.relative_to(REPO))] = lines
    assert found == {}
    assert method_name_comparisons(ast.parse('if mode == "guapo":\n    pass\nok = m in ("sac", "x")\n')) == [1, 3]


def test_training_and_evaluation_start_episodes_through_one_function() -> None:
    """``start_episode`` is called by GuapoEnv.reset, by the learned methods' evaluation setup, and by ``guapo dev
    explore --S-u-hat perceived``, which searches from the region training starts from."""
    callers = set()
    for path in sorted((REPO / "guapo_robosuite").rglob("*.py")):
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.Call) and isinstance(node.func, ast.Name) and node.func.id == "start_episode":
                callers.add(str(path.relative_to(REPO / "guapo_robosuite")))
    assert callers == {"guapo/wrapper.py", "experiments/learned_methods.py", "benchmarks/exploration.py"}
