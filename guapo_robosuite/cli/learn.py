"""``guapo train-vae``, ``train`` and ``train-perception``: the β-VAE (§IV-C), Algorithm 1's training of GUAPO
and the learned baselines (§IV-D, §V-A), and the learned detector (§IV-A)."""

from __future__ import annotations

import argparse
import shlex
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any

from guapo_robosuite.cli.parsing import (
    PERCEPTION_CONFIG,
    add_config_parser,
    add_progress_flag,
    default_from,
    describe_default,
    non_negative_int,
    positive_int,
    seed_int,
    show_progress,
    show_value,
)

#: The TrainConfig fields `guapo train` has a flag for (dotted paths; the flag is the leaf name, see
#: guapo_robosuite.config.flag_of); every other field keeps its declared default.
TRAIN_FLAGS: tuple[str, ...] = (
    "task", "robot", "detector", "iterations", "episodes_per_iteration", "horizon", "seed", "box_placement",
    "estimator.covariance_scale", "switch.rl_action_scale", "attractor.funnel_slope", "attractor.approach_funnel_slope", "sac.exploration_noise",
    "sac.ent_coef_hold_until_success",
)


#: The PerceptionTrainingConfig fields `guapo train-perception` has a flag of the field's name for (its other
#: config flags, --images, --val-images and --val-trials, are older names of fields: default None, the config's).
PERCEPTION_FLAGS: tuple[str, ...] = ("seed", "epochs")


def _add_perception_config_flags(parser: argparse.ArgumentParser) -> dict[str, str]:
    from guapo_robosuite.config import add_arguments
    from guapo_robosuite.perception.learned import PerceptionTrainingConfig

    return add_arguments(parser, PerceptionTrainingConfig, PERCEPTION_FLAGS)


def _add_train_config_flags(parser: argparse.ArgumentParser) -> dict[str, str]:
    from guapo_robosuite.config import add_arguments
    from guapo_robosuite.training import TrainConfig

    # --attractor-funnel-slope: the flag's name before the flags came from the declarations (docs, old scripts)
    return add_arguments(parser, TrainConfig, TRAIN_FLAGS, aliases={"attractor.funnel_slope": ("--attractor-funnel-slope",)},
                         help={"switch.rl_action_scale": "π_RL's action a ∈ [-1, 1]³ is executed as K · a (1.0 = 5 cm per "
                                                         "step); default: the task's (loose 1.0, the other tiers 0.3)"})


#: The flags of `guapo train-vae` that override a field of its --preset's VAETrainingConfig: (flag, field, type,
#: help). Each defaults to None, the preset's value, which --help shows.
VAE_FLAGS: tuple[tuple[str, str, Callable[[str], Any], str], ...] = (
    ("--epochs", "epochs", positive_int, "passes over the training frames"),
    ("--beta", "beta", float, "weight of the KL term"),
    ("--latent", "latent_dim", positive_int, "latent size (paper: 64)"),
    ("--batch-size", "batch_size", positive_int, "frames per gradient step"),
    ("--max-frames", "max_frames", positive_int, "most frames loaded from the dataset, a seeded uniform subset "
                                                 "(the paper trains on 160,000)"),
    ("--seed", "seed", seed_int, "seed of initialisation, frame subset, split and shuffling"),
)


def _vae_preset_default(field: str) -> Callable[[], str]:
    """The value of ``VAETrainingConfig`` field ``field`` in each ``train-vae --preset``."""

    def describe() -> str:
        from guapo_robosuite.vae.config import VAETrainingConfig

        return "the --preset's: " + ", ".join(
            f"{name} {show_value(getattr(VAETrainingConfig.preset(name), field))}" for name in ("cpu", "paper"))

    return describe


