# Frozen at commit 13b694970438acb4c5b8d118eb1be46f651a698f (2026-12-24): it ran against the package as it was then, and may not run on a later one
# (rerun it from `git worktree add /tmp/frozen 13b694970438`). Not linted or typed with the package:
# pyproject.toml excludes docs/results/scripts/ from ruff and mypy.
"""Run chosen jobs of a committed study (its SAC and Residual rows, say), then rebuild its reports in place.

Why: a committed study folder (``docs/results/<study>/``) keeps its job records (``jobs/``) but not the trained
files (``runs/``), and the study driver reruns a job whose files are gone. This script runs the chosen jobs with
the library's own ``run_job`` and stores them with its own ``_store``, on a local pool of 2 processes, into a work
folder that holds only the study's ``vae`` job; a job starts once the jobs it needs have finished there. The one
input the learned jobs need, ``runs/vae/vae.pt``, is a β-VAE the package ships: for the 5-seed paper study
``guapo_robosuite/models/vae.pt``, its ``vae`` job output byte for byte (the sidecar ``vae.json`` says so, and the
size matches the record's ``artifact_bytes``); for the learned-detector study (``--vae-source shipped``)
``guapo_robosuite/models/vae_quick.pt``, the file its ``vae`` job recorded (same sha256). Then ``report`` copies the
new records into the committed ``jobs/``, rebuilds the tables, curves, diagnostics and generalisation report from
all the records with the study's own report code, and enters the new jobs, and this run in ``driver_runs``, in
``manifest.json``.

Run it with the interpreter of a worktree at the study's commit (the records must match that code's job specs)::

    cd /work/wt-paper5b    # git worktree at 9bb450e, the commit of the paper study's method rows
    MUJOCO_GL=egl PYOPENGL_PLATFORM=egl OMP_NUM_THREADS=1 .venv/bin/python /path/to/baseline_jobs.py run \\
        /work/studies/paper5 /path/to/docs/results/paper_study_5seeds guapo-paper-sac,guapo-moving-box \\
        /path/to/guapo_robosuite/models/vae.pt sac-seed0,residual-seed0,generalisation-sac-seed0,...
    .venv/bin/python /path/to/baseline_jobs.py report /work/studies/paper5 \\
        /path/to/docs/results/paper_study_5seeds guapo-paper-sac,guapo-moving-box

``rows`` prints, for each method named, the per-seed markdown table that the study's page gives (training
insertions, first insertion, the fixed-box trials, the generalisation trials) from the committed records::

    python3 /path/to/baseline_jobs.py rows /path/to/docs/results/paper_study_5seeds sac,residual

``curves`` redraws a committed study's ``curves.png`` from its records with the installed package's Fig. 4 code
(run it with main's interpreter, after each ``report``, which draws them with the study's own code: that code
drew two GUAPO rows in the same blue)::

    .venv/bin/python docs/results/scripts/baseline_jobs.py curves docs/results/paper_study_5seeds \
        guapo-paper-sac,guapo-moving-box

``WORKERS=1`` runs one job at a time (default 2). The preset, detector and seed count come from the committed folder's ``study.json`` and ``manifest.json``;
``VARIANTS`` are the study's ``--variant`` rows (comma-separated).
"""

from __future__ import annotations

import dataclasses
import datetime
import json
import os
import shutil
import sys
from pathlib import Path

from guapo_robosuite.experiments import study as S
from guapo_robosuite.experiments.engines import make_engine

#: The engine name this script's runs have in the manifest's driver_runs.
ENGINE = "local (docs/results/scripts/baseline_jobs.py)"


def study_of(committed: Path) -> tuple[S.StudyPreset, str, int]:
    """The committed study's preset and detector (its ``study.json``) and seed count (its ``manifest.json``)."""
    saved = json.loads((committed / "study.json").read_text())
    fields = {k: tuple(v) if isinstance(v, list) else v for k, v in saved["preset"].items() if k != "name"}
    p = dataclasses.replace(S.get_preset(saved["preset"]["name"]), **fields)
    if p.to_dict() != saved["preset"]:
        raise SystemExit(f"this code's preset differs from {committed}/study.json: run it at the study's commit")
    seeds = len(json.loads((committed / "manifest.json").read_text())["seeds"]["indices"])
    return p, saved["detector"], seeds


def ok_record(folder: Path, job_id: str) -> dict | None:
    """The record ``folder/jobs/<job_id>.json`` if the job finished (its status is ok), else None."""
    path = folder / "jobs" / f"{job_id}.json"
    rec = json.loads(path.read_text()) if path.is_file() else None
    return rec if rec and rec.get("status") == "ok" else None


