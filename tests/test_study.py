"""``guapo reproduce`` (experiments/study/) on the tiny preset: every file, seven rows with CIs, resume,
failure isolation, valid figure and videos; presets, seeds and statistics.

The study itself runs once per pytest run, for all xdist workers (conftest's ``tiny_study_run``: ``guapo reproduce
--preset tiny --seeds 1``, whose ``reproduce`` dict is the ``tiny_study`` fixture; one seed, shared with
test_study_ray.py, test_cli.py and test_fault_train.py), about 80 s on two idle cores; every test that changes a study
works on a copy of its folder (``tiny_study_copy``). Intervals over several seeds
are checked on the report functions directly (:func:`test_table_of_three_seeds_has_student_t_intervals`).
"""

from __future__ import annotations

import csv
import json
import math
import shutil
from pathlib import Path
from typing import Any

import imageio.v3 as iio
import numpy as np
import pytest

from guapo_robosuite.environments.tasks import DEFAULT_TASK, TASK_NAMES
from guapo_robosuite.errors import ConfigError
from guapo_robosuite.experiments.evaluation import episode_seed
from guapo_robosuite.experiments.reporting import table_rows, write_table
from guapo_robosuite.experiments.statistics import mean_ci
from guapo_robosuite.experiments.study import PRESETS, StudyPreset, get_preset, plan_jobs, reproduce
from guapo_robosuite.experiments.study.preset import TRAIN_BOX_YAW_RANGE_RAD, recorded_preset
from guapo_robosuite.experiments.study.records import UNRECORDED_TASK, finished_records, study_task
from guapo_robosuite.experiments.videos import PANEL_PX, frame_count
from guapo_robosuite.methods import ALL_METHODS, LEARNED_METHODS
from guapo_robosuite.training import training_episode_seed
from tests.conftest import TINY_STUDY_SEEDS, Guapo

SEEDS = TINY_STUDY_SEEDS
FILES = ("table.md", "table.csv", "table.json", "curves.png", "generalisation.md", "generalisation.json",
         "diagnostics.md", "diagnostics.json", "rl_diagnostics.md", "rl_diagnostics.json", "rl_paths.png",
         "manifest.json", "study.json")
METRICS = ("success_rate", "avg_steps_to_success", "entered_S_u", "entered_S_u_hat")


TinyStudy = tuple[Path, dict[str, Any]]


def load(path: Path) -> Any:
    return json.loads(path.read_text())


