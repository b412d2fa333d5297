"""When a study may take a shipped β-VAE instead of training its own: the same recipe, and images of the same task.

The ``vae`` job (``StudyPreset.vae_source``):

* ``train``: collect the preset's demos and train the encoder (the paper preset: about 2 h on one core);
* ``shipped``: the package's encoder ``shipped_vae``, chosen by the user, refused when the study's images are of
  another task than the encoder's (a one-line :class:`~guapo_robosuite.errors.ConfigError` naming the fields that
  differ);
* ``auto``: a shipped encoder whose recipe is this preset's (the same demos, horizon, collection seed and training
  config, recorded in its sidecar ``.json``) and whose images are of the study's task: that encoder *is* this job's
  output (``vae.pt``, ``vae_paper.pt`` and ``vae_tight.pt`` are the paper preset's ``vae`` job's file byte for byte on
  ``loose``, ``paper`` and ``tight``), so it is taken; otherwise it trains.

The images are those of the task tier (:mod:`guapo_robosuite.environments.tasks`) the study's learned jobs train on,
as the encoder's sidecar records it (``data.task``; ``loose`` where it is absent, the tier of the first encoders).
The tiers differ in the hole, the chamfer and the start, all in view of the wrist camera. The job's record and
``manifest.json`` (``vae``) say which encoder was used and why.
"""

from __future__ import annotations

import hashlib
import json
from typing import Any

from guapo_robosuite.environments.config import PegInHoleConfig
from guapo_robosuite.environments.tasks import UNRECORDED_TASK, task_config, task_name_of
from guapo_robosuite.errors import ConfigError
from guapo_robosuite.experiments.study.plan import VAE_COLLECTION_SEED
from guapo_robosuite.experiments.study.preset import StudyPreset
from guapo_robosuite.models import SHIPPED_VAES, TASK_VAES, default_vae_path


def sidecar(name: str) -> dict[str, Any]:
    """The sidecar ``.json`` of shipped encoder ``name`` (its recipe, data and figures)."""
    loaded: dict[str, Any] = json.loads(default_vae_path(name).with_suffix(".json").read_text())
    return loaded


def encoder_task(name: str) -> str:
    """The task tier whose images shipped encoder ``name`` was trained on."""
    return str(sidecar(name).get("data", {}).get("task", UNRECORDED_TASK))


def image_differences(encoder: str, study: str | PegInHoleConfig) -> list[str]:
    """The config fields in which the tier ``encoder`` and the study's env (a tier's name, or its config with the
    preset's ``env_changes``) differ, ``field=study's (encoder: its)``."""
    a = task_config(encoder).to_dict()
    b = (task_config(study) if isinstance(study, str) else study).to_dict()
    return [f"{k}={b[k]!r} (encoder: {a[k]!r})" for k in sorted(a) if a[k] != b.get(k)]


def same_recipe(name: str, preset: StudyPreset) -> bool:
    """Whether shipped encoder ``name`` was made by this preset's ``vae`` job: its sidecar's demos, horizon, collection
    seed and training config (preset, epochs, batch size, most frames, seed 0) are the preset's."""
    meta = sidecar(name)
    data, config = meta.get("data", {}), meta.get("config", {})
    vae = preset.vae
    return (data.get("demos") == preset.vae_demo_episodes and data.get("demo_horizon") == preset.collection.horizon
            and data.get("collection_seed") == VAE_COLLECTION_SEED and config.get("preset") == vae.preset_name
            and config.get("epochs") == vae.epochs and config.get("batch_size") == vae.batch_size
            and config.get("max_frames") == vae.max_frames and config.get("seed") == vae.seed)


def choose_shipped(preset: StudyPreset, study_env: str | PegInHoleConfig) -> tuple[str, str] | None:
    """(encoder file, why) of the shipped encoder the ``vae`` job takes, or None where it trains (module docstring).
    ``study_env``: the study's task tier, or its env config (:meth:`TrainConfig.env_config`, with any env changes).

    Raises :class:`ConfigError` for ``vae_source='shipped'`` on a study whose images are of another task.
    """
    study_task = study_env if isinstance(study_env, str) else task_name_of(study_env)
    if preset.vae_source == "shipped":
        differ = image_differences(encoder_task(preset.shipped_vae), study_env)
        if differ:
            own = TASK_VAES.get(study_task)
            hint = f"; the package's encoder of these images is {own}" if own and not image_differences(
                encoder_task(own), study_env) else ""
            raise ConfigError(f"the shipped β-VAE {preset.shipped_vae} saw the images of the "
                              f"{encoder_task(preset.shipped_vae)!r} task and this study's are of {study_task!r} "
                              f"({', '.join(differ)}): train it (vae_source='train'), or 'auto' to take the "
                              f"shipped encoder of this recipe on these images{hint}")
        return preset.shipped_vae, "vae_source='shipped'"
    if preset.vae_source == "auto":
        for name in SHIPPED_VAES:
            if same_recipe(name, preset) and not image_differences(encoder_task(name), study_env):
                return name, f"vae_source='auto': the preset's recipe and the {study_task!r} task's images"
    return None


def shipped_record(name: str, why: str) -> tuple[dict[str, Any], bytes]:
    """The ``vae`` job's result for shipped encoder ``name``, and the file's bytes."""
    data = default_vae_path(name).read_bytes()
    return {"source": "shipped", "file": name, "sha256": hashlib.sha256(data).hexdigest(),
            "task": encoder_task(name), "why": why}, data


__all__ = ["choose_shipped", "encoder_task", "image_differences", "same_recipe", "shipped_record", "sidecar"]