def run(out: Path, committed: Path, vae: Path, order: list[str], variants: tuple[str, ...]) -> None:
    p, detector, seeds = study_of(committed)
    specs = {s.job_id: s for s in S.plan_jobs(p, seeds, detector, variants)}
    (out / "jobs").mkdir(parents=True, exist_ok=True)
    (out / "runs" / "vae").mkdir(parents=True, exist_ok=True)
    shutil.copy(committed / "jobs" / "vae.json", out / "jobs" / "vae.json")
    shutil.copy(vae, out / "runs" / "vae" / "vae.pt")
    S._check_study_file(out, p, detector)
    todo = [specs[j] for j in order if S._load_record(out, specs[j]) is None]
    print("todo", [s.job_id for s in todo], flush=True)
    engine = make_engine(S.run_job, None, int(os.environ.get("WORKERS", "2")))  # local processes

    def finished(job_id: str) -> bool:  # its record says ok (the vae record lacks its vae_recon.png here)
        return ok_record(out, job_id) is not None

    def ready() -> list[S.JobSpec]:  # a job starts once the jobs it needs are finished here
        return [s for s in todo if all(finished(d) for d in s.deps)]

    while todo or engine.pending():
        while (can := ready()) and engine.pending() < engine.capacity:
            spec = can[0]
            todo.remove(spec)
            engine.submit(dataclasses.replace(spec, inputs=S._inputs_for(out, spec),
                                              scratch_dir=str(out / "scratch" / spec.job_id)))
            print("submitted", spec.job_id, flush=True)
        if not engine.pending():
            raise SystemExit(f"nothing can start: {[s.job_id for s in todo]} need jobs that are not finished")
        for spec, record in engine.wait():
            stored = S._store(out, record, engine.name)
            print(stored["status"], spec.job_id, stored.get("wall_time_s"), stored.get("error", ""), flush=True)
    engine.close()


def copy_new_records(out: Path, committed: Path, job_ids: list[str]) -> list[str]:
    """Copy into ``committed/jobs`` each finished record of ``out`` that ``committed/manifest.json`` does not hold
    yet (no finished entry of that job with the record's ``started_at``), and return their ids. A job that an
    earlier run in the same work folder finished, and whose report entered it, is not new; one whose report stopped
    before it wrote the manifest still is."""
    entered = json.loads((committed / "manifest.json").read_text()).get("jobs", {})
    new = []
    for job_id in job_ids:
        rec, entry = ok_record(out, job_id), entered.get(job_id, {})
        if rec is None or (entry.get("status") in ("ok", "resumed") and entry.get("started_at") == rec.get("started_at")):
            continue
        shutil.copy(out / "jobs" / f"{job_id}.json", committed / "jobs" / f"{job_id}.json")
        new.append(job_id)
    return new


def report(out: Path, committed: Path, variants: tuple[str, ...]) -> None:
    p, detector, seeds = study_of(committed)
    specs = S.plan_jobs(p, seeds, detector, variants)
    new = copy_new_records(out, committed, [s.job_id for s in specs if s.job_id != "vae"])
    records = {}
    for spec in specs:  # the records only: the committed folder has no runs/
        rec = ok_record(committed, spec.job_id)
        if rec is not None and rec.get("spec") == spec.key():
            records[spec.job_id] = rec
    build = getattr(S, "_build_reports", None)  # the one-module study; later versions: study.report.build_reports
    if build is None:
        from guapo_robosuite.experiments.study.report import build_reports as build
    build(committed, p, seeds, detector, records, variants)
    _add_to_manifest(committed, specs, records, new)
    print(f"{len(new)} new records ({', '.join(new)}); pending: "
          f"{', '.join(s.job_id for s in specs if s.job_id not in records) or 'none'}")


def _add_to_manifest(committed: Path, specs: list, records: dict, new: list[str]) -> None:
    """Enter the new jobs in the committed ``manifest.json`` (its other entries stay, except a ``pending`` one
    whose finished record is committed, which becomes ``ok`` from that record) and this run in its
    ``driver_runs``: from the first new job's start to the last one's end. A job is new once: a later run in the
    same work folder enters only its own jobs, and a report rerun with nothing new leaves ``driver_runs`` as it is."""
    path = committed / "manifest.json"
    manifest = json.loads(path.read_text())
    by_id = {s.job_id: s for s in specs}
    # the new jobs, and any job the manifest still calls pending although its finished record is committed (a
    # study driver stopped before it wrote its final manifest): that record names its own engine
    stale = [j for j in records if j not in new and manifest["jobs"].get(j, {}).get("status") == "pending"]
    for job in [*new, *stale]:
        rec, spec = records[job], by_id[job]
        manifest["jobs"][job] = {"kind": spec.kind, "method": spec.method, "status": "ok", "resumed": False,
                                 "deps": list(spec.deps), "engine": ENGINE if job in new else rec.get("engine"),
                                 **{k: rec.get(k) for k in ("wall_time_s", "host", "git_commit", "started_at",
                                                            "finished_at")}}
    manifest["job_wall_time_s_total"] = round(sum(float(r.get("wall_time_s") or 0.0) for r in records.values()), 3)
    if new:
        started = min(records[j]["started_at"] for j in new)
        finished = max(records[j]["finished_at"] for j in new)
        wall = (datetime.datetime.fromisoformat(finished) - datetime.datetime.fromisoformat(started)).total_seconds()
        runs = [r for r in manifest.get("driver_runs", []) if not (r.get("engine") == ENGINE and r.get("started_at") == started)]
        manifest["driver_runs"] = [*runs, {"started_at": started, "finished_at": finished, "wall_time_s": wall,
                                           "git_commit": records[new[0]].get("git_commit"), "engine": ENGINE,
                                           "jobs_run": len(new), "argv": sys.argv}]
    tmp = path.with_name(f".{path.name}.tmp")
    tmp.write_text(json.dumps(manifest, indent=2) + "\n")
    os.replace(tmp, path)  # never a half-written manifest


