"""``rl_paths.png``: the traced tip paths of evaluation trials (``tip_path``, :mod:`~.trial_trace`) around the hole.

One row of panels per learned row with traced trials, two panels per evaluation setting: the top view (x, y in mm
relative to the hole opening's centre, world axes) with the hole's square opening (side ``hole_width_mm``, turned by
the box yaw), its chamfered top edge (dashed) and the square the tip's centre can reach inside it (dotted: side
hole_width − 2 peg_radius, the play), and the side view (the tip's lateral distance √(x² + y²) from the hole's axis
against its height z above the opening, mm), with the box top (z = 0), the chamfer and the wall at half the hole's
width; an inset of the top view spans ±:data:`ZOOM_MM` around the axis, where the play shows. Each step is a segment from the tip before it to the tip after it, red where π_RL chose the action and blue
where π_MB did; a cross marks the last point of a failed trial, a dot that of a success. The views span
±:data:`VIEW_MM`: the approach from far away leaves the frame.
"""

from __future__ import annotations

import io
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from guapo_robosuite.experiments.trial_trace import path_points
from guapo_robosuite.io.atomic import atomic_write_bytes

#: Half the span of each view, mm.
VIEW_MM = 50.0
#: Half the span of the top view's inset around the hole's axis, mm (the play of the paper tier is 2 mm per side).
ZOOM_MM = 5.0
#: The tick marks of the views, mm (fixed: a locator per panel measured every label, a third of the figure's time).
TICKS_MM = (-VIEW_MM, -VIEW_MM / 2, 0.0, VIEW_MM / 2, VIEW_MM)
#: The colours of the steps π_RL and π_MB chose.
RL_COLOR, MB_COLOR = "tab:red", "tab:blue"

#: ``{row: {setting: [the traced trials' records (with ``tip_path``)]}}``.
Paths = Mapping[str, Mapping[str, Sequence[Mapping[str, Any]]]]


def first_seed_paths(data: Mapping[str, Mapping[str, Sequence[Mapping[str, Any] | None]]]) -> dict[str, dict[str, list[
        dict[str, Any]]]]:
    """The trials with a ``tip_path`` of each row's first seed, per setting (``data[row][setting][seed]``: an
    evaluation result or None); rows and settings without any are left out."""
    out: dict[str, dict[str, list[dict[str, Any]]]] = {}
    for row, by_setting in data.items():
        for setting, results in by_setting.items():
            first = results[0] if results else None
            traced = [e for e in (first or {}).get("episodes") or [] if e.get("tip_path")]
            if traced:
                out.setdefault(row, {})[setting] = traced
    return out


def _square(side: float, yaw: float) -> np.ndarray:
    """The closed outline (5, 2) of a square of ``side`` centred at the origin, turned by ``yaw`` (radians)."""
    h = side / 2
    corners = np.array([[-h, -h], [h, -h], [h, h], [-h, h], [-h, -h]])
    c, s = np.cos(yaw), np.sin(yaw)
    return corners @ np.array([[c, s], [-s, c]])


def _draw_path(top: Any, zoom: Any, side: Any, trial: Mapping[str, Any]) -> None:
    from matplotlib.collections import LineCollection

    path = trial["tip_path"]
    p = path_points(path)  # (steps + 1, 3) mm
    rl = np.array([c == "1" for c in path["rl"]], dtype=bool)  # (steps,)
    lateral = np.hypot(p[:, 0], p[:, 1])
    colors = np.where(rl, RL_COLOR, MB_COLOR)
    for ax, xy in ((top, p[:, :2]), (zoom, p[:, :2]), (side, np.stack([lateral, p[:, 2]], axis=1))):
        if len(xy) > 1:
            ax.add_collection(LineCollection(np.stack([xy[:-1], xy[1:]], axis=1), colors=colors, linewidths=0.9,
                                             alpha=0.8))
        ax.plot(*xy[-1], marker="o" if trial.get("success") else "x", color="k", markersize=4)


