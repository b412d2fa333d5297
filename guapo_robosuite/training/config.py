"""The settings of one training run (§IV-D, §V-A): :class:`TrainConfig`, composed of the switch's, perception's,
π_MB's and SAC's configs (:class:`SACConfig`), and the rule that a resumed run keeps its checkpoint's settings.

**SAC hyper-parameters** (the paper gives none; chosen on training seeds only; see :class:`TrainConfig`):
``learning_starts=1000`` (one full episode of warm-up data; for GUAPO most of it is π_MB's approach, which is cheap
guidance, and uniform random actions inside Ŝ_u, the exploration that can find the hole), ``batch_size=256``,
one gradient step per stored decision transition (the UTD ratio of SAC; more would multiply the ~17 ms update cost),
``buffer_size=120_000`` (the whole 120-episode budget: nothing is ever overwritten), ``gamma=0.99`` (a 100-step
effective horizon, longer than a typical insertion phase inside Ŝ_u, which matters with the −1 per step reward),
the learnt entropy coefficient with target −dim(A) = −3 started at α = 0.1 instead of SB3's 1.0 (with rewards of
magnitude ≤ 1 per step, α = 1 makes the first thousands of updates pure entropy maximisation) and held there until
the first success is in the buffer (``ent_coef_hold_until_success``: with −1 on every step and an entropy above the target, the automatic
tuning otherwise lowers α steadily before anything rewarding has been found), τ = 0.005,
lr = 3e-4 and the 2-layer 256-unit MLP of §IV-C for actor and critics.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, ClassVar, Literal

from guapo_robosuite.config import MAX_SEED, Config, setting
from guapo_robosuite.controllers.attractor import AttractorConfig
from guapo_robosuite.environments.config import PegInHoleConfig
from guapo_robosuite.environments.make import DEFAULT_ROBOT
from guapo_robosuite.environments.robots import ARMS
from guapo_robosuite.environments.tasks import DEFAULT_TASK, TASK_FIELDS, TASK_NAMES, UNRECORDED_TASK, task_config
from guapo_robosuite.errors import ConfigError
from guapo_robosuite.guapo.switch import HybridEnvConfig, Mode
from guapo_robosuite.io.resume import check_identity
from guapo_robosuite.keys import JOINT_VEL_DIM
from guapo_robosuite.perception.estimate import EstimatorConfig
from guapo_robosuite.perception.learned_config import PerceptionTrainingConfig

#: The arms a learned method can train on: those with the 7 joints whose velocities π_RL and the β-VAE observe.
LEARNED_ROBOTS: tuple[str, ...] = tuple(name for name, arm in ARMS.items() if arm.n_joints == JOINT_VEL_DIM)


@dataclass(frozen=True)
class SACConfig(Config):
    """SAC's settings (the paper gives none; chosen on training seeds only, see the module docstring)."""

    learning_starts: int = setting(1000, low=0, high=100_000_000)
    """Env steps of uniform random agent actions before SAC updates start, steps."""
    batch_size: int = setting(256, low=1, high=65_536)
    """SAC minibatch size, transitions."""
    gradient_steps: int = setting(1, low=1, high=10_000)
    """SAC updates per env step (update-to-data ratio)."""
    buffer_size: int = setting(120_000, low=1, high=10_000_000)
    """Replay capacity, transitions (default: the whole 60 × 2 × 1000-step budget)."""
    gamma: float = setting(0.99, low=0.0, low_open=True, high=1.0, high_open=True)
    """Discount factor per 20 Hz step, dimensionless."""
    tau: float = setting(0.005, low=0.0, low_open=True, high=1.0)
    """Polyak coefficient of the target critics, dimensionless."""
    learning_rate: float = setting(3e-4, low=0.0, low_open=True)
    """Adam learning rate of actor, critics and entropy coefficient."""
    ent_coef_init: float = setting(0.1, low=0.0, low_open=True)
    """Initial value of SAC's learnt entropy coefficient α."""
    target_entropy: float = -3.0
    """SAC's entropy target, nats (−dim(A) for the 3-D Δx action)."""
    net_arch: tuple[int, ...] = setting((256, 256), low=1, high=65_536)
    """Hidden layer widths of the actor and critic MLPs (§IV-C: a 2-layer MLP)."""
    residual_zero_init: bool = True
    """Residual only: zero the actor's mean layer so the initial residual mean is 0 (as RPL does)."""
    ent_coef_hold_until_success: bool = True
    """Hold SAC's temperature α at ``ent_coef_init`` until the buffer holds a success, then learn it as usual
    (Haarnoja et al. 2018's automatic tuning). With −1 on every step and no reward yet, the automatic tuning drives
    α toward 0 and the policy toward a deterministic action before anything has been found; False is SB3's
    default (learn α from the first update)."""
    exploration_noise: Literal["white", "pink"] = "pink"
    """How π_RL's exploratory actions are drawn: ``"white"`` is SAC's own tanh(μ + σ ⊙ ε) with ε i.i.d. per step
    (the paper's SAC); ``"pink"`` draws ε from a 1/f (pink) noise sequence per episode and action axis (Eberhard et
    al., ICLR 2023), so exploratory steps are correlated in time and the tip sweeps across Ŝ_u instead of jittering
    in place. The SAC update is unchanged. The measurements behind the default are in docs/results/learning_fixes.md."""
    fast_update: bool = True
    """Run SAC's gradient update through :func:`~guapo_robosuite.sac.fast_sac.fast_train`: SB3's maths with
    fewer Python-level tensor ops and a fused Adam (parameters agree with SB3's update to ~1e-8; with
    ``fused_adam=False`` bit for bit). False uses SB3's own ``SAC.train``."""


