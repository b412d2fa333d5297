"""The study's report tables: Table I (``table.md|csv|json``), ``generalisation.*`` and ``diagnostics.*`` (what
lies behind Table I: perception error, Ŝ_u size, where the peg ended, training insertions). Fig. 4's training curves
are :mod:`~guapo_robosuite.experiments.curves`.

Every cell is the mean over seeds with its Student-t 95 % confidence interval
(:func:`guapo_robosuite.experiments.statistics.mean_ci`); one seed gives the degenerate interval
[mean, mean], which the Markdown files say. Rates are stored as fractions in the JSON and CSV files and shown
as percentages in Markdown; steps are 20 Hz policy steps. The paper's numbers (Table I, real robot, 30 trials)
sit beside ours for reference: they were measured on a real Panda with DOPE, ours in simulation.
"""

from __future__ import annotations

import csv
import io
import math
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from guapo_robosuite.experiments.robust_table import ROBUST_KEY, robust_lines
from guapo_robosuite.experiments.rows import VARIANTS
from guapo_robosuite.experiments.statistics import mean_ci
from guapo_robosuite.io.atomic import atomic_write_bytes, atomic_write_json
from guapo_robosuite.methods import ALL_METHODS, LEARNED_METHODS
from guapo_robosuite.methods import DISPLAY_NAMES as REGISTRY_DISPLAY_NAMES
from guapo_robosuite.methods import PAPER_TABLE as REGISTRY_PAPER_TABLE

#: The four metrics of Table I, as the evaluation JSON names them, with their row labels.
METRICS: tuple[tuple[str, str], ...] = (
    ("success_rate", "Success rate"),
    ("avg_steps_to_success", "Avg. steps for task completion"),
    ("entered_S_u", "% entered S_u"),
    ("entered_S_u_hat", "% entered Ŝ_u"),
)
#: Per-seed quantities behind Table I (``diagnostics.*``): each reduces one seed's evaluation episodes, or
#: (``training_*``, ``first_insertion_*``) its training progress, to one number; see :func:`seed_diagnostics`.
DIAGNOSTIC_METRICS: tuple[tuple[str, str], ...] = (
    ("hole_error_cm", "Hole estimate error, cm"),
    ("S_u_hat_volume_ratio", "vol Ŝ_u / vol S_u"),
    ("S_u_hat_covers_S_u", "% Ŝ_u ⊇ S_u"),
    ("final_tip_to_hole_cm", "Final tip to hole opening, cm"),
    ("rl_lateral_action_abs", "π_RL lateral \\|a\\|"),
    ("training_insertions", "Training insertions"),
    ("first_insertion_iteration", "First insertion, iteration"),
)
RATE_METRICS = frozenset({"success_rate", "entered_S_u", "entered_S_u_hat", "S_u_hat_covers_S_u"})
#: Decimals shown in Markdown for the non-rate metrics that need more than one.
DECIMALS = {"hole_error_cm": 2, "final_tip_to_hole_cm": 2, "rl_lateral_action_abs": 2}
#: Paper Table I (real robot, 30 trials; rates as fractions, None = "n/a"): the registry's rows
#: (:data:`~guapo_robosuite.methods.PAPER_TABLE`), and a variant row shows its method's.
PAPER_TABLE: dict[str, Mapping[str, float | None]] = {
    **REGISTRY_PAPER_TABLE, **{name: REGISTRY_PAPER_TABLE[v.method] for name, v in VARIANTS.items()}}
#: Row → its label: the registry's display names, then the variants'.
DISPLAY_NAMES: dict[str, str] = {**REGISTRY_DISPLAY_NAMES, **{name: v.display_name for name, v in VARIANTS.items()}}
CI_NOTE_ONE_SEED = ("With one seed there is no spread to estimate: every interval is the degenerate [mean, mean]. "
                    "Run with --seeds 2 or more for Student-t 95% intervals.")


