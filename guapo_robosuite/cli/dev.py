"""``guapo dev``: developer tools, the speed benchmarks (``bench env``, ``bench train``), π_RL's exploration
counts (``explore``) and the task's aim tolerance (``aim``)."""

from __future__ import annotations

import argparse
from typing import Any

from guapo_robosuite.cli.parsing import (
    TRAIN_CONFIG,
    Parser,
    add_config_parser,
    add_json_output,
    add_progress_flag,
    default_from,
    describe_default,
    non_negative_int,
    positive_int,
    run_with_json,
    seed_int,
    show_progress,
    show_value,
)

#: The ExplorationConfig fields `guapo dev explore` has a flag of the field's name for (--rl-action-scale,
#: --funnel-slope and --S-u-half-extents default to None: TrainConfig's and PegInHoleConfig's values).
EXPLORE_FLAGS: tuple[str, ...] = ("episodes", "horizon", "seed", "task", "S_u_hat", "noise")


def _add_exploration_config_flags(parser: argparse.ArgumentParser) -> dict[str, str]:
    from guapo_robosuite.benchmarks.exploration import ExplorationConfig
    from guapo_robosuite.config import add_arguments

    return add_arguments(parser, ExplorationConfig, EXPLORE_FLAGS)


#: The AimConfig fields `guapo dev aim` has a flag of the field's name for.
AIM_FLAGS: tuple[str, ...] = ("errors_mm", "directions", "horizon", "seed", "task")


def _add_aim_config_flags(parser: argparse.ArgumentParser) -> dict[str, str]:
    from guapo_robosuite.benchmarks.aim_tolerance import AimConfig
    from guapo_robosuite.config import add_arguments

    return add_arguments(parser, AimConfig, AIM_FLAGS)


def cmd_aim(args: argparse.Namespace) -> int:
    from guapo_robosuite.benchmarks.aim_tolerance import AimConfig, aim_tolerance, format_aim_tolerance
    from guapo_robosuite.config import from_args, parse_overrides
    from guapo_robosuite.environments.config import PegInHoleConfig

    config = from_args(args, AimConfig, AIM_FLAGS, env_changes=parse_overrides(PegInHoleConfig, args.env or ()))
    return run_with_json(args, lambda: aim_tolerance(config), format_aim_tolerance)


def cmd_bench_env(args: argparse.Namespace) -> int:
    from guapo_robosuite.benchmarks.env_benchmark import bench_env, format_env_bench

    return run_with_json(
        args,
        lambda: bench_env(steps=args.steps, seed=args.seed, include_stock_path=not args.skip_stock_path),
        format_env_bench,
    )


#: bench_train's keyword arguments that `guapo dev bench train` has a flag for, None by default (the function's own).
BENCH_TRAIN_OPTIONAL: tuple[str, ...] = ("naive_steps", "learning_starts", "update_reps")


def _bench_train_default(name: str) -> str:
    """``bench_train``'s own default of argument ``name``, for ``--help`` (read only when help is shown)."""
    import inspect

    from guapo_robosuite.benchmarks.train_benchmark import bench_train

    return show_value(inspect.signature(bench_train).parameters[name].default)


def cmd_bench_train(args: argparse.Namespace) -> int:
    from guapo_robosuite.benchmarks.train_benchmark import bench_train, format_train_bench

    given = {k: getattr(args, k) for k in BENCH_TRAIN_OPTIONAL if getattr(args, k) is not None}  # else bench_train's
    return run_with_json(
        args, lambda: bench_train(args.steps, seed=args.seed, include_naive=not args.skip_naive, method=args.method,
                                  **given),
        format_train_bench,
    )


def cmd_explore(args: argparse.Namespace) -> int:
    from guapo_robosuite.benchmarks.exploration import ExplorationConfig, explore, format_exploration
    from guapo_robosuite.config import from_args

    config = from_args(
        args, ExplorationConfig, EXPLORE_FLAGS,
        rl_action_scale=args.rl_action_scale,
        funnel_slope=args.funnel_slope,
        S_u_half_extents_m=None if args.S_u_half_extents is None else tuple(args.S_u_half_extents),
    )
    return run_with_json(args, lambda: explore(config), format_exploration)


