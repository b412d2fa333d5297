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


def cmd_evaluate(args: argparse.Namespace) -> int:
    from guapo_robosuite.experiments.evaluation import evaluate, format_table
    from guapo_robosuite.fileio import atomic_write_json, check_output_path

    if args.json:
        check_output_path(args.json, args.force)
    result = evaluate(
        args.method, trials=args.trials, seed=args.seed, progress=not args.no_progress, detector=args.detector
    )
    print(format_table([result]))
    if args.json:
        atomic_write_json(args.json, result)
        print(f"wrote {args.json}")
    return 0


def cmd_evaluate_perception(args: argparse.Namespace) -> int:
    from guapo_robosuite.experiments.perception_evaluation import evaluate_perception
    from guapo_robosuite.fileio import atomic_write_json, check_output_path

    for path in (args.json, args.figure):
        if path:
            check_output_path(path, args.force)
    result = evaluate_perception(
        args.detector, trials=args.trials, seed=args.seed, figure=args.figure, progress=not args.no_progress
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


def cmd_bench_env(args: argparse.Namespace) -> int:
    from guapo_robosuite.experiments.benchmarks import bench_env, format_env_bench
    from guapo_robosuite.fileio import atomic_write_json, check_output_path

    if args.json:
        check_output_path(args.json, args.force)
    results = bench_env(steps=args.steps, seed=args.seed, include_stock_path=not args.skip_stock_path)
    print(format_env_bench(results))
    if args.json:
        atomic_write_json(args.json, results)
        print(f"wrote {args.json}")
    return 0


def build_parser() -> argparse.ArgumentParser:
    from guapo_robosuite.experiments.evaluation import METHODS
    from guapo_robosuite.perception.perceive import DETECTORS

    parser = argparse.ArgumentParser(prog="guapo", description="GUAPO on robosuite: evaluate, benchmark, reproduce.")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")

    ev = sub.add_parser("evaluate", help="evaluate a method on PegInHole and print Table I's metrics")
    ev.add_argument("--method", required=True, choices=sorted(METHODS), help="the method to evaluate")
    ev.add_argument("--trials", type=_positive_int, default=30, help="number of trials (default 30)")
    ev.add_argument("--seed", type=_non_negative_int, default=0, help="evaluation seed (default 0)")
    ev.add_argument("--json", help="write the results as JSON to this path")
    ev.add_argument("--force", action="store_true", help="overwrite an existing --json file")
    ev.add_argument("--detector", choices=DETECTORS, default="simulated", help="perception for the *-dope methods")
    ev.add_argument("--no-progress", action="store_true", help="hide the progress bar")
    ev.set_defaults(func=cmd_evaluate)

    ep = sub.add_parser("evaluate-perception", help="calibrate a detector: hole error, coverage of S_u, volume ratio")
    ep.add_argument("--detector", choices=DETECTORS, default="simulated")
    ep.add_argument("--trials", type=_positive_int, default=200, help="number of box poses (default 200)")
    ep.add_argument("--seed", type=_non_negative_int, default=0)
    ep.add_argument("--json", help="write the results as JSON to this path")
    ep.add_argument("--figure", help="write a Fig. 2a-like PNG of the first trial to this path")
    ep.add_argument("--force", action="store_true", help="overwrite existing output files")
    ep.add_argument("--no-progress", action="store_true", help="hide the progress bar")
    ep.set_defaults(func=cmd_evaluate_perception)

    bench = sub.add_parser("bench", help="speed benchmarks, with ratios against a baseline measured in the same run")
    bench_sub = bench.add_subparsers(dest="bench_command", required=True, metavar="BENCH")
    be = bench_sub.add_parser("env", help="PegInHole steps/s with the wrist camera vs stock robosuite Lift")
    be.add_argument("--steps", type=_positive_int, default=300, help="timed steps per env (default 300)")
    be.add_argument("--seed", type=_non_negative_int, default=0)
    be.add_argument("--json", help="write the results as JSON to this path")
    be.add_argument("--force", action="store_true", help="overwrite an existing --json file")
    be.add_argument("--skip-stock-path", action="store_true", help="skip PegInHole on robosuite's own control/render")
    be.set_defaults(func=cmd_bench_env)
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
