"""Every artefact carries a content hash checked on load: a changed file is refused naming it, a file written before
the hashes loads with a warning, and a torch payload is refused as not the package's."""

from __future__ import annotations

import json
import pathlib
import shutil
import warnings
from pathlib import Path

import h5py
import pytest
import torch

from guapo_robosuite.demos import DemoFile
from guapo_robosuite.errors import DataFileError
from guapo_robosuite.experiments.study.plan import JobSpec
from guapo_robosuite.experiments.study.preset import get_preset
from guapo_robosuite.experiments.study.records import load_record, store_record
from guapo_robosuite.io.content_hash import HASH_KEY, MissingHashWarning
from guapo_robosuite.sac import checkpoint as sac
from guapo_robosuite.vae import load_checkpoint


def test_a_torch_payload_is_refused_as_not_a_checkpoint_of_this_package(tmp_path: Path) -> None:
    path = tmp_path / "vae.pt"
    torch.save({"format": "guapo-beta-vae", "obj": pathlib.PurePosixPath("x")}, path)
    with pytest.raises(DataFileError) as info:
        load_checkpoint(path)
    message = str(info.value)
    assert "is not a β-VAE checkpoint of this package" in message and "weights_only" not in message
    assert "\n" not in message


def test_a_changed_vae_is_refused_and_an_old_one_loads_with_a_warning(vae_file: str, tmp_path: Path) -> None:
    ckpt = torch.load(vae_file, weights_only=True)
    name = next(iter(ckpt["state_dict"]))
    ckpt["state_dict"][name] = ckpt["state_dict"][name] + 1e-6  # changed, the recorded hash kept
    torch.save(ckpt, tmp_path / "changed.pt")
    with pytest.raises(DataFileError, match="changed.pt'.*differ from the SHA-256"):
        load_checkpoint(tmp_path / "changed.pt")
    torch.save({k: v for k, v in ckpt.items() if k != HASH_KEY}, tmp_path / "old.pt")
    with pytest.warns(MissingHashWarning, match="old.pt"):
        load_checkpoint(tmp_path / "old.pt")


def test_changed_demo_data_or_attributes_are_refused_and_a_version_1_file_warns(small_demo_file: Path,
                                                                                tmp_path: Path) -> None:
    data = shutil.copy(small_demo_file, tmp_path / "data.hdf5")
    with h5py.File(data, "a") as f:
        f["data/demo_1/obs/robot0_joint_vel"][0, 0] += 1.0
    with DemoFile(data) as df, pytest.raises(DataFileError, match="demo_1/obs/robot0_joint_vel: its data differ"):
        df.read("demo_1", "obs/robot0_joint_vel")
    attrs = shutil.copy(small_demo_file, tmp_path / "attrs.hdf5")
    with h5py.File(attrs, "a") as f:
        f["data/demo_0"].attrs["success"] = not f["data/demo_0"].attrs["success"]
    with pytest.raises(DataFileError, match="data/demo_0: its attributes or layout differ"):
        DemoFile(attrs)
    old = shutil.copy(small_demo_file, tmp_path / "old.hdf5")
    with h5py.File(old, "a") as f:  # as written before the hashes
        f["data"].attrs["guapo_format_version"] = 1
        for obj in [f["data"], *(f["data"][d] for d in f["data"])]:
            obj.visititems(lambda name, o: o.attrs.__delitem__(HASH_KEY) if HASH_KEY in o.attrs else None)
            obj.attrs.pop(HASH_KEY, None)
    with pytest.warns(MissingHashWarning, match="old.hdf5"), DemoFile(old) as df:
        df.verify_data()
    with h5py.File(old, "a") as f:  # a version-2 file without its hashes is damaged
        f["data"].attrs["guapo_format_version"] = 2
    with pytest.raises(DataFileError, match="is missing"):
        DemoFile(old)


@pytest.mark.parametrize("name", [sac.POLICY, sac.OPTIM, sac.REPLAY, sac.STATE])
def test_a_changed_checkpoint_file_is_refused_naming_it(name: str, sac_run: Path, tmp_path: Path) -> None:
    ckpt = Path(shutil.copytree(sac.resolve_checkpoint(sac_run), tmp_path / "ckpt"))
    raw = bytearray((ckpt / name).read_bytes())
    raw[len(raw) // 2] ^= 0x10
    (ckpt / name).write_bytes(bytes(raw))
    load = {sac.POLICY: sac.load_policy_state, sac.OPTIM: sac.load_optim_state,
            sac.REPLAY: lambda c: sac.load_replay_arrays(c / sac.REPLAY), sac.STATE: sac.load_trainer_state}[name]
    with pytest.raises(DataFileError, match=f"{name}': corrupt: its SHA-256 differs"):
        load(ckpt)


def test_a_corrupt_replay_of_an_old_checkpoint_is_the_packages_error(sac_run: Path, tmp_path: Path) -> None:
    ckpt = Path(shutil.copytree(sac.resolve_checkpoint(sac_run), tmp_path / "ckpt"))
    meta = json.loads((ckpt / sac.META).read_text())
    for key in (HASH_KEY, sac.FILES_SHA256):  # a checkpoint written before the hashes
        del meta[key]
    (ckpt / sac.META).write_text(json.dumps(meta))
    raw = bytearray((ckpt / sac.REPLAY).read_bytes())
    raw[-30:] = bytes(30)  # the zip's central directory
    (ckpt / sac.REPLAY).write_bytes(bytes(raw))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", MissingHashWarning)
        sac.read_meta(ckpt)
        with pytest.raises(DataFileError, match="not a readable .npz"):
            sac.load_replay_arrays(ckpt / sac.REPLAY)


def test_a_changed_job_record_is_refused_naming_it(tmp_path: Path) -> None:
    spec = JobSpec("mb-perfect-seed0", "scripted", get_preset("tiny"), "simulated", method="mb-perfect")
    store_record(tmp_path, {"job_id": spec.job_id, "status": "ok", "spec": spec.key(), "result": {"x": 1}}, "local")
    assert load_record(tmp_path, spec)["result"] == {"x": 1}
    path = tmp_path / "jobs" / f"{spec.job_id}.json"
    path.write_text(path.read_text().replace('"x": 1', '"x": 2'))
    with pytest.raises(DataFileError, match="mb-perfect-seed0.json'.*differ from the SHA-256"):
        load_record(tmp_path, spec)
