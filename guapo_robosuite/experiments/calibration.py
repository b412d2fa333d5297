"""Calibrating a task tier against the paper's scripted rows of Table I (§V-A, §V-B): ``guapo dev calibrate``.

The four scripted rows involve no learning, so they measure the task itself: MB-Perfect (the true hole), MB-DOPE
(the perceived hole), and both with injected random actions of σ = the task's ``scripted_noise_std_m`` (§V-A: 2.5 to
3 cm). A candidate task is a tier with fields changed on top (:func:`~guapo_robosuite.environments.tasks.task_config`),
σ among them. Each row is run for ``trials`` trials on each of ``seeds`` training-side seeds
(:data:`CALIBRATION_SEED_BASE` onwards, apart from the study's evaluation seeds), and pooled: success k of n with its
95 % Clopper–Pearson interval, and the mean steps of the successful trials.

A row *matches* the paper when its pooled rate lies inside the paper row's band (:data:`PAPER_BANDS`: the 95 %
Clopper–Pearson interval of the paper's 30-trial figure) and, for MB-Perfect and MB-Rand-Perfect, its steps lie within
±30 % of the paper's (158.3 and 554.1).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from guapo_robosuite.environments.make import make_peg_in_hole
from guapo_robosuite.environments.tasks import task_config, task_name_of
from guapo_robosuite.errors import ConfigError
from guapo_robosuite.experiments.evaluation import run_episode, scripted_method
from guapo_robosuite.experiments.statistics import clopper_pearson
from guapo_robosuite.methods import REGISTRY
from guapo_robosuite.seeding import episode_seed

#: The scripted rows, in Table I's order: (noise on, perceive), from the method registry.
SCRIPTED_ROWS: Mapping[str, tuple[bool, bool]] = {
    m.name: (m.random_actions, m.perceives) for m in REGISTRY if not m.learned}
#: The first seed of a calibration; the study evaluates from 10_000 (``study.plan.EVAL_SEED_BASE``).
CALIBRATION_SEED_BASE = 500
#: Each row's band of success rates: the 95 % Clopper–Pearson interval of the paper's figure over its 30 trials
#: (30/30, 0/30, 26/30, 8/30), rounded as the task's done-when states them.
PAPER_BANDS: Mapping[str, tuple[float, float]] = {
    "mb-perfect": (0.90, 1.0), "mb-dope": (0.0, 0.10), "mb-rand-perfect": (0.70, 0.97), "mb-rand-dope": (0.10, 0.45)}
#: The paper's mean steps to success (Table I, the registry's rows) for the rows whose steps are matched (those with
#: the true hole, MB-Perfect and MB-Rand-Perfect), ±:data:`STEPS_TOLERANCE`.
PAPER_STEPS: Mapping[str, float] = {m.name: float(m.paper_row["avg_steps_to_success"] or 0.0) for m in REGISTRY
                                    if not m.learned and not m.perceives}
STEPS_TOLERANCE = 0.30


def row_result(row: str, records: Sequence[Mapping[str, Any]]) -> dict[str, Any]:
    """Pooled figures of one row's trial records: successes, trials, rate and its interval, mean steps, match."""
    k = sum(bool(r["success"]) for r in records)
    n = len(records)
    steps = [r["steps"] for r in records if r["success"]]
    mean_steps = float(np.mean(steps)) if steps else None
    lo, hi = PAPER_BANDS[row]
    rate = k / n
    matches = lo <= rate <= hi
    if row in PAPER_STEPS:
        target = PAPER_STEPS[row]
        matches = matches and mean_steps is not None and abs(mean_steps - target) <= STEPS_TOLERANCE * target
    return {"successes": k, "trials": n, "success_rate": rate, "ci95": list(clopper_pearson(k, n)),
            "avg_steps_to_success": mean_steps, "matches_paper": bool(matches),
            "sim_unstable_episodes": sum(r.get("sim_unstable") is not None for r in records)}