def row_order(per_row: Mapping[str, Any], base: Sequence[str] = ALL_METHODS) -> list[str]:
    """The rows of a report: the keys of ``per_row`` in ``base``'s order (the paper's methods in Table I's order),
    then its other keys (variants, :mod:`~guapo_robosuite.experiments.rows`) in their order. A study of some rows
    (``reproduce(methods=...)``) gives only those."""
    return [*(r for r in base if r in per_row), *(r for r in per_row if r not in base)]


def _task_phrase(info: Mapping[str, Any]) -> str:
    """``", task `NAME`"`` for the study's task tier in ``info`` (nothing where it names none)."""
    return f", task `{info['task']}`" if info.get("task") else ""


def _seed_note(seeds: Sequence[Any]) -> list[str]:
    """The markdown note under a report's heading when its intervals are degenerate (fewer than 2 seeds)."""
    return [f"**Note.** {CI_NOTE_ONE_SEED}", ""] if len(seeds) < 2 else []


def _md_table(cols: Sequence[str], rows: Sequence[Sequence[str]]) -> list[str]:
    """A markdown table's lines: header, rule and one line per row."""
    lines = ["| " + " | ".join(cols) + " |", "|" + "|".join(["---"] * len(cols)) + "|"]
    return lines + ["| " + " | ".join(cells) + " |" for cells in rows]


def _fmt(value: float | None, metric: str) -> str:
    if value is None:
        return "n/a"
    return f"{100 * value:.1f}%" if metric in RATE_METRICS else f"{value:.{DECIMALS.get(metric, 1)}f}"


def metric_range(metric: str, horizon: int | None) -> tuple[float, float]:
    """The values ``metric`` can take: a rate (or Fig. 4's ``success``) in [0, 1], a step count in [0, horizon]
    ([0, ∞) when ``horizon`` is None)."""
    if metric in RATE_METRICS or metric == "success":
        return 0.0, 1.0
    return 0.0, math.inf if horizon is None else float(horizon)


def format_cell(cell: Mapping[str, Any], metric: str, horizon: int | None = None) -> str:
    """``mean [lo, hi]`` in the metric's unit, ``n/a`` when no seed has a value.

    The Student-t interval over few seeds can leave the range the metric can take (a success rate of −7%);
    the shown bounds are clipped to :func:`metric_range` (the JSON and CSV files keep the raw bounds).
    """
    if cell.get("mean") is None:
        return "n/a"
    low, high = metric_range(metric, horizon)
    lo, hi = (min(max(v, low), high) for v in cell["ci95"])
    return f"{_fmt(cell['mean'], metric)} [{_fmt(lo, metric)}, {_fmt(hi, metric)}]"


def cell_of(results: Sequence[Mapping[str, Any] | None], metric: str) -> dict[str, Any]:
    """Mean and CI of ``metric`` over the per-seed evaluation results (None: the seed's job failed)."""
    values = [None if r is None else r.get(metric) for r in results]
    cell = mean_ci(values)
    return {"mean": cell["mean"], "ci95": cell["ci95"], "n": cell["n"], "per_seed": values}


def table_rows(per_method: Mapping[str, Sequence[Mapping[str, Any] | None]]) -> list[dict[str, Any]]:
    """Table I rows: ``{"method", <metric>: {"mean", "ci95", "n", "per_seed"}, "paper"}``.

    The rows are the paper's seven methods in its order, then any other row of ``per_method`` (a variant, see
    :mod:`~guapo_robosuite.experiments.rows`) in ``per_method``'s order.
    """
    rows = []
    for method in row_order(per_method):
        results = list(per_method.get(method, []))
        row: dict[str, Any] = {"method": method, "n_seeds": sum(r is not None for r in results)}
        for metric, _ in METRICS:
            row[metric] = cell_of(results, metric)
        row["paper"] = dict(PAPER_TABLE[method])
        rows.append(row)
    return rows


