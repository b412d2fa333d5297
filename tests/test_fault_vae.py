"""Interrupting and resuming `guapo train-vae` (guapo_robosuite.vae): SIGKILL, config/dataset mismatch, bad resume files."""

from __future__ import annotations

import contextlib
import os
import random
import signal
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest
import torch

import guapo_robosuite.vae.training as vae_module
from guapo_robosuite.cli import main
from guapo_robosuite.demos.hdf5_writer import DemoWriter
from guapo_robosuite.errors import ConfigError, DataFileError, OutputExistsError
from guapo_robosuite.io.lock import lock_path
from guapo_robosuite.vae import VAETrainingConfig, load_checkpoint, partial_path, recon_png_path, train_vae
from guapo_robosuite.vae.checkpoint import PARTIAL_FORMAT, read_partial
from tests.conftest import Guapo
from tests.test_vae import ENV_ARGS, TINY, _synthetic_demo

REPO = Path(__file__).resolve().parents[1]
SMALL = TINY.replace(epochs=3)


def _write_dataset(path: Path, demos: int, frames: int, seed: int = 0) -> Path:
    w = DemoWriter(path, ENV_ARGS)
    rng = np.random.default_rng(seed)
    for _ in range(demos):  # demo_1 is the held-out split
        w.append(_synthetic_demo(rng, frames))
    return path


def _weights(path: Path) -> dict[str, torch.Tensor]:
    return torch.load(path, map_location="cpu", weights_only=True)["state_dict"]


def _assert_same_weights(a: dict[str, torch.Tensor], b: dict[str, torch.Tensor]) -> None:
    assert a.keys() == b.keys()
    different = [k for k in a if not torch.equal(a[k], b[k])]
    assert not different, f"tensors differ: {different}"


class _Stop(Exception):
    pass


@contextlib.contextmanager
def _interrupt_after(epochs_done: int) -> Iterator[None]:
    """Make train_vae raise during the held-out evaluation of epoch ``epochs_done + 1``."""
    real = vae_module.evaluate
    calls = {"n": 0}

    def evaluate(*args, **kwargs):  # type: ignore[no-untyped-def]
        calls["n"] += 1
        if calls["n"] > epochs_done:
            raise _Stop
        return real(*args, **kwargs)

    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(vae_module, "evaluate", evaluate)
        yield


@pytest.fixture(scope="module")
def interrupted(tmp_path_factory: pytest.TempPathFactory) -> dict:
    """A tiny dataset, an uninterrupted SMALL run on it, and the resume file of a run stopped after epoch 1 of 3."""
    d = tmp_path_factory.mktemp("fault_vae")
    data = _write_dataset(d / "tiny.hdf5", demos=3, frames=24)
    reference = train_vae(data, d / "reference.pt", SMALL, progress=False)
    out = d / "stopped.pt"
    with _interrupt_after(1), pytest.raises(_Stop):
        train_vae(data, out, SMALL, progress=False)
    partial = partial_path(out)
    assert partial.name == "stopped.pt.partial.pt" and partial.is_file() and not out.exists()
    return {"dir": d, "data": data, "reference": reference, "partial_bytes": partial.read_bytes()}


def _place_partial(interrupted: dict, out: Path) -> Path:
    partial = partial_path(out)
    partial.write_bytes(interrupted["partial_bytes"])
    return partial


