"""``bench_train`` on a tiny run: GUAPO training with timers, the naive pipeline and the update micro-benchmark."""

from __future__ import annotations

import inspect
import json
import tempfile
import warnings
from pathlib import Path

import pytest

from guapo_robosuite import training
from guapo_robosuite.benchmarks.floor import FLOOR_PARTS
from guapo_robosuite.benchmarks.train_benchmark import BUCKETS, bench_train, format_train_bench
from guapo_robosuite.errors import ConfigError
from guapo_robosuite.io.content_hash import MissingHashWarning
from tests.conftest import Guapo


def test_bench_train_tiny(guapo: Guapo, tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """``guapo dev bench train`` on a tiny budget (also the command's smoke test): the trainer's real loop with its
    timers, the naive pipeline, the update micro-benchmark and the floor, printed and written as JSON."""
    for name in training.__all__:  # the lazy package's names and submodules loaded first, as any run loads them
        getattr(training, name)
    module_before = dict(vars(training))
    temp = tmp_path / "temp"
    temp.mkdir()
    monkeypatch.setattr(tempfile, "tempdir", str(temp))  # where SB3's own logger would make SB3-<date> folders
    out = tmp_path / "bench_train.json"
    with warnings.catch_warnings():
        warnings.simplefilter("error", MissingHashWarning)  # its own random β-VAE is written as the package writes one
        proc = guapo("dev", "bench", "train", "--steps", "80", "--naive-steps", "6", "--learning-starts", "5",
                     "--update-reps", "1", "--json", str(out))
    assert proc.returncode == 0, proc.stderr
    assert [p.name for p in temp.iterdir() if p.name.startswith("SB3-")] == []  # its SB3 models log nowhere
    assert {k: v for k, v in vars(training).items() if module_before.get(k) is not v} == {}  # the module untouched
    r = json.loads(out.read_text())
    g = r["guapo"]
    # one update per stored π_RL decision after the warm-up; π_MB's approach (~40 steps) stores none
    assert g["env_steps"] == 80 and 0 < g["sac_updates"] <= 75 and g["fast_update"] is True
    assert set(g["time_s"]) == set(BUCKETS)
    assert all(v >= 0 for v in g["time_s"].values())
    assert g["time_s"]["sac_update"] > 0 and g["time_s"]["render"] > 0 and g["time_s"]["encoder"] > 0
    assert 0 < g["renders_per_step"] <= 1 and 0 < g["encodes_per_step"] <= 1  # none where π_MB acts next
    assert abs(sum(g["time_fraction"].values()) - 1.0) < 1e-6
    assert g["steps_per_s"] > 0 and g["update_phase_steps_per_s"] > 0
    nv = r["naive"]
    assert nv["env_steps"] == 6 and nv["update_phase_steps_per_s"] > 0
    assert r["ratio_vs_naive"] > 0
    assert r["update"]["threads_1"]["sb3_ms"] > 0 and r["update"]["threads_1"]["fast_ms"] > 0
    # the trainer's own breakdown, and the floor: its parts measured bare on the run's env, encoder and model
    b, floor = g["step_breakdown"], g["floor"]
    assert b["steps"] == 80 and b["seconds"]["update"] > 0 and b["seconds"]["control"] > 0
    assert set(floor["floor_ms"]) == set(FLOOR_PARTS) and all(v > 0 for v in floor["floor_ms"].values())
    assert floor["updates"] == g["sac_updates"] and floor["wall_s"] == b["wall_s"] and floor["ratio"] > 0
    assert proc.stdout.startswith(format_train_bench(r)) and f"wrote {out}" in proc.stdout
    text = proc.stdout
    assert "ratio GUAPO / naive" in text and "sac_update" in text and "against a floor of" in text


def test_bench_train_flags_are_checked(guapo: Guapo) -> None:
    bad = guapo("dev", "bench", "train", "--update-reps", "-1")
    assert bad.returncode == 2 and "--update-reps" in bad.stderr and "non-negative" in bad.stderr
    shown = " ".join(guapo("dev", "bench", "train", "--help").stdout.split())  # its default is bench_train's own
    reps = inspect.signature(bench_train).parameters["update_reps"].default
    assert f"0 to skip it (default: {reps})" in shown


def test_bench_train_rejects_bad_steps() -> None:
    with pytest.raises(ConfigError):
        bench_train(0)
    with pytest.raises(ConfigError, match="method"):
        bench_train(10, method="ppo")
