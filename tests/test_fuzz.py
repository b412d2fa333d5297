"""Byte flips among the metadata of a demo file and of each checkpoint kind, each trial in a forked child: no crash,
no hang, no traceback and no silently changed content (:mod:`guapo_robosuite.benchmarks.fuzz`; the larger run is
``guapo dev fuzz``, its figures in docs/robustness.md)."""

from __future__ import annotations

import faulthandler
import os
import signal
import time
from pathlib import Path
from typing import Any

import pytest

from guapo_robosuite.benchmarks.fuzz import OUTCOMES, Target, fuzz, json_metadata_offsets, run_forked, targets
from guapo_robosuite.sac.checkpoint import resolve_checkpoint


def test_flipped_metadata_is_refused_or_harmless(small_demo_file: Path, tiny_study: tuple[Path, dict[str, Any]],
                                                 sac_run: Path, tmp_path: Path) -> None:
    found = targets(small_demo_file, tiny_study[0] / "runs" / "vae" / "vae.pt", resolve_checkpoint(sac_run))
    assert set(found) == {"demos", "vae", "policy", "optim", "replay", "meta"}
    assert all(len(t.offsets) > 100 for t in found.values())
    flips = {kind: 16 if kind == "demos" else 4 for kind in found}
    summary = fuzz(found, flips, tmp_path, seed=30, timeout_s=60)
    for kind, result in summary["kinds"].items():
        assert result["bad"] == [], (kind, result["bad"])
        assert result["counts"]["refused"] + result["counts"]["unchanged"] == flips[kind]


def test_the_harness_tells_a_crash_a_hang_a_traceback_and_a_silent_change(tmp_path: Path) -> None:
    """The fuzz can fail: a loader that checks nothing, segfaults, sleeps or raises is reported as such."""
    path = tmp_path / "x.json"
    path.write_text('{"a": 1, "b": [2, 3]}')
    unchecked = Target("meta", path, lambda p: p.read_bytes(), json_metadata_offsets(path))
    summary = fuzz({"meta": unchecked}, {"meta": 5}, tmp_path / "work", timeout_s=30)
    assert summary["kinds"]["meta"]["counts"]["silent change"] == 5

    def segfault(p: Path) -> None:
        faulthandler.disable()  # (pytest's handler would print the child's stack)
        os.kill(os.getpid(), signal.SIGSEGV)

    def sleep(p: Path) -> None:
        time.sleep(60)

    def fail(p: Path) -> None:
        raise KeyError("raw")

    assert run_forked(segfault, path, 30) == ("crash", "SIGSEGV")
    assert run_forked(sleep, path, 1)[0] == "hang"
    assert run_forked(fail, path, 30)[0] == "traceback"
    assert set(OUTCOMES[:2]) == {"refused", "unchanged"}


@pytest.mark.parametrize("flag", ["--demos", "--vae"])
def test_guapo_dev_fuzz_reports_its_counts(flag: str, small_demo_file: Path, vae_file: str, tmp_path: Path,
                                           capsys: pytest.CaptureFixture[str]) -> None:
    from guapo_robosuite.cli import main

    target = str(small_demo_file) if flag == "--demos" else vae_file
    out = tmp_path / "fuzz.json"
    assert main(["dev", "fuzz", flag, target, "--demo-flips", "3", "--checkpoint-flips", "3", "--json", str(out)]) == 0
    assert "refused" in capsys.readouterr().out and out.is_file()