# ------------------------------------------------------------------------------------------------
def test_sigkill_then_resume_matches_uninterrupted(guapo: Guapo, tmp_path: Path) -> None:
    data = _write_dataset(tmp_path / "d.hdf5", demos=4, frames=64)  # 192 train frames: 3 batches of 64 per epoch
    epochs, latent = 12, 8
    out = tmp_path / "o.pt"
    partial = partial_path(out)
    cmd = [sys.executable, "-m", "guapo_robosuite.cli", "train-vae", "--dataset", str(data), "--out", str(out),
           "--epochs", str(epochs), "--latent", str(latent)]
    env = {**os.environ, "MUJOCO_GL": os.environ.get("MUJOCO_GL", "egl")}
    delay = random.Random(20240611).uniform(0.0, 1.5)  # seconds after the first resume file appears
    proc = subprocess.Popen(cmd, cwd=REPO, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        deadline = time.monotonic() + 60
        while not partial.exists() and proc.poll() is None and time.monotonic() < deadline:
            time.sleep(0.01)
        assert partial.exists(), "no epoch finished within 60 s"
        time.sleep(delay)
        assert proc.poll() is None, "the run ended before it could be killed; give it more epochs"
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait(timeout=10)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait(timeout=10)
    assert proc.returncode == -signal.SIGKILL

    # after the kill: the output is absent or complete, the resume file is whole, and the only other leftovers
    # can be the temporary files of an atomic write cut short (removed by the next run)
    if out.exists():
        load_checkpoint(out)
    state = read_partial(partial)
    print(f"killed {delay:.2f} s after the first epoch, with {state['epochs_done']}/{epochs} epochs saved")
    assert 1 <= state["epochs_done"] <= epochs and len(state["history"]) == state["epochs_done"]
    names = {p.name for p in tmp_path.iterdir()}
    allowed = {data.name, partial.name, out.name, recon_png_path(out).name, lock_path(out).name}  # (a free lock)
    stray = {n for n in names - allowed if not (n.startswith((f".{out.name}.", f".{recon_png_path(out).name}.")) and n.endswith(".tmp"))}
    assert not stray, f"unexpected files after the kill: {sorted(stray)}"

    proc2 = guapo(*cmd[3:], "--resume")  # the rerun, by the console script's main in this process
    assert proc2.returncode == 0, proc2.stderr[-2000:]
    assert "resumed after epoch" in proc2.stdout
    assert {p.name for p in tmp_path.iterdir()} == {data.name, out.name, recon_png_path(out).name}

    # the uninterrupted run with the same seed (in this process: the library path the CLI calls)
    reference = tmp_path / "ref" / "o.pt"
    ref = train_vae(data, reference, VAETrainingConfig.preset("cpu", epochs=epochs, latent_dim=latent), progress=False)
    _assert_same_weights(_weights(out), _weights(reference))
    _, meta = load_checkpoint(out)
    assert meta["history"] == ref["history"] and [h["epoch"] for h in meta["history"]] == list(range(1, epochs + 1))
    assert meta["resumed_at_epochs"] == [state["epochs_done"]]


def test_resume_refuses_other_config_or_dataset_then_matches(interrupted: dict, tmp_path: Path, capsys) -> None:
    data, out = interrupted["data"], tmp_path / "v.pt"
    partial = _place_partial(interrupted, out)
    for changes, field in [({"beta": 2.0}, "beta"), ({"latent_dim": 8}, "latent_dim"), ({"epochs": 5}, "epochs")]:
        with pytest.raises(ConfigError, match=field) as info:
            train_vae(data, out, SMALL.replace(**changes), progress=False, resume=True)
        assert "v.pt.partial.pt" in str(info.value) and f"{field}: saved" in str(info.value)
    # through the CLI: one line, exit status 2 (the cpu preset differs from SMALL in more fields, beta among them)
    rc = main(["train-vae", "--dataset", str(data), "--out", str(out), "--resume", "--beta", "2"])
    err = capsys.readouterr().err
    assert rc == 2 and "beta" in err and "Traceback" not in err and err.count("\n") == 1
    # another dataset
    other = _write_dataset(tmp_path / "other.hdf5", demos=3, frames=24, seed=1)
    with pytest.raises(DataFileError, match="dataset") as info:
        train_vae(other, out, SMALL, progress=False, resume=True)
    assert "other.hdf5" in str(info.value)
    # without --resume an interrupted run is not thrown away silently
    with pytest.raises(OutputExistsError, match="--resume"):
        train_vae(data, out, SMALL, progress=False)
    assert partial.read_bytes() == interrupted["partial_bytes"]  # the refusals left it alone
    # the matching resume finishes, removes the resume file and equals the uninterrupted run
    result = train_vae(data, out, SMALL, progress=False, resume=True)
    assert not partial.exists() and result["resumed_at_epochs"] == [1]
    _assert_same_weights(_weights(out), _weights(Path(interrupted["reference"]["checkpoint"])))
    assert result["history"] == interrupted["reference"]["history"]
    # a finished output: --resume has nothing to continue; --force retrains
    with pytest.raises(OutputExistsError, match="no interrupted run"):
        train_vae(data, out, SMALL, progress=False, resume=True)
    # --force without --resume discards a resume file and starts over
    _place_partial(interrupted, out)
    again = train_vae(data, out, SMALL, progress=False, force=True)
    assert not partial.exists() and again["resumed_at_epochs"] == []
    _assert_same_weights(_weights(out), _weights(Path(interrupted["reference"]["checkpoint"])))


def test_corrupt_resume_file_raises_data_file_error(interrupted: dict, tmp_path: Path, capsys) -> None:
    data, out = interrupted["data"], tmp_path / "c.pt"
    partial = partial_path(out)
    good = interrupted["partial_bytes"]
    hashed = torch.load(partial_path(interrupted["dir"] / "stopped.pt"), weights_only=True)
    state = {k: v for k, v in hashed.items() if k != "content_sha256"}  # (layout checks: files without a hash)
    cases: list[tuple[str, bytes | dict, str]] = [
        ("truncated", good[: len(good) // 2], "truncated"),
        ("empty", b"", "not a loadable"),
        ("garbage", os.urandom(4096), "not a loadable"),
        ("non-tensor", {"format": PARTIAL_FORMAT, "obj": Path("x")}, "not a partial VAE run of this package"),
        ("tampered", {**hashed, "train_seconds": hashed["train_seconds"] + 1.0}, "corrupt partial VAE run"),
        ("format", {**state, "format": "other"}, "format"),
        ("version", {**state, "format_version": 99}, "format_version"),
        ("history", {**state, "history": []}, "history"),
        ("rng", {**state, "rng": {"shuffle": None}}, "rng"),
        ("weights", {**state, "model": {k: v for k, v in state["model"].items() if "mu" not in k}}, "does not fit"),
        ("generator", {**state, "rng": {**state["rng"], "shuffle": torch.zeros(3, dtype=torch.uint8)}}, "does not fit"),
    ]
    for name, content, message in cases:
        if isinstance(content, bytes):
            partial.write_bytes(content)
        else:
            torch.save(content, partial)
        with pytest.raises(DataFileError, match=message) as info:
            train_vae(data, out, SMALL, progress=False, resume=True)
        assert "c.pt.partial.pt" in str(info.value), name
        assert not out.exists(), name
    partial.write_bytes(good[:1000])
    rc = main(["train-vae", "--dataset", str(data), "--out", str(out), "--resume"])
    err = capsys.readouterr().err
    assert rc == 2 and "c.pt.partial.pt" in err and "Traceback" not in err and err.count("\n") == 1