def test_end_to_end_every_file_and_seven_rows_with_cis(tiny_study: TinyStudy) -> None:
    out, result = tiny_study
    assert result["failed"] == [] and result["skipped"] == []
    for name in FILES:
        assert (out / name).is_file(), name
    table = load(out / "table.json")
    assert [r["method"] for r in table["rows"]] == list(ALL_METHODS)
    for row in table["rows"]:
        assert row["n_seeds"] == SEEDS
        for metric in METRICS:
            cell = row[metric]
            assert set(cell) >= {"mean", "ci95"}
            if cell["mean"] is not None:
                lo, hi = cell["ci95"]
                assert lo <= cell["mean"] <= hi and cell["n"] >= 1
        assert row["success_rate"]["mean"] is not None and len(row["success_rate"]["per_seed"]) == SEEDS
    hat = {r["method"]: r["entered_S_u_hat"]["mean"] for r in table["rows"]}
    assert hat["mb-perfect"] is None and hat["mb-dope"] is not None  # perfect state has no Ŝ_u
    with open(out / "table.csv") as f:
        rows = list(csv.DictReader(f))
    assert [r["method"] for r in rows] == list(ALL_METHODS) and "success_rate_ci95_lo" in rows[0]
    assert float(rows[-1]["success_rate_paper"]) == pytest.approx(0.93)
    md = (out / "table.md").read_text()
    table_i, robust = md.split("## Success over all trials, IQM and probability of improvement")
    assert sum(line.startswith("| ") for line in table_i.splitlines()) == 1 + len(ALL_METHODS) and "469.6" in md
    assert sum(line.startswith("| ") for line in robust.splitlines()) == 1 + len(ALL_METHODS)
    trials = PRESETS["tiny"].eval_trials * SEEDS  # pooled over the evaluation episodes (test_robust_statistics.py)
    assert [(r["method"], r["pooled"]["trials"]) for r in table["robust_statistics"]["rows"]] == [
        (m, trials) for m in ALL_METHODS]
    gen = load(out / "generalisation.json")
    assert [(r["method"], r["setting"]) for r in gen["rows"]] == [
        (m, s) for m in LEARNED_METHODS for s in ("fixed", "perceive", "moved", "outside")]
    assert all(r["n_seeds"] == SEEDS for r in gen["rows"])
    diag = {r["method"]: r for r in load(out / "diagnostics.json")["rows"]}
    assert list(diag) == list(ALL_METHODS) and all(r["n_seeds"] == SEEDS for r in diag.values())
    assert diag["mb-perfect"]["hole_error_cm"]["mean"] is None and diag["mb-dope"]["hole_error_cm"]["mean"] > 0
    assert diag["guapo"]["training_insertions"]["mean"] is not None and diag["mb-dope"]["training_insertions"]["mean"] is None
    assert all(r["final_tip_to_hole_cm"]["mean"] > 0 for r in diag.values())
    for method in LEARNED_METHODS:  # each learned trial records π_RL's steps and mean |a_RL| per axis
        learned = load(out / "jobs" / f"{method}-seed0.json")["result"]
        for e in learned["evaluation"]["episodes"]:
            a = e["rl_action_abs_mean"]
            assert e["rl_steps"] >= 0 and (a is None) == (e["rl_steps"] == 0)
            assert a is None or (len(a) == 3 and all(0.0 <= v <= 1.0 for v in a))
        perceive = learned["perceive"]  # the training pose (as Table I's trials), perception in every trial
        assert perceive["setting"] == "perceive" and len(perceive["episodes"]) == PRESETS["tiny"].eval_trials
        assert all(e["perception"] and e["box_pos_world"] == f["box_pos_world"]
                   for e, f in zip(perceive["episodes"], learned["evaluation"]["episodes"]))
        assert perceive["episodes"][0]["tip_path"]["rl"].count("1") == perceive["episodes"][0]["rl_steps"]
        # a run that carries no localisation over played these episodes once, in the "fixed" evaluation
        carries = method == "guapo" and learned["train"]["goal_localized"]
        assert perceive.get("same_episodes_as") == (None if carries else "fixed")
        if not carries:
            assert {k: v for k, v in perceive.items() if k not in ("setting", "same_episodes_as")} == {
                k: v for k, v in learned["evaluation"].items() if k != "setting"}
    rl = {(r["method"], r["setting"]) for r in load(out / "rl_diagnostics.json")["rows"] if r["n_seeds"] == SEEDS}
    assert rl == {(m, s) for m in LEARNED_METHODS for s in ("fixed", "perceive", "moved", "outside")}
    manifest = load(out / "manifest.json")
    assert manifest["preset"]["name"] == "tiny" and manifest["seeds"]["training"] == list(range(SEEDS))
    assert set(manifest["seeds"]["evaluation"]).isdisjoint(manifest["seeds"]["training"])
    assert {"torch", "robosuite", "mujoco"} <= set(manifest["versions"]) and "git_commit" in manifest
    assert manifest["machine"]["cpu_count"] >= 1 and manifest["engine"]["name"] == "local"
    assert len(manifest["jobs"]) == 1 + SEEDS * 10 + 1
    assert all(j["status"] == "ok" and j["wall_time_s"] > 0 for j in manifest["jobs"].values())


def test_figure_and_videos_decode_with_the_expected_frames_and_size(tiny_study: TinyStudy) -> None:
    out, _ = tiny_study
    png = iio.imread(out / "curves.png")
    assert png.shape[:2] == (400, 1000) and png.std() > 0
    record = load(out / "jobs" / "video-guapo-seed0.json")
    videos = record["result"]["videos"]
    preset = PRESETS["tiny"]
    assert len(videos) == preset.video_episodes
    for v in videos:
        frames = iio.imread(out / v["path"], index=None)  # (n, H, W, 3)
        assert frames.shape[0] == v["frames"] == frame_count(v["steps"], preset.video_stride)
        assert frames.shape[1:3] == (240, 320 + PANEL_PX)
        assert 1 <= v["steps"] <= preset.train.horizon
    learned = load(out / "jobs" / "guapo-seed0.json")["result"]
    trial0 = learned["evaluation"]["episodes"][0]
    assert videos[0]["steps"] == trial0["steps"] and videos[0]["success"] == trial0["success"]  # the same trial


def test_resume_skips_finished_jobs_and_reruns_a_missing_one(tiny_study_copy: Path) -> None:
    out = tiny_study_copy
    before = (out / "table.json").read_text()
    records = {p.name: (p.read_bytes(), p.stat().st_mtime_ns) for p in (out / "jobs").iterdir()}
    again = reproduce("tiny", SEEDS, out, workers=2, progress=False)
    assert set(again["jobs"].values()) == {"resumed"}
    assert {p.name: (p.read_bytes(), p.stat().st_mtime_ns) for p in (out / "jobs").iterdir()} == records  # none rerun
    assert (out / "table.json").read_text() == before
    runs = load(out / "manifest.json")["driver_runs"]  # both runs on record, the first with its jobs
    assert len(runs) == 2 and all(r["finished_at"] for r in runs) and [r["jobs_run"] for r in runs][1] == 0
    assert runs[0]["jobs_run"] == len(load(out / "manifest.json")["jobs"])
    (out / "jobs" / "mb-rand-perfect-seed0.json").unlink()
    third = reproduce("tiny", SEEDS, out, workers=1, progress=False)
    assert {j for j, s in third["jobs"].items() if s != "resumed"} == {"mb-rand-perfect-seed0"}
    assert third["jobs"]["mb-rand-perfect-seed0"] == "ok"
    assert (out / "table.json").read_text() == before  # seeded: the rerun gives the same numbers