#: Where the keys of the flat TrainConfig layout (written before the configs were composed: checkpoints'
#: meta.json, study jobs' ``train_config``) live now; :meth:`Config.from_dict` moves them.
_FLAT_TRAIN_KEYS: dict[str, tuple[str, ...]] = {
    "loop_closure": ("switch", "loop_closure"),
    "rl_action_scale": ("switch", "rl_action_scale"),
    "perception_covariance_scale": ("estimator", "covariance_scale"),
    "attractor_funnel_slope": ("attractor", "funnel_slope"),
    "attractor_approach_funnel_slope": ("attractor", "approach_funnel_slope"),
    **{name: ("sac", name) for name in (
        "learning_starts", "batch_size", "gradient_steps", "buffer_size", "gamma", "tau", "learning_rate",
        "ent_coef_init", "target_entropy", "net_arch", "residual_zero_init", "ent_coef_hold_until_success",
        "exploration_noise", "fast_update")},
}


@dataclass(frozen=True)
class TrainConfig(Config):
    """One training run (defaults: the paper's schedule, §IV-D), holding the configs of its parts.

    ``from_dict`` also reads the flat layout of files written before the parts were nested (``rl_action_scale``,
    ``attractor_funnel_slope``, ``gamma``, ...: :data:`_FLAT_TRAIN_KEYS`).
    """

    LEGACY_KEYS: ClassVar[Mapping[str, tuple[str, ...]]] = _FLAT_TRAIN_KEYS

    method: Mode = "guapo"
    """Which learner: GUAPO (switch, sparse reward), SAC (RL everywhere) or Residual (a_MB + a_RL), §V-A."""
    vae_path: str = ""
    """Path of the frozen β-VAE checkpoint (``guapo train-vae``), copied into the run folder; ``""``: the encoder
    shipped with the package for ``task``'s images (:func:`guapo_robosuite.models.task_vae_path`; a tier without one is
    refused)."""
    task: str = setting(DEFAULT_TASK, choices=TASK_NAMES)
    """The task tier trained on (:mod:`guapo_robosuite.environments.tasks`: loose, paper, snug, tight); a checkpoint
    records it and is evaluated on it. Checkpoints written before tiers existed ran on ``loose``."""
    robot: str = setting(DEFAULT_ROBOT, choices=LEARNED_ROBOTS)
    """The robosuite arm holding the peg (robosuite's name): one with the 7 joints whose velocities π_RL observes
    (§IV-C). A checkpoint records it and is evaluated on it. Checkpoints written before this field ran on the Panda."""
    env_changes: Mapping[str, Any] = field(default_factory=dict)
    """:class:`PegInHoleConfig` fields changed on top of the tier ``task``, field name → value (for example
    ``{"wrist_view_geoms": "task", "controller_dynamics": "control_step"}``, the named speed options); empty: the tier
    as it is. A checkpoint records them and its evaluation env is built with them. The fields that make the task
    (those a tier sets: choose another ``task``) and those the run sets itself (horizon, reward, box placement, the
    wrist camera) are refused."""
    detector: Literal["learned", "simulated"] = "simulated"
    """Perception at reset: the trained keypoint CNN (DOPE stand-in) or the simulated detector."""
    iterations: int = setting(60, low=1, high=1_000_000)
    """Training iterations; a checkpoint is written after each (§IV-D: 60)."""
    episodes_per_iteration: int = setting(2, low=1, high=100_000)
    """Episodes per iteration (§IV-D: 2)."""
    horizon: int = setting(PegInHoleConfig.horizon, low=1, high=1_000_000)
    """Maximum steps per episode at 20 Hz; an episode also ends at success (§IV-D: 1000)."""
    seed: int = setting(0, low=0, high=MAX_SEED)
    """Training seed (networks, replay sampling, perception noise, box pose); at most 2**32 - 1, the seeds SB3's
    ``set_random_seed`` (numpy's legacy seeding) takes. Keep it apart from evaluation seeds."""
    box_placement: Literal["fixed", "random"] = "fixed"
    """'fixed': one box pose for the whole run (the paper's set-up, where loop closure pays off); 'random': a new
    pose every episode (localisation is then forgotten at every reset)."""
    torch_threads: int = setting(PerceptionTrainingConfig.torch_threads, low=1, high=1024)
    """torch CPU threads (1 measured fastest for these small nets on a shared 2-core machine)."""
    switch: HybridEnvConfig = HybridEnvConfig(observe_mb_steps=False)
    """The switch of eq. 2 (:class:`HybridEnvConfig`: loop closure, π_RL's action range). Its ``mode`` is always
    ``method`` (set from it). ``observe_mb_steps`` is off: π_MB's steps are folded into decision transitions, so no
    frame is needed there."""
    estimator: EstimatorConfig = EstimatorConfig()
    """Perception's pose estimator (:class:`EstimatorConfig`); ``covariance_scale`` 1.0 is the paper's method,
    smaller values tighten Ŝ_u (choose on training renders, keeping coverage of S_u)."""
    attractor: AttractorConfig = AttractorConfig(funnel_slope=0.2)
    """GUAPO only: π_MB (:class:`AttractorConfig`), with a shallower approach cone (``funnel_slope`` 0.2) than the
    scripted MB baselines' 2.0, whose steep funnel re-centres a knocked peg by lifting it. For GUAPO, π_MB mostly
    re-captures exploratory steps that left Ŝ_u, and a steep cone lifts them to the top of Ŝ_u, away from the
    opening; ``guapo dev explore --funnel-slope 2.0`` against the default measures it (docs/results.md). The
    baselines (SAC, Residual) use the default :class:`AttractorConfig`, as MB-DOPE does."""
    sac: SACConfig = SACConfig()
    """SAC's settings (:class:`SACConfig`)."""

    def check(self) -> None:
        if self.switch.mode != self.method:  # the switch's mode is the run's method, never another one
            object.__setattr__(self, "switch", self.switch.replace(mode=self.method))
        object.__setattr__(self, "env_changes", checked_env_changes(self.task, self.env_changes))

    def with_task_defaults(self) -> TrainConfig:
        """This config with what its task decides written in: π_RL's action range ``switch.rl_action_scale`` where it
        is None (the task's ``PegInHoleConfig.rl_action_scale``, :meth:`HybridEnvConfig.for_env`). A run records it
        so, and its checkpoint keeps the number it trained with whatever the tier's value later becomes."""
        return self.replace(switch=self.switch.for_env(self.env_config()))

    def env_config(self) -> PegInHoleConfig:
        """The run's env: the tier ``task`` with ``env_changes`` (the horizon, reward and placement are the run's own,
        passed when the env is made)."""
        return task_config(self.task, **self.env_changes)