def write_table(out: Any, rows: list[dict[str, Any]], info: Mapping[str, Any]) -> None:
    """``table.json``, ``table.csv`` and ``table.md`` in folder ``out``; ``info``: preset, seeds, detector, ..."""
    from pathlib import Path

    folder = Path(out)
    atomic_write_json(folder / "table.json", {"rows": rows, **info, "confidence": 0.95})
    buf = io.StringIO()
    header = ["method", "n_seeds"]
    for metric, _ in METRICS:
        header += [f"{metric}_mean", f"{metric}_ci95_lo", f"{metric}_ci95_hi", f"{metric}_paper"]
    writer = csv.writer(buf, lineterminator="\n")
    writer.writerow(header)
    for row in rows:
        line: list[Any] = [row["method"], row["n_seeds"]]
        for metric, _ in METRICS:
            cell = row[metric]
            lo, hi = cell["ci95"] if cell["ci95"] is not None else ("", "")
            paper = row["paper"][metric]
            line += ["" if cell["mean"] is None else cell["mean"], lo, hi, "" if paper is None else paper]
        writer.writerow(line)
    atomic_write_bytes(folder / "table.csv", buf.getvalue().encode())
    seeds = info.get("seeds", [])
    lines = [
        "# Table I, reproduced in simulation",
        "",
        f"Preset `{info.get('preset')}`{_task_phrase(info)}, {len(seeds)} seed(s), detector `{info.get('detector')}`, "
        f"{info.get('eval_trials')} evaluation trials per seed (learned methods: the training box pose, the paper's "
        "set-up). Each cell: mean over seeds [Student-t 95% CI, clipped to the metric's range; table.json and "
        "table.csv hold the raw bounds]; *paper*: the real-robot numbers of Table I.",
        "",
    ]
    lines += _seed_note(seeds)
    cols = ["Method", "seeds"]
    for _, label in METRICS:
        cols += [label, "paper"]
    body = []
    for row in rows:
        cells = [DISPLAY_NAMES[row["method"]] + f" (`{row['method']}`)", str(row["n_seeds"])]
        for metric, _ in METRICS:
            cells += [format_cell(row[metric], metric, info.get("horizon")), _fmt(row["paper"][metric], metric)]
        body.append(cells)
    lines += _md_table(cols, body)
    missing = [r["method"] for r in rows if r["n_seeds"] < len(seeds)]
    if missing:
        lines += ["", f"Missing seeds (jobs that failed, see manifest.json, or have not finished yet): "
                  f"{', '.join(missing)}."]
    lines += ["", "n/a: no seed had a value (no success for the average steps; no estimate Ŝ_u for the methods "
              "with perfect state)."]
    if ROBUST_KEY in info:  # pooled success, IQM and P(GUAPO > row): robust_table.py
        lines += robust_lines(info[ROBUST_KEY], DISPLAY_NAMES.__getitem__)
    atomic_write_bytes(folder / "table.md", ("\n".join(lines) + "\n").encode())


#: The generalisation report's settings: (key, label).
GENERALISATION_SETTINGS: tuple[tuple[str, str], ...] = (
    ("fixed", "training box pose"),
    ("perceive", "training box pose, perception every trial"),
    ("moved", "new poses, training range"),
    ("outside", "new poses, outside the training range"),
)


def _radians(value: Sequence[float] | None) -> str:
    """A yaw range as ``[lo, hi]`` to 2 decimals (``n/a`` where the report's info has none)."""
    return "n/a" if value is None else "[" + ", ".join(f"{v:.2f}" for v in value) + "]"


