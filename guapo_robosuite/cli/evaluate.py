"""``guapo evaluate``, ``evaluate-perception``, ``curves`` and ``probe-latent``: Table I's metrics of a method
(§V-A), a detector's calibration (§IV-A), Fig. 4 from training runs, and the latent probe."""

from __future__ import annotations

import argparse
import sys
from typing import Any

from guapo_robosuite.cli.parsing import (
    add_config_parser,
    add_json_output,
    add_progress_flag,
    add_task_flag,
    positive_int,
    run_with_json,
    seed_int,
    show_progress,
)

#: ``--setting``'s help (``guapo evaluate`` and ``guapo video``): the settings of ``experiments.method.SETTINGS``.
SETTING_HELP = ("learned methods: the training box pose (fixed: the localisation carried over; perceive: perception "
                "every trial), or a new box pose every trial (moved)")
#: The EvaluationConfig fields `guapo evaluate` has a flag for (the flag is the field's name).
EVALUATION_FLAGS: tuple[str, ...] = ("trials", "seed", "setting", "trace_trials")
#: The ProbeConfig fields `guapo probe-latent` has a flag for (the flag is the field's name).
PROBE_FLAGS: tuple[str, ...] = ("box_poses", "frames_per_pose", "seed")


def _add_probe_config_flags(parser: argparse.ArgumentParser) -> dict[str, str]:
    from guapo_robosuite.config import add_arguments
    from guapo_robosuite.experiments.latent_probe import ProbeConfig

    return add_arguments(parser, ProbeConfig, PROBE_FLAGS)


def _add_evaluation_config_flags(parser: argparse.ArgumentParser) -> dict[str, str]:
    from guapo_robosuite.config import add_arguments
    from guapo_robosuite.experiments.method import EvaluationConfig

    return add_arguments(parser, EvaluationConfig, EVALUATION_FLAGS, help={
        "trials": "number of trials", "seed": "evaluation seed", "setting": SETTING_HELP,
        "trace_trials": "record the peg tip's path in the first N trials (0: none)"})


def cmd_evaluate(args: argparse.Namespace) -> int:
    from guapo_robosuite.config import from_args
    from guapo_robosuite.experiments.evaluation import evaluate, format_table
    from guapo_robosuite.experiments.method import EvaluationConfig

    config = from_args(args, EvaluationConfig, EVALUATION_FLAGS)
    return run_with_json(
        args,
        lambda: evaluate(
            args.method,
            trials=config.trials,
            seed=config.seed,
            progress=show_progress(args),
            detector=args.detector,
            checkpoint=args.checkpoint,
            setting=config.setting,
            trace_trials=config.trace_trials,
            env_kwargs={"horizon": args.horizon, "robots": args.robot,
                        **({} if args.task is None else {"task": args.task})},
        ),
        lambda result: format_table([result]) + (f"\ndetector: {result['detector']}" if result.get("detector") else ""),
    )


def cmd_evaluate_perception(args: argparse.Namespace) -> int:
    from guapo_robosuite.experiments.perception_evaluation import evaluate_perception
    from guapo_robosuite.io.atomic import atomic_write_json, check_output_path

    for path in (args.json, args.figure):
        if path:
            check_output_path(path, args.force)
    result = evaluate_perception(
        args.detector,
        trials=args.trials,
        seed=args.seed,
        figure=args.figure,
        progress=show_progress(args),
        covariance_scale=args.covariance_scale,
    )
    err, ratio = result["hole_error_cm"], result["volume_ratio_S_u_hat"]
    error = ("n/a (no trial gave a pose)" if err["mean"] is None else
             f"mean {err['mean']:.2f} cm, median {err['median']:.2f} cm, p90 {err['p90']:.2f} cm")
    print(
        f"{args.detector}: hole error {error}; coverage of S_u by S_u_hat {result['coverage_S_u_hat']:.3f}; "
        f"volume ratio {'n/a' if ratio is None else f'{ratio:.1f}'}; failures {result['failures']}/{result['trials']}"
    )
    if args.json:
        atomic_write_json(args.json, result)
        print(f"wrote {args.json}")
    if args.figure:
        print(f"wrote {args.figure}")
    return 0


