"""The file-and-resume layer ``guapo_robosuite.io``: headers, the resume/force rule, provenance, its place in the layers."""

from __future__ import annotations

import ast
import hashlib
import json
import sys
from pathlib import Path

import numpy as np
import pytest
import torch

from guapo_robosuite.errors import ConfigError, DataFileError, OutputExistsError
from guapo_robosuite.io.header import FileFormat, check_header
from guapo_robosuite.io.provenance import file_sha256, git_commit, versions
from guapo_robosuite.io.resume import (
    StartDecision,
    check_identity,
    decide_start,
    identity_differences,
    identity_hash,
)

IO_DIR = Path(__file__).resolve().parents[1] / "guapo_robosuite" / "io"


# ------------------------------------------------------------------------------------------------
# header
# ------------------------------------------------------------------------------------------------
def test_header_round_trip_and_renamed_keys() -> None:
    fmt = FileFormat("guapo-thing", 3, oldest_readable=2)
    assert fmt.header() == {"format": "guapo-thing", "format_version": 3}
    assert list(fmt.header()) == ["format", "format_version"]  # the first two fields, in this order
    assert check_header({**fmt.header(), "x": 1}, fmt, "a.pt") == 3
    assert check_header({"format": "guapo-thing", "format_version": 2}, fmt, "a.pt") == 2  # an older readable version
    attrs = fmt.header(("guapo_format", "guapo_format_version"))
    assert attrs == {"guapo_format": "guapo-thing", "guapo_format_version": 3}
    # HDF5 attributes come back as numpy integers
    assert check_header({"guapo_format": "guapo-thing", "guapo_format_version": np.int64(3)}, fmt, "d.hdf5",
                     keys=("guapo_format", "guapo_format_version")) == 3
    with pytest.raises(ConfigError, match="oldest_readable"):
        FileFormat("x", 1, oldest_readable=2)


@pytest.mark.parametrize(
    "obj, fragments",
    [
        ({"format": "other", "format_version": 1}, ["not a guapo-thing file", "found format 'other'"]),
        ({"format_version": 1}, ["not a guapo-thing file", "found format None"]),
        ([1, 2], ["not a guapo-thing file", "a list, no header"]),
        ({"format": "guapo-thing", "format_version": 4}, ["unsupported format_version 4", "reads 2..3"]),
        ({"format": "guapo-thing", "format_version": 1}, ["unsupported format_version 1", "reads 2..3"]),
        ({"format": "guapo-thing", "format_version": "3"}, ["unsupported format_version '3'"]),
        ({"format": "guapo-thing", "format_version": True}, ["unsupported format_version True"]),
        ({"format": "guapo-thing"}, ["unsupported format_version None"]),
    ],
)
def test_header_mismatch_names_path_expected_and_found(obj: object, fragments: list[str]) -> None:
    fmt = FileFormat("guapo-thing", 3, oldest_readable=2)
    with pytest.raises(DataFileError) as info:
        check_header(obj, fmt, Path("/runs/a.pt"), what="weights file", hint="; retrain it")
    message = str(info.value)
    assert message.startswith("weights file '/runs/a.pt': ") and message.endswith("; retrain it")
    for fragment in fragments:
        assert fragment in message


def test_check_header_single_version_and_no_what() -> None:
    with pytest.raises(DataFileError, match=r"^'x.json': unsupported format_version 2 of f \(this code reads 1\)$"):
        check_header({"format": "f", "format_version": 2}, FileFormat("f"), "x.json")


def test_shipped_models_and_todays_files_load_through_the_header() -> None:
    """Files written before ``io.header`` existed carry the same names and versions: they pass the one check."""
    from guapo_robosuite.models import default_vae_path, packaged_path
    from guapo_robosuite.perception import learned
    from guapo_robosuite.sac import checkpoint
    from guapo_robosuite.vae import checkpoint as vae

    shipped_vae = torch.load(default_vae_path(), map_location="cpu", weights_only=True)
    assert check_header(shipped_vae, vae.CHECKPOINT, default_vae_path()) == 1
    model, meta = vae.load_checkpoint(default_vae_path())  # the whole loader, which now checks through io.header
    assert not model.training and meta["latent_dim"] == meta["config"]["latent_dim"]
    weights = packaged_path(learned.PERCEPTION_WEIGHTS)
    shipped_dope = torch.load(weights, map_location="cpu", weights_only=True)
    assert check_header(shipped_dope, FileFormat(learned.FORMAT_NAME, learned.FORMAT_VERSION), weights) == 1
    learned.load_checkpoint(weights)
    # the names and versions of today's artefacts are the ones the package has always written
    assert vae.CHECKPOINT.header() == {"format": "guapo-beta-vae", "format_version": 1}
    assert vae.PARTIAL.header() == {"format": "guapo-beta-vae-partial", "format_version": 1}
    assert checkpoint.SAC_CHECKPOINT.header() == {"format": "guapo-sac-checkpoint", "format_version": 1}


