"""SIGKILL fault injection for ``guapo train`` and ``guapo reproduce``: the files a killed run leaves are whole, and
a rerun with ``--resume`` (train) or the same ``--out`` (reproduce) finishes exactly as an uninterrupted run would.

The kill lands at a seeded-random point inside a training iteration (the run is a subprocess; the test polls
``latest.json`` and kills after a seeded fraction of the measured iteration time), so over repeated runs it falls in
every phase: an episode, the progress.csv write, the checkpoint folder write, the ``latest.json`` swap, the removal
of the old checkpoint.

What "whole" means after a SIGKILL (``io.atomic.atomic_write_bytes`` and ``checkpoint.save_checkpoint``): every file
with its final name is complete; the only leftovers allowed are temporary names, ``.<name>.<random>.tmp`` files of
an interrupted atomic write and a ``checkpoints/iter_<n>.tmp/`` folder of an interrupted checkpoint. The resumed run
removes both: the checkpoint folders, and the stray ``.<name>.*.tmp`` files in the run folder and its checkpoint
folders (:func:`test_resume_removes_stray_temp_files_of_a_killed_write`).
"""

from __future__ import annotations

import csv
import json
import os
import random
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import torch

from guapo_robosuite.sac.checkpoint import LATEST, latest_iteration, load_policy_state, read_meta, resolve_checkpoint
from guapo_robosuite.training import PROGRESS_COLUMNS, TrainConfig, train
from tests.conftest import Guapo

REPO = Path(__file__).resolve().parents[1]
WALL = {"wall_time_s", "total_wall_time_s"}
ENV = {**os.environ, "MUJOCO_GL": "egl", "PYTHONUNBUFFERED": "1"}
ITERATIONS = 8
#: The CLI's flags (``--detector simulated``: no dependence on the committed perception weights).
CLI_SETTINGS: dict[str, Any] = dict(method="guapo", detector="simulated", iterations=ITERATIONS,
                                    episodes_per_iteration=1, horizon=15, seed=3)
#: The API run: the SAC baseline (π_RL decides at every step, so every step is stored) with a small SAC, so that
#: gradient updates start at step 11 and the kill interrupts a learning run.
API_SETTINGS: dict[str, Any] = dict(CLI_SETTINGS, method="sac", seed=5, learning_starts=10, batch_size=16,
                                    buffer_size=1000, net_arch=(32, 32))


# ------------------------------------------------------------------------------------------------
# helpers
# ------------------------------------------------------------------------------------------------
def _cli_command(vae: str, out: Path, resume: bool) -> list[str]:
    s = CLI_SETTINGS
    return [sys.executable, "-m", "guapo_robosuite.cli", "train", "--method", s["method"], "--vae", vae,
            "--detector", s["detector"], "--iterations", str(s["iterations"]), "--episodes-per-iteration",
            str(s["episodes_per_iteration"]), "--horizon", str(s["horizon"]), "--seed", str(s["seed"]),
            "--out", str(out), *(["--resume"] if resume else [])]


def _api_command(vae: str, out: Path, resume: bool) -> list[str]:
    # resume=True on the first call too, as the study's learned jobs do (it starts the run if there is none)
    script = textwrap.dedent(
        f"""
        from guapo_robosuite.training import TrainConfig, train
        train(TrainConfig.from_dict(dict(vae_path={vae!r}, **{API_SETTINGS!r})), {str(out)!r}, resume=True, progress=False)
        """
    )
    return [sys.executable, "-c", script]


#: variant → (command, settings, kill phase)
VARIANTS = {"cli": (_cli_command, CLI_SETTINGS, "checkpoint"), "api-sac-updates": (_api_command, API_SETTINGS, "episode")}


def _latest_iteration(out: Path) -> int:
    return latest_iteration(out) or 0


def _rows(out: Path) -> list[dict[str, str]]:
    with open(out / "progress.csv", newline="") as f:
        return [{k: v for k, v in r.items() if k not in WALL} for r in csv.DictReader(f)]


def _is_temp(path: Path, root: Path) -> bool:
    """A temporary name: ``.<name>.<random>.tmp`` (atomic write) or inside ``<name>.tmp/`` (checkpoint folder)."""
    return any(part.endswith(".tmp") for part in path.relative_to(root).parts)