def test_a_failed_job_is_reported_and_the_others_are_kept(tiny_study_copy: Path) -> None:
    out = tiny_study_copy
    (out / "runs" / "vae" / "vae.pt").write_bytes(b"not a checkpoint")
    for job in ("guapo-seed0", "generalisation-guapo-seed0", "video-guapo-seed0"):
        (out / "jobs" / f"{job}.json").unlink()
    result = reproduce("tiny", SEEDS, out, workers=1, progress=False)
    assert result["failed"] == ["guapo-seed0"]
    assert result["skipped"] == ["generalisation-guapo-seed0", "video-guapo-seed0"]
    manifest = load(out / "manifest.json")
    assert "DataFileError" in manifest["jobs"]["guapo-seed0"]["traceback"]
    assert manifest["failed"] == ["guapo-seed0"] and manifest["jobs"]["sac-seed0"]["status"] == "resumed"
    assert load(out / "jobs" / "guapo-seed0.json")["status"] == "failed"
    rows = {r["method"]: r for r in load(out / "table.json")["rows"]}
    assert len(rows) == len(ALL_METHODS)
    assert rows["guapo"]["n_seeds"] == 0 and rows["guapo"]["success_rate"]["mean"] is None
    assert rows["sac"]["n_seeds"] == SEEDS
    assert "Missing seeds" in (out / "table.md").read_text()


def test_table_of_three_seeds_has_student_t_intervals(tmp_path: Path) -> None:
    def fake(success: float, steps: float | None) -> dict[str, Any]:
        return {"success_rate": success, "avg_steps_to_success": steps, "entered_S_u": 1.0, "entered_S_u_hat": None}

    per_method = {m: [fake(0.5, 100.0), fake(0.6, None), fake(0.7, 140.0)] for m in ALL_METHODS}
    rows = table_rows(per_method)
    write_table(tmp_path, rows, {"preset": "x", "seeds": [0, 1, 2], "detector": "simulated", "eval_trials": 30})
    table = load(tmp_path / "table.json")
    cell = table["rows"][0]["success_rate"]
    half = 4.302652729911275 * 0.1 / math.sqrt(3)
    assert np.allclose(cell["ci95"], [0.6 - half, 0.6 + half]) and cell["n"] == 3
    steps = table["rows"][0]["avg_steps_to_success"]  # the seed without a success is left out
    assert steps["mean"] == pytest.approx(120.0) and steps["n"] == 2 and steps["ci95"][0] < 120.0
    assert table["rows"][0]["entered_S_u_hat"]["mean"] is None
    md = (tmp_path / "table.md").read_text()
    assert "60.0% [" in md and "degenerate" not in md
    assert steps["ci95"][0] < 0 and "120.0 [0.0, " in md  # shown clipped to the range of a step count
    write_table(tmp_path, rows, {"preset": "x", "seeds": [0, 1, 2], "detector": "simulated", "eval_trials": 30,
                                 "horizon": 200})
    assert steps["ci95"][1] > 200 and "120.0 [0.0, 200.0]" in (tmp_path / "table.md").read_text()
    with open(tmp_path / "table.csv") as f:
        assert float(next(csv.DictReader(f))["success_rate_ci95_hi"]) == pytest.approx(0.6 + half)


def test_a_folder_of_another_preset_is_refused(tiny_study_copy: Path) -> None:
    out = tiny_study_copy
    with pytest.raises(ConfigError, match="another preset"):
        reproduce("quick", 1, out, progress=False)


def test_a_study_records_its_task_and_a_folder_of_another_task_is_refused(tiny_study_copy: Path) -> None:
    """study.json and the manifest name the task; resuming with another one is refused naming both; a study.json
    written before tiers existed (no task) is the loose tier's. A new folder takes its preset's task (tiny: loose)."""
    out = tiny_study_copy
    own = PRESETS["tiny"].train.task
    assert own == "loose" != DEFAULT_TASK
    assert json.loads((out / "study.json").read_text())["task"] == own
    assert json.loads((out / "manifest.json").read_text())["task"] == own
    assert "task `loose`" in (out / "table.md").read_text()
    other = next(t for t in TASK_NAMES if t != own)
    with pytest.raises(ConfigError, match=f"task.*{own!r}.*{other!r}|task.*{other!r}.*{own!r}"):
        reproduce("tiny", 1, out, progress=False, report_only=True, task=other)
    assert reproduce("tiny", 1, out, progress=False, report_only=True)["report_only"]  # no task: the folder's own
    study = json.loads((out / "study.json").read_text())
    del study["task"]
    (out / "study.json").write_text(json.dumps(study))
    assert study_task(out) == UNRECORDED_TASK
    assert reproduce("tiny", 1, out, progress=False, report_only=True, task=UNRECORDED_TASK)["report_only"]
    with pytest.raises(ConfigError, match="unknown task 'nope'"):
        reproduce("tiny", 1, out, progress=False, report_only=True, task="nope")