def test_legacy_sac_meta_and_demo_attrs_pass(tmp_path: Path) -> None:
    """A ``meta.json`` and a demo file's attributes as the code before this layer wrote them."""
    import h5py

    from guapo_robosuite.demos.hdf5_layout import DEMOS, HEADER_ATTRS
    from guapo_robosuite.sac.checkpoint import read_meta

    ckpt = tmp_path / "iter_000001"
    ckpt.mkdir()
    (ckpt / "meta.json").write_text(json.dumps({"format": "guapo-sac-checkpoint", "format_version": 1,
                                                "method": "guapo", "config": {}}))
    assert read_meta(ckpt, "guapo")["method"] == "guapo"
    path = tmp_path / "old.hdf5"
    with h5py.File(path, "w") as f:
        data = f.create_group("data")
        data.attrs["guapo_format"] = "guapo-demos"
        data.attrs["guapo_format_version"] = 1
    with h5py.File(path, "r") as f:
        assert check_header(f["data"].attrs, DEMOS, path, keys=HEADER_ATTRS) == 1


# ------------------------------------------------------------------------------------------------
# resume / force
# ------------------------------------------------------------------------------------------------
def test_decide_start_fresh_resume_and_discard(tmp_path: Path) -> None:
    out, state = tmp_path / "m.pt", tmp_path / "m.pt.partial.pt"
    for resume in (False, True):
        for force in (False, True):
            assert decide_start(out, state, resume=resume, force=force) == StartDecision(resume=False)
    state.write_bytes(b"s")
    assert decide_start(out, state, resume=True, force=False) == StartDecision(resume=True)
    assert decide_start(out, state, resume=True, force=True) == StartDecision(resume=True)
    assert decide_start(out, state, resume=False, force=True) == StartDecision(resume=False, discard_state=True)
    out.write_bytes(b"o")
    assert decide_start(out, state, resume=True, force=False) == StartDecision(resume=True)  # it was to replace out
    state.unlink()
    assert decide_start(out, state, resume=False, force=True) == StartDecision(resume=False)


def test_decide_start_refusals_name_the_path_and_the_flag(tmp_path: Path) -> None:
    out, state = tmp_path / "m.pt", tmp_path / "m.pt.partial.pt"
    out.write_bytes(b"o")
    with pytest.raises(OutputExistsError, match=r"^output '.*m\.pt' exists; pass --force to overwrite it$"):
        decide_start(out, state, resume=False, force=False)
    with pytest.raises(OutputExistsError, match=r"no interrupted run \(m\.pt\.partial\.pt\) to resume; pass --force"):
        decide_start(out, state, resume=True, force=False)
    out.unlink()
    state.write_bytes(b"s")
    with pytest.raises(OutputExistsError, match=r"partial\.pt' holds an interrupted run for this output; "
                                                 r"pass --resume to continue it or --force to start over$"):
        decide_start(out, state, resume=False, force=False)
    # a run whose folder is its state and that has no --force
    run = tmp_path / "run"
    run.mkdir()
    assert decide_start(None, run, resume=False, force=False, state_exists=False) == StartDecision(resume=False)
    (run / "x").write_text("x")
    assert decide_start(None, run, resume=True, force=False, state_exists=True) == StartDecision(resume=True)
    with pytest.raises(OutputExistsError, match=r"run' holds files; pass --resume to continue it$"):
        decide_start(None, run, resume=False, force=False, state_exists=True, state_holds="files", force_flag=None)