def _atomic_temp_leftovers(root: Path) -> set[str]:
    """Temp files of atomic writes (``.<name>.<random>.tmp``) outside checkpoint temp folders, root-relative."""
    out = set()
    for p in root.rglob("*.tmp"):
        rel = p.relative_to(root)
        if p.is_file() and p.name.startswith(".") and not any(part.endswith(".tmp") for part in rel.parts[:-1]):
            out.add(rel.as_posix())
    return out


def _check_whole_files(out: Path, vae_src: str, settings: dict[str, Any]) -> dict[str, Any]:
    """Every finally-named file of the run folder is complete; returns what the checks read."""
    temp = [p for p in out.rglob("*") if _is_temp(p, out)]
    for p in temp:  # only the two temp forms of io.atomic / checkpoint
        rel = p.relative_to(out)
        tmp_dirs = [part for part in rel.parts if part.endswith(".tmp")]
        assert (rel.parts[0] == "checkpoints" and rel.parts[1].endswith(".tmp")) or (
            p.name.startswith(".") and p.name.endswith(".tmp") and len(tmp_dirs) == 1
        ), f"unexpected leftover {rel}"
    for p in out.rglob("*.json"):
        if not _is_temp(p, out):
            json.loads(p.read_text())  # every JSON with its final name parses
    latest = json.loads((out / LATEST).read_text())
    it = int(latest["iteration"])
    ckpt = resolve_checkpoint(out)
    assert ckpt.name == f"iter_{it:06d}" and latest["checkpoint"] == f"checkpoints/{ckpt.name}"
    meta = read_meta(ckpt, settings["method"])
    # the run records its settings with what the task decided written in (π_RL's range)
    assert meta["config"] == TrainConfig.from_dict(dict(vae_path=vae_src, **settings)).with_task_defaults().to_dict()
    policy = load_policy_state(ckpt)
    optim = torch.load(ckpt / "optim.pt", map_location="cpu", weights_only=True)
    assert {"actor", "critic", "torch_rng", "ent_coef", "log_ent_coef"} <= set(optim)
    state = json.loads((ckpt / "state.json").read_text())
    assert state["iteration"] == it and len(state["progress"]) == it
    with np.load(ckpt / "replay.npz", allow_pickle=False) as data:
        replay = {k: np.array(data[k]) for k in data.files}
    # the buffer holds π_RL's decision transitions: at most one per env step
    assert replay["observations"].shape[0] == int(replay["pos"]) <= state["counters"]["num_timesteps"]
    assert (out / "vae.pt").read_bytes() == Path(vae_src).read_bytes()
    text = (out / "progress.csv").read_text()
    assert text.endswith("\n")
    with open(out / "progress.csv", newline="") as f:
        table = list(csv.reader(f))
    assert table[0] == list(PROGRESS_COLUMNS)
    assert all(len(r) == len(PROGRESS_COLUMNS) for r in table[1:]), "a progress.csv row is cut"
    assert [int(r[0]) for r in table[1:]] == list(range(1, len(table)))
    # progress.csv is written just before the checkpoint: it holds the checkpoint's rows, or one more
    assert it <= len(table) - 1 <= it + 1
    return {"iteration": it, "policy": policy, "rows": _rows(out), "temp": temp}


def _progress_rows(out: Path) -> int:
    try:
        return max(0, (out / "progress.csv").read_text().count("\n") - 1)
    except OSError:
        return 0