def cmd_calibrate(args: argparse.Namespace) -> int:
    import json

    from guapo_robosuite.errors import ConfigError
    from guapo_robosuite.experiments.calibration import format_calibration, read_candidates, run_calibration

    try:
        spec = json.loads(open(args.candidates, encoding="utf-8").read())
    except (OSError, ValueError) as exc:
        raise ConfigError(f"cannot read the candidates {args.candidates!r}: {exc}") from None
    results = run_calibration(read_candidates(spec), args.out, trials=args.trials, seeds=args.seeds,
                              rows=tuple(args.rows), progress=show_progress(args), seed_base=args.seed_base)
    print(format_calibration(results), end="")
    return 0


def cmd_fuzz(args: argparse.Namespace) -> int:
    """Exit status 1 when a trial crashed, hung, escaped with a traceback or loaded changed contents."""
    import tempfile
    from pathlib import Path

    from guapo_robosuite.benchmarks.fuzz import format_fuzz, fuzz, targets
    from guapo_robosuite.errors import ConfigError
    from guapo_robosuite.sac.checkpoint import resolve_checkpoint

    if not (args.demos or args.vae or args.checkpoint):
        raise ConfigError("pass at least one of --demos, --vae and --checkpoint")
    if not 0 < args.timeout <= 3600:
        raise ConfigError(f"--timeout must be in (0, 3600] seconds, got {args.timeout}")
    found = targets(args.demos and Path(args.demos), args.vae and Path(args.vae),
                    args.checkpoint and resolve_checkpoint(args.checkpoint))
    flips = {kind: args.demo_flips if kind == "demos" else args.checkpoint_flips for kind in found}
    results: list[dict[str, Any]] = []

    def run() -> dict[str, Any]:
        with tempfile.TemporaryDirectory(prefix="guapo-fuzz-") as work:
            results.append(fuzz(found, flips, Path(work), args.seed, args.timeout))
        return results[0]

    run_with_json(args, run, format_fuzz)
    return 1 if any(kind["bad"] for kind in results[0]["kinds"].values()) else 0