def cmd_curves(args: argparse.Namespace) -> int:
    from guapo_robosuite.experiments.curves import plot_runs
    from guapo_robosuite.io.atomic import check_output_path

    check_output_path(args.out, args.force)
    series = plot_runs(args.runs, args.out, title=args.title or "")
    print(f"wrote {args.out}: " + ", ".join(f"{m} ({len(s['success']['mean'])} iterations)" for m, s in series.items()))
    for method, s in series.items():
        if "iterations_longest_run" in s:
            print(f"{method}: its runs have {len(s['success']['mean'])} to {s['iterations_longest_run']} iterations; "
                  f"drawn to {len(s['success']['mean'])}, which all of them reached", file=sys.stderr)
    return 0


def cmd_probe_latent(args: argparse.Namespace) -> int:
    from guapo_robosuite.config import from_args
    from guapo_robosuite.environments.config import PegInHoleConfig
    from guapo_robosuite.experiments.latent_probe import ProbeConfig, format_probe, probe_latent

    camera = dict(PegInHoleConfig.TILTED_WRIST_CAMERA) if args.camera == "tilted" else {}
    task = {} if args.task is None else {"task": args.task}
    config = from_args(args, ProbeConfig, PROBE_FLAGS, env_kwargs={**camera, **task})
    from guapo_robosuite.environments.tasks import DEFAULT_TASK
    from guapo_robosuite.models import task_vae_path

    task_name = config.env_kwargs.get("task", DEFAULT_TASK)
    return run_with_json(args, lambda: probe_latent(args.vae or str(task_vae_path(task_name)), config), format_probe)


def add_evaluate(sub: Any) -> None:
    """Add ``guapo evaluate`` to the subcommands ``sub``."""
    from guapo_robosuite.environments.config import PegInHoleConfig
    from guapo_robosuite.environments.make import DEFAULT_ROBOT
    from guapo_robosuite.environments.perception import DETECTORS
    from guapo_robosuite.environments.robots import SUPPORTED_ROBOTS
    from guapo_robosuite.experiments.evaluation import DEFAULT_SCRIPTED_DETECTOR
    from guapo_robosuite.methods import ALL_METHODS, LEARNED_METHODS

    # --trials, --seed, --setting, --trace-trials: from EvaluationConfig's declarations
    ev = add_config_parser(sub, "evaluate", _add_evaluation_config_flags,
                           help="evaluate a method on PegInHole and print Table I's metrics")
    ev.add_argument("--method", required=True, choices=ALL_METHODS, help="the method to evaluate")
    ev.add_argument("--horizon", type=positive_int, default=PegInHoleConfig.horizon,
                    help=f"steps per trial (the paper's {PegInHoleConfig.horizon})")
    add_json_output(ev)
    ev.add_argument("--detector", choices=DETECTORS, default=None,
                    help="perception of the methods that perceive (default: a learned method's own, the one its "
                         f"checkpoint was trained with; {DEFAULT_SCRIPTED_DETECTOR} for the scripted methods)")
    ev.add_argument("--checkpoint", help=f"training output folder of a learned method ({', '.join(LEARNED_METHODS)}; "
                                         "default: none, required for them)")
    ev.add_argument("--robot", choices=SUPPORTED_ROBOTS, default=DEFAULT_ROBOT,
                    help="the robosuite arm holding the peg (the learned methods: 7-joint arms, as trained)")
    add_task_flag(ev, "the default task ({default}); a checkpoint's own task")
    add_progress_flag(ev)
    ev.set_defaults(func=cmd_evaluate)


def add_evaluate_perception(sub: Any) -> None:
    """Add ``guapo evaluate-perception`` to ``sub``."""
    from guapo_robosuite.environments.perception import DETECTORS
    from guapo_robosuite.perception.estimate import EstimatorConfig

    ep = sub.add_parser("evaluate-perception", help="calibrate a detector: hole error, coverage of S_u, volume ratio")
    ep.add_argument("--detector", choices=DETECTORS, default="simulated", help="the detector to calibrate")
    ep.add_argument("--trials", type=positive_int, default=200, help="number of box poses")
    ep.add_argument("--seed", type=seed_int, default=0, help="evaluation seed")
    ep.add_argument("--json", help="write the results as JSON to this path (default: none, print only)")
    ep.add_argument("--figure", help="write a Fig. 2a-like PNG of the first trial to this path (default: none)")
    ep.add_argument("--covariance-scale", type=float, default=EstimatorConfig.covariance_scale,
                    help="factor on the fitted keypoint covariances")
    ep.add_argument("--force", action="store_true", help="overwrite existing output files")
    add_progress_flag(ep)
    ep.set_defaults(func=cmd_evaluate_perception)