#: The PegInHoleConfig fields a training run sets itself, which ``TrainConfig.env_changes`` may not name.
RUN_ENV_FIELDS: tuple[str, ...] = ("horizon", "reward_mode", "box_placement", "use_wrist_camera")


def checked_env_changes(task: str, changes: Mapping[str, Any]) -> dict[str, Any]:
    """``changes`` (``TrainConfig.env_changes``) with each value as :class:`PegInHoleConfig` holds it (tuples, not
    the lists of a JSON record), sorted by name; :class:`ConfigError` names a field that is unknown, that makes the
    task (:data:`~guapo_robosuite.environments.tasks.TASK_FIELDS`) or that the run sets (:data:`RUN_ENV_FIELDS`), and
    any value the env config refuses."""
    if not isinstance(changes, Mapping):
        raise ConfigError(f"TrainConfig.env_changes must be a mapping of PegInHoleConfig fields, got {changes!r}")
    known = set(PegInHoleConfig.__dataclass_fields__)
    for name in changes:
        if name not in known:
            raise ConfigError(f"TrainConfig.env_changes: PegInHoleConfig has no field {name!r}")
        if name in TASK_FIELDS:
            raise ConfigError(f"TrainConfig.env_changes may not set {name!r}: it is one of the task tier's fields "
                              f"(choose another task of {list(TASK_NAMES)})")
        if name in RUN_ENV_FIELDS:
            raise ConfigError(f"TrainConfig.env_changes may not set {name!r}: the run sets it (TrainConfig's own fields)")
    env = task_config(task, **changes)  # each value checked by PegInHoleConfig, named in its error
    return {name: getattr(env, name) for name in sorted(changes)}