def cmd_train_vae(args: argparse.Namespace) -> int:
    from guapo_robosuite.vae import VAETrainingConfig, partial_path, train_vae

    overrides = {field: value for _, field, _, _ in VAE_FLAGS if (value := getattr(args, field)) is not None}
    config = VAETrainingConfig.preset(args.preset, **overrides)
    try:
        result = train_vae(args.dataset, args.out, config, force=args.force, resume=args.resume,
                           progress=show_progress(args))
    except KeyboardInterrupt:
        partial = partial_path(args.out)
        held = "holds the finished epochs" if partial.exists() else "was not written (no epoch had finished)"
        print(f"guapo train-vae: interrupted; {partial} {held} (rerun with --resume to continue)", file=sys.stderr)
        return 130
    final = result.get("final", result)
    resumed = result.get("resumed_at_epochs") or []
    note = f" (resumed after epoch {', '.join(map(str, resumed))})" if resumed else ""
    print(f"wrote {args.out}{note}: " + ", ".join(f"{k} {v:.4g}" for k, v in final.items() if isinstance(v, float)))
    return 0


def interrupted_run(out: str | Path) -> str:
    """What an interrupted training run left in ``out``: the iteration of its last checkpoint (Algorithm 1's
    iterations are written whole, :mod:`guapo_robosuite.sac.checkpoint`), or that none had finished."""
    from guapo_robosuite.sac.checkpoint import latest_iteration

    iteration = latest_iteration(out)
    if iteration is None:
        return f"{out} holds no finished iteration yet"
    return f"{out} keeps the checkpoint of iteration {iteration}"


def cmd_train(args: argparse.Namespace) -> int:
    from guapo_robosuite.config import from_args, parse_overrides
    from guapo_robosuite.environments.config import PegInHoleConfig
    from guapo_robosuite.training import TrainConfig, train

    config = from_args(args, TrainConfig, TRAIN_FLAGS, method=args.method, vae_path=args.vae or "",
                       env_changes=parse_overrides(PegInHoleConfig, args.env or ()))
    try:
        result = train(config, args.out, resume=args.resume, progress=show_progress(args))
    except KeyboardInterrupt:
        print(f"guapo train: interrupted; {interrupted_run(args.out)} (rerun with --resume to continue)",
              file=sys.stderr)
        return 130
    speed = result["steps_per_s"]
    print(
        f"{args.out}: {result['iterations']} iterations, {result['env_steps']} env steps"
        + (f", {speed:.1f} steps/s" if speed else "")
        + f"; last iteration: {result['final']}"
    )
    from guapo_robosuite.controllers.step_clock import format_breakdown

    print("\n".join(format_breakdown(result["step_breakdown"])))
    return 0


def cmd_train_perception(args: argparse.Namespace) -> int:
    """An existing ``--out`` needs ``--force``; an unfinished run's ``<out>.partial`` needs ``--resume`` (continue
    it) or ``--force`` (discard it). Ctrl-C exits with status 130; the partial state stays for ``--resume``."""
    from guapo_robosuite.config import from_args
    from guapo_robosuite.errors import OutputExistsError
    from guapo_robosuite.io.atomic import check_output_path
    from guapo_robosuite.perception.learned import PerceptionTrainingConfig
    from guapo_robosuite.perception_training.learned import train_perception
    from guapo_robosuite.perception_training.partial import partial_state_dir

    check_output_path(args.out, args.force)
    partial = partial_state_dir(args.out)
    if partial.exists() and not (args.resume or args.force):
        raise OutputExistsError(f"the unfinished run {str(partial)!r} exists; pass --resume to continue it "
                                f"or --force to discard it")
    renamed = (("n_train_images", args.images), ("n_val_images", args.val_images), ("n_val_trials", args.val_trials))
    config = from_args(args, PerceptionTrainingConfig, PERCEPTION_FLAGS, **{k: v for k, v in renamed if v is not None})
    command = shlex.join(["guapo", *args.argv])
    try:
        result = train_perception(config, args.out, command=command, resume=args.resume,
                                  progress=show_progress(args))
    except KeyboardInterrupt:
        print(f"guapo train-perception: interrupted; {partial} keeps the finished render chunks and epochs "
              f"(rerun the same command with --resume to continue)", file=sys.stderr)
        return 130
    pipe = result.get("pipeline", {})
    mean_cm = pipe.get("hole_error_cm", {}).get("mean")  # None where no validation trial gave a pose
    error = "n/a (no validation trial gave a pose)" if mean_cm is None else f"mean {mean_cm:.2f} cm"
    print(f"wrote {args.out}: validation hole error {error}, coverage {pipe.get('coverage', float('nan')):.2f}, "
          f"failures {pipe.get('failures')}/{pipe.get('n_trials')}")
    return 0


