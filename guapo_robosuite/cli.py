"""The ``guapo`` command line: thin wrappers that parse, call a library function and exit.

Usage errors (bad flags, bad values, an output that exists without ``--force``) end with a one-line
message and exit status 2; the library's own errors (:class:`guapo_robosuite.errors.GuapoError`)
are reported the same way, without a traceback.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Callable, Sequence
from typing import Any

from guapo_robosuite.errors import GuapoError


def _int_at_least(minimum: int, what: str) -> Callable[[str], int]:
    """An argparse type: an integer >= ``minimum``; the message says what was expected."""

    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            value = minimum - 1
        if value < minimum:
            raise argparse.ArgumentTypeError(f"expected {what}, got {text!r}")
        return value

    return parse


_positive_int = _int_at_least(1, "a positive integer")
_non_negative_int = _int_at_least(0, "a non-negative integer")


def _add_json_output(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--json", help="write the results as JSON to this path")
    parser.add_argument("--force", action="store_true", help="overwrite an existing --json file")


def _run_with_json(args: argparse.Namespace, run: Callable[[], dict[str, Any]], show: Callable[[dict[str, Any]], str]) -> int:
    """Refuse an existing ``--json`` (unless ``--force``) before running, print ``show(result)``, write the JSON atomically."""
    from guapo_robosuite.fileio import atomic_write_json, check_output_path

    if args.json:
        check_output_path(args.json, args.force)
    result = run()
    print(show(result))
    if args.json:
        atomic_write_json(args.json, result)
        print(f"wrote {args.json}")
    return 0


def cmd_evaluate(args: argparse.Namespace) -> int:
    from guapo_robosuite.experiments.evaluation import evaluate, format_table

    return _run_with_json(
        args,
        lambda: evaluate(
            args.method,
            trials=args.trials,
            seed=args.seed,
            progress=not args.no_progress,
            detector=args.detector,
            checkpoint=args.checkpoint,
            setting=args.setting,
            env_kwargs={"horizon": args.horizon},
        ),
        lambda result: format_table([result]),
    )


def cmd_evaluate_perception(args: argparse.Namespace) -> int:
    from guapo_robosuite.experiments.perception_evaluation import evaluate_perception
    from guapo_robosuite.fileio import atomic_write_json, check_output_path

    for path in (args.json, args.figure):
        if path:
            check_output_path(path, args.force)
    result = evaluate_perception(
        args.detector,
        trials=args.trials,
        seed=args.seed,
        figure=args.figure,
        progress=not args.no_progress,
        covariance_scale=args.covariance_scale,
    )
    err = result["hole_error_cm"]
    print(
        f"{args.detector}: hole error mean {err['mean']:.2f} cm, median {err['median']:.2f} cm, p90 {err['p90']:.2f} cm; "
        f"coverage of S_u by S_u_hat {result['coverage_S_u_hat']:.3f}; volume ratio {result['volume_ratio_S_u_hat']:.1f}; "
        f"failures {result['failures']}/{result['trials']}"
    )
    if args.json:
        atomic_write_json(args.json, result)
        print(f"wrote {args.json}")
    if args.figure:
        print(f"wrote {args.figure}")
    return 0


def cmd_collect(args: argparse.Namespace) -> int:
    from guapo_robosuite.demos.collection import CollectionInterrupted, collect

    env_kwargs = {"horizon": args.horizon} if args.horizon is not None else None
    try:
        summary = collect(args.episodes, args.out, seed=args.seed, resume=args.resume, env_kwargs=env_kwargs)
    except CollectionInterrupted as exc:
        print(f"guapo collect: interrupted; {args.out} holds {exc.summary.get('total_demos')} finished demos "
              f"(rerun with --resume to continue)", file=sys.stderr)
        return 130
    print(
        f"{args.out}: {summary['total_demos']} demos, {summary['total_samples']} frames, "
        f"success rate {summary['success_rate']:.2f}, {summary['frames_per_s']:.0f} frames/s"
    )
    return 0


def cmd_train_vae(args: argparse.Namespace) -> int:
    from guapo_robosuite.learning.vae import VAETrainingConfig, partial_path, train_vae

    overrides = {k: v for k, v in (("epochs", args.epochs), ("beta", args.beta), ("latent_dim", args.latent)) if v is not None}
    config = VAETrainingConfig.preset(args.preset, **overrides)
    try:
        result = train_vae(args.dataset, args.out, config, force=args.force, resume=args.resume)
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


def cmd_train(args: argparse.Namespace) -> int:
    from guapo_robosuite.learning.training import TrainConfig, train

    optional = {
        "detector": args.detector,
        "iterations": args.iterations,
        "episodes_per_iteration": args.episodes_per_iteration,
        "horizon": args.horizon,
        "seed": args.seed,
        "box_placement": args.box_placement,
        "perception_covariance_scale": args.covariance_scale,
        "rl_action_scale": args.rl_action_scale,
        "attractor_funnel_slope": args.attractor_funnel_slope,
        "exploration_noise": args.exploration_noise,
        "ent_coef_hold_until_success": args.ent_coef_hold_until_success,
    }
    config = TrainConfig(method=args.method, vae_path=args.vae, **{k: v for k, v in optional.items() if v is not None})
    result = train(config, args.out, resume=args.resume)
    speed = result["steps_per_s"]
    print(
        f"{args.out}: {result['iterations']} iterations, {result['env_steps']} env steps"
        + (f", {speed:.1f} steps/s" if speed else "")
        + f"; last iteration: {result['final']}"
    )
    return 0


def cmd_train_perception(args: argparse.Namespace) -> int:
    """An existing ``--out`` needs ``--force``; an unfinished run's ``<out>.partial`` needs ``--resume`` (continue
    it) or ``--force`` (discard it). Ctrl-C exits with status 130; the partial state stays for ``--resume``."""
    from guapo_robosuite.errors import OutputExistsError
    from guapo_robosuite.fileio import check_output_path
    from guapo_robosuite.perception.learned import PerceptionTrainingConfig, partial_state_dir, train_perception

    check_output_path(args.out, args.force)
    partial = partial_state_dir(args.out)
    if partial.exists() and not (args.resume or args.force):
        raise OutputExistsError(f"the unfinished run {str(partial)!r} exists; pass --resume to continue it "
                                f"or --force to discard it")
    flags = (("n_train_images", args.images), ("epochs", args.epochs), ("n_val_images", args.val_images),
             ("n_val_trials", args.val_trials))
    config = PerceptionTrainingConfig(seed=args.seed, **{k: v for k, v in flags if v is not None})
    command = " ".join(["guapo", *sys.argv[1:]]) if sys.argv[1:2] == ["train-perception"] else None
    try:
        result = train_perception(config, args.out, command=command, resume=args.resume)
    except KeyboardInterrupt:
        print(f"guapo train-perception: interrupted; {partial} keeps the finished render chunks and epochs "
              f"(rerun the same command with --resume to continue)", file=sys.stderr)
        return 130
    pipe = result.get("pipeline", {})
    err = pipe.get("hole_error_cm", {})
    print(f"wrote {args.out}: validation hole error mean {err.get('mean', float('nan')):.2f} cm, "
          f"coverage {pipe.get('coverage', float('nan')):.2f}, failures {pipe.get('failures')}")
    return 0


def cmd_reproduce(args: argparse.Namespace) -> int:
    from guapo_robosuite.experiments.study import reproduce, summary_lines

    result = reproduce(
        args.preset,
        args.seeds,
        args.out,
        detector=args.detector,
        ray_address=args.ray_address,
        workers=args.workers,
        progress=not args.no_progress,
        report_only=args.report_only,
        variants=tuple(args.variant or ()),
    )
    print("\n".join(summary_lines(result)))
    return 1 if result["failed"] else 0


def cmd_bench_env(args: argparse.Namespace) -> int:
    from guapo_robosuite.experiments.benchmarks import bench_env, format_env_bench

    return _run_with_json(
        args,
        lambda: bench_env(steps=args.steps, seed=args.seed, include_stock_path=not args.skip_stock_path),
        format_env_bench,
    )


def cmd_bench_train(args: argparse.Namespace) -> int:
    from guapo_robosuite.experiments.train_benchmark import bench_train, format_train_bench

    return _run_with_json(
        args, lambda: bench_train(args.steps, seed=args.seed, include_naive=not args.skip_naive), format_train_bench
    )


def cmd_explore(args: argparse.Namespace) -> int:
    from guapo_robosuite.experiments.exploration import ExplorationConfig, explore, format_exploration

    config = ExplorationConfig(
        episodes=args.episodes,
        horizon=args.horizon,
        seed=args.seed,
        rl_action_scale=args.rl_action_scale,
        funnel_slope=args.funnel_slope,
        S_u_half_extents_m=None if args.S_u_half_extents is None else tuple(args.S_u_half_extents),
    )
    return _run_with_json(args, lambda: explore(config), format_exploration)


def cmd_curves(args: argparse.Namespace) -> int:
    from guapo_robosuite.experiments.reporting import plot_runs
    from guapo_robosuite.fileio import check_output_path

    check_output_path(args.out, args.force)
    series = plot_runs(args.runs, args.out, title=args.title or "")
    print(f"wrote {args.out}: " + ", ".join(f"{m} ({len(s['success']['mean'])} iterations)" for m, s in series.items()))
    return 0


def cmd_probe_latent(args: argparse.Namespace) -> int:
    from guapo_robosuite.environments.config import PegInHoleConfig
    from guapo_robosuite.experiments.latent_probe import ProbeConfig, format_probe, probe_latent

    config = ProbeConfig(
        box_poses=args.box_poses,
        frames_per_pose=args.frames_per_pose,
        seed=args.seed,
        env_kwargs=dict(PegInHoleConfig.TILTED_WRIST_CAMERA) if args.camera == "tilted" else {},
    )
    return _run_with_json(args, lambda: probe_latent(args.vae, config), format_probe)


def build_parser() -> argparse.ArgumentParser:
    from guapo_robosuite.experiments.evaluation import ALL_METHODS, LEARNED_METHODS, SETTINGS
    from guapo_robosuite.perception.perceive import DETECTORS

    parser = argparse.ArgumentParser(prog="guapo", description="GUAPO on robosuite: evaluate, benchmark, reproduce.")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")

    ev = sub.add_parser("evaluate", help="evaluate a method on PegInHole and print Table I's metrics")
    ev.add_argument("--method", required=True, choices=ALL_METHODS, help="the method to evaluate")
    ev.add_argument("--trials", type=_positive_int, default=30, help="number of trials (default 30)")
    ev.add_argument("--seed", type=_non_negative_int, default=0, help="evaluation seed (default 0)")
    ev.add_argument("--horizon", type=_positive_int, default=1000, help="steps per trial (default 1000, the paper's)")
    _add_json_output(ev)
    ev.add_argument("--detector", choices=DETECTORS, default="simulated", help="perception of the methods that perceive")
    ev.add_argument("--checkpoint", help=f"training output folder of a learned method ({', '.join(LEARNED_METHODS)})")
    ev.add_argument("--setting", choices=SETTINGS, default="fixed", help="learned methods: training box pose or moved box")
    ev.add_argument("--no-progress", action="store_true", help="hide the progress bar")
    ev.set_defaults(func=cmd_evaluate)

    ep = sub.add_parser("evaluate-perception", help="calibrate a detector: hole error, coverage of S_u, volume ratio")
    ep.add_argument("--detector", choices=DETECTORS, default="simulated")
    ep.add_argument("--trials", type=_positive_int, default=200, help="number of box poses (default 200)")
    ep.add_argument("--seed", type=_non_negative_int, default=0)
    ep.add_argument("--json", help="write the results as JSON to this path")
    ep.add_argument("--figure", help="write a Fig. 2a-like PNG of the first trial to this path")
    ep.add_argument("--covariance-scale", type=float, default=1.0, help="factor on the fitted keypoint covariances")
    ep.add_argument("--force", action="store_true", help="overwrite existing output files")
    ep.add_argument("--no-progress", action="store_true", help="hide the progress bar")
    ep.set_defaults(func=cmd_evaluate_perception)

    co = sub.add_parser("collect", help="collect scripted demos (wrist images, proprioception, states) as robomimic HDF5")
    co.add_argument("--episodes", type=_positive_int, required=True, help="number of demos the file should hold")
    co.add_argument("--out", required=True, help="the .hdf5 file to write")
    co.add_argument("--resume", action="store_true", help="append to an existing file (after an interruption)")
    co.add_argument("--seed", type=_non_negative_int, default=None, help="collection seed (default 0, or the file's)")
    co.add_argument("--horizon", type=_positive_int, default=None, help="steps per demo (default 300)")
    co.set_defaults(func=cmd_collect)

    tv = sub.add_parser("train-vae", help="train the beta-VAE of the wrist image and joint velocities")
    tv.add_argument("--dataset", required=True, help="HDF5 file from `guapo collect`")
    tv.add_argument("--out", required=True, help="checkpoint path (.pt); a <stem>_recon.png grid is written beside it")
    tv.add_argument("--preset", choices=("cpu", "paper"), default="cpu", help="cpu: minutes on 2 cores; paper: 12 epochs")
    tv.add_argument("--epochs", type=_positive_int, default=None)
    tv.add_argument("--beta", type=float, default=None, help="weight of the KL term")
    tv.add_argument("--latent", type=_positive_int, default=None, help="latent size (paper: 64)")
    tv.add_argument(
        "--force", action="store_true",
        help="overwrite an existing checkpoint; without --resume also discard an interrupted run's <out>.partial.pt",
    )
    tv.add_argument(
        "--resume", action="store_true",
        help="continue an interrupted run from <out>.partial.pt (same dataset and settings; a fresh run if it is absent)",
    )
    tv.set_defaults(func=cmd_train_vae)

    tr = sub.add_parser("train", help="train GUAPO or a learned baseline (SAC, Residual)")
    tr.add_argument("--method", required=True, choices=LEARNED_METHODS)
    tr.add_argument("--vae", required=True, help="frozen beta-VAE checkpoint from `guapo train-vae`")
    # Defaults (None here) come from TrainConfig, the one place they live.
    tr.add_argument("--detector", choices=DETECTORS, default=None, help="perception at reset (default learned)")
    tr.add_argument("--iterations", type=_positive_int, default=None, help="training iterations (paper: 60)")
    tr.add_argument("--episodes-per-iteration", type=_positive_int, default=None, help="episodes per iteration (paper: 2)")
    tr.add_argument("--horizon", type=_positive_int, default=None, help="steps per episode (paper: 1000)")
    tr.add_argument("--seed", type=_non_negative_int, default=None, help="training seed (default 0)")
    tr.add_argument("--box-placement", choices=("fixed", "random"), default=None, help="default fixed")
    tr.add_argument("--covariance-scale", type=float, default=None, help="factor on perception's keypoint covariances")
    tr.add_argument("--rl-action-scale", type=float, default=None, help="pi_RL's actions are executed times this")
    tr.add_argument("--attractor-funnel-slope", type=float, default=None, help="GUAPO's pi_MB approach-cone slope")
    tr.add_argument("--exploration-noise", choices=("white", "pink"), default=None,
                    help="pi_RL's exploration noise: 1/f pink noise (the default) or SAC's own white noise (the paper's)")
    tr.add_argument("--ent-coef-hold-until-success", action=argparse.BooleanOptionalAction, default=None,
                    help="hold SAC's temperature alpha at its initial value until the first success (default on)")
    tr.add_argument("--out", required=True, help="run folder (checkpoints, progress.csv, TensorBoard logs)")
    tr.add_argument("--resume", action="store_true", help="continue (or extend) the run in --out")
    tr.set_defaults(func=cmd_train)

    tp = sub.add_parser("train-perception", help="train the DOPE-like keypoint CNN on domain-randomised renders")
    tp.add_argument("--out", required=True, help="weights path (.pt); a .json of the run's figures is written beside it")
    tp.add_argument("--seed", type=_non_negative_int, default=0)
    tp.add_argument("--images", type=_positive_int, default=None, help="training renders (default 3000)")
    tp.add_argument("--epochs", type=_positive_int, default=None, help="training epochs (default 12)")
    tp.add_argument("--val-images", type=_non_negative_int, default=None, help="held-out renders (default 200)")
    tp.add_argument("--val-trials", type=_non_negative_int, default=None, help="held-out env resets (default 60)")
    tp.add_argument("--force", action="store_true", help="overwrite existing weights (and discard an unfinished run)")
    tp.add_argument("--resume", action="store_true",
                    help="continue the unfinished run in <out>.partial (same settings; starts afresh if none)")
    tp.set_defaults(func=cmd_train_perception)

    from guapo_robosuite.experiments.rows import VARIANTS
    from guapo_robosuite.experiments.study import PRESETS

    rp = sub.add_parser("reproduce", help="the whole study: Table I, Fig. 4, generalisation, videos, manifest")
    rp.add_argument("--preset", choices=sorted(PRESETS), required=True, help="quick: <= 10 min on 2 cores; paper: the paper's budget")
    rp.add_argument("--seeds", type=_positive_int, default=1, help="training seeds per learned method")
    rp.add_argument("--out", required=True, help="study folder (a rerun with the same folder resumes)")
    rp.add_argument("--detector", choices=DETECTORS, default="simulated")
    rp.add_argument("--ray-address", default=None, help="run the jobs on a Ray cluster (ADDR or auto)")
    rp.add_argument("--workers", type=_positive_int, default=2, help="local worker processes (default 2)")
    rp.add_argument("--no-progress", action="store_true", help="hide the progress bar")
    rp.add_argument("--report-only", action="store_true",
                    help="run nothing: rebuild the tables and curves from the jobs finished so far")
    rp.add_argument("--variant", action="append", choices=sorted(VARIANTS), metavar="NAME",
                    help="add a learned row trained with a named config change, once per row "
                         f"({', '.join(sorted(VARIANTS))}: GUAPO with the paper's SAC exploration); default: none")
    rp.set_defaults(func=cmd_reproduce)

    cu = sub.add_parser("curves", help="Fig. 4 (training success and steps per iteration) from `guapo train` folders")
    cu.add_argument("runs", nargs="+", help="run folders; runs of the same method are seeds of one band")
    cu.add_argument("--out", required=True, help="PNG path")
    cu.add_argument("--title", default=None)
    cu.add_argument("--force", action="store_true", help="overwrite an existing --out")
    cu.set_defaults(func=cmd_curves)

    ex = sub.add_parser("explore", help="how often pi_RL's random exploration inside S_u inserts (no learning)")
    ex.add_argument("--episodes", type=_positive_int, default=24)
    ex.add_argument("--horizon", type=_positive_int, default=1000)
    ex.add_argument("--seed", type=_non_negative_int, default=100, help="a training-side seed")
    ex.add_argument("--rl-action-scale", type=float, default=None, help="default: TrainConfig's")
    ex.add_argument("--funnel-slope", type=float, default=None, help="pi_MB's cone slope (default: TrainConfig's)")
    ex.add_argument("--S-u-half-extents", type=float, nargs=3, default=None, metavar=("X", "Y", "Z"), help="metres")
    _add_json_output(ex)
    ex.set_defaults(func=cmd_explore)

    pl = sub.add_parser(
        "probe-latent", help="how well a ridge probe on the frozen beta-VAE latent locates the hole from the tip (mm)"
    )
    pl.add_argument("--vae", required=True, help="frozen beta-VAE checkpoint from `guapo train-vae`")
    pl.add_argument("--camera", choices=("stock", "tilted"), default="stock",
                    help="wrist camera mount: robosuite's stock one (the default) or PegInHoleConfig.TILTED_WRIST_CAMERA")
    pl.add_argument("--box-poses", type=_int_at_least(2, "an integer >= 2"), default=12, help="box poses (default 12)")
    pl.add_argument("--frames-per-pose", type=_positive_int, default=40, help="tip targets per box pose (default 40)")
    pl.add_argument("--seed", type=_non_negative_int, default=200, help="a training-side seed (default 200)")
    _add_json_output(pl)
    pl.set_defaults(func=cmd_probe_latent)

    bench = sub.add_parser("bench", help="speed benchmarks, with ratios against a baseline measured in the same run")
    bench_sub = bench.add_subparsers(dest="bench_command", required=True, metavar="BENCH")
    be = bench_sub.add_parser("env", help="PegInHole steps/s with the wrist camera vs stock robosuite Lift")
    be.add_argument("--steps", type=_positive_int, default=300, help="timed steps per env (default 300)")
    be.add_argument("--seed", type=_non_negative_int, default=0)
    _add_json_output(be)
    be.add_argument("--skip-stock-path", action="store_true", help="skip PegInHole on robosuite's own control/render")
    be.set_defaults(func=cmd_bench_env)
    bt = bench_sub.add_parser("train", help="GUAPO training steps/s and time split vs the naive SB3 pipeline")
    bt.add_argument("--steps", type=_positive_int, default=2000, help="GUAPO training steps (default 2000)")
    bt.add_argument("--seed", type=_non_negative_int, default=0)
    _add_json_output(bt)
    bt.add_argument("--skip-naive", action="store_true", help="skip the naive pipeline")
    bt.set_defaults(func=cmd_bench_train)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    func: Callable[[argparse.Namespace], int] = args.func
    try:
        return func(args)
    except GuapoError as exc:
        prog: Any = f"guapo {args.command}"
        print(f"{prog}: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