def write_generalisation(
    out: Any, data: Mapping[str, Mapping[str, Sequence[Mapping[str, Any] | None]]], info: Mapping[str, Any]
) -> dict[str, Any]:
    """``generalisation.json`` and ``generalisation.md``: the learned methods, no retraining, per setting.

    ``data[method][setting]`` holds the per-seed evaluation results of ``setting`` (see
    :data:`GENERALISATION_SETTINGS`); ``info`` the box ranges, trials and seeds.
    """
    from pathlib import Path

    rows = []
    for method in row_order(data, LEARNED_METHODS):
        for key, label in GENERALISATION_SETTINGS:
            results = list(data.get(method, {}).get(key, []))
            row: dict[str, Any] = {"method": method, "setting": key, "label": label,
                                   "n_seeds": sum(r is not None for r in results)}
            for metric, _ in METRICS:
                row[metric] = cell_of(results, metric)
            rows.append(row)
    doc = {"rows": rows, **info, "confidence": 0.95}
    atomic_write_json(Path(out) / "generalisation.json", doc)
    seeds = info.get("seeds", [])
    lines = [
        "# Generalisation: learned methods on new box positions, no retraining",
        "",
        f"Trained with the box at one pose (drawn from x ∈ {info.get('train_box_x_range_m')} m, "
        f"y ∈ {info.get('train_box_y_range_m')} m, yaw ∈ {_radians(info.get('train_box_yaw_range_rad'))} rad); "
        f"evaluated at that pose ({info.get('eval_trials')} trials), at new poses in the training range and at poses "
        f"outside it (x ∈ {info.get('outside_box_x_range_m')} m, y ∈ {info.get('outside_box_y_range_m')} m, "
        f"yaw ∈ {_radians(info.get('outside_box_yaw_range_rad'))} rad), {info.get('generalisation_trials')} trials each, "
        "perception run every trial. Mean over seeds [Student-t 95% CI, clipped to the metric's range; the JSON "
        "holds the raw bounds].",
        "",
    ]
    lines += _seed_note(seeds)
    cols = ["Method", "box", "seeds", *(label for _, label in METRICS)]
    lines += _md_table(cols, [[DISPLAY_NAMES[row["method"]], row["label"], str(row["n_seeds"]),
                               *(format_cell(row[m], m, info.get("horizon")) for m, _ in METRICS)] for row in rows])
    atomic_write_bytes(Path(out) / "generalisation.md", ("\n".join(lines) + "\n").encode())
    return doc


def seed_diagnostics(evaluation: Mapping[str, Any] | None,
                     progress: Sequence[Mapping[str, Any]] | None = None) -> dict[str, float | None]:
    """One seed's :data:`DIAGNOSTIC_METRICS` (None where it has no value).

    From the evaluation episodes (perception failures left out of the perception columns):
    ``hole_error_cm`` = mean ‖μ̂_hole − p_hole‖ (cm); ``S_u_hat_volume_ratio`` = median vol(Ŝ_u) / vol(S_u);
    ``S_u_hat_covers_S_u`` = fraction of trials with Ŝ_u ⊇ S_u (the paper's super-set assumption, §III-B);
    ``final_tip_to_hole_cm`` = median distance from the peg tip to the hole opening at the episode's end
    (about 3 cm for an insertion, the tip sits below the opening); ``rl_lateral_action_abs`` = mean over the
    trials with π_RL steps of (|a_x| + |a_y|) / 2, the trial's mean sideways action of the deterministic
    π_RL in [0, 1] (a π_RL that pushes sideways at full scale drives the peg to the edge of Ŝ_u instead of
    searching around μ̂_hole; older records without ``rl_action_abs_mean`` give None). From ``progress`` (the learned methods'
    progress.csv rows): ``training_insertions`` = Σ_i success_i · (episodes_i − episodes_{i−1}) and
    ``first_insertion_iteration``, the first iteration with one (None when there was none; the seed then
    drops out of that column's mean).
    """
    out: dict[str, float | None] = dict.fromkeys((m for m, _ in DIAGNOSTIC_METRICS), None)
    if evaluation is not None:
        eps = list(evaluation.get("episodes") or [])
        seen = [e["perception"] for e in eps if e.get("perception") and not e["perception"].get("failed")]
        errors = [float(q["hole_error_cm"]) for q in seen if q.get("hole_error_cm") is not None]
        ratios = [float(q["volume_ratio"]) for q in seen if q.get("volume_ratio") is not None]
        covered = [bool(q["covered"]) for q in seen if q.get("covered") is not None]
        tips_cm = [100.0 * float(e["final_tip_to_hole_m"]) for e in eps if e.get("final_tip_to_hole_m") is not None]
        lateral = [(abs(a[0]) + abs(a[1])) / 2.0 for e in eps if (a := e.get("rl_action_abs_mean")) is not None]
        out["hole_error_cm"] = float(np.mean(errors)) if errors else None
        out["S_u_hat_volume_ratio"] = float(np.median(ratios)) if ratios else None
        out["S_u_hat_covers_S_u"] = float(np.mean(covered)) if covered else None
        out["final_tip_to_hole_cm"] = float(np.median(tips_cm)) if tips_cm else None
        out["rl_lateral_action_abs"] = float(np.mean(lateral)) if lateral else None
    if progress:
        inserted, first, before = 0, None, 0
        for row in progress:
            new_episodes = int(row["episodes"]) - before
            before = int(row["episodes"])
            k = int(round(float(row["success"]) * new_episodes))
            inserted += k
            if k and first is None:
                first = int(row["iteration"])
        out["training_insertions"] = float(inserted)
        out["first_insertion_iteration"] = None if first is None else float(first)
    return out


