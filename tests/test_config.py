"""The config base (guapo_robosuite/config/) and the flat TrainConfig layout of files written before the configs
were composed (tests/data/train_config_flat_v1.json: TrainConfig().to_dict() and a changed one, as written then)."""

from __future__ import annotations

import json
import math
from pathlib import Path

import pytest

from guapo_robosuite.controllers.attractor import AttractorConfig
from guapo_robosuite.errors import ConfigError
from guapo_robosuite.guapo.switch import HybridEnvConfig
from guapo_robosuite.perception.estimate import EstimatorConfig
from guapo_robosuite.training import SACConfig, TrainConfig
from guapo_robosuite.training.config import check_resumable, recorded_train_config

FLAT = json.loads((Path(__file__).parent / "data" / "train_config_flat_v1.json").read_text())


def test_the_flat_layout_of_older_files_loads_as_the_nested_config() -> None:
    # the defaults then: detector learned (simulated now), and π_RL's whole range (now: the task's, None)
    assert TrainConfig.from_dict(FLAT["default"]) == TrainConfig(detector="learned").replace(rl_action_scale=1.0)
    changed = TrainConfig.from_dict(FLAT["changed"])
    assert changed == TrainConfig(
        method="residual", vae_path="vae.pt", detector="simulated", iterations=3, seed=7,
        switch=HybridEnvConfig(mode="residual", loop_closure=False, rl_action_scale=0.5, observe_mb_steps=False),
        estimator=EstimatorConfig(covariance_scale=0.5), attractor=AttractorConfig(funnel_slope=0.7),
        sac=SACConfig(learning_starts=10, batch_size=32, exploration_noise="white", ent_coef_hold_until_success=False,
                      net_arch=(64, 32), gamma=0.95, fast_update=False),
    )
    assert TrainConfig.from_dict(changed.to_dict()) == changed


def test_a_checkpoint_in_the_flat_layout_resumes_and_a_changed_field_is_still_refused(tmp_path: Path) -> None:
    own = recorded_train_config(FLAT["changed"])  # written before tiers: the loose task's
    assert own.task == "loose"
    check_resumable(FLAT["changed"], own.replace(iterations=9), tmp_path)
    with pytest.raises(ConfigError, match="sac.gamma"):
        check_resumable(FLAT["changed"], own.replace(gamma=0.9), tmp_path)
    with pytest.raises(ConfigError, match="task"):  # resumed on today's default task, paper
        check_resumable(FLAT["changed"], TrainConfig.from_dict(FLAT["changed"]), tmp_path)


def test_the_defaults_that_differ_between_callers_are_kept_by_name() -> None:
    assert TrainConfig().attractor.funnel_slope == 0.2 and AttractorConfig().funnel_slope == 2.0
    assert TrainConfig().switch.observe_mb_steps is False and HybridEnvConfig().observe_mb_steps is True
    assert TrainConfig(method="sac").switch.mode == "sac"


def test_errors_name_the_config_the_field_the_range_and_the_value() -> None:
    with pytest.raises(ConfigError, match=r"AttractorConfig.max_step_m must be .* \(0.0, action_scale_m=0.05\], got 0.06"):
        AttractorConfig(max_step_m=0.06)
    with pytest.raises(ConfigError, match=r"unknown TrainConfig key\(s\) \['nope'\]; known: \["):
        TrainConfig.from_dict({"nope": 1})
    with pytest.raises(ConfigError, match="given twice"):
        TrainConfig.from_dict({"gamma": 0.9, "sac": {"gamma": 0.8}})
    assert TrainConfig().replace(sac={"gamma": 0.5}).sac == SACConfig(gamma=0.5)