def _kill_during_training(cmd: list[str], out: Path, rng: random.Random, log: Path, phase: str) -> tuple[int, float]:
    """Start ``cmd`` and SIGKILL it at a seeded-random point of iteration k+1 (k seeded in 2..3).

    ``phase="episode"``: a seeded fraction of the measured iteration time after iteration k's checkpoint (mostly
    inside an episode). ``phase="checkpoint"``: 0-50 ms after iteration k+1's progress.csv row appears, i.e. in
    the checkpoint write that follows it (temp folder, rename, ``latest.json`` swap, removal of the old one:
    ~25-40 ms here). Returns (the latest iteration seen just before the kill, the delay in seconds).
    """
    k = rng.randint(2, 3)
    fraction = rng.random()
    with open(log, "w") as err:
        proc = subprocess.Popen(cmd, cwd=REPO, env=ENV, stdout=subprocess.DEVNULL, stderr=err)
    try:
        deadline = time.monotonic() + 180
        seen: dict[int, float] = {}
        while proc.poll() is None and time.monotonic() < deadline:
            it = _latest_iteration(out)
            seen.setdefault(it, time.monotonic())
            if it >= k:
                break
            time.sleep(0.005)
        assert proc.poll() is None, f"the run ended before iteration {k} (rc {proc.returncode}): {log.read_text()[-2000:]}"
        assert _latest_iteration(out) >= k, "no checkpoint in time"
        if phase == "checkpoint":
            while _progress_rows(out) <= k and proc.poll() is None and time.monotonic() < deadline:
                time.sleep(0.001)
            delay = 0.05 * fraction
        else:
            earlier = [j for j in seen if 1 <= j < k]  # time per iteration, measured between two checkpoints
            last = max(seen)
            delay = fraction * ((seen[last] - seen[max(earlier)]) / (last - max(earlier)) if earlier else 0.1)
        time.sleep(delay)
        before = _latest_iteration(out)
        assert proc.poll() is None, "the run finished before the kill"
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait(timeout=30)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert proc.returncode == -signal.SIGKILL
    return before, delay


# ------------------------------------------------------------------------------------------------
# guapo train
# ------------------------------------------------------------------------------------------------
@pytest.mark.parametrize("variant", sorted(VARIANTS))
def test_sigkilled_training_resumes_to_the_uninterrupted_run(variant: str, vae_file: str, tmp_path: Path,
                                                           guapo: Guapo) -> None:
    command, settings, phase = VARIANTS[variant]
    rng = random.Random(f"fault-train-{variant}")
    killed, ref = tmp_path / "killed", tmp_path / "reference"
    train(TrainConfig.from_dict(dict(vae_path=vae_file, **settings)), ref, progress=False)  # uninterrupted, in this process
    ref_rows = _rows(ref)
    assert len(ref_rows) == ITERATIONS

    before, _ = _kill_during_training(command(vae_file, killed, False), killed, rng, tmp_path / "killed.log", phase)
    after_kill = _check_whole_files(killed, vae_file, settings)
    it = after_kill["iteration"]
    assert before <= it < ITERATIONS  # nothing that was checkpointed is lost; the run was interrupted
    rows_at_kill = after_kill["rows"]
    assert it >= len(rows_at_kill) - 1  # at most the iteration in flight is lost
    assert rows_at_kill == ref_rows[: len(rows_at_kill)]  # the killed run's rows are the reference's
    leftovers_at_kill = _atomic_temp_leftovers(killed)

    # the rerun after the kill, in this process: the console script's main, or the API call of the killed script
    if variant == "cli":
        resumed = guapo(*command(vae_file, killed, True)[3:])
        assert resumed.returncode == 0, resumed.stderr[-3000:]
    else:
        train(TrainConfig.from_dict(dict(vae_path=vae_file, **settings)), killed, resume=True, progress=False)
    final = _check_whole_files(killed, vae_file, settings)
    assert final["iteration"] == ITERATIONS
    rows = _rows(killed)
    assert rows[: len(rows_at_kill)] == rows_at_kill  # progress.csv only grew
    assert rows == ref_rows
    # no checkpoint temp folder and no old checkpoint survives; no new temp file was left (see module docstring)
    assert sorted(p.name for p in (killed / "checkpoints").iterdir()) == [f"iter_{ITERATIONS:06d}"]
    assert _atomic_temp_leftovers(killed) <= leftovers_at_kill
    assert not [p for p in (killed / "checkpoints").rglob("*") if _is_temp(p, killed)]

    # the final state equals the uninterrupted run's, bit for bit
    a, b = resolve_checkpoint(ref), resolve_checkpoint(killed)
    pa, pb = load_policy_state(a), final["policy"]
    assert pa.keys() == pb.keys()
    for key in pa:
        assert torch.equal(pa[key], pb[key]), key
    oa = torch.load(a / "optim.pt", weights_only=True)
    ob = torch.load(b / "optim.pt", weights_only=True)
    assert torch.equal(oa["log_ent_coef"], ob["log_ent_coef"]) and torch.equal(oa["torch_rng"], ob["torch_rng"])
    assert oa["actor"]["state"].keys() == ob["actor"]["state"].keys()
    for group in ("actor", "critic", "ent_coef"):
        for idx, sa in oa[group]["state"].items():
            for name, value in sa.items():
                assert torch.equal(value, ob[group]["state"][idx][name]), (group, idx, name)
    with np.load(a / "replay.npz") as ra, np.load(b / "replay.npz") as rb:
        assert ra.files == rb.files
        for key in ra.files:
            np.testing.assert_array_equal(ra[key], rb[key], err_msg=key)
    sa_, sb_ = json.loads((a / "state.json").read_text()), json.loads((b / "state.json").read_text())
    assert sa_["counters"] == sb_["counters"] and sa_["rng"] == sb_["rng"]
    assert sa_["localization"] == sb_["localization"] and sa_["box_pose"] == sb_["box_pose"]
    if variant == "api-sac-updates":
        assert sb_["counters"]["n_updates"] > 0  # the kill interrupted a run that was learning


