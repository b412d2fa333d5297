"""The study's reports from its finished job records: Table I, Fig. 4, the diagnostics and the generalisation.

Each cell is over the seeds whose job finished (:mod:`guapo_robosuite.experiments.reporting` writes the tables and
:mod:`guapo_robosuite.experiments.curves` the curves: mean and Student-t 95 % CI over seeds).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from guapo_robosuite.experiments.rl_report import write_rl_report
from guapo_robosuite.experiments.robust_table import ROBUST_KEY, robust_section
from guapo_robosuite.experiments.rows import VARIANTS, learned_rows
from guapo_robosuite.experiments.study.jobs import PERCEIVE_KEY
from guapo_robosuite.experiments.study.plan import (
    EVAL_SEED_BASE,
    GENERALISATION_SEED_BASE,
    check_methods,
    learned_job_id,
)
from guapo_robosuite.experiments.study.preset import (
    TRAIN_BOX_X_RANGE_M,
    TRAIN_BOX_Y_RANGE_M,
    TRAIN_BOX_YAW_RANGE_RAD,
    StudyPreset,
)


def curves_title(preset_name: str, seeds: int) -> str:
    """The title of a study's curves.png (Fig. 4); the band is a 95 % CI only over 2 or more seeds."""
    return f"Training curves (Fig. 4), preset {preset_name}: mean over {seeds} seed(s)" + (
        ", band: 95% CI" if seeds > 1 else "")


def build_reports(out: Path, preset: StudyPreset, seeds: int, detector: str,
                   records: Mapping[str, dict[str, Any]], variants: Sequence[str] = (),
                   task: str | None = None, methods: Sequence[str] | None = None) -> dict[str, Any]:
    """Write table.*, diagnostics.*, curves.png, generalisation.* and rl_diagnostics.* with rl_paths.png into ``out``
    from ``records`` (job id → finished record), each naming the study's task tier ``task``, with the rows
    ``methods`` (None: all seven) and the ``variants``; a job without a record leaves its cells empty. Returns
    ``{"rows": Table I's rows}``."""
    from guapo_robosuite.experiments import curves as training_curves
    from guapo_robosuite.experiments import reporting

    def result_of(job_id: str, key: str = "evaluation") -> dict[str, Any] | None:
        rec = records.get(job_id)
        if rec is None or rec.get("status") != "ok":
            return None
        res: dict[str, Any] | None = rec["result"].get(key)
        return res

    ks = list(range(seeds))
    shown = check_methods(methods)
    learned = [m for m in learned_rows(variants) if m in shown or m in variants]
    per_method = {m: [result_of(f"{m}-seed{k}") for k in ks] for m in (*shown, *variants)}
    info = {"preset": preset.name, "task": task, "seeds": ks, "evaluation_seeds": [EVAL_SEED_BASE + k for k in ks],
            "detector": detector, "variants": {v: {"method": VARIANTS[v].method,
                                                   "train_changes": dict(VARIANTS[v].train_changes)}
                                               for v in variants}, "eval_trials": preset.eval_trials, "horizon": preset.train.horizon}
    rows = reporting.table_rows(per_method)
    reporting.write_table(out, rows, {**info, ROBUST_KEY: robust_section(per_method)})
    progress = {m: [r["result"]["progress"] if (r := records.get(learned_job_id(m, k))) and r["status"] == "ok" else None
                    for k in ks] for m in learned}  # per seed, None: not finished
    reporting.write_diagnostics(out, per_method, progress, info)
    curves = {m: [rows for rows in runs if rows is not None] for m, runs in progress.items()}
    training_curves.write_curves(out, curves, curves_title(preset.name, seeds), horizon=preset.train.horizon)
    # a row trained on a moving box has no training pose: its Table I trials were on new poses (``setting``)
    gen = {m: {"fixed": [r if r is None or r.get("setting", "fixed") == "fixed" else None for r in per_method[m]],
               "perceive": [result_of(learned_job_id(m, k), PERCEIVE_KEY) for k in ks],  # None in older records
               "moved": [result_of(learned_job_id(m, k), "moved") for k in ks],
               "outside": [result_of(f"generalisation-{m}-seed{k}") for k in ks]} for m in learned}
    reporting.write_generalisation(out, gen, {
        **info, "generalisation_trials": preset.generalisation_trials,
        "generalisation_seeds": [GENERALISATION_SEED_BASE + k for k in ks],
        "train_box_x_range_m": list(TRAIN_BOX_X_RANGE_M), "train_box_y_range_m": list(TRAIN_BOX_Y_RANGE_M),
        "outside_box_x_range_m": list(preset.generalisation_box_x_range_m),
        "outside_box_y_range_m": list(preset.generalisation_box_y_range_m),
        "train_box_yaw_range_rad": list(TRAIN_BOX_YAW_RANGE_RAD),
        "outside_box_yaw_range_rad": list(preset.generalisation_box_yaw_range_rad),
    })
    write_rl_report(out, gen, info)  # rl_diagnostics.* and rl_paths.png: what π_RL does in each setting
    return {"rows": rows}


__all__ = ["build_reports"]
