"""``guapo collect``: the β-VAE's off-line data, scripted demos as a robomimic-layout HDF5 file (§IV-C)."""

from __future__ import annotations

import argparse
import sys
from typing import Any

from guapo_robosuite.cli.parsing import (
    add_config_parser,
    add_progress_flag,
    add_task_flag,
    positive_int,
    seed_int,
    show_progress,
)

#: The CollectionConfig fields `guapo collect` has a flag for (the flag is the field's name, see
#: guapo_robosuite.config.flag_of); every other field keeps its declared default.
COLLECT_FLAGS: tuple[str, ...] = ("horizon",)


def _add_collection_config_flags(parser: argparse.ArgumentParser) -> dict[str, str]:
    from guapo_robosuite.config import add_arguments
    from guapo_robosuite.demos.scripted_policy import CollectionConfig

    return add_arguments(parser, CollectionConfig, COLLECT_FLAGS)


def cmd_collect(args: argparse.Namespace) -> int:
    from guapo_robosuite.config import from_args
    from guapo_robosuite.demos.collection import CollectionInterrupted, collect
    from guapo_robosuite.demos.scripted_policy import CollectionConfig

    config = from_args(args, CollectionConfig, COLLECT_FLAGS)  # (refuses a bad value, naming the flag)
    # The flags set the env's horizon; the policy mixture is the default one, or with --resume the file's.
    try:
        summary = collect(args.episodes, args.out, seed=args.seed, resume=args.resume,
                          env_kwargs={"horizon": config.horizon, **({} if args.task is None else {"task": args.task})},
                          progress=show_progress(args))
    except CollectionInterrupted as exc:
        print(f"guapo collect: interrupted; {args.out} holds {exc.summary.get('total_demos')} finished demos "
              f"(rerun with --resume to continue)", file=sys.stderr)
        return 130
    if not summary["collected"]:  # --resume on a finished file
        print(f"{args.out}: finished already, {summary['total_demos']} demos (--episodes {args.episodes}); "
              f"nothing to collect")
        return 0
    print(
        f"{args.out}: {summary['total_demos']} demos, {summary['total_samples']} frames, "
        f"success rate {summary['success_rate']:.2f}, {summary['frames_per_s']:.0f} frames/s"
    )
    return 0


def add_collect(sub: Any) -> None:
    """Add ``guapo collect`` to the subcommands ``sub`` (its config flags are added when it is first parsed)."""
    # --horizon ...: flags, defaults and help from CollectionConfig's declarations, added when `collect` is parsed
    # or its help shown (guapo_robosuite.config.add_arguments)
    co = add_config_parser(sub, "collect", _add_collection_config_flags,
                           help="collect scripted demos (wrist images, proprioception, states) as robomimic HDF5")
    co.add_argument("--episodes", type=positive_int, required=True, help="number of demos the file should hold")
    co.add_argument("--out", required=True, help="the .hdf5 file to write")
    co.add_argument("--resume", action="store_true", help="append to an existing file (after an interruption)")
    add_task_flag(co, "the default task ({default}); with --resume it must be the file's")
    co.add_argument("--seed", type=seed_int, default=None,
                    help="collection seed (default: 0, or with --resume the file's)")
    add_progress_flag(co)
    co.set_defaults(func=cmd_collect)


__all__ = ["COLLECT_FLAGS", "add_collect"]