def cmd_video(args: argparse.Namespace) -> int:
    from guapo_robosuite.errors import ConfigError
    from guapo_robosuite.experiments.videos import write_video

    if args.method is None and args.checkpoint is None:
        raise ConfigError("name a scripted method (--method mb-perfect) or a trained run (--checkpoint RUN)")
    env_kwargs = {k: v for k, v in (("horizon", args.horizon), ("robots", args.robot), ("task", args.task))
                  if v is not None}
    result = write_video(args.out, args.method, args.checkpoint, trials=args.trials, eval_seed=args.seed,
                         stride=args.stride, detector=args.detector, setting=args.setting, env_kwargs=env_kwargs,
                         force=args.force)
    outcomes = ", ".join(f"trial {t['trial']}: {'success' if t['success'] else 'time out'} after {t['steps']} steps"
                         for t in result["trials"])
    print(f"wrote {result['out']} ({result['method']}; {outcomes})")
    return 0


def add_video(sub: Any) -> None:
    """Add ``guapo video`` to ``sub``."""
    from guapo_robosuite.environments.perception import DETECTORS
    from guapo_robosuite.environments.robots import SUPPORTED_ROBOTS
    from guapo_robosuite.experiments.method import SETTINGS
    from guapo_robosuite.methods import ALL_METHODS

    vi = sub.add_parser("video", help="a GIF of evaluation trials with the S_u_hat and controller (MB/RL) overlay")
    vi.add_argument("--checkpoint", help="a `guapo train` folder (default: none; then --method names a scripted one)")
    vi.add_argument("--method", choices=ALL_METHODS, default=None,
                    help="the method (default: the one the --checkpoint trained)")
    vi.add_argument("--out", required=True, help="the .gif file to write")
    vi.add_argument("--trials", type=positive_int, default=1, help="evaluation trials, one after the other")
    vi.add_argument("--seed", type=seed_int, default=0, help="evaluation seed (trial i is evaluate's trial i)")
    vi.add_argument("--horizon", type=positive_int, default=None, help="steps per trial (default: the env's, 1000)")
    vi.add_argument("--stride", type=positive_int, default=2, help="record every stride-th step (and the last)")
    vi.add_argument("--detector", choices=DETECTORS, default=None,
                    help="perception (default: a trained run's own; simulated for the scripted methods)")
    vi.add_argument("--setting", choices=SETTINGS, default="fixed", help=SETTING_HELP)
    vi.add_argument("--robot", choices=SUPPORTED_ROBOTS, default=None,
                    help="the arm (default: the one the run was trained with; the Panda for scripted methods)")
    add_task_flag(vi, "a checkpoint's own task; the default task for the scripted methods")
    vi.add_argument("--force", action="store_true", help="overwrite an existing --out")
    vi.set_defaults(func=cmd_video)


def add_curves(sub: Any) -> None:
    """Add ``guapo curves`` to ``sub``."""
    cu = sub.add_parser("curves", help="Fig. 4 (training success and steps per iteration) from `guapo train` folders")
    cu.add_argument("runs", nargs="+", help="run folders; runs of the same method are seeds of one band")
    cu.add_argument("--out", required=True, help="PNG path")
    cu.add_argument("--title", default=None, help="figure title (default: none)")
    cu.add_argument("--force", action="store_true", help="overwrite an existing --out")
    cu.set_defaults(func=cmd_curves)


def add_probe_latent(sub: Any) -> None:
    """Add ``guapo probe-latent`` to ``sub``."""
    # --box-poses, --frames-per-pose, --seed: from ProbeConfig's declarations (guapo_robosuite.config.add_arguments)
    pl = add_config_parser(
        sub, "probe-latent", _add_probe_config_flags,
        help="how well a ridge probe on the frozen beta-VAE latent locates the hole from the tip (mm)",
    )
    pl.add_argument("--vae", help="frozen beta-VAE checkpoint from `guapo train-vae` (default: the encoder shipped "
                                  "with the package for --task's images: vae_paper.pt, vae_tight.pt or, for "
                                  "loose, vae.pt in guapo_robosuite/models/; snug ships none)")
    pl.add_argument("--camera", choices=("stock", "tilted"), default="stock",
                    help="wrist camera mount: robosuite's stock one or PegInHoleConfig.TILTED_WRIST_CAMERA")
    add_task_flag(pl)
    add_json_output(pl)
    pl.set_defaults(func=cmd_probe_latent)


__all__ = ["PROBE_FLAGS", "add_curves", "add_evaluate", "add_evaluate_perception", "add_probe_latent", "add_video"]
