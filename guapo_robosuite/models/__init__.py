"""Model files shipped inside the package (package data), found with :mod:`importlib.resources`.

Every file in this folder that matches ``setup.cfg``'s ``[options.package_data]`` (``*.pt``, ``*.json``) goes into
the wheel, so an installed package finds its models wherever it is installed, not through a path relative to a
source checkout::

    perception_dope.pt     the learned keypoint detector (``guapo train-perception --out ...``), the default weights
                           of :class:`~guapo_robosuite.perception.learned.LearnedDetector`
    perception_dope.json   its sidecar: command, seed, config, validation figures
    vae.pt                 the frozen β-VAE of the ``loose`` tier's images, trained at the paper's budget (§IV-D;
                           sidecar vae.json), see :func:`default_vae_path`
    vae_paper.pt           the same recipe on the ``paper`` tier's images (sidecar vae_paper.json)
    vae_tight.pt           the same recipe on the ``tight`` tier's images (sidecar vae_tight.json)
    vae_quick.pt           the quick study preset's small-budget β-VAE (sidecar vae_quick.json), see
                           :data:`SHIPPED_VAES`

Nothing here imports robosuite, torch or MuJoCo.
"""

from __future__ import annotations

import atexit
import contextlib
import importlib.resources
from pathlib import Path

from guapo_robosuite.errors import DataFileError

#: The learned keypoint detector's weights and their ``.json`` sidecar (same stem).
PERCEPTION_WEIGHTS = "perception_dope.pt"
PERCEPTION_SIDECAR = "perception_dope.json"
#: The ``loose`` tier's β-VAE: 800 demos, 147,121 frames, 12 epochs (the paper's budget, §IV-D).
VAE = "vae.pt"
#: The quick study preset's β-VAE: 100 demos, 5 epochs, on the ``loose`` tier (``StudyPreset.shipped_vae``).
VAE_QUICK = "vae_quick.pt"
#: The ``paper`` and ``tight`` tiers' β-VAEs: the paper preset's recipe (800 demos, 12 epochs) on each tier's images,
#: the ``vae`` jobs of their studies byte for byte.
VAE_PAPER, VAE_TIGHT = "vae_paper.pt", "vae_tight.pt"
#: The β-VAE files the package ships, each with a ``.json`` sidecar of the same stem (commands, data (``data.task``:
#: the tier of its images), figures).
SHIPPED_VAES = (VAE, VAE_QUICK, VAE_PAPER, VAE_TIGHT)
#: The encoder a run on each task tier takes when it names none (``TrainConfig.vae_path=""``, ``guapo train`` without
#: ``--vae``): the one trained at the paper's budget on that tier's images. A tier not here ships none.
TASK_VAES: dict[str, str] = {"loose": VAE, "paper": VAE_PAPER, "tight": VAE_TIGHT}

_extracted = contextlib.ExitStack()  # files extracted from a zipped install live until the interpreter exits
atexit.register(_extracted.close)


def packaged_path(name: str) -> Path:
    """The file-system path of model file ``name`` of this package, whether or not it exists.

    From a normal (unzipped) install or a source checkout this is the file inside the installed package folder. From
    a zipped import the file is extracted to a temporary file that lives until the interpreter exits.
    """
    if not name or "/" in name or "\\" in name or name in (".", ".."):
        raise ValueError(f"a packaged model file name has no folder part, got {name!r}")
    resource = importlib.resources.files(__name__) / name
    if isinstance(resource, Path):
        return resource
    if not resource.is_file():  # a zipped install without this file: a path that does not exist
        return Path(str(resource))
    return Path(_extracted.enter_context(importlib.resources.as_file(resource)))


def has_model(name: str) -> bool:
    """Whether the package ships model file ``name``."""
    return importlib.resources.files(__name__).joinpath(name).is_file()


def model_path(name: str) -> Path:
    """The path of shipped model file ``name``; :class:`DataFileError` (naming the file) if the package lacks it."""
    if not has_model(name):
        raise DataFileError(f"the package ships no model file {name!r} (looked in {str(packaged_path(name).parent)!r})")
    return packaged_path(name)


def default_vae_path(name: str = VAE) -> Path:
    """The β-VAE checkpoint ``name`` shipped with the package (default ``guapo_robosuite/models/vae.pt``, the
    ``loose`` tier's; one of :data:`SHIPPED_VAES`).

    Raises:
        ValueError: ``name`` is not one of :data:`SHIPPED_VAES`.
        DataFileError: the package ships no such β-VAE; the message says to pass ``--vae`` and how to make one.
    """
    if name not in SHIPPED_VAES:
        raise ValueError(f"the package ships the β-VAEs {list(SHIPPED_VAES)}, not {name!r}")
    if not has_model(name):
        raise DataFileError(
            f"this installation ships no β-VAE {name!r} ({str(packaged_path(name))!r} is absent): pass --vae PATH with "
            f"a checkpoint made by `guapo collect --episodes N --out demos.hdf5` then "
            f"`guapo train-vae --dataset demos.hdf5 --out vae.pt`"
        )
    return packaged_path(name)


def task_vae_path(task: str) -> Path:
    """The shipped β-VAE trained on task tier ``task``'s wrist images (:data:`TASK_VAES`): the encoder of a run
    that names none. The tiers differ in the hole, its chamfer and the start pose, all in the wrist camera's view, so
    an encoder of another tier's images is not taken in its place.

    Raises:
        DataFileError: the package ships no encoder of ``task``'s images; the message names the tiers it has one for
            and how to make one (``--vae``).
    """
    if task not in TASK_VAES:
        raise DataFileError(
            f"the package ships no β-VAE trained on the {task!r} task's images (it ships those of "
            f"{', '.join(sorted(TASK_VAES))}): pass --vae PATH with a checkpoint made on this task, by "
            f"`guapo collect --task {task} --episodes N --out demos.hdf5` then "
            f"`guapo train-vae --dataset demos.hdf5 --out vae.pt`"
        )
    return default_vae_path(TASK_VAES[task])


__all__ = ["PERCEPTION_SIDECAR", "PERCEPTION_WEIGHTS", "SHIPPED_VAES", "TASK_VAES", "VAE", "VAE_PAPER", "VAE_QUICK",
           "VAE_TIGHT", "default_vae_path", "has_model", "model_path", "packaged_path", "task_vae_path"]
