"""The study's schedule (:class:`StudyPreset`) and its named presets (:data:`PRESETS`).

A preset fixes Algorithm 1's training budget (iterations × episodes per iteration × horizon, §IV-D), the size of
each evaluation (Table I: 30 trials per method and seed), the β-VAE's off-line data and training (§IV-C, §IV-D) and
the videos. ``study.json`` keeps :meth:`StudyPreset.to_dict` of its folder's preset; a rerun must match it.
"""

from __future__ import annotations

from dataclasses import MISSING, dataclass

from guapo_robosuite.config import Config, setting
from guapo_robosuite.errors import ConfigError
from guapo_robosuite.geometry.workspace import WORKSPACE
from guapo_robosuite.models import SHIPPED_VAES, VAE, VAE_QUICK
from guapo_robosuite.training.config import SACConfig

#: The PegInHole box placement ranges used for training (the workspace's, which the env reads), metres.
TRAIN_BOX_X_RANGE_M = WORKSPACE.box_x_range_m
TRAIN_BOX_Y_RANGE_M = WORKSPACE.box_y_range_m


@dataclass(frozen=True)
class StudyPreset(Config):
    """The schedule of a study: training budget, evaluation sizes, β-VAE data and videos.

    The fields without a default (``name`` to ``learning_starts``) must be given.
    """

    name: str = setting(MISSING)
    """Label (``paper``, ``quick``, ``tiny`` or your own), non-empty."""
    iterations: int = setting(MISSING, low=1, high=1_000_000)
    """Training iterations per learned method and seed (§IV-D: 60)."""
    episodes_per_iteration: int = setting(MISSING, low=1, high=100_000)
    """Training episodes per iteration (§IV-D: 2)."""
    horizon: int = setting(MISSING, low=1, high=1_000_000)
    """Maximum steps per episode, training and evaluation, 20 Hz (§IV-D: 1000)."""
    learning_starts: int = setting(MISSING, low=0, high=100_000_000)
    """Env steps of uniform random agent actions before SAC updates start."""
    eval_trials: int = setting(30, low=1, high=1_000_000)
    """Evaluation trials per method and seed for Table I (the paper: 30)."""
    generalisation_trials: int = setting(30, low=1, high=1_000_000)
    """Trials per seed of each generalisation setting (new in-range poses; poses outside the range)."""
    generalisation_box_x_range_m: tuple[float, float] = setting(TRAIN_BOX_X_RANGE_M)
    """Box centre x range of the out-of-range evaluation, metres, (low, high) with low <= high."""
    generalisation_box_y_range_m: tuple[float, float] = setting((-0.26, -0.20))
    """Box centre y range of the out-of-range evaluation, metres, (low, high) with low <= high (training:
    −0.20..−0.10; this is 6 cm beyond)."""
    vae_demo_episodes: int = setting(800, low=1, high=1_000_000)
    """Scripted demos collected for the β-VAE."""
    vae_demo_horizon: int = setting(300, low=1, high=100_000)
    """Steps per demo."""
    vae_source: str = setting("train", choices=("train", "shipped"))
    """Where the ``vae`` job's β-VAE comes from: ``train`` (collect ``vae_demo_episodes`` scripted demos and train it
    with the ``vae_*`` fields below) or ``shipped`` (the package's encoder ``shipped_vae``:
    :func:`guapo_robosuite.models.default_vae_path`; the ``vae_*`` fields are then unused)."""
    shipped_vae: str = setting(VAE, choices=SHIPPED_VAES)
    """Which shipped β-VAE file ``vae_source="shipped"`` uses: ``vae.pt`` (the paper's budget, the default of
    ``guapo train``) or ``vae_quick.pt`` (100 demos, 5 epochs: the quick preset's, with which 6-iteration runs learn
    more reliably; docs/results/quick_encoder_screen.md)."""
    vae_preset: str = setting("cpu", choices=("cpu", "paper"))
    """``VAETrainingConfig.preset`` name (``cpu`` or ``paper``) the overrides below apply to."""
    vae_epochs: int = setting(10, low=1, high=1_000_000)
    """β-VAE training epochs."""
    vae_max_frames: int | None = setting(20_000, low=2, high=100_000_000)
    """Most frames the β-VAE trains on (None: all)."""
    vae_batch_size: int = setting(64, low=1, high=65_536)
    """β-VAE minibatch size."""
    video_episodes: int = setting(3, low=1, high=1000)
    """GUAPO evaluation trials recorded as GIF (seed index 0)."""
    video_stride: int = setting(2, low=1, high=10_000)
    """Record every ``video_stride``-th step (and the last)."""
    batch_size: int = setting(SACConfig.batch_size, low=1, high=65_536)
    """SAC minibatch size."""
    net_arch: tuple[int, ...] = setting(SACConfig.net_arch, low=1, high=65_536)
    """SAC actor and critic hidden layers (widths >= 1, at least one layer)."""

    def check(self) -> None:
        """A non-empty name, and each generalisation range ordered (low <= high)."""
        if not self.name:
            raise ConfigError(f"StudyPreset.name must be a non-empty string, got {self.name!r}")
        for name in ("generalisation_box_x_range_m", "generalisation_box_y_range_m"):
            low, high = getattr(self, name)
            if not low <= high:
                raise ConfigError(f"StudyPreset.{name} must be a (low, high) tuple of numbers with low <= high, "
                                  f"got {(low, high)!r}")

    @property
    def buffer_size(self) -> int:
        """Replay capacity: the whole training budget (nothing is overwritten), at most SAC's default 120,000."""
        return min(120_000, self.iterations * self.episodes_per_iteration * self.horizon)