def test_a_tuple_of_pairs_is_declared_checked_and_stored_as_nested_lists() -> None:
    """CollectionConfig.via_box_m (a (low, high) pair per axis): the base checks the shape and each number, the
    config's check() the order of each pair; the dict form holds nested lists, read back as nested tuples."""
    from guapo_robosuite.demos.scripted_policy import CollectionConfig

    with pytest.raises(ConfigError, match=r"CollectionConfig.via_box_m must be a tuple of 3 tuples of 2 finite numbers"):
        CollectionConfig(via_box_m=((0.0, 1.0), (0.0, 1.0)))
    with pytest.raises(ConfigError, match=r"CollectionConfig.via_box_m must be .*, got \(\(0.0, 1.0\), \(0.0, nan\)"):
        CollectionConfig(via_box_m=((0.0, 1.0), (0.0, math.nan), (0.0, 1.0)))
    with pytest.raises(ConfigError, match=r"CollectionConfig.via_box_m\[z\] must be a \(low, high\) pair with low <= high"):
        CollectionConfig(via_box_m=((0, 1), (0, 1), (1, 0)))
    with pytest.raises(ConfigError, match=r"CollectionConfig.gain_per_step_range must be .*, each in \(0.0, 1.0\]"):
        CollectionConfig(gain_per_step_range=(0.0, 0.5))
    assert CollectionConfig().to_dict()["via_box_m"] == [[-0.1, 0.1], [-0.1, 0.1], [0.05, 0.15]]
    assert CollectionConfig.from_dict(json.loads(json.dumps(CollectionConfig().to_dict()))) == CollectionConfig()
    assert CollectionConfig(via_box_m=((0, 1), (0, 1), (0, 1))).via_box_m == ((0.0, 1.0),) * 3


#: Field names that several configs declare for settings that differ in meaning (each run's own seed), so that the
#: same literal default in two of them is no copy.
DISTINCT_SETTINGS = {"seed": "the seed of each config's own run"}


def literal_defaults(source: str, module: str) -> list[tuple[str, str, str]]:
    """(field, class, default) for each field of a ``Config`` class in ``source`` whose default is written as a
    literal (a number, string, bool or tuple of them, directly or as ``setting(literal, ...)``'s first argument)."""
    import ast

    def literal(node: ast.expr) -> bool:
        return all(isinstance(n, ast.Constant | ast.Tuple | ast.UnaryOp | ast.USub | ast.Load) for n in ast.walk(node))

    out = []
    for cls in ast.walk(ast.parse(source)):
        if not isinstance(cls, ast.ClassDef) or not any(ast.unparse(b).endswith("Config") for b in cls.bases):
            continue
        for st in cls.body:
            if isinstance(st, ast.AnnAssign) and isinstance(st.target, ast.Name) and st.value is not None:
                value: ast.expr | None = st.value
                if isinstance(value, ast.Call) and ast.unparse(value.func) == "setting":
                    value = value.args[0] if value.args else None
                if value is not None and literal(value):
                    out.append((st.target.id, f"{module}.{cls.name}", ast.unparse(value)))
    return out


def copied_defaults(declared: list[tuple[str, str, str]]) -> dict[str, list[str]]:
    """Field → the configs that declare it with the same literal default (a copy), for names not in
    :data:`DISTINCT_SETTINGS`."""
    by_key: dict[tuple[str, str], list[str]] = {}
    for name, cls, default in declared:
        by_key.setdefault((name, default), []).append(cls)
    return {name: classes for (name, _), classes in by_key.items() if len(classes) > 1 and name not in DISTINCT_SETTINGS}


def test_no_two_configs_declare_the_same_setting_with_their_own_literal_default() -> None:
    """A default is written once: a second config with the same setting takes it from the first
    (``setting(OtherConfig.field, ...)``), so that the two cannot drift apart."""
    root = Path(__file__).resolve().parents[1] / "guapo_robosuite"
    declared = [d for p in sorted(root.rglob("*.py")) for d in literal_defaults(p.read_text(), p.stem)]
    assert len({cls for _, cls, _ in declared}) >= 10  # the scan sees the package's configs
    assert copied_defaults(declared) == {}
    copy = "class A(Config):\n    horizon: int = setting(1000, low=1)\nclass B(Config):\n    horizon: int = 1000\n"
    reference = "class C(Config):\n    horizon: int = setting(A.horizon, low=1)\n"
    assert copied_defaults(literal_defaults(copy + reference, "m")) == {"horizon": ["m.A", "m.B"]}