def calibrate_candidate(
    name: str, task: str, fields: Mapping[str, Any], *, trials: int, seeds: int,
    rows: Sequence[str] = tuple(SCRIPTED_ROWS), seed_base: int = CALIBRATION_SEED_BASE, detector: str = "simulated",
) -> dict[str, Any]:
    """The scripted ``rows`` on the tier ``task`` with ``fields`` on top, ``trials`` × ``seeds`` trials each.

    The trials of seed s are ``episode_seed(seed_base + s, t)``, as ``evaluate`` runs them. The σ of the random
    actions is the config's ``scripted_noise_std_m`` (a field like any other). Returns
    ``{"name", "task", "fields", "noise_std_m", "resolved_task", "rows": {row: row_result}, "matches": n}``.
    """
    unknown = sorted(set(rows) - set(SCRIPTED_ROWS))
    if unknown:
        raise ConfigError(f"unknown scripted row(s) {unknown}; choose from {list(SCRIPTED_ROWS)}")
    for flag, value in (("trials", trials), ("seeds", seeds)):
        if isinstance(value, bool) or not isinstance(value, int) or value < 1:
            raise ConfigError(f"{flag} must be a positive integer, got {value!r}")
    config = task_config(task, **dict(fields))
    env = make_peg_in_hole(config, seed=seed_base, use_wrist_camera=False)
    results: dict[str, Any] = {}
    try:
        for row in rows:
            noisy, perceive = SCRIPTED_ROWS[row]
            method = scripted_method(row, noisy, perceive)(env, detector)
            records = [run_episode(env, method, episode_seed(seed_base + s, t))
                       for s in range(seeds) for t in range(trials)]
            results[row] = row_result(row, records)
    finally:
        env.close_renderers()
        env.close()
    return {"name": name, "task": task, "fields": dict(fields), "noise_std_m": config.scripted_noise_std_m,
            "resolved_task": task_name_of(config), "rows": results,
            "matches": sum(r["matches_paper"] for r in results.values())}


def format_calibration(candidates: Sequence[Mapping[str, Any]]) -> str:
    """A markdown table: one line per candidate, each row's pooled rate [95 % CI] and steps, and the matches."""
    rows = [r for r in SCRIPTED_ROWS if any(r in c["rows"] for c in candidates)]
    head = "| candidate | changes | " + " | ".join(rows) + " | rows matching |"
    lines = [head, "|" + "---|" * (len(rows) + 3)]
    for c in candidates:
        changes = ", ".join(f"{k}={v}" for k, v in c["fields"].items()) or "(the tier)"
        if "scripted_noise_std_m" not in c["fields"] and c["noise_std_m"] != _tier_noise(c["task"]):
            changes += f", noise σ={c['noise_std_m']}"  # a file written before σ was a field
        cells = []
        for r in rows:
            res = c["rows"].get(r)
            if res is None:
                cells.append("")
                continue
            steps = "" if res["avg_steps_to_success"] is None else f", {res['avg_steps_to_success']:.0f} steps"
            cells.append(f"{100 * res['success_rate']:.0f}% [{100 * res['ci95'][0]:.0f}–{100 * res['ci95'][1]:.0f}]"
                         f"{steps}")
        lines.append(f"| {c['name']} ({c['task']}) | {changes} | " + " | ".join(cells) +
                     f" | {c['matches']}/{len(c['rows'])} |")
    bands = "; ".join(f"{r} {100 * lo:.0f}–{100 * hi:.0f}%" for r, (lo, hi) in PAPER_BANDS.items())
    return "\n".join(lines) + f"\n\nPaper bands: {bands}; steps within ±30 % of 158.3 (MB-Perfect) and 554.1 (MB-Rand-Perfect).\n"


def _tier_noise(task: str) -> float | None:
    """The tier's σ of the random actions (None for a name that is no longer a tier)."""
    try:
        return task_config(task).scripted_noise_std_m
    except ConfigError:
        return None