def _draw_hole(top: Any, zoom: Any, side: Any, geometry: Mapping[str, Any]) -> None:
    w, c = float(geometry["hole_width_mm"]), float(geometry["chamfer_mm"])
    r, yaw = float(geometry["peg_radius_mm"]), float(geometry["box_yaw_rad"])
    for ax in (top, zoom):
        ax.plot(*_square(w, yaw).T, color="k", linewidth=1.0)
        if c > 0:
            ax.plot(*_square(w + 2 * c, yaw).T, color="k", linewidth=0.6, linestyle="--")
        ax.plot(*_square(w - 2 * r, yaw).T, color="tab:green", linewidth=0.8, linestyle=":")
    side.plot([w / 2 + c, VIEW_MM], [0.0, 0.0], color="k", linewidth=1.0)  # the box top
    side.plot([w / 2 + c, w / 2, w / 2], [0.0, -c, -VIEW_MM], color="k", linewidth=1.0)  # chamfer, then the wall
    side.axvline(w / 2 - r, color="tab:green", linewidth=0.8, linestyle=":")


def write_rl_paths(out: str | Path, paths: Paths, settings: Sequence[str]) -> None:
    """Write the PNG ``out`` (module docstring) of ``paths`` (:func:`first_seed_paths`), one column pair per setting
    in ``settings``; without any traced trial it says so."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure
    from matplotlib.lines import Line2D

    rows = [r for r in paths if paths[r]]
    n_rows, n_cols = max(len(rows), 1), 2 * len(settings)
    fig = Figure(figsize=(2.3 * n_cols, 2.4 * n_rows + 0.6), dpi=80)  # inches
    FigureCanvasAgg(fig)
    if not rows:
        fig.text(0.5, 0.5, "no traced tip paths in these records", ha="center", va="center")
    else:
        axes = np.asarray(fig.subplots(n_rows, n_cols, squeeze=False))
        for i, row in enumerate(rows):
            for j, setting in enumerate(settings):
                top, side = axes[i, 2 * j], axes[i, 2 * j + 1]
                trials = paths[row].get(setting, [])
                if trials:
                    zoom = top.inset_axes((0.64, 0.64, 0.35, 0.35))
                    for trial in trials:
                        _draw_path(top, zoom, side, trial)
                    _draw_hole(top, zoom, side, trials[0]["tip_path"])
                    zoom.set(xlim=(-ZOOM_MM, ZOOM_MM), ylim=(-ZOOM_MM, ZOOM_MM), aspect="equal", xticks=[], yticks=[])
                top.set(xlim=(-VIEW_MM, VIEW_MM), ylim=(-VIEW_MM, VIEW_MM), aspect="equal", xticks=TICKS_MM,
                        yticks=TICKS_MM)
                side.set(xlim=(0.0, VIEW_MM), ylim=(-VIEW_MM, VIEW_MM), xticks=TICKS_MM[2:], yticks=TICKS_MM)
                top.set_title(f"{row}, {setting}: top (x, y mm)" if trials else f"{row}, {setting}: none",
                              fontsize=7)
                side.set_title("side (lateral, z mm)", fontsize=7)
                for ax in (top, side):
                    ax.tick_params(labelsize=6)
        handles = [Line2D([], [], color=RL_COLOR, label="π_RL step"), Line2D([], [], color=MB_COLOR, label="π_MB step"),
                   Line2D([], [], color="tab:green", linestyle=":", label="tip centre's play")]
        fig.legend(handles=handles, loc="lower center", ncol=3, fontsize=7)
    height = 2.4 * n_rows + 0.6  # inches: fixed margins (tight_layout measured every label: 1.5 s a figure)
    fig.subplots_adjust(left=0.45 / (2.3 * n_cols), right=0.99, bottom=0.75 / height, top=1.0 - 0.3 / height,
                        wspace=0.45, hspace=0.5)
    buf = io.BytesIO()
    fig.savefig(buf, format="png")
    atomic_write_bytes(Path(out), buf.getvalue())


__all__ = ["MB_COLOR", "RL_COLOR", "VIEW_MM", "ZOOM_MM", "Paths", "first_seed_paths", "write_rl_paths"]