def test_resume_removes_stray_temp_files_of_a_killed_write(vae_file: str, tmp_path: Path) -> None:
    """Once a gap: the ``.<name>.<random>.tmp`` file of a SIGKILLed atomic write stayed in the run folder forever."""
    out = tmp_path / "run"
    cfg = TrainConfig.from_dict({"vae_path": vae_file, **CLI_SETTINGS, "iterations": 1})
    train(cfg, out, progress=False)
    ckpt = resolve_checkpoint(out)
    strays = [out / ".progress.csv.k1ll3d.tmp",  # what a SIGKILL between the temp file's creation and the rename leaves
              out / ".latest.json.a2b4c6d8.tmp", out / "checkpoints" / ".iter_000002.x.tmp", ckpt / ".meta.json.q.tmp"]
    for stray in strays:
        stray.write_text("iteration,epis")
    kept = [out / "notes.tmp", out / ".hidden"]  # not temp names of an atomic write: left alone
    for path in kept:
        path.write_text("mine")
    train(cfg.replace(iterations=2), out, resume=True, progress=False)
    assert [p for p in strays if p.exists()] == []
    assert all(p.read_text() == "mine" for p in kept)
    assert _atomic_temp_leftovers(out) == set()


@pytest.mark.parametrize("vae_path, error", [("missing.pt", "DataFileError"), (".", "DataFileError")])
def test_train_refuses_a_bad_vae_path_before_creating_the_run_folder(tmp_path: Path, vae_path: str, error: str) -> None:
    """A path that is no file (missing, or a folder) is refused; "" is the shipped encoder (test_training.py)."""
    out = tmp_path / "run"
    with pytest.raises(Exception) as info:
        train(TrainConfig(vae_path=str(tmp_path / vae_path)), out, progress=False)
    assert type(info.value).__name__ == error and "vae_path" in str(info.value)
    assert not out.exists()


# ------------------------------------------------------------------------------------------------
# guapo reproduce
# ------------------------------------------------------------------------------------------------
def _reproduce_command(out: Path) -> list[str]:
    return [sys.executable, "-m", "guapo_robosuite.cli", "reproduce", "--preset", "tiny", "--seeds", "1",
            "--out", str(out), "--no-progress"]


def _job_files(out: Path) -> dict[str, tuple[bytes, int]]:
    jobs = out / "jobs"
    if not jobs.is_dir():
        return {}
    return {p.name: (p.read_bytes(), p.stat().st_mtime_ns) for p in jobs.glob("*.json") if not p.name.startswith(".")}


def _group_alive(pgid: int) -> bool:
    try:
        os.killpg(pgid, 0)
    except ProcessLookupError:
        return False
    return True


def _wait_group_gone(pgid: int, timeout_s: float) -> bool:
    deadline = time.monotonic() + timeout_s
    while _group_alive(pgid) and time.monotonic() < deadline:
        time.sleep(0.1)
    return not _group_alive(pgid)


def _start_reproduce(out: Path, log: Path) -> subprocess.Popen[bytes]:
    with open(log, "w") as err:
        return subprocess.Popen(_reproduce_command(out), cwd=REPO, env=ENV, stdout=subprocess.DEVNULL, stderr=err,
                                start_new_session=True)  # its own process group: the driver and its workers