def write_diagnostics(
    out: Any,
    evaluations: Mapping[str, Sequence[Mapping[str, Any] | None]],
    progress: Mapping[str, Sequence[Sequence[Mapping[str, Any]] | None]],
    info: Mapping[str, Any],
) -> dict[str, Any]:
    """``diagnostics.json`` and ``diagnostics.md``: :func:`seed_diagnostics` per method, mean [95% CI] over seeds.

    ``evaluations[method]`` holds the per-seed Table I evaluation results (None: not finished or failed),
    ``progress[method]`` the learned methods' per-seed training progress rows, aligned with them.
    """
    from pathlib import Path

    rows = []
    for method in row_order(evaluations):
        results = list(evaluations.get(method, []))
        runs = list(progress.get(method, []))
        per_seed = [None if r is None else seed_diagnostics(r, runs[i] if i < len(runs) else None)
                    for i, r in enumerate(results)]
        row: dict[str, Any] = {"method": method, "n_seeds": sum(d is not None for d in per_seed)}
        for metric, _ in DIAGNOSTIC_METRICS:
            row[metric] = cell_of(per_seed, metric)
        rows.append(row)
    doc = {"rows": rows, **info, "confidence": 0.95}
    atomic_write_json(Path(out) / "diagnostics.json", doc)
    lines = [
        "# Behind Table I: perception, Ŝ_u and where the peg ended",
        "",
        f"Preset `{info.get('preset')}`{_task_phrase(info)}, detector `{info.get('detector')}`, the Table I evaluation "
        "trials. Per seed: "
        "the mean hole-estimate error, the median Ŝ_u/S_u volume ratio, the share of trials whose Ŝ_u contains "
        "S_u, the median final distance from the peg tip to the hole opening (an insertion ends about 3 cm "
        "below it) and, for the learned methods, π_RL's mean sideways action (|a_x| + |a_y|) / 2 in [0, 1], the "
        "insertions in the training episodes and the first iteration with one. Each cell: mean over seeds [Student-t 95% CI, clipped to the metric's range]; "
        "n/a: no value (perfect state has no estimate; a seed without an insertion has no first one).",
        "",
    ]
    lines += _seed_note(info.get("seeds", []))
    cols = ["Method", "seeds", *(label for _, label in DIAGNOSTIC_METRICS)]
    lines += _md_table(cols, [[DISPLAY_NAMES[row["method"]], str(row["n_seeds"]),
                               *(format_cell(row[m], m) for m, _ in DIAGNOSTIC_METRICS)] for row in rows])
    atomic_write_bytes(Path(out) / "diagnostics.md", ("\n".join(lines) + "\n").encode())
    return doc
