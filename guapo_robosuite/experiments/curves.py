"""Fig. 4 of the paper: the learned methods' training curves (``curves.png``), from ``guapo train``'s progress.csv.

Per training iteration i and method, the curve is the mean over seeds of the iteration's training success rate and
of its mean steps to completion (successful episodes only), with the band of its Student-t 95 % confidence interval
(:func:`guapo_robosuite.experiments.statistics.band`); a band is drawn clipped to the range the metric can take
(:func:`~guapo_robosuite.experiments.reporting.metric_range`), and returned unclipped for the JSON report. A method's
seeds are drawn to the last iteration all of them reached: a mean past a shorter run would be over fewer seeds than
its legend says (its series says how far the longest went, ``iterations_longest_run``).
"""

from __future__ import annotations

import csv
import io
import math
from collections.abc import Mapping, Sequence
from typing import Any

from guapo_robosuite.errors import ConfigError, DataFileError
from guapo_robosuite.experiments.reporting import DISPLAY_NAMES, metric_range, row_order
from guapo_robosuite.experiments.rows import VARIANTS
from guapo_robosuite.experiments.statistics import band
from guapo_robosuite.io.atomic import atomic_write_bytes
from guapo_robosuite.methods import LEARNED_METHODS
from guapo_robosuite.methods import LINE_COLORS as REGISTRY_LINE_COLORS


def _num(v: Any) -> float | None:
    """A progress.csv cell as a finite number, None where it is empty or not finite."""
    if v is None or v == "":
        return None
    x = float(v)
    return x if math.isfinite(x) else None


def drawn_band(b: Mapping[str, Sequence[float | None]], key: str, horizon: int | None) -> tuple[list[float], list[float]]:
    """The (lo, hi) of band ``b`` of metric ``key`` as drawn: clipped to the metric's range, NaN where missing.

    A Student-t band over few seeds can leave the range a metric can take: a success rate lies in [0, 1], a step
    count in [0, horizon] ([0, ∞) when ``horizon`` is None). The plot never shows the impossible part.
    """
    low, top = metric_range(key, horizon)

    def clip(values: Sequence[float | None]) -> list[float]:
        return [math.nan if v is None else min(max(v, low), top) for v in values]

    return clip(b["lo"]), clip(b["hi"])


#: The line colour of each paper row and named variant; any other row takes the next of the tab10 colours that no
#: row has fixed.
LINE_COLORS: dict[str, str] = {**REGISTRY_LINE_COLORS, **{name: v.line_color for name, v in VARIANTS.items()}}
_PALETTE = tuple(c for c in ("tab:brown", "tab:pink", "tab:olive", "tab:cyan", "tab:gray", "gold", "teal", "navy")
                 if c not in LINE_COLORS.values())


def line_colors(methods: Sequence[str]) -> dict[str, str]:
    """A colour per row: the fixed one where :data:`LINE_COLORS` names it, else the next palette colour (none of
    them fixed ones), so that the colours are distinct for up to ``len(_PALETTE)`` such rows."""
    others = [m for m in methods if m not in LINE_COLORS]
    return {m: LINE_COLORS[m] if m in LINE_COLORS else _PALETTE[others.index(m) % len(_PALETTE)] for m in methods}