PRESETS: dict[str, StudyPreset] = {
    # §IV-D: 60 iterations × 2 episodes × 1000 steps; 160,000 VAE frames for 12 epochs; 30 trials.
    # The paper gives no β-VAE architecture: the study uses the package's default net (``cpu``), the one
    # GUAPO was tested with, at the paper's data budget; the wider ``train-vae --preset paper`` net takes
    # about 126 min for 12 epochs on one core here, the default net about 45 min (a one-off timing of one
    # training batch per net, 2026-12-15, not a committed benchmark).
    "paper": StudyPreset(
        name="paper", iterations=60, episodes_per_iteration=2, horizon=1000, learning_starts=1000,
        eval_trials=30, generalisation_trials=30, vae_demo_episodes=800, vae_demo_horizon=300,
        vae_preset="cpu", vae_epochs=12, vae_max_frames=160_000, vae_batch_size=64, video_episodes=3,
        video_stride=2,
    ),
    # ≤ 10 minutes on a 2-core CPU machine: the paper's 1000-step horizon, 6 of its 60 iterations, the shipped
    # β-VAE instead of a new one, smaller SAC nets (64×64, batch 64) and 10 evaluation trials. Enough for GUAPO
    # to localise the hole and learn the insertion at the training pose; SAC and Residual get the same budget.
    "quick": StudyPreset(
        name="quick", iterations=6, episodes_per_iteration=2, horizon=1000, learning_starts=1000,
        eval_trials=10, generalisation_trials=5, vae_source="shipped", shipped_vae=VAE_QUICK, video_episodes=1, video_stride=4,
        batch_size=64, net_arch=(64, 64),
    ),
    # Tests only: seconds per job.
    "tiny": StudyPreset(
        name="tiny", iterations=1, episodes_per_iteration=1, horizon=24, learning_starts=8,
        eval_trials=2, generalisation_trials=1, vae_demo_episodes=2, vae_demo_horizon=24,
        vae_preset="cpu", vae_epochs=1, vae_max_frames=48, vae_batch_size=16, video_episodes=1,
        video_stride=3, batch_size=16, net_arch=(32, 32),
    ),
}


def get_preset(preset: str | StudyPreset) -> StudyPreset:
    """The preset called ``preset`` (or ``preset`` itself); :class:`ConfigError` lists the names otherwise."""
    if isinstance(preset, StudyPreset):
        return preset
    if preset not in PRESETS:
        raise ConfigError(f"unknown preset {preset!r}; choose one of {sorted(PRESETS)}")
    return PRESETS[preset]


__all__ = ["PRESETS", "TRAIN_BOX_X_RANGE_M", "TRAIN_BOX_Y_RANGE_M", "StudyPreset", "get_preset"]