def test_a_preset_holds_the_configs_of_its_parts_and_reads_the_flat_layout() -> None:
    """StudyPreset nests the learned runs' TrainConfig, the β-VAE's and the collection's configs; a study.json of the
    flat layout (written before) loads as the same preset, flat names still change the nested fields, and a nested
    field the flat layout never had (SAC's gamma) reaches every learned job."""
    from guapo_robosuite.experiments.study.jobs import learned_train_config

    committed = json.loads((Path(__file__).parents[1] / "docs/results/reproduce_quick/study.json").read_text())
    assert "iterations" in committed["preset"] and "train" not in committed["preset"]  # the flat layout
    # the same preset as a study folder compares it (train.task, the task of a new folder, is recorded on its own;
    # the out-of-range yaw, which it predates, is the training one's: test_generalisation_yaw.py)
    assert StudyPreset.from_dict(committed["preset"]).identity() == PRESETS["quick"].identity()
    assert recorded_preset(committed["preset"]).identity() == PRESETS["quick"].replace(
        generalisation_box_yaw_range_rad=TRAIN_BOX_YAW_RANGE_RAD).identity()
    tiny = PRESETS["tiny"]
    assert tiny.replace(iterations=3, vae_epochs=2).train.iterations == 3 and tiny.replace(vae_epochs=2).vae.epochs == 2
    changed = tiny.replace(train={"sac": {"gamma": 0.9}})
    job = next(s for s in plan_jobs(changed, 1, "simulated") if s.kind == "learned")
    config = learned_train_config(job, "vae.pt")
    assert config.sac.gamma == 0.9 and config.sac.net_arch == tiny.train.sac.net_arch == (32, 32)
    assert config.sac.buffer_size == tiny.buffer_size == 24 and config.method == "guapo" and config.seed == 0


def test_every_job_of_a_study_runs_on_its_task() -> None:
    """plan_jobs hands the task to every job, and a learned job trains on it."""
    from guapo_robosuite.experiments.study.jobs import learned_train_config

    specs = plan_jobs(PRESETS["tiny"], 1, "simulated", task="snug")
    assert {s.task for s in specs} == {"snug"}
    learned = next(s for s in specs if s.kind == "learned")
    assert learned_train_config(learned, "vae.pt").task == "snug"


@pytest.mark.parametrize(
    "changes, field",
    [({"iterations": 0}, "iterations"), ({"horizon": 1.5}, "horizon"), ({"vae_preset": "gpu"}, "preset_name"),
     ({"generalisation_box_y_range_m": (0.1, -0.1)}, "generalisation_box_y_range_m"),
     ({"net_arch": ()}, "net_arch"), ({"learning_starts": -1}, "learning_starts")],
)
def test_bad_preset_names_the_field(changes: dict[str, Any], field: str) -> None:
    with pytest.raises(ConfigError, match=field):
        PRESETS["tiny"].replace(**changes)


def test_presets_and_bad_arguments(tmp_path: Path) -> None:
    paper = get_preset("paper")
    assert (paper.train.iterations, paper.train.episodes_per_iteration, paper.train.horizon, paper.eval_trials) == (60, 2, 1000, 30)
    quick = get_preset("quick")
    assert (quick.train.horizon, quick.vae_source) == (paper.train.horizon, "shipped")  # the paper's episodes, shipped encoder
    with pytest.raises(ConfigError, match="vae_source"):
        paper.replace(vae_source="download")
    assert isinstance(get_preset(paper), StudyPreset)
    with pytest.raises(ConfigError, match="unknown preset"):
        get_preset("huge")
    with pytest.raises(ConfigError, match="seeds"):
        reproduce("tiny", 0, tmp_path / "x", progress=False)
    with pytest.raises(ConfigError, match="detector"):
        reproduce("tiny", 1, tmp_path / "x", detector="oracle", progress=False)
    with pytest.raises(ConfigError, match="unknown StudyPreset field"):
        paper.replace(epochs=3)


def test_training_and_evaluation_seeds_are_disjoint() -> None:
    preset = PRESETS["paper"]
    jobs = plan_jobs(preset, 5, "simulated")
    train = {training_episode_seed(j.train_seed, e) for j in jobs if j.kind == "learned" and j.train_seed is not None
             for e in range(preset.train.iterations * preset.train.episodes_per_iteration)}
    evals = {episode_seed(j.eval_seed, t) for j in jobs if j.eval_seed is not None for t in range(preset.eval_trials)}
    assert train and evals and train.isdisjoint(evals)
    assert len({j.job_id for j in jobs}) == len(jobs) == 1 + 5 * 10 + 1