def test_identity_differences_and_the_one_message() -> None:
    saved = {"config": {"epochs": 2, "lr": 0.002, "seed": 0}, "detector": "learned", "iterations": 5}
    given = {"config": {"epochs": 3, "lr": 0.001, "seed": 0}, "detector": "simulated", "iterations": 9, "new": 1}
    assert identity_differences(saved, given, ignore=("iterations",)) == [
        "config.epochs: saved 2 vs now 3",
        "config.lr: saved 0.002 vs now 0.001",
        "detector: saved 'learned' vs now 'simulated'",
        "new: saved '<missing>' vs now 1",
    ]
    assert identity_differences(saved, saved) == []
    check_identity(saved, {**saved, "iterations": 6}, "run/meta.json", ignore=("iterations",))  # no error
    with pytest.raises(ConfigError) as info:
        check_identity(saved, given, "run/meta.json", what="config", remedy="use another --out")
    message = str(info.value)
    assert message.startswith("cannot resume 'run/meta.json': it was written with another config (config.epochs: ")
    assert message.endswith("; use another --out") and "iterations" in message
    assert identity_hash({"a": 1, "b": [2]}) == identity_hash({"b": [2], "a": 1})
    assert identity_hash({"a": 1}) == hashlib.sha256(b'{"a": 1}').hexdigest()
    assert identity_hash({"a": 1}) != identity_hash({"a": 2})


def test_identity_message_keeps_the_cli_flag_rewrite() -> None:
    """``guapo`` rewrites field names to flags in a one-line error: the identity message keeps that working."""
    from guapo_robosuite.cli.flag_names import name_flags

    with pytest.raises(ConfigError) as info:
        check_identity({"detector": "learned"}, {"detector": "simulated"}, "m.json")
    assert "(--detector: saved 'learned' vs now 'simulated')" in name_flags(str(info.value), {"detector": "--detector"})


# ------------------------------------------------------------------------------------------------
# provenance
# ------------------------------------------------------------------------------------------------
def test_file_sha256_versions_and_git_commit(tmp_path: Path) -> None:
    data = np.random.default_rng(0).bytes(3 * 1000 + 17)
    path = tmp_path / "blob.bin"
    path.write_bytes(data)
    assert file_sha256(path) == hashlib.sha256(data).hexdigest()
    assert file_sha256(path, block_bytes=1000) == hashlib.sha256(data).hexdigest()  # several blocks
    with pytest.raises(DataFileError, match="missing.bin.*cannot be read"):
        file_sha256(tmp_path / "missing.bin")
    record = versions(("numpy", "no-such-distribution-guapo"))
    assert list(record) == ["numpy", "no-such-distribution-guapo"]
    assert record["numpy"] == np.__version__ and record["no-such-distribution-guapo"] is None
    assert git_commit(tmp_path) is None  # not a checkout
    commit = git_commit()
    assert commit is None or (len(commit) == 40 and all(c in "0123456789abcdef" for c in commit))


# ------------------------------------------------------------------------------------------------
# layering
# ------------------------------------------------------------------------------------------------
def test_io_imports_only_errors_and_the_standard_library_at_import_time() -> None:
    """``io`` sits below every other layer: its modules' top-level imports are ``errors`` or the standard library."""
    allowed_package = {"guapo_robosuite.errors"} | {f"guapo_robosuite.io.{p.stem}" for p in IO_DIR.glob("*.py")}
    for path in sorted(IO_DIR.glob("*.py")):
        tree = ast.parse(path.read_text())
        for node in tree.body:  # top level only: numpy / torch may be imported lazily inside a function
            names: list[str] = []
            if isinstance(node, ast.Import):
                names = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom) and node.module:
                names = [node.module]
            for name in names:
                root = name.split(".")[0]
                ok = name in allowed_package or (root != "guapo_robosuite" and root in sys.stdlib_module_names)
                assert ok or name == "__future__", f"{path.name} imports {name}"


def test_keys_module_imports_nothing_and_matches_the_camera() -> None:
    from guapo_robosuite import keys
    from guapo_robosuite.environments.cameras import WRIST_CAMERA

    tree = ast.parse(Path(keys.__file__).read_text())
    imports = [n for n in tree.body if isinstance(n, (ast.Import, ast.ImportFrom))]
    assert [getattr(n, "module", None) for n in imports] == ["__future__"]
    assert keys.WRIST_IMAGE_KEY == f"{WRIST_CAMERA}_image"
