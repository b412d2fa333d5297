"""The β-VAE (guapo_robosuite.vae): tiny training, checkpoint format, frozen encoder, config errors."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import torch

from guapo_robosuite.demos.hdf5_layout import IMAGE_KEY, Demo
from guapo_robosuite.demos.hdf5_writer import DemoWriter
from guapo_robosuite.errors import ConfigError, DataFileError, OutputExistsError
from guapo_robosuite.io.provenance import file_sha256
from guapo_robosuite.vae import FrozenEncoder, VAETrainingConfig, load_checkpoint, recon_png_path, train_vae
from guapo_robosuite.vae.checkpoint import CHECKPOINT_FORMAT
from guapo_robosuite.vae.data import to_input as _to_input

torch.set_num_threads(1)

TINY = VAETrainingConfig(epochs=2, batch_size=8, channels=(4, 4, 8, 8), hidden_dim=16, recon_grid_frames=4)
ENV_ARGS = {"env_name": "PegInHole", "type": 1, "env_version": "1.5.2", "env_kwargs": {"robots": "Panda"}}


def _synthetic_demo(rng: np.random.Generator, n: int) -> Demo:
    img = np.zeros((n, 64, 64, 3), np.uint8)
    for t in range(n):  # a bright square that moves: something to reconstruct
        x = int(rng.integers(0, 48))
        img[t, 16:32, x : x + 16] = (200, 150, 90)
    jv = rng.normal(0, 0.2, size=(n, 7))
    obs = {IMAGE_KEY: img, "robot0_joint_pos": np.zeros((n, 7)), "robot0_joint_vel": jv, "robot0_eef_pos": np.zeros((n, 3))}
    return Demo(
        obs=obs,
        next_obs={k: v.copy() for k, v in obs.items()},
        actions=np.zeros((n, 3)),
        rewards=-np.ones(n),
        dones=np.r_[np.zeros(n - 1, np.int64), 1],
        states=np.zeros((n, 15)),
        model_file="<mujoco/>",
    )


@pytest.fixture(scope="module")
def trained(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path, dict]:
    d = tmp_path_factory.mktemp("vae")
    data = d / "tiny.hdf5"
    w = DemoWriter(data, ENV_ARGS)
    rng = np.random.default_rng(0)
    for _ in range(3):  # demo_1 is the held-out split
        w.append(_synthetic_demo(rng, 24))
    out = d / "vae.pt"
    result = train_vae(data, out, TINY, progress=False)
    return data, out, result


def test_training_outputs(trained: tuple[Path, Path, dict]) -> None:
    data, out, result = trained
    assert out.exists() and recon_png_path(out).exists() and recon_png_path(out).name == "vae_recon.png"
    assert result["split"] == "mask/valid" and result["val_frames"] == 24 and result["train_frames"] == 48
    assert [h["epoch"] for h in result["history"]] == [1, 2]
    for h in result["history"]:
        assert np.isfinite(h["val_recon"]) and h["val_kl"] >= 0 and np.isfinite(h["train_loss"])
    assert result["final"]["val_recon"] == result["history"][-1]["val_recon"]
    assert result["dataset_sha256"] == file_sha256(data)
    with pytest.raises(OutputExistsError):
        train_vae(data, out, TINY, progress=False)


def test_checkpoint_loads_weights_only(trained: tuple[Path, Path, dict]) -> None:
    _, out, result = trained
    ckpt = torch.load(out, map_location="cpu", weights_only=True)
    assert ckpt["format"] == CHECKPOINT_FORMAT and ckpt["format_version"] == 1
    assert all(isinstance(v, torch.Tensor) for v in ckpt["state_dict"].values())
    meta = ckpt["metadata"]
    json.dumps(meta)  # JSON-able
    assert meta["config"]["latent_dim"] == 64 and meta["config"]["beta"] == TINY.beta
    assert len(meta["joint_vel_mean"]) == 7 and len(meta["joint_vel_std"]) == 7
    assert meta["final"] == result["final"]
    np.testing.assert_allclose(ckpt["state_dict"]["jv_mean"].numpy(), meta["joint_vel_mean"], rtol=1e-6)


def test_frozen_encoder(trained: tuple[Path, Path, dict]) -> None:
    _, out, _ = trained
    enc = FrozenEncoder.load(out)
    assert not enc.module.training and not any(p.requires_grad for p in enc.module.parameters())
    rng = np.random.default_rng(1)
    imgs = rng.integers(0, 256, size=(5, 64, 64, 3), dtype=np.uint8)
    jv = rng.normal(0, 0.3, size=(5, 7))
    z1 = enc(imgs[0], jv[0])
    assert z1.shape == (64,) and z1.dtype == np.float32
    np.testing.assert_array_equal(z1, enc(imgs[0], jv[0]))  # deterministic: the posterior mean
    zb = enc(imgs, jv)
    assert zb.shape == (5, 64)
    np.testing.assert_allclose(zb[0], z1, atol=1e-5)
    # the folded normalisation gives the trained encoder's μ
    model, _ = load_checkpoint(out)
    with torch.no_grad():
        mu, _ = model.encoder(_to_input(torch.from_numpy(imgs)), model.normalise_jv(torch.from_numpy(jv).float()))
    np.testing.assert_allclose(zb, mu.numpy(), atol=1e-4)
    t = enc.encode_tensor(torch.from_numpy(imgs), torch.from_numpy(jv))
    assert t.shape == (5, 64) and not t.requires_grad
    torch.set_num_threads(2)
    try:
        np.testing.assert_allclose(enc(imgs, jv), zb, atol=1e-5)
        assert torch.get_num_threads() == 2  # restored after the single-threaded call
    finally:
        torch.set_num_threads(1)
    ro = imgs[0].copy()
    ro.flags.writeable = False
    np.testing.assert_array_equal(enc(ro, jv[0]), z1)
    with pytest.raises(ConfigError, match="image"):
        enc(imgs[0].astype(np.float32), jv[0])
    with pytest.raises(ConfigError, match="joint_vel"):
        enc(imgs, jv[0])


@pytest.mark.parametrize(
    "overrides, field",
    [
        ({"beta": 0.0}, "beta"),
        ({"beta": float("nan")}, "beta"),
        ({"latent_dim": 0}, "latent_dim"),
        ({"epochs": "3"}, "epochs"),
        ({"channels": (8, 8)}, "channels"),
        ({"max_frames": 1}, "max_frames"),
        ({"val_fraction": 1.0}, "val_fraction"),
        ({"num_threads": 8}, "num_threads"),
        ({"pixel_noise_std": -1.0}, "pixel_noise_std"),
        ({"device": "tpu"}, "device"),
    ],
)
def test_bad_config_names_field(overrides: dict, field: str) -> None:
    with pytest.raises(ConfigError, match=field):
        VAETrainingConfig(**overrides)


def test_presets() -> None:
    cpu, paper = VAETrainingConfig.preset("cpu"), VAETrainingConfig.preset("paper")
    assert cpu == VAETrainingConfig(preset_name="cpu") and cpu.latent_dim == 64
    assert paper.epochs == 12 and paper.max_frames == 160_000 and paper.preset_name == "paper"
    assert VAETrainingConfig.preset("paper", beta=4.0).beta == 4.0
    with pytest.raises(ConfigError, match="preset"):
        VAETrainingConfig.preset("gpu")
    with pytest.raises(ConfigError, match="betta"):
        VAETrainingConfig.preset("cpu", betta=2.0)


def test_bad_checkpoints_raise_data_file_error(trained: tuple[Path, Path, dict], tmp_path: Path) -> None:
    _, out, _ = trained
    with pytest.raises(DataFileError, match="nope.pt.*no such file"):
        FrozenEncoder.load(tmp_path / "nope.pt")
    empty = tmp_path / "empty.pt"
    empty.write_bytes(b"")
    with pytest.raises(DataFileError, match="empty.pt"):
        FrozenEncoder.load(empty)
    truncated = tmp_path / "trunc.pt"
    truncated.write_bytes(out.read_bytes()[:500])
    with pytest.raises(DataFileError, match="trunc.pt"):
        FrozenEncoder.load(truncated)
    pickled = tmp_path / "pickled.pt"
    torch.save({"format": CHECKPOINT_FORMAT, "obj": Path("x")}, pickled)  # a non-tensor object
    with pytest.raises(DataFileError, match="pickled.pt"):
        FrozenEncoder.load(pickled)
    ckpt = torch.load(out, weights_only=True)
    for name, bad, message in [
        ("format.pt", {**ckpt, "format": "other"}, "format"),
        ("version.pt", {**ckpt, "format_version": 99}, "format_version"),
        ("weights.pt", {**ckpt, "state_dict": {k: v for k, v in ckpt["state_dict"].items() if "mu" not in k}}, "weights"),
        ("config.pt", {**ckpt, "metadata": {**ckpt["metadata"], "config": {"beta": -1}}}, "config"),
    ]:
        torch.save(bad, tmp_path / name)
        with pytest.raises(DataFileError, match=message) as info:
            FrozenEncoder.load(tmp_path / name)
        assert name in str(info.value)


def test_bad_dataset_raises_data_file_error(tmp_path: Path) -> None:
    bogus = tmp_path / "bogus.hdf5"
    bogus.write_bytes(b"not hdf5")
    with pytest.raises(DataFileError, match="bogus.hdf5"):
        train_vae(bogus, tmp_path / "v.pt", TINY, progress=False)