def test_mean_ci_is_student_t() -> None:
    cell = mean_ci([1.0, 2.0, 3.0])
    half = 4.302652729911275 * 1.0 / math.sqrt(3)  # t_{0.975, 2} · s / √n with s = 1
    assert cell["mean"] == pytest.approx(2.0) and np.allclose(cell["ci95"], [2 - half, 2 + half])
    one = mean_ci([0.5, None])
    assert one["ci95"] == [0.5, 0.5] and one["degenerate"] and one["n_missing"] == 1
    assert mean_ci([None, None])["mean"] is None
    with pytest.raises(ConfigError):
        mean_ci([float("nan")])


def test_drawn_bands_stay_in_the_metrics_range() -> None:
    """Fig. 4's bands: a t-interval over 2 seeds overshoots [0, 1] and [0, horizon]; the drawn band is clipped."""
    from guapo_robosuite.experiments.curves import drawn_band
    from guapo_robosuite.experiments.statistics import band

    rates = band([[1.0, 0.0, None], [0.5, 0.0, None]])  # (seeds, iterations)
    assert rates["hi"][0] > 1.0 and rates["lo"][0] < 0.0  # the raw interval leaves [0, 1]
    lo, hi = drawn_band(rates, "success", horizon=1000)
    assert (lo[0], hi[0]) == (0.0, 1.0) and (lo[1], hi[1]) == (0.0, 0.0)
    assert math.isnan(lo[2]) and math.isnan(hi[2])  # no value: nothing drawn

    steps = band([[990.0], [300.0]])
    assert steps["hi"][0] > 1000 and steps["lo"][0] < 0
    assert drawn_band(steps, "steps_to_success", horizon=1000) == ([0.0], [1000.0])
    assert drawn_band(steps, "steps_to_success", horizon=None)[1] == [steps["hi"][0]]  # no horizon: no top


def test_curves_of_seeds_of_different_lengths_stop_where_the_shortest_does(tmp_path: Path) -> None:
    """A run extended past the others (a 120-iteration seed beside 60-iteration ones) does not turn Fig. 4's mean
    into one seed's curve under a legend of all of them: each method is drawn to the iterations all its seeds
    reached, and the series says how far the longest went."""
    from guapo_robosuite.experiments.curves import write_curves

    def rows(successes: list[float]) -> list[dict[str, Any]]:
        return [{"success": v, "steps_to_success": 100.0 if v else None} for v in successes]

    series = write_curves(tmp_path, {"guapo": [rows([0.0, 1.0, 1.0]), rows([0.0, 0.0, 0.5, 0.0, 0.0])],
                                     "sac": [rows([0.0, 0.0]), rows([0.0, 0.5])]}, horizon=1000)
    assert series["guapo"]["success"]["mean"] == [0.0, 0.5, 0.75] and series["guapo"]["iterations_longest_run"] == 5
    assert series["guapo"]["success"]["n"] == [2, 2, 2]
    assert "iterations_longest_run" not in series["sac"] and series["sac"]["success"]["mean"] == [0.0, 0.25]
    assert (tmp_path / "curves.png").stat().st_size > 0


def test_every_curve_has_its_own_colour() -> None:
    """Fig. 4 draws each row in its own colour: the paper's methods, every named variant, and rows it has no fixed
    colour for (a GUAPO variant once took GUAPO's blue from matplotlib's cycle)."""
    from guapo_robosuite.experiments.curves import line_colors
    from guapo_robosuite.experiments.rows import VARIANTS
    from guapo_robosuite.methods import LEARNED_METHODS

    rows = [*LEARNED_METHODS, *VARIANTS, "my-variant", "another"]
    colors = line_colors(rows)
    assert set(colors) == set(rows) and len(set(colors.values())) == len(rows), colors
    assert line_colors(["guapo", "guapo-moving-box"]) == {"guapo": "tab:blue", "guapo-moving-box": "tab:red"}


def test_seed_diagnostics_reduce_episodes_and_progress() -> None:
    """diagnostics.*: means, medians and shares over trials; training insertions from progress rows."""
    from guapo_robosuite.experiments.reporting import seed_diagnostics

    def ep(err: float | None, ratio: float, covered: bool, tip_m: float, failed: bool = False,
           rl_abs: list[float] | None = None) -> dict[str, Any]:
        return {"final_tip_to_hole_m": tip_m, "rl_action_abs_mean": rl_abs,
                "perception": {"failed": failed, "hole_error_cm": err, "volume_ratio": ratio, "covered": covered}}

    evaluation = {"episodes": [ep(1.0, 10.0, True, 0.01, rl_abs=[0.9, 0.7, 0.1]), ep(3.0, 30.0, False, 0.05),
                               ep(2.0, 20.0, True, 0.02, rl_abs=[0.1, 0.3, 1.0]),
                               ep(None, 99.0, False, 0.04, failed=True)]}  # a perception failure: no perception columns
    progress = [{"iteration": 1, "episodes": 2, "success": 0.0}, {"iteration": 2, "episodes": 4, "success": 0.5},
                {"iteration": 3, "episodes": 6, "success": 1.0}]
    d = seed_diagnostics(evaluation, progress)
    assert d["hole_error_cm"] == pytest.approx(2.0) and d["S_u_hat_volume_ratio"] == pytest.approx(20.0)
    assert d["S_u_hat_covers_S_u"] == pytest.approx(2 / 3) and d["final_tip_to_hole_cm"] == pytest.approx(3.0)
    assert d["training_insertions"] == 3 and d["first_insertion_iteration"] == 2
    assert d["rl_lateral_action_abs"] == pytest.approx((0.8 + 0.2) / 2)  # trials without π_RL steps left out
    none = seed_diagnostics({"episodes": [{"final_tip_to_hole_m": 0.03, "perception": None}]},
                            [{"iteration": 1, "episodes": 2, "success": 0.0}])
    assert none["hole_error_cm"] is None and none["training_insertions"] == 0 and none["first_insertion_iteration"] is None
    assert seed_diagnostics(None)["final_tip_to_hole_cm"] is None


