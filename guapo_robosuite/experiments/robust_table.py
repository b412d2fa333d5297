"""Table I's success rate, as rliable reports it: the ``robust_statistics`` section of ``table.json`` and its table
in ``table.md`` (the statistics: :mod:`~guapo_robosuite.experiments.robust_statistics`).

Per row and seed, the successes k_s and trials n_s are counted from the seed's evaluation episodes (``episodes[i]
["success"]``), not from its rate; a seed whose job has not finished, or whose record holds no episodes, is left
out. From them: the pooled success K/N with its Clopper–Pearson and Wilson 95 % intervals, the IQM of the per-seed
rates k_s / n_s with its stratified bootstrap 95 % interval, and, for each row that is GUAPO or one of its variants
(a *candidate*), the probability of improvement P(candidate > row) over every other row (a *baseline*) with its
bootstrap interval. A variant's Table I trials are those of its own setting (the moving-box variant's are on new
poses, ``setting``), so its comparisons are with baselines measured on the training pose.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from typing import Any

from guapo_robosuite.experiments.robust_statistics import (
    DEFAULT_BOOTSTRAP_SEED,
    DEFAULT_REPS,
    improvement_interval,
    iqm_interval,
    pooled_success,
)
from guapo_robosuite.experiments.rows import VARIANTS
from guapo_robosuite.experiments.statistics import CONFIDENCE
from guapo_robosuite.methods import PAPER_METHOD

#: The key of the section in table.json.
ROBUST_KEY = "robust_statistics"
#: The paper the statistics follow.
CITATION = ('Agarwal, Schwarzer, Castro, Courville, Bellemare, "Deep Reinforcement Learning at the Edge of the '
            'Statistical Precipice", NeurIPS 2021')


def seed_counts(result: Mapping[str, Any] | None) -> dict[str, int] | None:
    """``{"successes", "trials", "distinct_trials"}`` of one seed's evaluation result, counted from its episodes
    (None: no result, or one without episodes). ``distinct_trials`` counts distinct episode seeds."""
    if result is None or not result.get("episodes"):
        return None
    episodes = list(result["episodes"])
    seeds = {e.get("episode_seed", i) for i, e in enumerate(episodes)}
    return {"successes": sum(bool(e["success"]) for e in episodes), "trials": len(episodes),
            "distinct_trials": len(seeds)}


def _row_stats(counts: Sequence[dict[str, int] | None], reps: int, seed: int) -> dict[str, Any]:
    present = [c for c in counts if c is not None]
    out: dict[str, Any] = {"n_seeds": len(present), "per_seed": list(counts), "pooled": None, "iqm": None}
    if present:
        out["pooled"] = pooled_success([c["successes"] for c in present], [c["trials"] for c in present])
        out["iqm"] = iqm_interval(seed_rates(counts), reps=reps, seed=seed)
    return out


def seed_rates(counts: Sequence[dict[str, int] | None]) -> list[float]:
    """The per-seed success rates k_s / n_s of the seeds with counts (the runs of the IQM and of P(X > Y))."""
    return [c["successes"] / c["trials"] for c in counts if c is not None]


def robust_section(per_method: Mapping[str, Sequence[Mapping[str, Any] | None]], reps: int = DEFAULT_REPS,
                   seed: int = DEFAULT_BOOTSTRAP_SEED) -> dict[str, Any]:
    """The ``robust_statistics`` section of table.json from ``per_method[row]``, the per-seed evaluation results.

    ``{"rows": [{"method", "setting", "n_seeds", "per_seed": [counts | None], "pooled", "iqm", "improvement":
    {baseline: {"p", "ci95", ...}} (candidates only)}], "reference", "bootstrap": {...}, "citation"}``.
    """
    counts = {m: [seed_counts(r) for r in results] for m, results in per_method.items()}
    candidates = [m for m in per_method if m == PAPER_METHOD or m in VARIANTS]
    rows = []
    for method, results in per_method.items():
        setting = next((r.get("setting", "fixed") for r in results if r is not None), None)
        row = {"method": method, "setting": setting, **_row_stats(counts[method], reps, seed)}
        if method in candidates:
            row["improvement"] = {}
            for other in (m for m in per_method if m not in candidates):
                mine, theirs = seed_rates(counts[method]), seed_rates(counts[other])
                row["improvement"][other] = (improvement_interval(mine, theirs, reps=reps, seed=seed)
                                             if mine and theirs else None)
        rows.append(row)
    return {"rows": rows, "reference": PAPER_METHOD, "citation": CITATION,
            "bootstrap": {"reps": reps, "seed": seed, "interval": "percentile", "confidence": CONFIDENCE,
                          "resampling": "seeds with replacement (stratified bootstrap, one task); P(X > Y): X's and "
                                        "Y's seeds independently"}}


def _pct(value: float) -> str:
    return f"{100 * value:.1f}%"


def _interval(cell: Mapping[str, Any] | None, value_key: str, as_pct: bool = True) -> str:
    if cell is None:
        return "n/a"
    shown = _pct if as_pct else (lambda v: f"{v:.2f}")
    lo, hi = cell["ci95"]
    return f"{shown(cell[value_key])} [{shown(lo)}, {shown(hi)}]"


def robust_lines(section: Mapping[str, Any], label: Callable[[str], str]) -> list[str]:
    """The markdown of ``section`` (:func:`robust_section`) for table.md: one row per method, and the variants'
    comparisons with the baselines when the study has variants. ``label`` gives a row's display name."""
    rows = list(section["rows"])
    by_method = {r["method"]: r for r in rows}
    reference = by_method.get(section["reference"], {}).get("improvement") or {}
    boot = section["bootstrap"]
    lines = [
        "", "## Success over all trials, IQM and probability of improvement", "",
        f"As rliable computes them ({section['citation']}). *Successes per seed*: counted from the evaluation "
        "episodes. *Pooled*: all trials of all seeds, with the Clopper–Pearson (exact) and Wilson 95% intervals. "
        "*IQM*: the interquartile mean of the per-seed success rates (25% trimmed mean) [stratified bootstrap "
        f"95% CI: {boot['reps']:,} resamples of the seeds, percentile interval, seed {boot['seed']}]. "
        f"*P({label(section['reference'])} > row)*: the probability that a seed of {label(section['reference'])} "
        "scores above a seed of the row, ties counting ½ (Mann–Whitney U / (n m)) [bootstrap 95% CI, both rows' "
        "seeds resampled independently].", "",
    ]
    head = ["Method", "successes per seed", "pooled", "Clopper–Pearson 95%", "Wilson 95%", "IQM [95% CI]",
            f"P({label(section['reference'])} > row) [95% CI]"]
    lines += ["| " + " | ".join(head) + " |", "|" + "|".join(["---"] * len(head)) + "|"]
    for r in rows:
        per_seed = ", ".join("–" if c is None else f"{c['successes']}/{c['trials']}" for c in r["per_seed"]) or "–"
        pooled = r["pooled"]
        cells = [label(r["method"]), per_seed,
                 "n/a" if pooled is None else f"{pooled['successes']}/{pooled['trials']} ({_pct(pooled['rate'])})",
                 "n/a" if pooled is None else "[{}, {}]".format(*map(_pct, pooled["clopper_pearson95"])),
                 "n/a" if pooled is None else "[{}, {}]".format(*map(_pct, pooled["wilson95"])),
                 _interval(r["iqm"], "iqm"),
                 _interval(reference.get(r["method"]), "p", as_pct=False) if r["method"] in reference else "–"]
        lines.append("| " + " | ".join(cells) + " |")
    variants = [r for r in rows if r["method"] in VARIANTS and r.get("improvement")]
    if variants:
        baselines = list(variants[0]["improvement"])
        lines += ["", "P(variant > row) [bootstrap 95% CI] on each row's Table I trials (a row's `setting`: "
                  + ", ".join(f"{label(r['method'])}: {r['setting']}" for r in variants) + ").", ""]
        lines += ["| Variant | " + " | ".join(label(b) for b in baselines) + " |",
                  "|" + "|".join(["---"] * (len(baselines) + 1)) + "|"]
        for r in variants:
            lines.append(f"| {label(r['method'])} | "
                         + " | ".join(_interval(r["improvement"][b], "p", as_pct=False) for b in baselines) + " |")
    return lines


__all__ = ["CITATION", "ROBUST_KEY", "robust_lines", "robust_section", "seed_counts", "seed_rates"]