ROW_HEAD = ("| Training seed | Training insertions (of {n} episodes) | First insertion | Fixed box, {t} trials "
            "| Steps to success | entered S_u | entered Ŝ_u | Outside the range ({g} trials) |\n|---|---|---|---|---|---|---|---|")


def seed_row(committed: Path, method: str, seed: int) -> str:
    """One seed's row: insertions and first insertion from the training record's per-iteration progress (an
    iteration's success is the fraction of its episodes that inserted), the fixed-box evaluation, and the success
    rate of its generalisation job; "not run yet" where a record is missing."""
    rec = ok_record(committed, f"{method}-seed{seed}")
    if rec is None:
        return f"| {seed} | not run yet |  |  |  |  |  |  |"
    per_iter = rec["spec"]["preset"]["episodes_per_iteration"]
    progress = rec["result"]["progress"]
    inserted = round(sum(it["success"] * per_iter for it in progress))
    first = next((it["iteration"] for it in progress if it["success"] > 0), "none")
    ev, gen = rec["result"]["evaluation"], ok_record(committed, f"generalisation-{method}-seed{seed}")
    steps = "n/a" if ev["avg_steps_to_success"] is None else f"{ev['avg_steps_to_success']:.1f}"
    outside = "not run yet" if gen is None else f"{100 * gen['result']['evaluation']['success_rate']:.1f} %"
    return (f"| {seed} | {inserted} | {first} | {100 * ev['success_rate']:.1f} % | {steps} "
            f"| {100 * ev['entered_S_u']:.1f} % | {100 * ev['entered_S_u_hat']:.1f} % | {outside} |")


def rows(committed: Path, methods: list[str]) -> None:
    manifest = json.loads((committed / "manifest.json").read_text())
    preset = json.loads((committed / "study.json").read_text())["preset"]
    head = ROW_HEAD.format(n=preset["iterations"] * preset["episodes_per_iteration"], t=preset["eval_trials"],
                           g=preset["generalisation_trials"])
    for method in methods:
        print(f"{method}:\n\n{head}")
        for seed in range(len(manifest["seeds"]["indices"])):
            print(seed_row(committed, method, seed))
        print()


def curves(committed: Path, variants: tuple[str, ...]) -> None:
    """Redraw the committed study's ``curves.png`` from its records with this package's Fig. 4 code (its line
    colours: each row its own), the title and series as the study's report draws them."""
    from guapo_robosuite.experiments.curves import write_curves
    from guapo_robosuite.experiments.rows import learned_rows
    from guapo_robosuite.experiments.study.report import curves_title

    preset = json.loads((committed / "study.json").read_text())["preset"]
    seeds = len(json.loads((committed / "manifest.json").read_text())["seeds"]["indices"])
    runs = {m: [r["result"]["progress"] for k in range(seeds) if (r := ok_record(committed, f"{m}-seed{k}"))]
            for m in learned_rows(variants)}
    write_curves(committed, runs, curves_title(preset["name"], seeds), horizon=preset["horizon"])


def main() -> None:
    if sys.argv[1] == "rows":
        rows(Path(sys.argv[2]), sys.argv[3].split(","))
        return
    if sys.argv[1] == "curves":
        curves(Path(sys.argv[2]), tuple(sys.argv[3].split(",")))
        return
    mode, out, committed, variants = sys.argv[1], Path(sys.argv[2]), Path(sys.argv[3]), tuple(sys.argv[4].split(","))
    if mode == "run":
        run(out, committed, Path(sys.argv[5]), sys.argv[6].split(","), variants)
    elif mode == "report":
        report(out, committed, variants)
    else:
        raise SystemExit(f"mode must be run, report, rows or curves, got {mode!r}")


if __name__ == "__main__":
    main()