def test_report_only_rebuilds_the_reports_from_the_finished_jobs_and_runs_nothing(guapo: Guapo, tmp_path: Path,
                                                                                  tiny_study_copy: Path) -> None:
    out = tiny_study_copy
    for job in ("guapo-seed0", "mb-dope-seed0"):  # as if still running
        (out / "jobs" / f"{job}.json").unlink()
    kept = {p: p.stat().st_mtime_ns for p in [out / "manifest.json", *(out / "jobs").iterdir()]}
    result = reproduce("tiny", SEEDS, out, progress=False, report_only=True)
    assert {j for j, s in result["jobs"].items() if s == "pending"} == set(result["pending"])
    assert {"guapo-seed0", "mb-dope-seed0"} <= set(result["pending"]) and result["manifest"] is None
    assert {p: p.stat().st_mtime_ns for p in kept} == kept  # no job ran, no record or manifest was written
    rows = {r["method"]: r for r in load(out / "table.json")["rows"]}
    assert rows["guapo"]["n_seeds"] == 0 and rows["mb-dope"]["n_seeds"] == 0 and rows["mb-perfect"]["n_seeds"] == 1
    assert "Missing seeds" in (out / "table.md").read_text()
    proc = guapo("reproduce", "--preset", "tiny", "--seeds", str(SEEDS), "--out", str(out), "--report-only",
                 "--no-progress")
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert "not finished yet" in proc.stdout and "guapo-seed0" in proc.stdout
    with pytest.raises(ConfigError, match="holds no study"):
        reproduce("tiny", SEEDS, tmp_path / "empty", progress=False, report_only=True)


def test_report_only_needs_the_job_records_but_not_the_trained_files(tiny_study_copy: Path) -> None:
    """A committed study keeps jobs/ but not runs/: --report-only rebuilds the same table from the records alone,
    while a resume (which must give later jobs their inputs) still reruns a job whose files are gone."""
    out = tiny_study_copy
    table = load(out / "table.json")["rows"]
    shutil.rmtree(out / "runs")
    result = reproduce("tiny", SEEDS, out, progress=False, report_only=True)
    assert result["pending"] == [] and load(out / "table.json")["rows"] == table
    specs = plan_jobs(get_preset("tiny"), SEEDS, "simulated")
    assert len(finished_records(out, specs, need_artifacts=False)) == len(specs)
    assert "guapo-seed0" not in finished_records(out, specs)  # its policy files are gone: a resume trains it again


def test_a_restored_folder_reruns_only_what_its_missing_jobs_need(tiny_study_copy: Path,
                                                                  capsys: pytest.CaptureFixture[str]) -> None:
    """A folder restored from its committed records and β-VAE (no policy files): a job without a record runs, and
    so does the finished training whose policy it needs, saying why; every other finished job is kept, though its
    files are gone, and the tables come out as before."""
    out = tiny_study_copy
    table = (out / "table.json").read_bytes()
    for run in (out / "runs").iterdir():
        if run.name != "vae":
            shutil.rmtree(run)
    (out / "jobs" / "generalisation-sac-seed0.json").unlink()
    kept = {p.name: p.stat().st_mtime_ns for p in (out / "jobs").iterdir()}
    result = reproduce("tiny", SEEDS, out, progress=True)
    ran = {j for j, status in result["jobs"].items() if status != "resumed"}
    assert ran == {"sac-seed0", "generalisation-sac-seed0"} and result["failed"] == []
    assert "rerun sac-seed0: finished, but its files are gone (runs/sac-seed0/run/" in capsys.readouterr().out
    assert {n: t for n, t in kept.items() if n != "sac-seed0.json"} == {
        p.name: p.stat().st_mtime_ns for p in (out / "jobs").iterdir() if p.name in kept and p.name != "sac-seed0.json"}
    assert (out / "table.json").read_bytes() == table  # the retrained run is the same run