def _wait_first_job(proc: subprocess.Popen[bytes], out: Path, log: Path, timeout_s: float = 300) -> None:
    deadline = time.monotonic() + timeout_s
    while not _job_files(out) and proc.poll() is None and time.monotonic() < deadline:
        time.sleep(0.02)
    assert proc.poll() is None, f"the study ended before a job finished: {log.read_text()[-2000:]}"
    assert _job_files(out), "no job finished in time"


def _check_study_files(out: Path) -> None:
    """Every JSON parses, every job record's artifacts are there with their recorded sizes."""
    for p in out.rglob("*.json"):
        if not _is_temp(p, out) and "scratch" not in p.relative_to(out).parts:
            json.loads(p.read_text())
    for name in _job_files(out):
        record = json.loads((out / "jobs" / name).read_text())
        for rel, size in record["artifact_bytes"].items():
            assert (out / rel).stat().st_size == size, rel
    for p in out.rglob("*.tmp"):
        if "scratch" not in p.relative_to(out).parts:  # scratch/<job>/: a job's resumable work folder
            assert p.name.startswith("."), f"unexpected leftover {p.relative_to(out)}"


#: The job the killed rerun of :func:`test_sigkilled_study_reruns_only_unfinished_jobs` finishes first, and the
#: two that need it (in flight at the kill).
KILLED_JOBS = ("guapo-seed0", "generalisation-guapo-seed0", "video-guapo-seed0")
#: The reports a study writes once all its jobs are done (none exist while it runs).
REPORT_FILES = ("table.md", "table.csv", "table.json", "curves.png", "generalisation.md", "generalisation.json",
                "diagnostics.md", "diagnostics.json", "rl_diagnostics.md", "rl_diagnostics.json", "rl_paths.png")


def _wait_job_finished(proc: subprocess.Popen[bytes], out: Path, job: str, log: Path, timeout_s: float = 300) -> None:
    deadline = time.monotonic() + timeout_s
    while f"{job}.json" not in _job_files(out) and proc.poll() is None and time.monotonic() < deadline:
        time.sleep(0.02)
    assert proc.poll() is None, f"the study ended before {job} finished: {log.read_text()[-2000:]}"
    assert f"{job}.json" in _job_files(out), f"{job} did not finish in time"


def test_sigkilled_study_reruns_only_unfinished_jobs(guapo: Guapo, tiny_study: tuple[Path, dict[str, Any]],
                                                     tiny_study_copy: Path, tmp_path: Path) -> None:
    """A copy of the session's tiny study, put back to where a study stands while GUAPO trains (GUAPO's job and the
    two that need it unfinished, no reports yet); ``guapo reproduce`` reruns them and is SIGKILLed (driver and pool
    workers) at a seeded-random point just after GUAPO's job is stored, with its two dependents in flight. The rerun
    after the kill runs only the unfinished jobs, rewrites no finished record and gives the study's own tables."""
    from guapo_robosuite.methods import ALL_METHODS

    out, log = tiny_study_copy, tmp_path / "study.log"
    for job in KILLED_JOBS:
        (out / "jobs" / f"{job}.json").unlink()
    for name in REPORT_FILES:
        (out / name).unlink()
    rng = random.Random("fault-reproduce")
    proc = _start_reproduce(out, log)
    try:
        _wait_job_finished(proc, out, KILLED_JOBS[0], log)
        time.sleep(rng.uniform(0.0, 0.5))
        os.killpg(proc.pid, signal.SIGKILL)  # the whole run: driver and pool workers (a crash of the machine's job)
        proc.wait(timeout=30)
    finally:
        if _group_alive(proc.pid):
            os.killpg(proc.pid, signal.SIGKILL)
        _wait_group_gone(proc.pid, 10)
    finished = _job_files(out)
    assert f"{KILLED_JOBS[0]}.json" in finished and not (out / "table.json").exists()
    assert {f"{j}.json" for j in KILLED_JOBS[1:]} - set(finished), "the kill came after every job had finished"
    _check_study_files(out)
    leftovers_at_kill = _atomic_temp_leftovers(out)

    again = guapo(*_reproduce_command(out)[3:])  # the rerun, by the console script's main in this process
    assert again.returncode == 0, again.stderr[-3000:]
    after = _job_files(out)
    for name, (data, mtime) in finished.items():
        assert after[name] == (data, mtime), f"{name} was rewritten"
    manifest = json.loads((out / "manifest.json").read_text())
    assert manifest["failed"] == [] and manifest["skipped"] == []
    first, killed, rerun = manifest["driver_runs"]  # the study's own run, then the killed one, unfinished, on record
    assert first["finished_at"] and first["jobs_run"] == len(manifest["jobs"])
    assert killed["finished_at"] is None and killed["wall_time_s"] is None and killed["started_at"]
    assert rerun["finished_at"] and rerun["wall_time_s"] > 0 and rerun["started_at"] >= killed["started_at"]
    for job_id, entry in manifest["jobs"].items():
        assert entry["resumed"] == (f"{job_id}.json" in finished), job_id
        assert entry["status"] == ("resumed" if entry["resumed"] else "ok"), job_id
    table = json.loads((out / "table.json").read_text())
    assert [r["method"] for r in table["rows"]] == list(ALL_METHODS) and len(ALL_METHODS) == 7
    for name in ("table.json", "generalisation.json", "rl_diagnostics.json"):  # seeded: the study's numbers
        assert (out / name).read_bytes() == (tiny_study[0] / name).read_bytes(), name
    assert not (out / "scratch").exists()  # every interrupted job's work folder was resumed and removed
    _check_study_files(out)
    assert _atomic_temp_leftovers(out) <= leftovers_at_kill


