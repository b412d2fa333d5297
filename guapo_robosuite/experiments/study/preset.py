"""The study's schedule (:class:`StudyPreset`) and its named presets (:data:`PRESETS`).

A preset fixes Algorithm 1's training runs (a :class:`TrainConfig`: iterations × episodes per iteration × horizon,
§IV-D), the size of each evaluation (Table I: 30 trials per method and seed), the β-VAE's off-line data and training
(a :class:`CollectionConfig` and a :class:`VAETrainingConfig`, §IV-C, §IV-D) and the videos. ``study.json`` keeps :meth:`StudyPreset.to_dict` of its folder's preset; a rerun must match it.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import MISSING, dataclass
from typing import Any, ClassVar

from guapo_robosuite.config import Config, setting
from guapo_robosuite.demos.scripted_policy import CollectionConfig
from guapo_robosuite.errors import ConfigError
from guapo_robosuite.experiments.method import EvaluationConfig
from guapo_robosuite.geometry.workspace import WORKSPACE
from guapo_robosuite.models import SHIPPED_VAES, VAE, VAE_QUICK
from guapo_robosuite.training.config import SACConfig, TrainConfig
from guapo_robosuite.vae.config import PRESETS as VAE_PRESETS
from guapo_robosuite.vae.config import VAETrainingConfig

#: The PegInHole box placement ranges used for training (the workspace's, which the env reads), metres.
TRAIN_BOX_X_RANGE_M = WORKSPACE.box_x_range_m
TRAIN_BOX_Y_RANGE_M = WORKSPACE.box_y_range_m
#: The PegInHole box yaw range used for training (±π/8), radians.
TRAIN_BOX_YAW_RANGE_RAD = WORKSPACE.box_yaw_range_rad


#: Where the keys of the flat StudyPreset layout (study.json and job records written before the preset held the
#: training, β-VAE and collection configs) live now; :meth:`Config.from_dict` and ``replace`` move them.
_FLAT_PRESET_KEYS: dict[str, tuple[str, ...]] = {
    "iterations": ("train", "iterations"), "episodes_per_iteration": ("train", "episodes_per_iteration"),
    "horizon": ("train", "horizon"), "learning_starts": ("train", "sac", "learning_starts"),
    "batch_size": ("train", "sac", "batch_size"), "net_arch": ("train", "sac", "net_arch"),
    "vae_preset": ("vae", "preset_name"), "vae_epochs": ("vae", "epochs"), "vae_max_frames": ("vae", "max_frames"),
    "vae_batch_size": ("vae", "batch_size"), "vae_demo_horizon": ("collection", "horizon"),
}


@dataclass(frozen=True)
class StudyPreset(Config):
    """The schedule of a study: the training runs' config, evaluation sizes, the β-VAE's data and training, videos.

    It holds the configs of its parts rather than copies of their fields: ``train`` (every learned job's
    :class:`TrainConfig`, of which the job sets ``method``, ``seed``, ``vae_path``, ``detector``, ``task`` and
    ``sac.buffer_size``), ``vae`` (the ``vae`` job's :class:`VAETrainingConfig`) and ``collection`` (its demos'
    :class:`CollectionConfig`). ``from_dict`` and ``replace`` also take the flat names of the layout before
    (``iterations``, ``vae_epochs``, ...: :data:`_FLAT_PRESET_KEYS`), so older study folders load.
    """

    LEGACY_KEYS: ClassVar[Mapping[str, tuple[str, ...]]] = _FLAT_PRESET_KEYS

    name: str = setting(MISSING)
    """Label (``paper``, ``quick``, ``tiny`` or your own), non-empty."""
    train: TrainConfig = TrainConfig()
    """The learned runs' schedule and settings (§IV-D: 60 iterations × 2 episodes × 1000 steps); its ``horizon`` is the
    evaluation's and the videos' too. Its ``task`` is the task of a new study folder run without ``task``; every job
    runs on the study's task (``study.json``), so the preset's identity (:meth:`identity`) leaves it out."""
    eval_trials: int = setting(EvaluationConfig.trials, low=1, high=1_000_000)
    """Evaluation trials per method and seed for Table I (the paper: 30, ``EvaluationConfig.trials``)."""
    generalisation_trials: int = setting(30, low=1, high=1_000_000)
    """Trials per seed of each generalisation setting (new in-range poses; poses outside the range)."""
    generalisation_box_x_range_m: tuple[float, float] = setting(TRAIN_BOX_X_RANGE_M)
    """Box centre x range of the out-of-range evaluation, metres, (low, high) with low <= high."""
    generalisation_box_y_range_m: tuple[float, float] = setting((-0.26, -0.20))
    """Box centre y range of the out-of-range evaluation, metres, (low, high) with low <= high (training:
    −0.20..−0.10; this is 6 cm beyond)."""
    generalisation_box_yaw_range_rad: tuple[float, float] = setting((0.45, 0.75))
    """Box yaw range of the out-of-range evaluation, radians, (low, high) with low <= high. Training draws the yaw
    from ±π/8 (``WORKSPACE.box_yaw_range_rad``); the box and its hole are square, so yaw θ looks like θ ± π/2 and
    the yaws furthest from every training one lie in (π/8, π/4] (π/4 is π/8 from π/8 and from the repeat
    −π/8 + π/2). This range is 0.06–0.36 rad beyond the training edge and 0.43–0.73 rad below its repeat. The peg
    is round: yaw changes what the cameras see, which is what breaks a policy trained at one pose. A record
    written before this field ran the group at the training yaw (:func:`recorded_preset`)."""
    vae_demo_episodes: int = setting(800, low=1, high=1_000_000)
    """Scripted demos collected for the β-VAE."""
    collection: CollectionConfig = CollectionConfig()
    """The scripted collection policy of those demos (its ``horizon``: steps per demo)."""
    vae_source: str = setting("train", choices=("train", "shipped", "auto"))
    """Where the ``vae`` job's β-VAE comes from: ``train`` (collect ``vae_demo_episodes`` scripted demos and train it
    with ``vae``), ``shipped`` (the package's encoder ``shipped_vae``:
    :func:`guapo_robosuite.models.default_vae_path`; ``vae`` and the demo fields are then unused; refused where the
    study's images are of another task) or ``auto`` (a shipped encoder made by this recipe, on the images of the
    study's task, else ``train``: :mod:`~guapo_robosuite.experiments.study.vae_reuse`)."""
    shipped_vae: str = setting(VAE, choices=SHIPPED_VAES)
    """Which shipped β-VAE file ``vae_source="shipped"`` uses (:data:`~guapo_robosuite.models.SHIPPED_VAES`):
    ``vae.pt``, ``vae_paper.pt`` or ``vae_tight.pt`` (the paper's budget on the ``loose``, ``paper`` and ``tight``
    tiers' images) or ``vae_quick.pt`` (100 demos, 5 epochs on ``loose``: the quick preset's, with which 6-iteration
    runs learn more reliably; docs/results/quick_encoder_screen.md)."""
    vae: VAETrainingConfig = VAETrainingConfig()
    """The β-VAE's training (its ``preset_name`` names the ``VAETrainingConfig.preset`` its fields started from)."""
    video_episodes: int = setting(3, low=1, high=1000)
    """GUAPO evaluation trials recorded as GIF (seed index 0)."""
    video_stride: int = setting(2, low=1, high=10_000)
    """Record every ``video_stride``-th step (and the last)."""

    def check(self) -> None:
        """A non-empty name, each generalisation range ordered (low <= high), and a known β-VAE preset name."""
        if not self.name:
            raise ConfigError(f"StudyPreset.name must be a non-empty string, got {self.name!r}")
        for name in ("generalisation_box_x_range_m", "generalisation_box_y_range_m", "generalisation_box_yaw_range_rad"):
            low, high = getattr(self, name)
            if not low <= high:
                raise ConfigError(f"StudyPreset.{name} must be a (low, high) tuple of numbers with low <= high, "
                                  f"got {(low, high)!r}")
        if self.vae.preset_name not in VAE_PRESETS:
            raise ConfigError(f"StudyPreset.vae.preset_name must be one of {sorted(VAE_PRESETS)}, got "
                              f"{self.vae.preset_name!r}")

    def identity(self) -> dict[str, Any]:
        """:meth:`to_dict` without ``train.task``: what a study folder's records compare (the study's task is recorded
        on its own, and a record written before the preset named a task compares equal)."""
        values = self.to_dict()
        values["train"] = {k: v for k, v in values["train"].items() if k != "task"}
        return values

    @property
    def buffer_size(self) -> int:
        """Replay capacity: the whole training budget (nothing is overwritten), at most SAC's default 120,000."""
        t = self.train
        return min(SACConfig.buffer_size, t.iterations * t.episodes_per_iteration * t.horizon)


PRESETS: dict[str, StudyPreset] = {
    # §IV-D: 60 iterations × 2 episodes × 1000 steps (TrainConfig's defaults); 160,000 VAE frames for 12 epochs; 30
    # trials. The paper gives no β-VAE architecture: the study uses the package's default net (``cpu``), the one
    # GUAPO was tested with, at the paper's data budget; the wider ``train-vae --preset paper`` net takes about
    # 126 min for 12 epochs on one core here, the default net about 45 min (a one-off timing of one training batch
    # per net, 2026-12-15, not a committed benchmark).
    "paper": StudyPreset(name="paper", vae=VAETrainingConfig(epochs=12, max_frames=160_000)),
    # ≤ 10 minutes on a 2-core CPU machine: the paper's 1000-step horizon, 6 of its 60 iterations, the shipped
    # β-VAE instead of a new one, smaller SAC nets (64×64, batch 64) and 10 evaluation trials, on the ``loose`` task (the
    # images of the shipped β-VAE it takes). Enough for GUAPO
    # to localise the hole and learn the insertion at the training pose; SAC and Residual get the same budget.
    "quick": StudyPreset(
        name="quick", train=TrainConfig(task="loose", iterations=6, sac=SACConfig(batch_size=64, net_arch=(64, 64))),
        eval_trials=10, generalisation_trials=5, vae_source="shipped", shipped_vae=VAE_QUICK, video_episodes=1,
        video_stride=4,
    ),
    # Tests only: seconds per job.
    "tiny": StudyPreset(
        name="tiny",
        train=TrainConfig(task="loose", iterations=1, episodes_per_iteration=1, horizon=24,
                          sac=SACConfig(learning_starts=8, batch_size=16, net_arch=(32, 32))),
        eval_trials=2, generalisation_trials=1, vae_demo_episodes=2, collection=CollectionConfig(horizon=24),
        vae=VAETrainingConfig(epochs=1, max_frames=48, batch_size=16), video_episodes=1, video_stride=3,
    ),
}


def recorded_preset(saved: Mapping[str, Any]) -> StudyPreset:
    """The preset a study.json or job record holds (:meth:`StudyPreset.from_dict`, the flat layout included); one
    written before ``generalisation_box_yaw_range_rad`` existed ran the out-of-range group at the training yaw
    (:data:`TRAIN_BOX_YAW_RANGE_RAD`), and loads with it."""
    if not isinstance(saved, Mapping):
        return StudyPreset.from_dict(saved)  # the ConfigError naming what it got
    return StudyPreset.from_dict({"generalisation_box_yaw_range_rad": TRAIN_BOX_YAW_RANGE_RAD, **saved})


def get_preset(preset: str | StudyPreset) -> StudyPreset:
    """The preset called ``preset`` (or ``preset`` itself); :class:`ConfigError` lists the names otherwise."""
    if isinstance(preset, StudyPreset):
        return preset
    if preset not in PRESETS:
        raise ConfigError(f"unknown preset {preset!r}; choose one of {sorted(PRESETS)}")
    return PRESETS[preset]


__all__ = ["PRESETS", "TRAIN_BOX_X_RANGE_M", "TRAIN_BOX_YAW_RANGE_RAD", "TRAIN_BOX_Y_RANGE_M", "StudyPreset", "get_preset",
           "recorded_preset"]
