"""``guapo reproduce``: the whole study (§V; :mod:`guapo_robosuite.experiments.study`)."""

from __future__ import annotations

import argparse
import contextlib
import json
import sys
from pathlib import Path
from typing import Any

from guapo_robosuite.cli.parsing import add_progress_flag, add_task_flag, positive_int, show_progress


def cmd_reproduce(args: argparse.Namespace) -> int:
    from guapo_robosuite.config import apply_overrides
    from guapo_robosuite.experiments.study import get_preset, reproduce, summary_lines

    preset = apply_overrides(get_preset(args.preset), args.set or ())
    if args.vae_source is not None:
        preset = preset.replace(vae_source=args.vae_source)
    try:
        result = reproduce(preset, args.seeds, args.out, detector=args.detector, ray_address=args.ray_address,
                           workers=args.workers, progress=show_progress(args), report_only=args.report_only,
                           variants=tuple(args.variant or ()), task=args.task, methods=args.methods)
    except KeyboardInterrupt:
        print(f"guapo reproduce: interrupted; {interrupted_study(args.out)} (rerun the same command to resume: each "
              "unfinished training continues from its last checkpoint)", file=sys.stderr)
        return 130
    print("\n".join(summary_lines(result)))
    return 1 if result["failed"] else 0


def interrupted_study(out: str | Path) -> str:
    """What an interrupted study left in ``out``: its finished jobs' records (``jobs/``) and the tables the driver
    writes from them as it stops."""
    from guapo_robosuite.experiments.study.plan import JOBS_DIR

    done = 0
    for path in (Path(out) / JOBS_DIR).glob("*.json"):  # a failed job's record is kept too: count the finished ones
        with contextlib.suppress(OSError, ValueError):
            done += json.loads(path.read_text()).get("status") == "ok"
    return f"{out} keeps the records of its {done} finished job{'s' if done != 1 else ''} and their tables"


def add_reproduce(sub: Any) -> None:
    """Add ``guapo reproduce`` to the subcommands ``sub``."""
    from guapo_robosuite.environments.perception import DETECTORS
    from guapo_robosuite.experiments.rows import VARIANTS
    from guapo_robosuite.experiments.study import PRESETS
    from guapo_robosuite.methods import ALL_METHODS

    rp = sub.add_parser("reproduce", help="the whole study: Table I, Fig. 4, generalisation, videos, manifest")
    rp.add_argument("--preset", choices=sorted(PRESETS), required=True, help="quick: <= 10 min on 2 cores; paper: the paper's budget")
    rp.add_argument("--vae-source", choices=("train", "shipped", "auto"), default=None,
                    help="the β-VAE: train it as the preset says, use the encoder shipped with the package (for "
                         "a second study, e.g. --detector learned, that should not train the same encoder again; "
                         "refused on another task's images), or auto: the shipped one made by the preset's recipe on "
                         "the study's task, else train (default: the preset's)")
    rp.add_argument("--seeds", type=positive_int, default=1, help="training seeds per learned method")
    rp.add_argument("--out", required=True, help="study folder (a rerun with the same folder resumes)")
    rp.add_argument("--detector", choices=DETECTORS, default="simulated",
                    help="perception of every method that perceives, in training and evaluation alike")
    rp.add_argument("--ray-address", default=None,
                    help="run the jobs on a Ray cluster (ADDR or auto; default: none, local processes)")
    rp.add_argument("--workers", type=positive_int, default=2, help="local worker processes")
    own = ", ".join(f"{name}: {p.train.task}" for name, p in sorted(PRESETS.items()))
    add_task_flag(rp, f"the folder's own task; for a new folder the preset's ({own})")
    add_progress_flag(rp)
    rp.add_argument("--report-only", action="store_true",
                    help="run nothing: rebuild the tables and curves from the job records finished so far "
                         "(the trained files under runs/ are not needed)")
    rp.add_argument("--variant", action="append", choices=sorted(VARIANTS), metavar="NAME",
                    help="add a learned row trained with a named config change, once per row ("
                         + "; ".join(f"{name}: {VARIANTS[name].display_name}" for name in sorted(VARIANTS))
                         + "); default: none")
    rp.add_argument("--methods", nargs="+", choices=ALL_METHODS, metavar="NAME", default=None,
                    help=f"run and report only these rows of Table I ({', '.join(ALL_METHODS)}); rows may be added "
                         "to the folder later (default: all seven)")
    rp.add_argument("--set", action="append", metavar="FIELD=VALUE", default=None,
                    help="change one field of the preset, by its dotted path (train.iterations=120, eval_trials=40, "
                         "train.sac.batch_size=128; a tuple as a,b); repeat for more. A changed preset is a "
                         "different study: it needs its own folder (default: none)")
    rp.set_defaults(func=cmd_reproduce)


__all__ = ["add_reproduce"]
