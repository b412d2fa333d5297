"""The method registry: one :class:`MethodSpec` per method of Table I (§V), scripted and learned.

Every table and branch of the package that names a method is derived from :data:`REGISTRY`: the names
``guapo evaluate --method`` and ``guapo train --method`` take (:data:`ALL_METHODS`, :data:`LEARNED_METHODS`), the
report's labels and the paper's row (:data:`DISPLAY_NAMES`, :data:`PAPER_TABLE`), Fig. 4's line colours
(:data:`LINE_COLORS`), the reward a learned method trains on, whether it closes the loop, what it observes beyond
o^l and how its action is formed (:data:`Acting`). A new method is one entry here plus its acting code where
``acts`` is new (docs/design.md, "Where to add what").

This module imports nothing of the package but ``errors``: every layer may read it.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Literal

from guapo_robosuite.errors import ConfigError

#: How a method forms its action (a normalised Δx in [-1, 1]³):
#: ``"attractor"`` π_MB alone, to the true hole or to the estimate μ̂_hole (the scripted rows, §V-A);
#: ``"switch"`` eq. 2, π_MB outside Ŝ_u and π_RL inside (GUAPO, §III-A);
#: ``"everywhere"`` π_RL at every step (SAC);
#: ``"mb-plus-rl"`` clip(a_MB + a_RL, −1, 1) with MB-DOPE's π_MB (Residual, Johannink et al. 2019).
Acting = Literal["attractor", "switch", "everywhere", "mb-plus-rl"]
#: The learned methods' names, as ``HybridEnvConfig.mode`` and ``TrainConfig.method`` type them.
LearnedName = Literal["guapo", "sac", "residual"]
#: The extra observation p_tip − μ̂_hole (metres) that the end-to-end baselines see beside o^l.
TIP_TO_HOLE_OBS = "tip_minus_mu_hole"
#: Dimension of each extra observation a method may name in ``extra_observations``.
EXTRA_OBSERVATION_DIMS: Mapping[str, int] = {TIP_TO_HOLE_OBS: 3}

PaperRow = Mapping[str, float | None]


@dataclass(frozen=True)
class MethodSpec:
    """One method's facts: what it is called, what the paper measured for it, and how it trains and acts."""

    name: str
    """The CLI name (``--method``), the job ids' and the reports' key."""
    display_name: str
    """Its label in the reports (Table I's row name)."""
    paper_row: PaperRow
    """The paper's Table I row (real robot, 30 trials): success rate and entered fractions as fractions, steps in
    20 Hz policy steps, None for "n/a"."""
    acts: Acting
    """How it forms its action (:data:`Acting`)."""
    reward_mode: Literal["sparse", "shaped"] | None = None
    """The env reward a learned method trains on (§IV-E): ``"sparse"`` (−1 per step, 0 on success) or ``"shaped"``
    (−L2 to μ̂_hole, 0 in Ŝ_u, 1 on success); None for a scripted method, which does not train."""
    loop_closure: bool = False
    """Algorithm 1's Ŝ_u ← S_u(ĥ) after a success, kept while the box stays (§III-D)."""
    extra_observations: tuple[str, ...] = ()
    """What π_RL observes beyond o^l = [β-VAE μ, joint velocities], by name (:data:`EXTRA_OBSERVATION_DIMS`)."""
    perceives: bool = True
    """Whether it acts on perception's estimate (μ̂_hole, Ŝ_u) rather than the true hole."""
    random_actions: bool = False
    """A scripted method that adds DOPE-sized random actions to π_MB (MB-Rand-*, §V-A)."""
    line_color: str | None = None
    """Fig. 4's fixed line colour (a matplotlib name) of a learned method."""

    @property
    def learned(self) -> bool:
        """True for a method trained with SAC (``guapo train``); its evaluation needs a checkpoint."""
        return self.acts != "attractor"

    @property
    def extra_observation_dim(self) -> int:
        """The summed dimension of :attr:`extra_observations`."""
        return sum(EXTRA_OBSERVATION_DIMS[o] for o in self.extra_observations)


