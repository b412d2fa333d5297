"""Installing the package: the wheel carries the model files (package data), an install from it finds them through
``importlib.resources``, and the default β-VAE's helper says what to do while none is shipped."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

from guapo_robosuite.errors import DataFileError
from guapo_robosuite.models import SHIPPED_VAES, VAE, default_vae_path, has_model, model_path, packaged_path

REPO = Path(__file__).resolve().parents[1]
MODELS = REPO / "guapo_robosuite" / "models"
PIP = [sys.executable, "-m", "pip", "--disable-pip-version-check", "--no-input", "-q"]


def _build_wheel(tmp_path: Path) -> Path:
    """``pip wheel`` of a copy of the sources (so the build leaves nothing in the checkout); returns the wheel."""
    src = tmp_path / "src"
    src.mkdir()
    for name in ("setup.cfg", "pyproject.toml", "README.md"):
        shutil.copy2(REPO / name, src / name)
    for package in ("guapo_robosuite", "guapo_robosuite_cli"):
        shutil.copytree(REPO / package, src / package, ignore=shutil.ignore_patterns("__pycache__", "*.pyc"))
    out = tmp_path / "wheel"
    proc = subprocess.run([*PIP, "wheel", "--no-deps", "--no-build-isolation", "-w", str(out), str(src)],
                          capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    (wheel,) = out.glob("guapo_robosuite-*.whl")
    return wheel


def test_the_wheel_holds_the_model_files_and_an_install_from_it_loads_them(tmp_path: Path) -> None:
    wheel = _build_wheel(tmp_path)
    shipped = sorted(p.name for p in MODELS.iterdir() if p.suffix in (".pt", ".json"))
    sidecars = {name.replace(".pt", ".json") for name in SHIPPED_VAES}
    assert {"perception_dope.pt", "perception_dope.json", *SHIPPED_VAES, *sidecars} <= set(shipped)
    with zipfile.ZipFile(wheel) as zf:
        names = set(zf.namelist())
        (entry_points,) = (n for n in names if n.endswith(".dist-info/entry_points.txt"))
        assert "guapo = guapo_robosuite_cli:main" in zf.read(entry_points).decode()
        for name in shipped:  # every model file, byte for byte
            assert zf.read(f"guapo_robosuite/models/{name}") == (MODELS / name).read_bytes(), name
    assert {"guapo_robosuite/models/__init__.py", "guapo_robosuite/py.typed", "guapo_robosuite_cli/__init__.py"} <= names

    # an install from the wheel (no source tree on the path) finds and loads the learned detector's weights
    site = tmp_path / "site"
    proc = subprocess.run([*PIP, "install", "--no-deps", "--no-index", "--target", str(site), str(wheel)],
                          capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    code = (
        "import json, guapo_robosuite\n"
        "from guapo_robosuite.perception.learned import DEFAULT_WEIGHTS, LearnedDetector\n"
        "from guapo_robosuite.vae.frozen import FrozenEncoder\n"
        "from guapo_robosuite.models import default_vae_path\n"
        "det = LearnedDetector()\n"
        "FrozenEncoder.load(default_vae_path())\n"
        "print(json.dumps({'package': guapo_robosuite.__file__, 'weights': str(det.weights_path),\n"
        "                  'vae': str(default_vae_path()),\n"
        "                  'sidecar': DEFAULT_WEIGHTS.with_suffix('.json').is_file()}))\n"
    )
    env = {**os.environ, "PYTHONPATH": str(site)}
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300, cwd=tmp_path, env=env)
    assert proc.returncode == 0, proc.stderr
    found = json.loads(proc.stdout.strip().splitlines()[-1])
    assert Path(found["package"]).is_relative_to(site), found
    assert Path(found["weights"]) == site / "guapo_robosuite" / "models" / "perception_dope.pt"
    assert found["sidecar"] and Path(found["vae"]) == site / "guapo_robosuite" / "models" / "vae.pt"


def test_packaged_model_paths() -> None:
    assert model_path("perception_dope.pt") == packaged_path("perception_dope.pt") == MODELS / "perception_dope.pt"
    assert has_model("perception_dope.json") and not has_model("no-such-model.pt")
    with pytest.raises(DataFileError, match="no-such-model.pt"):
        model_path("no-such-model.pt")
    for bad in ("", "../setup.cfg", "sub/vae.pt"):
        with pytest.raises(ValueError):
            packaged_path(bad)


def test_the_shipped_vae_is_the_default_encoder_and_without_it_the_error_says_how_to_make_one(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    import hashlib

    import guapo_robosuite.models as models
    from guapo_robosuite.vae.frozen import FrozenEncoder

    assert has_model(VAE) and default_vae_path() == MODELS / VAE
    for name in SHIPPED_VAES:  # each shipped encoder loads and its sidecar names it, its digest, commands, figures
        FrozenEncoder.load(default_vae_path(name))
        sidecar = json.loads((MODELS / name.replace(".pt", ".json")).read_text())
        assert sidecar["file"] == name
        assert sidecar["sha256"] == hashlib.sha256(default_vae_path(name).read_bytes()).hexdigest()
        assert sidecar["commands"] and 0 < sidecar["latent_probe"]["lateral_rmse_mm"] < 6  # under the 6 mm hole play
    assert json.loads((MODELS / "vae.json").read_text())["data"]["demos"] == 800  # the paper's budget (§IV-D)
    with pytest.raises(ValueError, match="vae_quick.pt"):
        default_vae_path("other.pt")
    monkeypatch.setattr(models, "has_model", lambda name: False)  # an installation without the file
    with pytest.raises(DataFileError) as info:
        default_vae_path()
    message = str(info.value)
    assert "--vae" in message and "guapo collect" in message and "guapo train-vae" in message