def write_curves(
    out: Any, curves: Mapping[str, Sequence[Sequence[Mapping[str, Any]]]], title: str = "", filename: str = "curves.png",
    horizon: int | None = None,
) -> dict[str, Any]:
    """``out/filename``: training success rate and steps to completion per iteration (Fig. 4), bands across seeds.

    ``curves[method]`` is one list of progress.csv rows per seed, cut to the shortest (module docstring);
    ``horizon`` (steps per episode), when given, bounds the drawn steps band from above. Returns the plotted series
    (mean, lo, hi per iteration, unclipped) for the JSON report, with ``iterations_longest_run`` where a method's runs
    differ in length.
    """
    from pathlib import Path

    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(10, 4), dpi=100)
    FigureCanvasAgg(fig)
    axes = fig.subplots(1, 2)
    series: dict[str, Any] = {}
    methods = row_order(curves, LEARNED_METHODS)
    colors = line_colors(methods)
    for method in methods:
        runs = curves.get(method, [])
        if not runs:
            continue
        series[method] = {}
        common, longest = min(map(len, runs)), max(map(len, runs))
        if common < longest:
            runs = [rows[:common] for rows in runs]
            series[method]["iterations_longest_run"] = longest
        for ax, key in zip(axes, ("success", "steps_to_success")):
            b = band([[_num(r.get(key)) for r in rows] for rows in runs])
            series[method][key] = b
            its = list(range(1, len(b["mean"]) + 1))
            mean = [math.nan if v is None else v for v in b["mean"]]
            lo, hi = drawn_band(b, key, horizon)
            color = colors[method]
            ax.plot(its, mean, marker="o", ms=3, color=color, label=f"{DISPLAY_NAMES[method]} ({len(runs)} seed(s))")
            if len(runs) > 1:
                ax.fill_between(its, lo, hi, color=color, alpha=0.2, linewidth=0)
    n_its = max((len(m["success"]["mean"]) for m in series.values()), default=1)
    any_steps = any(v is not None for m in series.values() for v in m["steps_to_success"]["mean"])
    if not any_steps:
        axes[1].text(0.5, 0.5, "no successful training episode", ha="center", va="center",
                     transform=axes[1].transAxes, color="0.4")
        axes[1].set_ylim(0, horizon if horizon else 1)  # an empty panel keeps the steps scale, not matplotlib's ±0.05
    axes[0].set_ylabel("training success rate")
    axes[0].set_ylim(-0.05, 1.05)
    axes[1].set_ylabel("steps to completion (successful episodes)")
    from matplotlib.ticker import MaxNLocator

    for ax in axes:
        ax.set_xlim(0.5, n_its + 0.5)
        ax.xaxis.set_major_locator(MaxNLocator(integer=True))
        ax.set_xlabel("training iteration")
        ax.grid(alpha=0.3)
    if series:
        axes[0].legend(loc="upper left", fontsize=8)
    fig.suptitle(title or "Training curves (Fig. 4): mean over seeds, band: 95% CI")
    fig.tight_layout()
    buf = io.BytesIO()
    fig.savefig(buf, format="png")
    atomic_write_bytes(Path(out) / filename, buf.getvalue())
    return series


def read_progress(path: Any) -> list[dict[str, Any]]:
    """The rows of a ``guapo train`` progress.csv, with numbers, booleans and None (empty cells) parsed."""
    from pathlib import Path

    def num(v: str) -> Any:
        if v == "":
            return None
        if v in ("True", "False"):
            return v == "True"
        try:
            return int(v)
        except ValueError:
            return float(v)

    try:
        with open(Path(path), newline="") as f:
            return [{k: num(v) for k, v in row.items()} for row in csv.DictReader(f)]
    except (OSError, ValueError, csv.Error) as exc:
        raise DataFileError(f"{str(path)!r}: not a readable progress.csv: {exc}") from exc


def plot_runs(run_dirs: Sequence[Any], out_png: Any, title: str = "") -> dict[str, Any]:
    """Fig. 4 from ``guapo train`` run folders: runs of the same method are seeds of one band.

    The method of each run is read from its latest checkpoint's metadata. Returns the plotted series.
    """
    from pathlib import Path

    from guapo_robosuite.sac.checkpoint import read_meta, resolve_checkpoint

    if not run_dirs:
        raise ConfigError("run_dirs must name at least one `guapo train` output folder")
    curves: dict[str, list[list[dict[str, Any]]]] = {}
    horizons: list[int] = []
    for run in map(Path, run_dirs):
        meta = read_meta(resolve_checkpoint(run))
        method = str(meta.get("method"))
        if method not in LEARNED_METHODS:
            raise DataFileError(f"{str(run)!r}: checkpoint method {method!r} is not one of {LEARNED_METHODS}")
        horizon = meta["config"].get("horizon")
        if isinstance(horizon, int) and not isinstance(horizon, bool):
            horizons.append(horizon)
        curves.setdefault(method, []).append(read_progress(run / "progress.csv"))
    out = Path(out_png)
    if out.suffix.lower() != ".png":
        raise ConfigError(f"out_png must end in .png, got {str(out_png)!r}")
    out.parent.mkdir(parents=True, exist_ok=True)
    return write_curves(out.parent, curves, title or "Training curves (Fig. 4)", filename=out.name,
                        horizon=max(horizons, default=None))