def add_dev(sub: Any) -> None:
    """Add ``guapo dev`` and its tools to the subcommands ``sub``."""
    dev = sub.add_parser("dev", help="developer tools: speed benchmarks, exploration counts, artefact fuzzing")
    dev_sub = dev.add_subparsers(dest="dev_command", required=True, metavar="TOOL", parser_class=Parser)
    # --episodes, --horizon, --seed: from ExplorationConfig's declarations (guapo_robosuite.config.add_arguments)
    ex = add_config_parser(dev_sub, "explore", _add_exploration_config_flags,
                           help="how often pi_RL's random exploration inside S_u inserts (no learning)")
    default_from(ex.add_argument("--rl-action-scale", type=float, default=None, help="pi_RL's action range (TrainConfig's; "
                                 "default: the task's, loose 1.0, the other tiers 0.3)"),
                  *TRAIN_CONFIG, "switch.rl_action_scale")
    default_from(ex.add_argument("--funnel-slope", type=float, default=None, help="pi_MB's cone slope (TrainConfig's)"),
                  *TRAIN_CONFIG, "attractor.funnel_slope")
    default_from(ex.add_argument("--S-u-half-extents", type=float, nargs=3, default=None, metavar=("X", "Y", "Z"),
                                  help="S_u's half-size, metres (PegInHoleConfig's)"),
                  "guapo_robosuite.environments.config", "PegInHoleConfig", "S_u_half_extents_m")
    add_json_output(ex)
    ex.set_defaults(func=cmd_explore)

    aim = add_config_parser(dev_sub, "aim", _add_aim_config_flags,
                            help="how far from the hole pi_MB may aim and still insert (the task's aim tolerance)")
    aim.add_argument("--env", action="append", metavar="FIELD=VALUE", default=None,
                     help="change one PegInHoleConfig field on top of --task (AimConfig.env_changes), a task field "
                          "too, e.g. impedance.stiffness_n_per_m=6000,6000,3000; repeat for more (default: none)")
    add_json_output(aim)
    aim.set_defaults(func=cmd_aim)

    from guapo_robosuite.experiments.calibration import SCRIPTED_ROWS

    cal = dev_sub.add_parser("calibrate", help="the four scripted rows of Table I on candidate tasks, against the paper")
    cal.add_argument("--candidates", required=True, help="JSON list of {name, task, fields[, noise_std_m]}")
    cal.add_argument("--out", required=True, help="folder for calibration.json and calibration.md (resumable)")
    cal.add_argument("--trials", type=positive_int, default=10, help="trials per seed and row")
    cal.add_argument("--seeds", type=positive_int, default=1, help="seeds: --seed-base, --seed-base + 1, ...")
    cal.add_argument("--seed-base", type=seed_int, default=500,
                     help="first seed: 500 (training side) to search; 10000, the study's evaluation seeds, to confirm")
    cal.add_argument("--rows", nargs="+", choices=list(SCRIPTED_ROWS), default=list(SCRIPTED_ROWS), help="rows to run")
    add_progress_flag(cal)
    cal.set_defaults(func=cmd_calibrate)

    bench = dev_sub.add_parser("bench", help="speed benchmarks, with ratios against a baseline measured in the same run")
    bench_sub = bench.add_subparsers(dest="bench_command", required=True, metavar="BENCH", parser_class=Parser)
    be = bench_sub.add_parser("env", help="PegInHole steps/s with the wrist camera vs stock robosuite Lift")
    be.add_argument("--steps", type=positive_int, default=300, help="timed steps per env")
    be.add_argument("--seed", type=seed_int, default=0, help="env seed")
    add_json_output(be)
    be.add_argument("--skip-stock-path", action="store_true", help="skip PegInHole on robosuite's own control/render")
    be.set_defaults(func=cmd_bench_env)
    bt = bench_sub.add_parser("train", help="GUAPO training steps/s and time split vs the naive SB3 pipeline")
    bt.add_argument("--steps", type=positive_int, default=2000, help="GUAPO training steps")
    bt.add_argument("--seed", type=seed_int, default=0, help="training seed")
    add_json_output(bt)
    bt.add_argument("--skip-naive", action="store_true", help="skip the naive pipeline")
    bt.add_argument("--naive-steps", type=positive_int, default=None,
                    help="the naive pipeline's env steps (default: min(STEPS, 200))")
    bt.add_argument("--learning-starts", type=non_negative_int, default=None,
                    help="warm-up steps without updates, both pipelines (default: min(1000, STEPS // 10))")
    describe_default(bt.add_argument("--update-reps", type=non_negative_int, default=None,
                                     help="updates per block of the SB3-vs-fast update benchmark, 0 to skip it"),
                     lambda: _bench_train_default("update_reps"))
    bt.add_argument("--method", choices=("guapo", "sac", "residual"), default="guapo",
                    help="the trainer's method (default: guapo)")
    bt.set_defaults(func=cmd_bench_train)

    fz = dev_sub.add_parser("fuzz", help="flip bytes among the metadata of artefacts; count crashes, hangs, tracebacks "
                                         "and silently changed contents (each trial a forked child)")
    fz.add_argument("--demos", help="a demo file of `guapo collect` (default: none)")
    fz.add_argument("--vae", help="a beta-VAE checkpoint of `guapo train-vae` (default: none)")
    fz.add_argument("--checkpoint", help="a `guapo train` run folder or checkpoint folder: flips its policy.pt, "
                                         "optim.pt, replay.npz and meta.json (default: none)")
    fz.add_argument("--demo-flips", type=positive_int, default=1000, help="trials on the demo file")
    fz.add_argument("--checkpoint-flips", type=positive_int, default=100, help="trials on each checkpoint file")
    fz.add_argument("--seed", type=seed_int, default=0, help="seed of the flipped offsets and values")
    fz.add_argument("--timeout", type=float, default=60.0, help="seconds a trial may take before it counts as a hang")
    add_json_output(fz)
    fz.set_defaults(func=cmd_fuzz)


__all__ = ["add_dev"]
