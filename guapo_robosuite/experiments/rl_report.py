"""What π_RL does, per learned row and evaluation setting: ``rl_diagnostics.md|json`` (and ``rl_paths.png``,
:mod:`~guapo_robosuite.experiments.rl_paths`) of a study folder.

Per row and setting (:data:`RL_SETTINGS`: the training pose with the localisation carried over, the training pose
with perception every trial, new poses in the training range, new poses outside it), from each seed's evaluation
(:mod:`~guapo_robosuite.experiments.trial_trace`):

* ``rl_steps_per_success``: mean π_RL steps over the seed's successful trials; the cell is the mean over seeds
  [Student-t 95 % CI] (:func:`~guapo_robosuite.experiments.reporting.cell_of`, which keeps ``per_seed``);
* ``rl_step_share``: Σ rl_steps / Σ steps over the seed's trials, mean over seeds [95 % CI];
* ``failure_ends``: the failed trials' ends (wedged: in S_u, not in S_g; parked: in Ŝ_u, outside S_u; outside:
  outside Ŝ_u), summed over seeds (``total``) and per seed.

A seed without a value (its job not finished, a setting a row does not have, such as the training pose of a run
trained on a moving box, or a record made before these keys existed) is n/a.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from guapo_robosuite.experiments.reporting import DISPLAY_NAMES, GENERALISATION_SETTINGS, cell_of, row_order
from guapo_robosuite.experiments.trial_trace import FAILURE_ENDS
from guapo_robosuite.io.atomic import atomic_write_bytes, atomic_write_json
from guapo_robosuite.methods import LEARNED_METHODS

#: The settings of the report: (key, label), those of the generalisation report.
RL_SETTINGS: tuple[tuple[str, str], ...] = GENERALISATION_SETTINGS
#: The report's files in the study folder.
RL_JSON, RL_MD, RL_PNG = "rl_diagnostics.json", "rl_diagnostics.md", "rl_paths.png"

Evaluations = Mapping[str, Mapping[str, Sequence[Mapping[str, Any] | None]]]


def failure_end_cell(results: Sequence[Mapping[str, Any] | None]) -> dict[str, Any]:
    """``{"total": {end: count summed over the seeds with a value} or None, "per_seed": [{end: count} or None]}``."""
    per_seed: list[dict[str, int] | None] = []
    for r in results:
        ends = None if r is None else r.get("failure_ends")
        per_seed.append(None if ends is None else {k: int(ends.get(k, 0)) for k in FAILURE_ENDS})
    known = [e for e in per_seed if e is not None]
    total = {k: sum(e[k] for e in known) for k in FAILURE_ENDS} if known else None
    return {"total": total, "per_seed": per_seed}


def rl_rows(data: Evaluations) -> list[dict[str, Any]]:
    """One row per (learned row, setting): ``{"method", "setting", "label", "n_seeds", "rl_steps_per_success",
    "rl_step_share", "failure_ends"}``; ``data[row][setting]`` holds the per-seed evaluation results (None: none)."""
    rows = []
    for method in row_order(data, LEARNED_METHODS):
        for key, label in RL_SETTINGS:
            results = list(data.get(method, {}).get(key, []))
            rows.append({
                "method": method, "setting": key, "label": label, "n_seeds": sum(r is not None for r in results),
                "rl_steps_per_success": cell_of(results, "rl_steps_per_success"),
                "rl_step_share": cell_of(results, "rl_step_share"),
                "failure_ends": failure_end_cell(results),
            })
    return rows


def _cell(cell: Mapping[str, Any], percent: bool) -> str:
    """``mean [lo, hi]``, a share in % (clipped to [0, 100] %), steps to 0.1; ``n/a`` without a value."""
    if cell.get("mean") is None:
        return "n/a"

    def fmt(v: float) -> str:
        return f"{100 * min(max(v, 0.0), 1.0):.1f}%" if percent else f"{max(v, 0.0):.1f}"

    lo, hi = cell["ci95"]
    return f"{fmt(cell['mean'])} [{fmt(lo)}, {fmt(hi)}]"


def _ends(ends: Mapping[str, int] | None) -> str:
    return "n/a" if ends is None else "/".join(str(ends[k]) for k in FAILURE_ENDS)


def write_rl_report(out: str | Path, data: Evaluations, info: Mapping[str, Any]) -> dict[str, Any]:
    """``rl_diagnostics.json``, ``rl_diagnostics.md`` and ``rl_paths.png`` in ``out`` from ``data`` (as
    :func:`rl_rows` takes it; the tip paths are those of each row's first seed); ``info``: preset, task, seeds, ...
    Returns the JSON document."""
    from guapo_robosuite.experiments.rl_paths import first_seed_paths, write_rl_paths

    folder = Path(out)
    rows = rl_rows(data)
    doc = {"rows": rows, **info, "settings": dict(RL_SETTINGS), "failure_ends": list(FAILURE_ENDS),
           "confidence": 0.95}
    atomic_write_json(folder / RL_JSON, doc)
    task = f", task `{info['task']}`" if info.get("task") else ""
    lines = [
        "# What π_RL does: its steps, its share of the steps, where failures end",
        "",
        f"Preset `{info.get('preset')}`{task}, detector `{info.get('detector')}`, {len(info.get('seeds', []))} "
        "seed(s). Per learned row and evaluation setting: π_RL's steps per successful trial and its share of all "
        "steps (mean over seeds [Student-t 95% CI]; rl_diagnostics.json keeps each seed's value), and where the "
        "failed trials ended, wedged/parked/outside (wedged: the tip in S_u but not in S_g, at the hole; parked: in "
        "Ŝ_u, outside S_u; outside: outside Ŝ_u, π_MB's region), summed over seeds and per seed. n/a: no value "
        "(no success, a setting the row does not have, or a record made before these figures).",
        "",
        "| Method | box | seeds | π_RL steps per success | π_RL share of steps | failures: wedged/parked/outside "
        "| per seed |",
        "|---|---|---|---|---|---|---|",
    ]
    for row in rows:
        ends = row["failure_ends"]
        per_seed = "; ".join(_ends(e) for e in ends["per_seed"]) or "n/a"
        lines.append(f"| {DISPLAY_NAMES.get(row['method'], row['method'])} | {row['label']} | {row['n_seeds']} | "
                     f"{_cell(row['rl_steps_per_success'], False)} | {_cell(row['rl_step_share'], True)} | "
                     f"{_ends(ends['total'])} | {per_seed} |")
    paths = first_seed_paths(data)
    traced = sum(len(p) for by_setting in paths.values() for p in by_setting.values())
    lines += ["", f"{RL_PNG}: the traced tip paths of each row's first seed ({traced} trial(s)), top view and side "
              "view around the hole opening, π_RL's steps drawn apart from π_MB's."]
    atomic_write_bytes(folder / RL_MD, ("\n".join(lines) + "\n").encode())
    write_rl_paths(folder / RL_PNG, paths, [k for k, _ in RL_SETTINGS])
    return doc


__all__ = ["RL_JSON", "RL_MD", "RL_PNG", "RL_SETTINGS", "failure_end_cell", "rl_rows", "write_rl_report"]