def _flat_fields(values: Mapping[str, Any], prefix: str = "") -> dict[str, Any]:
    """Nested config dicts as one level of dotted names (``{"sac": {"gamma": g}}`` → ``{"sac.gamma": g}``)."""
    out: dict[str, Any] = {}
    for k, v in values.items():
        out.update(_flat_fields(v, f"{prefix}{k}.") if isinstance(v, Mapping) else {f"{prefix}{k}": v})
    return out


def recorded_train_config(saved: Mapping[str, Any]) -> TrainConfig:
    """A :class:`TrainConfig` as a record wrote it (a checkpoint's meta.json, a study job's record):
    :meth:`TrainConfig.from_dict`, except that a record naming no ``task`` was written before task tiers existed and
    is :data:`~guapo_robosuite.environments.tasks.UNRECORDED_TASK`'s, not today's default tier's."""
    if not isinstance(saved, Mapping):
        raise ConfigError(f"a recorded TrainConfig must be a mapping of its fields, got {type(saved).__name__}")
    return TrainConfig.from_dict({"task": UNRECORDED_TASK, **saved})


def _resume_identity(saved: Mapping[str, Any], path: Path) -> dict[str, Any]:
    """A checkpoint's config as dotted field names, loaded through :func:`recorded_train_config` first so that a
    checkpoint written in the flat layout of older versions compares field by field with today's nested one."""
    try:
        return _flat_fields(recorded_train_config(saved).to_dict())
    except ConfigError as exc:
        raise ConfigError(f"cannot resume {str(path)!r}: its config does not load ({exc})") from None


def check_resumable(saved: Mapping[str, Any], config: TrainConfig, path: Path) -> None:
    """Refuse to resume a run whose settings changed: every field but ``iterations`` (a run may be extended) must
    match the checkpoint's config ``saved`` (read from ``path``), compared field by field after loading both through
    :class:`TrainConfig` (so the flat layout of older checkpoints resumes); else a :class:`ConfigError` names the
    fields and the remedy."""
    check_identity(_resume_identity(saved, path), _flat_fields(config.to_dict()), path, ignore=("iterations",),
                   remedy="resume with the same settings (only iterations may change), or train into another folder")