def test_a_finished_job_trained_with_another_train_config_is_refused(tiny_study_copy: Path) -> None:
    """A changed code default must not mix old and new trainings in one table: the rerun names the field."""
    out = tiny_study_copy
    path = out / "jobs" / "guapo-seed0.json"
    record = load(path)
    assert record["result"]["train_config"]["switch"]["rl_action_scale"] == 1.0  # the default it was trained with
    record["result"]["train_config"]["switch"]["rl_action_scale"] = 0.5  # as if trained before the default changed
    del record["content_sha256"]  # (a record of that time, written before the records' hashes)
    path.write_text(json.dumps(record))
    before = {p: p.stat().st_mtime_ns for p in (out / "jobs").iterdir()}
    for report_only in (False, True):
        with pytest.raises(ConfigError, match=r"'guapo-seed0'.*switch\.rl_action_scale=0\.5 \(this code: 1\.0\)"):
            reproduce("tiny", SEEDS, out, workers=1, progress=False, report_only=report_only)
    assert {p: p.stat().st_mtime_ns for p in (out / "jobs").iterdir()} == before  # nothing was rerun or lost


#: The variant rows :func:`study_with_variants` adds, in this order.
VARIANTS = ("guapo-paper-sac", "guapo-moving-box")


@pytest.fixture(scope="module")
def study_with_variants(tiny_study: TinyStudy, tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, dict[str, Any],
                                                                                                    dict[str, bytes]]:
    """A copy of the session's finished tiny study, both variant rows then added by one ``reproduce(...,
    variants=VARIANTS)`` call: (DIR, its result, the job records as they were before)."""
    import shutil

    out = tmp_path_factory.mktemp("variants") / "study"
    shutil.copytree(tiny_study[0], out)
    before = {p.name: p.read_bytes() for p in (out / "jobs").iterdir()}
    result = reproduce("tiny", SEEDS, out, workers=2, progress=False, variants=VARIANTS)
    return out, result, before


def test_a_variant_row_is_added_to_a_finished_study_and_trained_with_its_changes(
        study_with_variants: tuple[Path, dict[str, Any], dict[str, bytes]]) -> None:
    """``variants=("guapo-paper-sac", ...)`` on a finished folder: only the variants' jobs run; their rows follow
    GUAPO's in every report, in the order given, with GUAPO's paper numbers; ``guapo-paper-sac`` is trained with
    the paper's SAC exploration."""
    out, result, before = study_with_variants
    assert {j for j, s in result["jobs"].items() if s != "resumed"} == {
        job for v in VARIANTS for job in (f"{v}-seed0", f"generalisation-{v}-seed0")}
    assert result["failed"] == [] and all((out / "jobs" / n).read_bytes() == b for n, b in before.items())
    config = load(out / "jobs" / "guapo-paper-sac-seed0.json")["result"]["train_config"]
    default = load(out / "jobs" / "guapo-seed0.json")["result"]["train_config"]
    assert config["method"] == "guapo"
    assert (config["sac"]["exploration_noise"], config["sac"]["ent_coef_hold_until_success"]) == ("white", False)
    assert (default["sac"]["exploration_noise"], default["sac"]["ent_coef_hold_until_success"]) == ("pink", True)
    assert {k for k in config if config[k] != default[k]} == {"sac"}
    assert {k for k in config["sac"] if config["sac"][k] != default["sac"][k]} == {
        "exploration_noise", "ent_coef_hold_until_success"}
    table = load(out / "table.json")
    assert [r["method"] for r in table["rows"]] == [*ALL_METHODS, *VARIANTS]
    guapo_row = table["rows"][len(ALL_METHODS) - 1]
    assert all(r["paper"] == guapo_row["paper"] and r["n_seeds"] == SEEDS for r in table["rows"][len(ALL_METHODS):])
    assert "GUAPO (paper's SAC noise)" in (out / "table.md").read_text()
    gen = [r["method"] for r in load(out / "generalisation.json")["rows"]]
    assert gen[-8:] == [VARIANTS[0]] * 4 + [VARIANTS[1]] * 4  # fixed, perceive, moved, outside
    assert [r["method"] for r in load(out / "diagnostics.json")["rows"]][-2:] == list(VARIANTS)
    manifest = load(out / "manifest.json")
    assert manifest["variants"] == list(VARIANTS)
    assert manifest["jobs"]["guapo-paper-sac-seed0"]["git_commit"] == manifest["driver_runs"][-1]["git_commit"]


def test_variants_are_checked_and_planned_after_guapo_and_before_the_baselines() -> None:
    for bad, match in ((["nope"], "unknown variant"), ("guapo-paper-sac", "list of names"),
                       (["guapo-paper-sac", "guapo-paper-sac"], "must not repeat")):
        with pytest.raises(ConfigError, match=match):
            reproduce("tiny", 1, "/nonexistent/never-made", progress=False, variants=bad)  # type: ignore[arg-type]
    jobs = [j.job_id for j in plan_jobs(PRESETS["tiny"], 2, "simulated", ("guapo-paper-sac",)) if j.kind != "scripted"]
    baselines = [m for m in LEARNED_METHODS if m != "guapo"]
    method_rows = ["guapo", "guapo-paper-sac"]
    assert jobs == ["vae", "guapo-seed0", "guapo-seed1", "guapo-paper-sac-seed0", "guapo-paper-sac-seed1"] + [
        f"generalisation-{m}-seed{k}" for k in range(2) for m in method_rows] + ["video-guapo-seed0"] + [
        f"{m}-seed{k}" for k in range(2) for m in baselines] + [
        f"generalisation-{m}-seed{k}" for k in range(2) for m in baselines]


