"""Named task tiers of PegInHole: sets of :class:`~guapo_robosuite.environments.config.PegInHoleConfig` fields.

A tier fixes what makes the insertion hard: the play between peg and hole, the chamfer, the friction, the peg's
contact margin, where the arm starts, the model-based controller's alignment tolerance and the arm's torque law.
Every other field (horizon, reward, cameras, box placement, ...) keeps its default and can be changed on top::

    robosuite.make("PegInHole", task="tight")                      # the tier
    robosuite.make("PegInHole", task="tight", contact_friction=0.5)  # the tier with one field changed
    gymnasium.make("guapo_robosuite/PegInHole-v0", task="snug")

The play per side is (hole_width_m − 2 peg_radius_m) / 2 along the hole's axes (a round Ø24 mm peg in a square
hole). ``paper`` is :class:`PegInHoleConfig`'s own defaults (:data:`DEFAULT_TASK`), so it sets no field; every other
tier sets each task field where it differs from them. ``loose`` is the task of the committed studies
(docs/results/), and of every record that names no task (:data:`UNRECORDED_TASK`); the tighter tiers use the
decoupled impedance controller, without which even perfect perception fails at 1 mm of play (the OSC's coupled
stiffness pushes the tip sideways as it presses down).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from types import MappingProxyType
from typing import Any

from guapo_robosuite.controllers.attractor import AttractorConfig
from guapo_robosuite.controllers.impedance import ImpedanceConfig
from guapo_robosuite.controllers.scripted import DOPE_NOISE_STD_M
from guapo_robosuite.environments.config import PegInHoleConfig
from guapo_robosuite.errors import ConfigError


@dataclass(frozen=True)
class TaskTier:
    """One tier: its name, a sentence saying what it is, and the config fields it sets."""

    name: str
    summary: str
    fields: Mapping[str, Any]

    def config(self, **changes: Any) -> PegInHoleConfig:
        """The tier's :class:`PegInHoleConfig`, with ``changes`` (any config fields) applied on top. A nested config
        given as a mapping changes the tier's own (``impedance={"stiffness_n_per_m": ...}`` keeps the tier's clip)."""
        return PegInHoleConfig().replace(**self.fields).replace(**changes)


def _tier(name: str, summary: str, **fields: Any) -> TaskTier:
    PegInHoleConfig().replace(**fields)  # a tier names only real fields, with valid values
    return TaskTier(name, summary, MappingProxyType(dict(fields)))


#: What the tighter tiers keep of the ``loose`` tier, where the defaults (the ``paper`` tier) differ: μ = 0.3, 2.5 cm
#: random actions and the stock impedance gains.
_LOOSE_CONTACT = {"contact_friction": 0.3, "scripted_noise_std_m": DOPE_NOISE_STD_M}

#: The tiers, loosest first.
TASKS: Mapping[str, TaskTier] = MappingProxyType({t.name: t for t in (
    _tier("loose", "3 mm of play per side, a 2.5 mm chamfer, mu = 0.3, OSC; the committed studies' task",
          hole_width_m=0.030, chamfer_m=0.0025, peg_contact_margin_m=0.001, controller="osc",
          attractor_xy_align_tol_m=0.004, attractor_xy_release_tol_m=None, start_hand_pos_world=None,
          impedance=ImpedanceConfig(), rl_action_scale=1.0, **_LOOSE_CONTACT),
    _tier("paper", "2 mm of play per side, a 1 mm chamfer, mu = 0.5, impedance control (15 N sideways, 24 N down "
                   "at most), a far start, pi_MB pressing towards its target from 2 cm, 3 cm random actions: "
                   "calibrated against the paper's scripted rows of Table I (docs/results/calibration.md); the "
                   "defaults"),
    _tier("snug", "1 mm of play per side, no chamfer, mu = 0.3, impedance control, a far start",
          hole_width_m=0.026, chamfer_m=0.0, peg_contact_margin_m=0.0002, attractor_xy_align_tol_m=0.0005,
          attractor_xy_release_tol_m=0.002, impedance=ImpedanceConfig(), **_LOOSE_CONTACT),
    _tier("tight", "0.5 mm of play per side (IndustReal's clearance), no chamfer, mu = 0.3, impedance control "
                   "pressing down with at most 18 N, a far start",
          hole_width_m=0.025, chamfer_m=0.0, peg_contact_margin_m=0.0001, attractor_xy_align_tol_m=0.00025,
          attractor_xy_release_tol_m=0.001, impedance=ImpedanceConfig(error_clip_m=(0.007, 0.007, 0.006)),
          **_LOOSE_CONTACT),
)})
TASK_NAMES: tuple[str, ...] = tuple(TASKS)
#: The tier of :class:`PegInHoleConfig`'s own defaults: the task of ``TrainConfig``, the env and every ``--task``
#: that is not given.
DEFAULT_TASK = "paper"
#: The tier of a record that names no task (a checkpoint's ``TrainConfig``, a demo file's ``env_args``, a study
#: folder's ``study.json``, an encoder's sidecar): it was written before task tiers existed, on what is now ``loose``.
UNRECORDED_TASK = "loose"
#: Every field some tier sets: what makes two configs the same task.
TASK_FIELDS: tuple[str, ...] = tuple(sorted({k for t in TASKS.values() for k in t.fields}))


def task_tier(name: str) -> TaskTier:
    """The tier called ``name``; :class:`ConfigError` lists the tiers otherwise."""
    if not isinstance(name, str) or name not in TASKS:
        raise ConfigError(f"unknown task {name!r}; choose one of {list(TASK_NAMES)}")
    return TASKS[name]


def task_config(name: str, **changes: Any) -> PegInHoleConfig:
    """``task_tier(name).config(**changes)``: the tier's config with ``changes`` on top."""
    return task_tier(name).config(**changes)


def task_name_of(config: PegInHoleConfig) -> str:
    """The tier whose fields ``config`` has (every field of :data:`TASK_FIELDS` equal to that tier's), else
    ``"custom"``. Fields no tier sets (horizon, reward, cameras, ...) do not count."""
    for name, tier in TASKS.items():
        reference = tier.config()
        if all(getattr(config, f) == getattr(reference, f) for f in TASK_FIELDS):
            return name
    return "custom"


def task_attractor_config(config: PegInHoleConfig, base: AttractorConfig | None = None) -> AttractorConfig:
    """π_MB's gains on the task ``config``: ``base`` (default :class:`AttractorConfig`) with the task's alignment
    tolerance ``attractor_xy_align_tol_m``."""
    return (AttractorConfig() if base is None else base).replace(
        xy_align_tol_m=config.attractor_xy_align_tol_m, xy_release_tol_m=config.attractor_xy_release_tol_m)
