"""The ``guapo`` command line: thin wrappers that parse, call a library function and exit.

Usage errors (bad flags, bad values, an output that exists without ``--force``) end with a one-line
message and exit status 2; the library's own errors (:class:`guapo_robosuite.errors.GuapoError`)
are reported the same way, without a traceback, and with the library's names for a value (``vae_path``,
``checkpoint``, ``setting='moved'``) replaced by the flag the user typed (``--vae``, ``--checkpoint``,
``--setting moved``): see :func:`name_flags`.

Every option's ``--help`` line ends with its default (:class:`DefaultsHelpFormatter`).

The ``guapo`` console script starts in :mod:`guapo_robosuite_cli`, which imports the library with robosuite's
import-time warnings silenced, then calls :func:`main`.
"""

from __future__ import annotations

import argparse
import dataclasses
import importlib
import re
import sys
from collections.abc import Callable, Iterator, Mapping, Sequence
from typing import Any

from guapo_robosuite.errors import GuapoError


class DefaultsHelpFormatter(argparse.HelpFormatter):
    """Ends every option's help with ``(default: X)``.

    X is argparse's default; for an option whose default is ``None`` because a config class holds the real one, it
    is that class's value (:func:`_default_from`, looked up only when help is shown); an option whose ``None`` means
    something else says so in its help text (``(default: ...)``), which is then left as written. Options that are off
    unless given (``store_true``) and required options show none.
    """

    def _get_help_string(self, action: argparse.Action) -> str | None:
        text = action.help or ""
        if "(default" in text or action.default is argparse.SUPPRESS or action.required or not action.option_strings:
            return text
        describe: Callable[[], str] | None = getattr(action, "describe_default", None)
        if describe is not None:
            return f"{text} (default: {describe()})".lstrip().replace("%", "%%")
        if action.default is None or (action.nargs == 0 and isinstance(action.default, bool)):
            return text
        return f"{text} (default: %(default)s)".lstrip()


def _show(value: Any) -> str:
    if isinstance(value, bool):
        return "on" if value else "off"
    if isinstance(value, (tuple, list)):
        return " ".join(map(str, value))
    return str(value)


def _describe_default(action: argparse.Action, describe: Callable[[], str]) -> argparse.Action:
    """Show ``describe()`` as ``action``'s default in ``--help`` (called only when help is shown)."""
    action.describe_default = describe  # type: ignore[attr-defined]
    return action


def _default_from(action: argparse.Action, module: str, cls: str, field: str) -> argparse.Action:
    """Show the default of ``module.cls.field`` (a dataclass field) as ``action``'s default in ``--help``; the
    option itself keeps ``None`` (the config applies its own default), so the value is written in one place only."""

    def describe() -> str:
        klass = getattr(importlib.import_module(module), cls)
        first, *rest = field.split(".")  # a dotted field: a field of a nested config (TrainConfig.switch....)
        (f,) = (f for f in dataclasses.fields(klass) if f.name == first)
        value = f.default
        for name in rest:
            value = getattr(value, name)
        return _show(value)

    return _describe_default(action, describe)


def _vae_preset_default(field: str) -> Callable[[], str]:
    """The value of ``VAETrainingConfig`` field ``field`` in each ``train-vae --preset``."""

    def describe() -> str:
        from guapo_robosuite.vae.beta_vae import VAETrainingConfig

        return "the --preset's: " + ", ".join(
            f"{name} {_show(getattr(VAETrainingConfig.preset(name), field))}" for name in ("cpu", "paper"))

    return describe


_TRAIN_CONFIG = ("guapo_robosuite.training", "TrainConfig")
_PERCEPTION_CONFIG = ("guapo_robosuite.perception.learned", "PerceptionTrainingConfig")

#: Library names (config fields, function parameters) that differ from the flag of a command (by default a flag
#: ``--x-y`` is named ``x_y`` in the library); :func:`name_flags` rewrites them in error messages.
FIELD_FLAGS: dict[str, dict[str, str]] = {
    "evaluate-perception": {"covariance_scale": "--covariance-scale"},
    "train": {"vae_path": "--vae"},
    "train-vae": {"latent_dim": "--latent", "dataset_path": "--dataset"},
    "train-perception": {"n_train_images": "--images", "n_val_images": "--val-images", "n_val_trials": "--val-trials"},
    "dev explore": {"S_u_half_extents_m": "--S-u-half-extents"},
    "probe-latent": {"vae_path": "--vae"},
}