def test_the_moving_box_variant_trains_on_a_new_pose_every_episode_and_is_measured_on_new_poses(
        study_with_variants: tuple[Path, dict[str, Any], dict[str, bytes]]) -> None:
    """``guapo-moving-box`` (issue: GUAPO on box poses it never trained on): ``box_placement="random"`` in its
    training config, and, having no training pose, its Table I cell measured on moved boxes with perception."""
    out, result, _ = study_with_variants
    assert result["failed"] == []
    record = load(out / "jobs" / "guapo-moving-box-seed0.json")["result"]
    default = load(out / "jobs" / "guapo-seed0.json")["result"]
    assert record["train_config"]["box_placement"] == "random" and default["train_config"]["box_placement"] == "fixed"
    assert record["evaluation"]["setting"] == "moved" and default["evaluation"]["setting"] == "fixed"
    assert "GUAPO (box moves every episode)" in (out / "table.md").read_text()
    gen = {(r["method"], r["setting"]): r["n_seeds"] for r in load(out / "generalisation.json")["rows"]}
    assert gen[("guapo-moving-box", "fixed")] == 0 and gen[("guapo-moving-box", "moved")] == SEEDS
    assert record["perceive"] is None and gen[("guapo-moving-box", "perceive")] == 0  # no training pose
    assert gen[("guapo", "fixed")] == SEEDS


def test_reproduce_cli_takes_variants_by_name() -> None:
    from guapo_robosuite.cli import build_parser

    args = build_parser().parse_args(["reproduce", "--preset", "tiny", "--out", "x", "--variant", "guapo-paper-sac"])
    assert args.variant == ["guapo-paper-sac"]
    assert build_parser().parse_args(["reproduce", "--preset", "tiny", "--out", "x"]).variant is None
    with pytest.raises(SystemExit):
        build_parser().parse_args(["reproduce", "--preset", "tiny", "--out", "x", "--variant", "nope"])


def test_a_shipped_encoder_preset_copies_the_packages_vae_without_collecting() -> None:
    import hashlib

    from guapo_robosuite.experiments.study import JobSpec, run_job
    from guapo_robosuite.models import default_vae_path

    for name in ("vae.pt", "vae_quick.pt"):  # the paper-budget encoder (the default) and the quick preset's
        spec = JobSpec("vae", "vae", PRESETS["tiny"].replace(vae_source="shipped", shipped_vae=name), "simulated")
        record = run_job(spec)
        assert record["status"] == "ok", record.get("traceback")
        data = default_vae_path(name).read_bytes()
        assert record["artifacts"] == {"runs/vae/vae.pt": data}
        assert record["result"] == {"vae": {"source": "shipped", "file": name, "sha256": hashlib.sha256(data).hexdigest(),
                                            "task": "loose", "why": "vae_source='shipped'"}}
    assert default_vae_path("vae.pt").read_bytes() != default_vae_path("vae_quick.pt").read_bytes()
    assert PRESETS["tiny"].shipped_vae == "vae.pt" and PRESETS["quick"].shipped_vae == "vae_quick.pt"
    with pytest.raises(ConfigError, match="shipped_vae"):
        PRESETS["tiny"].replace(shipped_vae="other.pt")


def test_reproduce_cli_can_take_the_shipped_encoder_in_place_of_the_presets() -> None:
    from guapo_robosuite.cli import build_parser

    args = build_parser().parse_args(["reproduce", "--preset", "paper", "--out", "x", "--vae-source", "shipped"])
    assert args.vae_source == "shipped"
    assert build_parser().parse_args(["reproduce", "--preset", "paper", "--out", "x"]).vae_source is None
    assert get_preset("paper").replace(vae_source="shipped").to_dict()["vae_source"] == "shipped"  # study.json keeps it


def test_reproduce_cli_hands_the_vae_source_to_the_study(capsys: pytest.CaptureFixture[str],
                                                         tiny_study_copy: Path) -> None:
    """The tiny study's folder was made with the tiny preset as it is: with --vae-source shipped it is another one."""
    from guapo_robosuite.cli import main

    out = tiny_study_copy
    assert main(["reproduce", "--preset", "tiny", "--out", str(out), "--report-only", "--no-progress"]) == 0
    assert main(["reproduce", "--preset", "tiny", "--out", str(out), "--report-only", "--no-progress",
                 "--vae-source", "shipped"]) == 2
    assert "another preset" in capsys.readouterr().err
