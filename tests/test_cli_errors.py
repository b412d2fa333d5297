"""The CLI's one error path: an OS error, an overflow or an out-of-range integer ends with one line on stderr and a
non-zero exit status, never a traceback."""

from __future__ import annotations

import errno
from pathlib import Path

import pytest

from guapo_robosuite.cli import main
from guapo_robosuite.config import Config, field_specs


def run(argv: list[str], capsys: pytest.CaptureFixture[str]) -> tuple[int, str]:
    capsys.readouterr()
    try:
        status = main(argv)
    except SystemExit as exc:  # argparse's usage errors
        status = exc.code if isinstance(exc.code, int) else 1
    return status, capsys.readouterr().err


def assert_one_line(err: str, command: str) -> None:
    assert err.startswith(f"guapo {command}: error: ") or f"guapo {command}: error: " in err.splitlines()[-1], err
    assert "Traceback" not in err
    assert len([line for line in err.splitlines() if "error" in line]) == 1, err


@pytest.mark.parametrize("argv", [
    ["collect", "--episodes", "1", "--horizon", "5", "--out", "{file}/demos.hdf5"],
    ["train", "--method", "sac", "--iterations", "1", "--horizon", "5", "--out", "{file}/run"],
    ["train-vae", "--dataset", "{demos}", "--out", "{file}/vae.pt"],
    ["evaluate", "--method", "mb-perfect", "--trials", "1", "--horizon", "3", "--no-progress", "--json", "{file}/e.json"],
])
def test_an_output_under_a_file_is_one_line_and_exit_1(argv: list[str], tmp_path: Path, small_demo_file: Path,
                                                       capsys: pytest.CaptureFixture[str]) -> None:
    blocker = tmp_path / "afile"
    blocker.write_text("not a folder")
    status, err = run([a.format(file=blocker, demos=small_demo_file) for a in argv], capsys)
    assert status == 1, err
    assert_one_line(err, argv[0])
    assert f"{str(blocker)!r} is a file, not a folder" in err


@pytest.mark.parametrize("code", [errno.ENOSPC, errno.EROFS, errno.EACCES])
def test_an_os_error_in_a_write_is_one_line_naming_the_path(code: int, tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
                                                            capsys: pytest.CaptureFixture[str]) -> None:
    import guapo_robosuite.io.atomic as atomic

    def refuse(fd: int, *args: object, **kwargs: object) -> None:
        raise OSError(code, __import__("os").strerror(code))

    monkeypatch.setattr(atomic.os, "fdopen", refuse)
    out = tmp_path / "e.json"
    status, err = run(["evaluate", "--method", "mb-perfect", "--trials", "1", "--horizon", "3", "--no-progress",
                       "--json", str(out)], capsys)
    assert status == 1, err
    assert_one_line(err, "evaluate")
    assert str(out) in err and __import__("os").strerror(code) in err
    assert not out.exists() and not list(tmp_path.glob(".*.tmp"))


@pytest.mark.parametrize("argv, flag", [
    (["evaluate", "--method", "mb-perfect", "--trials", "99999999999999999999999"], "--trials"),
    (["evaluate", "--method", "mb-perfect", "--seed", "4294967296"], "--seed"),
    (["collect", "--episodes", "10000000000", "--out", "x.hdf5"], "--episodes"),
    (["collect", "--episodes", "1", "--horizon", "99999999999999999999", "--out", "x.hdf5"], "--horizon"),
    (["train-vae", "--dataset", "x.hdf5", "--out", "v.pt", "--seed", "99999999999999999999999"], "--seed"),
    (["train-vae", "--dataset", "x.hdf5", "--out", "v.pt", "--latent", "99999999"], "--latent"),
    (["train", "--method", "sac", "--out", "r", "--seed", "99999999999999999999999"], "--seed"),
    (["train", "--method", "sac", "--out", "r", "--iterations", "99999999999999999999999"], "--iterations"),
    (["reproduce", "--preset", "tiny", "--out", "s", "--workers", "99999999999999999999999"], "--workers"),
])
def test_an_out_of_range_integer_is_refused_naming_the_flag(argv: list[str], flag: str, tmp_path: Path,
                                                            monkeypatch: pytest.MonkeyPatch,
                                                            capsys: pytest.CaptureFixture[str]) -> None:
    monkeypatch.chdir(tmp_path)
    status, err = run(argv, capsys)
    assert status == 2, err
    assert flag in err and "Traceback" not in err
    assert not list(tmp_path.iterdir())  # refused before anything was written


def _config_classes() -> list[type[Config]]:
    import importlib
    import pkgutil

    import guapo_robosuite

    for info in pkgutil.walk_packages(guapo_robosuite.__path__, "guapo_robosuite."):
        if ".cli" not in info.name:
            importlib.import_module(info.name)
    found, todo = [], list(Config.__subclasses__())
    while todo:
        cls = todo.pop()
        found.append(cls)
        todo.extend(cls.__subclasses__())
    return sorted(set(found), key=lambda c: c.__qualname__)


def test_every_integer_setting_is_bounded_above() -> None:
    """Every int field of every config declares a ``high`` (or choices), so no flag can overflow what it feeds."""
    classes = _config_classes()
    assert len(classes) >= 10
    unbounded = [f"{cls.__name__}.{name}" for cls in classes for name, spec in field_specs(cls).items()
                 if "int" in (spec.kind, spec.item) and spec.bounds.high is None and spec.choices is None]
    assert not unbounded