def add_train_vae(sub: Any) -> None:
    """Add ``guapo train-vae`` to the subcommands ``sub``."""
    tv = sub.add_parser("train-vae", help="train the beta-VAE of the wrist image and joint velocities")
    tv.add_argument("--dataset", required=True, help="HDF5 file from `guapo collect`")
    tv.add_argument("--out", required=True, help="checkpoint path (.pt); a <stem>_recon.png grid is written beside it")
    tv.add_argument("--preset", choices=("cpu", "paper"), default="cpu", help="cpu: minutes on 2 cores; paper: 12 epochs")
    for flag, field, kind, what in VAE_FLAGS:
        describe_default(tv.add_argument(flag, dest=field, type=kind, default=None, help=what), _vae_preset_default(field))
    tv.add_argument(
        "--force", action="store_true",
        help="overwrite an existing checkpoint; without --resume also discard an interrupted run's <out>.partial.pt",
    )
    tv.add_argument(
        "--resume", action="store_true",
        help="continue an interrupted run from <out>.partial.pt (same dataset and settings; a fresh run if it is absent)",
    )
    add_progress_flag(tv)
    tv.set_defaults(func=cmd_train_vae)


def add_train(sub: Any) -> None:
    """Add ``guapo train`` to ``sub`` (its config flags are added when it is first parsed)."""
    from guapo_robosuite.methods import LEARNED_METHODS

    # The run's settings: flags, defaults, choices and help from TrainConfig's field declarations
    # (guapo_robosuite.config.add_arguments), added when `train` is parsed or its help shown (importing the trainer
    # takes seconds, which the other commands should not pay).
    tr = add_config_parser(sub, "train", _add_train_config_flags, help="train GUAPO or a learned baseline (SAC, Residual)")
    tr.add_argument("--method", required=True, choices=LEARNED_METHODS)
    tr.add_argument("--vae", help="frozen beta-VAE checkpoint from `guapo train-vae` (default: the encoder shipped "
                                  "with the package for --task's images: vae_paper.pt, vae_tight.pt or, for loose, "
                                  "vae.pt in guapo_robosuite/models/; snug ships none)")
    tr.add_argument("--out", required=True, help="run folder (checkpoints, progress.csv, TensorBoard logs)")
    tr.add_argument("--resume", action="store_true", help="continue (or extend) the run in --out")
    tr.add_argument("--env", action="append", metavar="FIELD=VALUE", default=None,
                    help="change one PegInHoleConfig field on top of --task (TrainConfig.env_changes), e.g. "
                         "wrist_view_geoms=task or controller_dynamics=control_step; repeat for more; the task's own "
                         "fields are refused (default: none)")
    add_progress_flag(tr)
    tr.set_defaults(func=cmd_train)


def add_train_perception(sub: Any) -> None:
    """Add ``guapo train-perception`` to ``sub``."""
    # --seed, --epochs: from PerceptionTrainingConfig's declarations, added when the command is parsed or its help shown
    tp = add_config_parser(sub, "train-perception", _add_perception_config_flags,
                           help="train the DOPE-like keypoint CNN on domain-randomised renders")
    tp.add_argument("--out", required=True, help="weights path (.pt); a .json of the run's figures is written beside it")
    for flag, field, kind, what in (("--images", "n_train_images", positive_int, "training renders"),
                                    ("--val-images", "n_val_images", non_negative_int, "held-out renders"),
                                    ("--val-trials", "n_val_trials", non_negative_int, "held-out env resets")):
        default_from(tp.add_argument(flag, type=kind, default=None, help=what), *PERCEPTION_CONFIG, field)
    tp.add_argument("--force", action="store_true", help="overwrite existing weights (and discard an unfinished run)")
    tp.add_argument("--resume", action="store_true",
                    help="continue the unfinished run in <out>.partial (same settings; starts afresh if none)")
    add_progress_flag(tp)
    tp.set_defaults(func=cmd_train_perception)


__all__ = ["PERCEPTION_FLAGS", "TRAIN_FLAGS", "add_train", "add_train_perception", "add_train_vae"]
