"""``collect --resume``: on a finished file it says so and exits 0; a resume reuses the seed recorded when the file
was created, also when the run was killed before its first demo."""

from __future__ import annotations

import shutil
from pathlib import Path

import pytest

import guapo_robosuite.demos.collection as collection
from guapo_robosuite.cli import main
from guapo_robosuite.demos import DemoFile
from guapo_robosuite.demos.collection import CollectionInterrupted, collect
from guapo_robosuite.errors import ConfigError
from guapo_robosuite.seeding import episode_seed


def test_resume_on_a_finished_file_says_so_and_exits_0(small_demo_file: Path, tmp_path: Path,
                                                       capsys: pytest.CaptureFixture[str]) -> None:
    out = shutil.copy(small_demo_file, tmp_path / "demos.hdf5")
    before = Path(out).read_bytes()
    capsys.readouterr()
    assert main(["collect", "--episodes", "2", "--horizon", "12", "--out", str(out), "--resume"]) == 0
    captured = capsys.readouterr()
    assert "finished already, 2 demos" in captured.out and "Traceback" not in captured.err
    assert Path(out).read_bytes() == before


def test_a_run_killed_before_its_first_demo_resumes_with_its_own_seed(tmp_path: Path,
                                                                      monkeypatch: pytest.MonkeyPatch) -> None:
    out = tmp_path / "demos.hdf5"
    real = collection.run_episode

    def killed(*args: object, **kwargs: object) -> None:
        raise KeyboardInterrupt

    monkeypatch.setattr(collection, "run_episode", killed)
    with pytest.raises(CollectionInterrupted) as info:
        collect(2, out, seed=7, progress=False, env_kwargs={"horizon": 8})
    assert info.value.summary["total_demos"] == 0
    monkeypatch.setattr(collection, "run_episode", real)
    with pytest.raises(ConfigError, match="--seed 3 differs from the seed 7"):
        collect(1, out, seed=3, resume=True, progress=False, env_kwargs={"horizon": 8})
    summary = collect(1, out, resume=True, progress=False, env_kwargs={"horizon": 8})  # no --seed: the file's
    assert summary["seed"] == 7
    with DemoFile(out) as df:
        assert df.demo_attrs("demo_0")["episode_seed"] == episode_seed(7, 0)