def name_flags(message: str, flags: Mapping[str, str]) -> str:
    """``message`` (a library error) with the library's names for a value replaced by the user's flags.

    ``flags`` maps a library name to its flag (``{"vae_path": "--vae", "checkpoint": "--checkpoint"}``). Where a name
    stands for the value, it is rewritten: ``name=value`` becomes ``--flag value``; a name with an underscore (an
    identifier, never an English word) becomes ``--flag`` wherever it stands as a word; a plain word (``checkpoint``,
    ``seed``) only after "pass" (``pass checkpoint``) or where it opens a clause about it (at the start of the
    message or after its leading ``'path': ``, ``(``, ``,`` or ``;``, followed by "must", "is not", "has" or ":"), so
    "a checkpoint of method 'guapo'" stays as it is. Quoted text and paths are never touched.
    """
    for name, flag in sorted(flags.items(), key=lambda kv: -len(kv[0])):
        word = re.escape(name)  # "\0" stands for the flag until this name's rules are done
        # name=value, value quoted or bare: "--flag value"
        message = re.sub(rf"(?<![\w.'\-/]){word}=(?:'([^']*)'|([^\s,;:)']+))",
                         lambda m: f"\0 {m.group(1) if m.group(1) is not None else m.group(2)}", message)
        if "_" in name:
            message = re.sub(rf"(?<![\w.'\-/\"]){word}(?![\w'\-/\"=])", "\0", message)
        else:
            message = re.sub(rf"\b(pass (?:no )?){word}\b(?![\-'/\"=])", "\\g<1>\0", message)
            message = re.sub(rf"(^'[^']*': |^|[(;,] ?){word}(?=(?: must| is not| has|:) )", "\\g<1>\0", message)
        message = message.replace("\0", flag)
    return message


def _leaf_commands(parser: argparse.ArgumentParser, prefix: str = "") -> Iterator[tuple[str, argparse.ArgumentParser]]:
    """``("train", parser)``, ..., ``("dev bench env", parser)``: every subcommand that runs something."""
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for name, sub in action.choices.items():
                inner = list(_leaf_commands(sub, f"{prefix}{name} "))
                yield from inner or [(f"{prefix}{name}", sub)]


def _config_field_names(message: str, flags: Mapping[str, str]) -> str:
    """``message`` with a config's qualified field name (``EstimatorConfig.covariance_scale``, as
    :mod:`guapo_robosuite.config` names a field) shortened to the field where a flag stands for it."""

    def shorten(m: re.Match[str]) -> str:
        leaf = m.group(0).rsplit(".", 1)[-1]
        return leaf if leaf in flags else m.group(0)

    return re.sub(r"\b[A-Z]\w*Config(?:\.\w+)+", shorten, message)


def _record_flag_names(parser: argparse.ArgumentParser) -> None:
    """Give each subcommand its ``flag_names`` (library name -> flag) for :func:`name_flags`."""
    for command, sub in _leaf_commands(parser):
        flags = {a.dest: next(o for o in a.option_strings if o.startswith("--"))
                 for a in sub._actions if any(o.startswith("--") for o in a.option_strings) and a.dest != "help"}
        sub.set_defaults(flag_names={**flags, **FIELD_FLAGS.get(command, {})})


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
    parser.add_argument("--json", help="write the results as JSON to this path (default: none, print only)")
    parser.add_argument("--force", action="store_true", help="overwrite an existing --json file")