@pytest.mark.slow
def test_study_workers_exit_when_the_driver_is_sigkilled(tmp_path: Path) -> None:
    """Once a bug: the spawn pool workers of LocalEngine outlived a SIGKILLed driver, blocked on their call queue."""
    out, log = tmp_path / "study", tmp_path / "study.log"
    proc = _start_reproduce(out, log)
    try:
        _wait_first_job(proc, out, log)
        os.kill(proc.pid, signal.SIGKILL)  # the driver only (e.g. the OOM killer); its workers are orphaned
        proc.wait(timeout=30)
        assert _wait_group_gone(proc.pid, 45), "pool workers still running 45 s after the driver was killed"
    finally:
        if _group_alive(proc.pid):
            os.killpg(proc.pid, signal.SIGKILL)
        _wait_group_gone(proc.pid, 10)


@pytest.mark.parametrize("platform", ["linux", "other"], ids=["prctl", "poll-fallback"])
def test_a_pool_worker_initializer_makes_the_worker_die_with_its_parent(tmp_path: Path, platform: str) -> None:
    """engines._init_worker's parent-death hook, on its own: a parent process starts a child that arms it (on
    Linux with prctl, elsewhere with the polling thread) and sleeps; the parent is SIGKILLed; the child must go."""
    child = textwrap.dedent(f"""
        import os, sys, time
        sys.platform = {platform!r} if {platform!r} != "linux" else sys.platform
        from guapo_robosuite.experiments.engines import _exit_when_parent_dies
        how = _exit_when_parent_dies(int(sys.argv[1]), poll_s=0.2)
        print(how, flush=True)
        time.sleep(60)
    """)
    parent = textwrap.dedent("""
        import os, subprocess, sys, time
        proc = subprocess.Popen([sys.executable, "-c", sys.argv[1], str(os.getpid())], stdout=subprocess.PIPE, text=True)
        print(proc.pid, proc.stdout.readline().strip(), flush=True)
        time.sleep(60)
    """)
    proc = subprocess.Popen([sys.executable, "-c", parent, child], cwd=REPO, env=ENV, stdout=subprocess.PIPE, text=True,
                            start_new_session=True)
    try:
        assert proc.stdout is not None
        pid_text, how = proc.stdout.readline().split()
        assert how == ("prctl" if platform == "linux" else "poll")
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait(timeout=10)
        assert _wait_group_gone(proc.pid, 10), f"the child {pid_text} outlived its SIGKILLed parent"
    finally:
        if _group_alive(proc.pid):
            os.killpg(proc.pid, signal.SIGKILL)
