"""``guapo collect``: the β-VAE's off-line data, scripted demos as a robomimic-layout HDF5 file (§IV-C)."""

from __future__ import annotations

import argparse
import sys
from typing import Any

from guapo_robosuite.cli.parsing import default_from, non_negative_int, positive_int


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


def add_collect(sub: Any) -> None:
    """Add ``guapo collect`` to the subcommands ``sub``."""
    co = sub.add_parser("collect", help="collect scripted demos (wrist images, proprioception, states) as robomimic HDF5")
    co.add_argument("--episodes", type=positive_int, required=True, help="number of demos the file should hold")
    co.add_argument("--out", required=True, help="the .hdf5 file to write")
    co.add_argument("--resume", action="store_true", help="append to an existing file (after an interruption)")
    co.add_argument("--seed", type=non_negative_int, default=None,
                    help="collection seed (default: 0, or with --resume the file's)")
    default_from(co.add_argument("--horizon", type=positive_int, default=None, help="steps per demo"),
                  "guapo_robosuite.demos.collection", "CollectionConfig", "horizon")
    co.set_defaults(func=cmd_collect)


__all__ = ["add_collect"]