def _run_with_json(args: argparse.Namespace, run: Callable[[], dict[str, Any]], show: Callable[[dict[str, Any]], str]) -> int:
    """Refuse an existing ``--json`` (unless ``--force``) before running, print ``show(result)``, write the JSON atomically."""
    from guapo_robosuite.io.atomic import atomic_write_json, check_output_path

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
            env_kwargs={"horizon": args.horizon, "robots": args.robot},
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
    from guapo_robosuite.vae.beta_vae import VAETrainingConfig, partial_path, train_vae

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
    from guapo_robosuite.config import from_args
    from guapo_robosuite.training import TrainConfig, train

    config = from_args(args, TrainConfig, TRAIN_FLAGS, method=args.method, vae_path=args.vae or "")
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
    from guapo_robosuite.io.atomic import check_output_path
    from guapo_robosuite.perception.learned import PerceptionTrainingConfig
    from guapo_robosuite.perception.training.learned import partial_state_dir, train_perception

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
    from guapo_robosuite.experiments.study import get_preset, reproduce, summary_lines

    preset = get_preset(args.preset)
    if args.vae_source is not None:
        preset = preset.replace(vae_source=args.vae_source)
    result = reproduce(
        preset,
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
    from guapo_robosuite.benchmarks.env_benchmark import bench_env, format_env_bench

    return _run_with_json(
        args,
        lambda: bench_env(steps=args.steps, seed=args.seed, include_stock_path=not args.skip_stock_path),
        format_env_bench,
    )


def cmd_bench_train(args: argparse.Namespace) -> int:
    from guapo_robosuite.benchmarks.train_benchmark import bench_train, format_train_bench

    return _run_with_json(
        args, lambda: bench_train(args.steps, seed=args.seed, include_naive=not args.skip_naive), format_train_bench
    )


def cmd_explore(args: argparse.Namespace) -> int:
    from guapo_robosuite.benchmarks.exploration import ExplorationConfig, explore, format_exploration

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
    from guapo_robosuite.io.atomic import check_output_path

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
    from guapo_robosuite.models import default_vae_path

    return _run_with_json(args, lambda: probe_latent(args.vae or str(default_vae_path()), config), format_probe)


def build_parser() -> argparse.ArgumentParser:
    from guapo_robosuite.environments.perception import DETECTORS
    from guapo_robosuite.environments.robots import SUPPORTED_ROBOTS
    from guapo_robosuite.experiments.evaluation import ALL_METHODS, DEFAULT_SCRIPTED_DETECTOR, LEARNED_METHODS, SETTINGS

    parser = argparse.ArgumentParser(prog="guapo", description="GUAPO on robosuite: evaluate, benchmark, reproduce.")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND", parser_class=_Parser)

    ev = sub.add_parser("evaluate", help="evaluate a method on PegInHole and print Table I's metrics")
    ev.add_argument("--method", required=True, choices=ALL_METHODS, help="the method to evaluate")
    ev.add_argument("--trials", type=_positive_int, default=30, help="number of trials")
    ev.add_argument("--seed", type=_non_negative_int, default=0, help="evaluation seed")
    ev.add_argument("--horizon", type=_positive_int, default=1000, help="steps per trial (the paper's 1000)")
    _add_json_output(ev)
    ev.add_argument("--detector", choices=DETECTORS, default=None,
                    help="perception of the methods that perceive (default: a learned method's own, the one its "
                         f"checkpoint was trained with; {DEFAULT_SCRIPTED_DETECTOR} for the scripted methods)")
    ev.add_argument("--checkpoint", help=f"training output folder of a learned method ({', '.join(LEARNED_METHODS)}; "
                                         "default: none, required for them)")
    ev.add_argument("--setting", choices=SETTINGS, default="fixed", help="learned methods: training box pose or moved box")
    ev.add_argument("--robot", choices=SUPPORTED_ROBOTS, default="Panda",
                    help="the robosuite arm holding the peg (the learned methods: 7-joint arms, as trained)")
    ev.add_argument("--no-progress", action="store_true", help="hide the progress bar")
    ev.set_defaults(func=cmd_evaluate)

    ep = sub.add_parser("evaluate-perception", help="calibrate a detector: hole error, coverage of S_u, volume ratio")
    ep.add_argument("--detector", choices=DETECTORS, default="simulated", help="the detector to calibrate")
    ep.add_argument("--trials", type=_positive_int, default=200, help="number of box poses")
    ep.add_argument("--seed", type=_non_negative_int, default=0, help="evaluation seed")
    ep.add_argument("--json", help="write the results as JSON to this path (default: none, print only)")
    ep.add_argument("--figure", help="write a Fig. 2a-like PNG of the first trial to this path (default: none)")
    ep.add_argument("--covariance-scale", type=float, default=1.0, help="factor on the fitted keypoint covariances")
    ep.add_argument("--force", action="store_true", help="overwrite existing output files")
    ep.add_argument("--no-progress", action="store_true", help="hide the progress bar")
    ep.set_defaults(func=cmd_evaluate_perception)

    co = sub.add_parser("collect", help="collect scripted demos (wrist images, proprioception, states) as robomimic HDF5")
    co.add_argument("--episodes", type=_positive_int, required=True, help="number of demos the file should hold")
    co.add_argument("--out", required=True, help="the .hdf5 file to write")
    co.add_argument("--resume", action="store_true", help="append to an existing file (after an interruption)")
    co.add_argument("--seed", type=_non_negative_int, default=None,
                    help="collection seed (default: 0, or with --resume the file's)")
    _default_from(co.add_argument("--horizon", type=_positive_int, default=None, help="steps per demo"),
                  "guapo_robosuite.demos.collection", "CollectionConfig", "horizon")
    co.set_defaults(func=cmd_collect)

    tv = sub.add_parser("train-vae", help="train the beta-VAE of the wrist image and joint velocities")
    tv.add_argument("--dataset", required=True, help="HDF5 file from `guapo collect`")
    tv.add_argument("--out", required=True, help="checkpoint path (.pt); a <stem>_recon.png grid is written beside it")
    tv.add_argument("--preset", choices=("cpu", "paper"), default="cpu", help="cpu: minutes on 2 cores; paper: 12 epochs")
    for flag, field, kind, what in (("--epochs", "epochs", _positive_int, "passes over the dataset"),
                                    ("--beta", "beta", float, "weight of the KL term"),
                                    ("--latent", "latent_dim", _positive_int, "latent size (paper: 64)")):
        _describe_default(tv.add_argument(flag, type=kind, default=None, help=what), _vae_preset_default(field))
    tv.add_argument(
        "--force", action="store_true",
        help="overwrite an existing checkpoint; without --resume also discard an interrupted run's <out>.partial.pt",
    )
    tv.add_argument(
        "--resume", action="store_true",
        help="continue an interrupted run from <out>.partial.pt (same dataset and settings; a fresh run if it is absent)",
    )
    tv.set_defaults(func=cmd_train_vae)

    sub._parser_class = _ConfigParser  # (argparse's add_parser takes no parser class of its own)
    tr = sub.add_parser("train", help="train GUAPO or a learned baseline (SAC, Residual)")
    sub._parser_class = _Parser
    tr.add_argument("--method", required=True, choices=LEARNED_METHODS)
    tr.add_argument("--vae", help="frozen beta-VAE checkpoint from `guapo train-vae` (default: the encoder shipped "
                                  "with the package, guapo_robosuite/models/vae.pt)")
    # The run's settings: flags, defaults, choices and help from TrainConfig's field declarations
    # (guapo_robosuite.config.add_arguments), added when `train` is parsed or its help shown (importing the trainer
    # takes seconds, which the other commands should not pay).
    tr.populate = _add_train_config_flags  # type: ignore[attr-defined]
    tr.add_argument("--out", required=True, help="run folder (checkpoints, progress.csv, TensorBoard logs)")
    tr.add_argument("--resume", action="store_true", help="continue (or extend) the run in --out")
    tr.set_defaults(func=cmd_train)

    tp = sub.add_parser("train-perception", help="train the DOPE-like keypoint CNN on domain-randomised renders")
    tp.add_argument("--out", required=True, help="weights path (.pt); a .json of the run's figures is written beside it")
    tp.add_argument("--seed", type=_non_negative_int, default=0, help="training seed")
    for flag, field, kind, what in (("--images", "n_train_images", _positive_int, "training renders"),
                                    ("--epochs", "epochs", _positive_int, "training epochs"),
                                    ("--val-images", "n_val_images", _non_negative_int, "held-out renders"),
                                    ("--val-trials", "n_val_trials", _non_negative_int, "held-out env resets")):
        _default_from(tp.add_argument(flag, type=kind, default=None, help=what), *_PERCEPTION_CONFIG, field)
    tp.add_argument("--force", action="store_true", help="overwrite existing weights (and discard an unfinished run)")
    tp.add_argument("--resume", action="store_true",
                    help="continue the unfinished run in <out>.partial (same settings; starts afresh if none)")
    tp.set_defaults(func=cmd_train_perception)

    from guapo_robosuite.experiments.rows import VARIANTS
    from guapo_robosuite.experiments.study import PRESETS

    rp = sub.add_parser("reproduce", help="the whole study: Table I, Fig. 4, generalisation, videos, manifest")
    rp.add_argument("--preset", choices=sorted(PRESETS), required=True, help="quick: <= 10 min on 2 cores; paper: the paper's budget")
    rp.add_argument("--vae-source", choices=("train", "shipped"), default=None,
                    help="the β-VAE: train it as the preset says, or use the encoder shipped with the package (for "
                         "a second study, e.g. --detector learned, that should not train the same encoder again; "
                         "default: the preset's)")
    rp.add_argument("--seeds", type=_positive_int, default=1, help="training seeds per learned method")
    rp.add_argument("--out", required=True, help="study folder (a rerun with the same folder resumes)")
    rp.add_argument("--detector", choices=DETECTORS, default="simulated",
                    help="perception of every method that perceives, in training and evaluation alike")
    rp.add_argument("--ray-address", default=None,
                    help="run the jobs on a Ray cluster (ADDR or auto; default: none, local processes)")
    rp.add_argument("--workers", type=_positive_int, default=2, help="local worker processes")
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
    cu.add_argument("--title", default=None, help="figure title (default: none)")
    cu.add_argument("--force", action="store_true", help="overwrite an existing --out")
    cu.set_defaults(func=cmd_curves)

    pl = sub.add_parser(
        "probe-latent", help="how well a ridge probe on the frozen beta-VAE latent locates the hole from the tip (mm)"
    )
    pl.add_argument("--vae", help="frozen beta-VAE checkpoint from `guapo train-vae` (default: the encoder shipped "
                                  "with the package, guapo_robosuite/models/vae.pt)")
    pl.add_argument("--camera", choices=("stock", "tilted"), default="stock",
                    help="wrist camera mount: robosuite's stock one or PegInHoleConfig.TILTED_WRIST_CAMERA")
    pl.add_argument("--box-poses", type=_int_at_least(2, "an integer >= 2"), default=12, help="box poses")
    pl.add_argument("--frames-per-pose", type=_positive_int, default=40, help="tip targets per box pose")
    pl.add_argument("--seed", type=_non_negative_int, default=200, help="a training-side seed")
    _add_json_output(pl)
    pl.set_defaults(func=cmd_probe_latent)

    dev = sub.add_parser("dev", help="developer tools: speed benchmarks and exploration counts")
    dev_sub = dev.add_subparsers(dest="dev_command", required=True, metavar="TOOL", parser_class=_Parser)
    ex = dev_sub.add_parser("explore", help="how often pi_RL's random exploration inside S_u inserts (no learning)")
    ex.add_argument("--episodes", type=_positive_int, default=24, help="episodes, each with a new box pose")
    ex.add_argument("--horizon", type=_positive_int, default=1000, help="steps per episode")
    ex.add_argument("--seed", type=_non_negative_int, default=100, help="a training-side seed")
    _default_from(ex.add_argument("--rl-action-scale", type=float, default=None, help="pi_RL's action range (TrainConfig's)"),
                  *_TRAIN_CONFIG, "switch.rl_action_scale")
    _default_from(ex.add_argument("--funnel-slope", type=float, default=None, help="pi_MB's cone slope (TrainConfig's)"),
                  *_TRAIN_CONFIG, "attractor.funnel_slope")
    _default_from(ex.add_argument("--S-u-half-extents", type=float, nargs=3, default=None, metavar=("X", "Y", "Z"),
                                  help="S_u's half-size, metres (PegInHoleConfig's)"),
                  "guapo_robosuite.environments.config", "PegInHoleConfig", "S_u_half_extents_m")
    _add_json_output(ex)
    ex.set_defaults(func=cmd_explore)

    bench = dev_sub.add_parser("bench", help="speed benchmarks, with ratios against a baseline measured in the same run")
    bench_sub = bench.add_subparsers(dest="bench_command", required=True, metavar="BENCH", parser_class=_Parser)
    be = bench_sub.add_parser("env", help="PegInHole steps/s with the wrist camera vs stock robosuite Lift")
    be.add_argument("--steps", type=_positive_int, default=300, help="timed steps per env")
    be.add_argument("--seed", type=_non_negative_int, default=0, help="env seed")
    _add_json_output(be)
    be.add_argument("--skip-stock-path", action="store_true", help="skip PegInHole on robosuite's own control/render")
    be.set_defaults(func=cmd_bench_env)
    bt = bench_sub.add_parser("train", help="GUAPO training steps/s and time split vs the naive SB3 pipeline")
    bt.add_argument("--steps", type=_positive_int, default=2000, help="GUAPO training steps")
    bt.add_argument("--seed", type=_non_negative_int, default=0, help="training seed")
    _add_json_output(bt)
    bt.add_argument("--skip-naive", action="store_true", help="skip the naive pipeline")
    bt.set_defaults(func=cmd_bench_train)
    _record_flag_names(parser)
    return parser


class _Parser(argparse.ArgumentParser):
    """The subcommands' parser: its ``--help`` shows every default (:class:`DefaultsHelpFormatter`)."""

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        kwargs.setdefault("formatter_class", DefaultsHelpFormatter)
        super().__init__(*args, **kwargs)


class _ConfigParser(_Parser):
    """A subcommand whose config flags are added by its ``populate(parser)`` when it is first parsed or its help or
    usage is shown (:func:`ensure_populated`), so that building the whole parser imports no heavy module."""

    populate: Callable[[argparse.ArgumentParser], None] | None = None

    def parse_known_args(self, *args: Any, **kwargs: Any) -> Any:  # type: ignore[override]
        ensure_populated(self)
        return super().parse_known_args(*args, **kwargs)

    def format_help(self) -> str:
        ensure_populated(self)
        return super().format_help()

    def format_usage(self) -> str:
        ensure_populated(self)
        return super().format_usage()


def ensure_populated(parser: argparse.ArgumentParser) -> argparse.ArgumentParser:
    """Add a :class:`_ConfigParser`'s config flags (once) and its flag names for :func:`name_flags`."""
    populate = getattr(parser, "populate", None)
    if populate is not None:
        parser.populate = None  # type: ignore[attr-defined]
        names = populate(parser)
        parser.set_defaults(flag_names={**parser.get_default("flag_names"), **names})
    return parser


#: The TrainConfig fields `guapo train` has a flag for (dotted paths; the flag is the leaf name, see
#: guapo_robosuite.config.flag_of); every other field keeps its declared default.
TRAIN_FLAGS: tuple[str, ...] = (
    "detector", "iterations", "episodes_per_iteration", "horizon", "seed", "box_placement",
    "estimator.covariance_scale", "switch.rl_action_scale", "attractor.funnel_slope", "sac.exploration_noise",
    "sac.ent_coef_hold_until_success",
)


def _add_train_config_flags(parser: argparse.ArgumentParser) -> dict[str, str]:
    from guapo_robosuite.config import add_arguments
    from guapo_robosuite.training import TrainConfig

    # --attractor-funnel-slope: the flag's name before the flags came from the declarations (docs, old scripts)
    return add_arguments(parser, TrainConfig, TRAIN_FLAGS, aliases={"attractor.funnel_slope": ("--attractor-funnel-slope",)})


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    func: Callable[[argparse.Namespace], int] = args.func
    try:
        return func(args)
    except GuapoError as exc:
        command = " ".join(c for c in (args.command, getattr(args, "bench_command", None)) if c)
        flags = getattr(args, "flag_names", {})
        message = name_flags(_config_field_names(str(exc), flags), flags)
        print(f"guapo {command}: error: {message}", file=sys.stderr)
        return 2

