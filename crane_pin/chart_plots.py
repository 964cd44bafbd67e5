"""Figures of a load chart (``crane-pin chart``): the rated load over outreach and the static load of each drive.

``load_chart.png``: the rated load [kg] over the outreach radius [m], one colour per value of the grid's other axes
(the legend names them with units, joint angles in degrees). A curve's points are joined in order of outreach: a
luffing sweep passes each radius twice (boom low and boom high), so the grid sequence is cut where the radius turns
back into its monotone branches (:func:`outreach_branches`), each drawn sorted by radius, the branch's range of the
first grid axis in its legend entry (the first branch solid, the next dashed, alternating). The governing limit of
the rating at each point, the CSV's ``limit`` column, is drawn on the curve: a marker shape per limit
(:func:`limit_markers`: a filled circle for tipping, the rated load ``tipping_factor x tipping load``; a square,
triangle, ... for the capacity of each drive), explained in a legend of its own; a point that nothing limits (rated
load inf) is not drawn. Each branch's line has the gid ``rated:<curve>:<branch>``, each set of limit markers
``limit:<limit>:<curve>:<branch>`` (the figure's objects, read back in tests/test_chart_plots.py).

``load_<drive>.png``: the drive's static load [N or N m] without payload and with the largest payload of the tables,
a line over the first grid axis for a one-axis grid, else a heat map over the first two (further axes at their
first value, named in the title). Revolute grid joints are in degrees on every axis.

Figures are drawn on matplotlib's Agg canvas without pyplot (no display, no global figure registry) and written
atomically.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
from matplotlib.figure import Figure
from matplotlib.lines import Line2D

from crane_pin.results import atomic_output

if TYPE_CHECKING:
    from crane_pin.charts import LoadChart

__all__ = ["axis_scale", "chart_figures", "limit_markers", "outreach_branches", "write_chart_figures", "DPI",
           "TIPPING_MARKER"]

DPI = 110  # [dots/in]
TIPPING_MARKER = "o"
OUTREACH_TOL = 1e-6  # [m] a smaller change of radius is round-off (a slewing sweep keeps the radius), not a turn
DRIVE_MARKERS = ("s", "^", "D", "v", "P", "X", "<", ">", "h", "*")  # one per drive with a capacity, scenario order


def axis_scale(chart: LoadChart, joint: str) -> tuple[float, str]:
    """The factor from a grid joint's value to its plotted value, and the plotted unit: revolute [deg], else [m].

    A grid joint is a drive (charts._check_axes): its load unit says its type ("N m": revolute, "N": prismatic).
    """
    unit = chart.drive_units[chart.drive_names.index(joint)]
    return (180.0 / math.pi, "deg") if unit == "N m" else (1.0, "m")


def _value_label(chart: LoadChart, joint: str, value: float) -> str:
    scale, unit = axis_scale(chart, joint)
    return f"{joint} = {value * scale:.4g} {unit}"


def limit_markers(chart: LoadChart) -> dict[str, str]:
    """The marker of each governing limit: ``"tipping"`` and ``"drive <joint>"`` for every drive (scenario order)."""
    markers = {"tipping": TIPPING_MARKER}
    for k, name in enumerate(chart.drive_names):
        markers[f"drive {name}"] = DRIVE_MARKERS[k % len(DRIVE_MARKERS)]
    return markers


def _limit_label(chart: LoadChart, limit: str) -> str:
    if limit == "tipping":
        return f"tipping ({chart.tipping_factor:g} x tipping load, {chart.supports} supports)"
    joint = limit.removeprefix("drive ")
    unit = chart.drive_units[chart.drive_names.index(joint)]
    low, high = chart.capacities.get(joint, (-math.inf, math.inf))
    return f"capacity of drive {joint} ([{low:.3g}, {high:.3g}] {unit})"


def outreach_branches(radius: np.ndarray) -> list[np.ndarray]:
    """Cut a curve's points (grid order) into the runs along which the outreach is monotone.

    Args:
        radius: The outreach of the curve's points in grid order [m], shape ``(n,)``.

    Returns:
        Index arrays into ``radius``, one per branch, each sorted by outreach (ties within :data:`OUTREACH_TOL`
        keep the grid order); together they hold every index once. A point where the radius turns back belongs to
        the branch it ends; a change within :data:`OUTREACH_TOL` turns nothing.
    """
    n = len(radius)
    level = np.round(radius / OUTREACH_TOL)  # sort keys: ties within the tolerance keep the grid order
    if n < 3:
        return [np.lexsort((np.arange(n), level))]
    step = np.sign(np.diff(radius)) * (np.abs(np.diff(radius)) > OUTREACH_TOL)
    starts = [0]
    direction = 0.0
    for i, s in enumerate(step):  # s = sign(r[i+1] - r[i]); a reversal starts a branch at i + 1
        if s == 0.0:
            continue
        if direction and s != direction:
            starts.append(i + 1)
        direction = s
    bounds = [*starts, n]
    branches = []
    for a, b in zip(bounds[:-1], bounds[1:], strict=True):
        run = np.arange(a, b)
        branches.append(run[np.lexsort((run, level[run]))])
    return branches


def _rated_figure(chart: LoadChart) -> Figure:
    shape = chart.shape
    first, rest = chart.axes[0], chart.axes[1:]
    scale, unit = axis_scale(chart, first.joint)
    markers = limit_markers(chart)
    figure = Figure(figsize=(10.0, 5.0), dpi=DPI, layout="constrained")
    ax = figure.subplots()
    colours = [f"C{k % 10}" for k in range(int(np.prod(shape[1:])))]
    drawn_limits: list[str] = []
    for curve, index in enumerate(np.ndindex(*shape[1:])):
        column = (slice(None), *index)
        rated, radius, limit = chart.rated_load[column], chart.radius[column], chart.limit[column]
        name = ", ".join(_value_label(chart, axis.joint, axis.values[i]) for axis, i in zip(rest, index, strict=True))
        branches = outreach_branches(radius)
        for b, order in enumerate(branches):
            values = first.values[order] * scale
            span = f"{first.joint} {values.min():.3g}..{values.max():.3g} {unit}" if len(branches) > 1 else ""
            label = "; ".join(part for part in (name, span) if part)
            shown = np.where(np.isfinite(rated[order]), rated[order], np.nan)
            ax.plot(radius[order], shown, color=colours[curve], linewidth=1.2, label=label or None,
                    gid=f"rated:{curve}:{b}", linestyle="-" if b % 2 == 0 else "--")
            for kind, marker in markers.items():
                hit = order[limit[order] == kind]
                if hit.size == 0:
                    continue
                ax.plot(radius[hit], rated[hit], linestyle="none", marker=marker, markersize=5,
                        color=colours[curve], gid=f"limit:{kind}:{curve}:{b}")
                if kind not in drawn_limits:
                    drawn_limits.append(kind)
    ax.set_xlabel("outreach radius [m]")
    ax.set_ylabel("rated load [kg]")
    ax.set_title(f"{chart.scenario}: rated load over outreach ({first.joint} swept, tipping factor "
                 f"{chart.tipping_factor:g}, {chart.supports} supports)", fontsize="medium")
    ax.grid(True, linewidth=0.3)
    handles = [Line2D([], [], linestyle="none", marker=markers[kind], color="0.25", label=_limit_label(chart, kind))
               for kind in drawn_limits]
    if any(not str(line.get_label()).startswith("_") for line in ax.get_lines()):
        curves = ax.legend(fontsize="small", loc="upper left", bbox_to_anchor=(1.01, 1.0), title="curves")
        ax.add_artist(curves)
    if handles:
        ax.legend(handles=handles, fontsize="small", loc="lower left", bbox_to_anchor=(1.01, 0.0),
                  title="governing limit")
    return figure


def _drive_figure(chart: LoadChart, k: int) -> Figure:
    name, load_unit = chart.drive_names[k], chart.drive_units[k]
    shape, first = chart.shape, chart.axes[0]
    masses = sorted({float(chart.payloads.min()), float(chart.payloads.max())})
    figure = Figure(figsize=(5.5 * len(masses), 4.4), dpi=DPI, layout="constrained")
    axs = figure.subplots(1, len(masses), squeeze=False)[0]
    x_scale, x_unit = axis_scale(chart, first.joint)
    held = ", ".join(_value_label(chart, axis.joint, axis.values[0]) for axis in chart.axes[2:])
    for ax, mass in zip(axs, masses, strict=True):
        loads = chart.load_empty[..., k] + mass * chart.load_per_kg[..., k]
        if len(shape) == 1:
            ax.plot(first.values * x_scale, loads, gid=f"load:{name}:{mass:g}")
            ax.set_xlabel(f"{first.joint} [{x_unit}]")
            ax.set_ylabel(f"{name} static load [{load_unit}]")
        else:
            second = chart.axes[1]
            y_scale, y_unit = axis_scale(chart, second.joint)
            plane = loads.reshape(shape[0], shape[1], -1)[:, :, 0]
            mesh = ax.pcolormesh(second.values * y_scale, first.values * x_scale, plane, shading="auto",
                                 cmap="viridis")
            figure.colorbar(mesh, ax=ax, label=f"{name} static load [{load_unit}]")
            ax.set_xlabel(f"{second.joint} [{y_unit}]")
            ax.set_ylabel(f"{first.joint} [{x_unit}]")
        ax.set_title(f"{name}, payload {mass:g} kg" + (f" ({held})" if held else ""), fontsize="medium")
    return figure


def chart_figures(chart: LoadChart) -> dict[str, Figure]:
    """The chart's figures by file name: ``load_chart.png`` and ``load_<drive>.png`` per drive (module docstring)."""
    drawn = {"load_chart.png": _rated_figure(chart)}
    for k, name in enumerate(chart.drive_names):
        drawn[f"load_{name}.png"] = _drive_figure(chart, k)
    return drawn


def write_chart_figures(chart: LoadChart, folder: Path) -> list[Path]:
    """Write :func:`chart_figures` as PNG files into the existing ``folder``, each atomically; return their paths."""
    written: list[Path] = []
    for file_name, figure in chart_figures(chart).items():
        target = folder / file_name
        with atomic_output(target) as tmp:
            figure.savefig(tmp, format="png", dpi=DPI)
        written.append(target)
    return written