def _row(success: float, steps: float | None, s_u: float, s_u_hat: float) -> PaperRow:
    return {"success_rate": success, "avg_steps_to_success": steps, "entered_S_u": s_u, "entered_S_u_hat": s_u_hat}


#: The paper's proposed method: the study trains it first and films it.
PAPER_METHOD = "guapo"

#: Every method, in Table I's row order.
REGISTRY: tuple[MethodSpec, ...] = (
    MethodSpec("mb-perfect", "MB-Perfect", _row(1.0, 158.3, 1.0, 1.0), "attractor", perceives=False),
    MethodSpec("mb-dope", "MB-DOPE", _row(0.0, None, 0.0, 1.0), "attractor"),
    MethodSpec("mb-rand-perfect", "MB-Rand-Perfect", _row(0.8667, 554.1, 1.0, 1.0), "attractor", perceives=False,
               random_actions=True),
    MethodSpec("mb-rand-dope", "MB-Rand-DOPE", _row(0.266, 925.4, 0.70, 0.933), "attractor", random_actions=True),
    MethodSpec("sac", "SAC", _row(0.0, None, 0.0, 0.0), "everywhere", reward_mode="shaped",
               extra_observations=(TIP_TO_HOLE_OBS,), line_color="tab:orange"),
    MethodSpec("residual", "Residual", _row(0.0, None, 0.0, 1.0), "mb-plus-rl", reward_mode="shaped",
               extra_observations=(TIP_TO_HOLE_OBS,), line_color="tab:green"),
    MethodSpec("guapo", "GUAPO", _row(0.93, 469.6, 1.0, 1.0), "switch", reward_mode="sparse", loop_closure=True,
               line_color="tab:blue"),
)
METHOD_SPECS: Mapping[str, MethodSpec] = {m.name: m for m in REGISTRY}
#: Every name ``guapo evaluate --method`` takes, in Table I's order.
ALL_METHODS: tuple[str, ...] = tuple(METHOD_SPECS)
#: The trained methods (``guapo train --method``): the paper's method first, then the baselines in Table I's order.
LEARNED_METHODS: tuple[str, ...] = (PAPER_METHOD, *(m.name for m in REGISTRY if m.learned and m.name != PAPER_METHOD))
#: The scripted methods, in Table I's order.
SCRIPTED_METHODS: tuple[str, ...] = tuple(m.name for m in REGISTRY if not m.learned)
#: Method → its report label.
DISPLAY_NAMES: Mapping[str, str] = {m.name: m.display_name for m in REGISTRY}
#: Method → the paper's Table I row.
PAPER_TABLE: Mapping[str, PaperRow] = {m.name: m.paper_row for m in REGISTRY}
#: Learned method → its fixed line colour in Fig. 4.
LINE_COLORS: Mapping[str, str] = {m.name: m.line_color for m in REGISTRY if m.line_color is not None}


def method_spec(name: str, learned: bool | None = None) -> MethodSpec:
    """The entry of ``name``; ``learned`` True (False) also requires a learned (scripted) method. A
    :class:`ConfigError` lists the names that fit otherwise."""
    spec = METHOD_SPECS.get(name) if isinstance(name, str) else None
    if spec is None or (learned is not None and spec.learned != learned):
        names = ALL_METHODS if learned is None else (LEARNED_METHODS if learned else SCRIPTED_METHODS)
        raise ConfigError(f"unknown method {name!r}; choose one of {list(names)}")
    return spec


__all__ = [
    "ALL_METHODS", "DISPLAY_NAMES", "EXTRA_OBSERVATION_DIMS", "LEARNED_METHODS", "LINE_COLORS", "METHOD_SPECS",
    "PAPER_METHOD", "PAPER_TABLE", "REGISTRY", "SCRIPTED_METHODS", "TIP_TO_HOLE_OBS", "Acting", "LearnedName",
    "MethodSpec", "method_spec",
]
