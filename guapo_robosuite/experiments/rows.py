"""The rows of Table I: the seven methods of the paper, and named variants of a learned method.

A *variant* is a learned method trained with a few :class:`~guapo_robosuite.training.TrainConfig`
fields changed. It lets a study report a change from the paper beside the paper's own configuration (or the
reverse): each variant is its own row, with its own training jobs, evaluated exactly like its method.

``guapo-paper-sac``
    GUAPO with SAC's exploration as the paper runs it (§IV-D: SAC, Haarnoja et al. 2018): white Gaussian
    action noise drawn from the policy, and the temperature α auto-tuned from the first update. The ``guapo``
    row uses the package's defaults instead: temporally correlated (pink, 1/f) noise and α held at its initial
    value until the first success is in the buffer (``TrainConfig.sac``: ``exploration_noise``, ``ent_coef_hold_until_success``).

``guapo-moving-box``
    GUAPO trained with the box at a new random pose every episode (``TrainConfig.box_placement="random"``), so that
    perception runs, and π_RL acts on its Ŝ_u, in every episode until that pose's first success. Algorithm 1 keeps
    the box at one pose (the ``guapo`` row), where after loop closure π_RL trains almost only inside the tight S_u
    of that pose; moving the box is how π_RL learns to search across Ŝ_u's locations (§III-C's argument for local
    observations). Such a run has no training pose, so its Table I cell is measured on new poses.

``guapo-full-range``
    GUAPO with π_RL's action range the controller's whole 5 cm per step (``rl_action_scale=1.0``), where the
    impedance-controlled tiers give π_RL 0.3 of it (``PegInHoleConfig.rl_action_scale``). The paper names no range
    for π_RL's Δx; this row reports the package's choice beside the unscaled one (on ``loose``, whose range is 1.0
    already, it trains the ``guapo`` row's configuration).

``guapo-steep-approach``, ``guapo-moving-box-steep-approach``
    GUAPO (with the box fixed, or moving every episode) whose π_MB approaches each new Ŝ_u with the scripted
    baselines' steep cone (``AttractorConfig.approach_funnel_slope`` 2.0) until the tip first enters it, and
    re-captures with GUAPO's shallow one (0.2) after. The shallow cone alone can drive the peg into the box's side
    when Ŝ_u is estimated low on the approach side, and the tip then never enters Ŝ_u (docs/results.md, the
    ``paper`` tier). A remedy inside the method (π_MB is the model-based part), reported beside the rows without it.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

from guapo_robosuite.errors import ConfigError
from guapo_robosuite.methods import LEARNED_METHODS, PAPER_METHOD


@dataclass(frozen=True)
class Variant:
    """A learned method trained with some :class:`TrainConfig` fields changed."""

    method: str
    """The learned method (``guapo``, ``sac`` or ``residual``) it trains and evaluates."""
    display_name: str
    """Its label in the reports."""
    line_color: str
    """Its fixed line colour in Fig. 4 (a matplotlib name)."""
    train_changes: Mapping[str, Any] = field(default_factory=dict)
    """``TrainConfig`` field → value, applied with ``TrainConfig.replace`` over the study's schedule and the code's
    defaults (a field of a nested config by its flat name, ``TrainConfig.LEGACY_KEYS``, as study.json records it)."""


VARIANTS: dict[str, Variant] = {
    "guapo-paper-sac": Variant(
        PAPER_METHOD, "GUAPO (paper's SAC noise)", "tab:purple",
        {"exploration_noise": "white", "ent_coef_hold_until_success": False},
    ),
    "guapo-moving-box": Variant(PAPER_METHOD, "GUAPO (box moves every episode)", "tab:red", {"box_placement": "random"}),
    "guapo-full-range": Variant(PAPER_METHOD, "GUAPO (π_RL's whole 5 cm range)", "darkkhaki", {"rl_action_scale": 1.0}),
    "guapo-steep-approach": Variant(PAPER_METHOD, "GUAPO (π_MB's steep approach cone)", "sienna",
                                    {"attractor_approach_funnel_slope": 2.0}),
    "guapo-moving-box-steep-approach": Variant(PAPER_METHOD, "GUAPO (box moves, π_MB's steep approach)", "darkmagenta",
                                               {"box_placement": "random", "attractor_approach_funnel_slope": 2.0}),
}


def check_variants(variants: Sequence[str]) -> tuple[str, ...]:
    """``variants`` as a tuple of known, distinct names; :class:`ConfigError` names the known ones otherwise."""
    if isinstance(variants, str) or not all(isinstance(v, str) for v in variants):
        raise ConfigError(f"variants must be a list of names, got {variants!r}")
    unknown = [v for v in variants if v not in VARIANTS]
    if unknown:
        raise ConfigError(f"unknown variant(s) {unknown}; choose from {sorted(VARIANTS)}")
    if len(set(variants)) != len(variants):
        raise ConfigError(f"variants must not repeat, got {list(variants)}")
    return tuple(variants)


def base_method(row: str) -> str:
    """The method a row trains and evaluates: the row itself, or a variant's method."""
    return VARIANTS[row].method if row in VARIANTS else row


def learned_rows(variants: Sequence[str] = ()) -> tuple[str, ...]:
    """The learned rows: the paper's learned methods, then the variants in the given order."""
    return (*LEARNED_METHODS, *variants)


__all__ = ["VARIANTS", "Variant", "base_method", "check_variants", "learned_rows"]