def read_candidates(spec: Any) -> list[dict[str, Any]]:
    """Candidates as a list of ``{"name", "task", "fields", "noise_std_m"?}`` (a JSON file's content), checked: each
    name unique, each task a tier, each ``fields`` a mapping of config fields (:class:`ConfigError` naming it).
    ``noise_std_m`` is short for the field ``scripted_noise_std_m``."""
    if not isinstance(spec, list) or not spec:
        raise ConfigError("the candidates must be a non-empty JSON list of {name, task, fields[, noise_std_m]}")
    out, names = [], set()
    for i, c in enumerate(spec):
        if not isinstance(c, Mapping) or not isinstance(c.get("name"), str) or set(c) - {"name", "task", "fields",
                                                                                     "noise_std_m"}:
            raise ConfigError(f"candidate {i} must be an object with a string 'name' and only 'task', 'fields' and "
                              f"'noise_std_m' besides, got {c!r}")
        if c["name"] in names:
            raise ConfigError(f"candidate name {c['name']!r} is given twice")
        names.add(c["name"])
        fields = c.get("fields", {})
        if not isinstance(fields, Mapping):
            raise ConfigError(f"candidate {c['name']!r}: 'fields' must be an object of PegInHoleConfig fields")
        task = c.get("task", "paper")
        fields = dict(fields)
        if "noise_std_m" in c:
            noise = c["noise_std_m"]
            if isinstance(noise, bool) or not isinstance(noise, (int, float)) or not 0.0 <= noise < float("inf"):
                raise ConfigError(f"candidate {c['name']!r}: noise_std_m must be a finite number >= 0, got {noise!r}")
            fields["scripted_noise_std_m"] = float(noise)
        task_config(task, **fields)  # the tier exists and the fields are valid
        out.append({"name": c["name"], "task": task, "fields": fields})
    return out


def run_calibration(candidates: Sequence[Mapping[str, Any]], out: str, *, trials: int, seeds: int,
                    rows: Sequence[str] = tuple(SCRIPTED_ROWS), progress: bool = True,
                    seed_base: int = CALIBRATION_SEED_BASE) -> list[dict[str, Any]]:
    """Calibrate each candidate, writing ``out``/calibration.json and .md after each one (atomically). A rerun on
    the same folder with the same settings keeps the finished candidates and runs the rest; other settings are
    refused. ``seed_base`` is :data:`CALIBRATION_SEED_BASE` for a search; a chosen candidate is confirmed on the
    study's evaluation seeds (``study.plan.EVAL_SEED_BASE``), which no search has seen."""
    import json
    from pathlib import Path

    from tqdm import tqdm

    from guapo_robosuite.io.atomic import atomic_write_bytes, atomic_write_json

    folder = Path(out)
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / "calibration.json"
    settings = {"trials": trials, "seeds": seeds, "rows": list(rows), "seed_base": seed_base}
    done: list[dict[str, Any]] = []
    if path.is_file():
        try:
            saved = json.loads(path.read_text())
            candidates_done = list(saved["candidates"])
        except (OSError, ValueError, KeyError, TypeError) as exc:
            raise ConfigError(f"{str(path)!r} is not a calibration file this command wrote ({exc}): use another "
                              "--out") from None
        if saved.get("settings") != settings:
            raise ConfigError(f"{str(path)!r} was run with {saved.get('settings')}, not {settings}: use another --out")
        done = candidates_done
    finished = {c["name"]: c for c in done}
    for c in tqdm(candidates, desc="calibrate", unit="candidate", disable=not progress):
        if c["name"] in finished:
            continue
        result = calibrate_candidate(c["name"], c["task"], c["fields"], trials=trials, seeds=seeds, rows=rows,
                                     seed_base=seed_base)
        done.append(result)
        finished[c["name"]] = result
        atomic_write_json(path, {"settings": settings, "candidates": done})
        atomic_write_bytes(folder / "calibration.md", format_calibration(done).encode())
    return done
