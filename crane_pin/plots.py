"""Figures of a Results as PNG files: the seed's figures and one figure per kind of element.

Figures (each written only when its datasets are present in the main Results; ARCHITECTURE.md names them):

1. ``seat_acceleration.png``: ``points/seat/acceleration`` x, y, z over time (seed 001 Fig. 4a-c), with the
   ISO 2631-1 weighted r.m.s. values (:func:`seat_title`) in the title and in the legends; with ``compare``, the
   title gives every run's a_v;
2. ``trunk_cog.png``: ``bodies/trunk/com_position`` z and ``com_velocity`` z over time, the phase portrait
   (z, dz/dt) (seed 001 Fig. 5), and the vertical CoG acceleration (Fig. 4d) when ``com_acceleration`` exists;
3. ``drive_loads.png``: every ``drives/<joint>/load`` (seed 001 Fig. 6: f_dr4 [N], t_dr7 [N m]); a load within
   :data:`ROUND_OFF` of the largest drive load of all runs is drawn as zero (an idle drive's 1e-10 N m is
   rounding, not a load);
4. ``joint_friction.png``: per joint ``joints/<joint>/normal_force`` and ``joints/<joint>/friction``;
5. ``supports.png``: the vertical force F_z of every support (tires and outriggers); the title names the supports
   that lift off (F_z = 0 exactly: a unilateral support transmits nothing) with the first time they do. The
   lift-off and touch-down events of the attribute ``support_events`` are vertical lines (gid
   ``support-event:<support>:<event>``), labelled with the support and the event; the intervals where
   ``supports/<s>/contact`` says a support is off the ground are shaded in its colour. With ``stability/*``, a
   panel each for the static stability margin (log scale, the tipping limit 1 and the EN 12999 limit 1 / 0.75
   marked) and the minimum support force;
6. ``ropes.png`` (tensions), ``loops.png`` (per cut joint: the reaction force norm, the moment norm when some cut
   joint transmits a moment, and the closure residual ``loops/<name>/residual`` [m] on a log scale spanning
   :data:`LOG_DECADES` decades below its peak), ``energy.png`` (every ``energy/*``);
7. ``loads.png``: the sway of every rope, ``ropes/<name>/sway`` (its angles to the vertical in the world x-z and
   y-z planes [deg]), and the load's kinetic energy ``energy/load_kinetic`` [J] (the indicator of seed 000's
   companion paper). Each axes is titled with the peak value of each run: the peak angle of the rope to the
   vertical, theta = arctan(sqrt(tan^2 theta_xz + tan^2 theta_yz)), and the peak kinetic energy.
8. ``control.png``: a controller's commands ``control/commands/<drive>`` (zero-order held: steps), a rate drive's
   command with the speed the drive reached (``joints/<drive>/velocity``, dashed), and every sensor the controller
   read, ``control/sensors/<dataset>`` (docs/control.md).

Every Results in ``compare`` is drawn on the same axes, labelled. The unit of a joint quantity (force or torque)
is the dataset attribute ``unit`` when present, else it follows from the joint's type in the URDF text of the
attribute ``model`` (prismatic: [N], revolute: [N m]). Figures are drawn on matplotlib's Agg canvas without pyplot
(no display, no global figure registry) and written atomically.
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from matplotlib.axes import Axes
from matplotlib.figure import Figure
from matplotlib.ticker import LogFormatter

from crane_pin.comfort import comfort_dataset, seat_comfort_values
from crane_pin.errors import ResultsError
from crane_pin.metrics import peak_sway
from crane_pin.results import Results, atomic_output
from crane_pin.scenario import DEFAULT_PAYLOAD_BODY

__all__ = [
    "plot",
    "figures",
    "seat_title",
    "seat_comfort_values",
    "peak_sway",
    "lifted_off",
    "support_events",
    "EVENT_GID",
    "LOG_DECADES",
    "ROUND_OFF",
    "figure_size",
    "FIGURE_NAMES",
    "DPI",
    "FIGURE_WIDTH",
    "ROW_HEIGHT",
]

DPI = 100  # [dots/in]
FIGURE_WIDTH = 9.0  # [in]
ROW_HEIGHT = 2.25  # [in] per row of axes; with TITLE_HEIGHT exact in binary, so figsize * DPI is a whole pixel count
TITLE_HEIGHT = 0.75  # [in]
SEAT = "points/seat/acceleration"
SEAT_LOCAL = "points/seat/acceleration_local"  # in the seat's own axes (the column turns): preferred when present


def _payload_body(results: Results) -> str:
    """The payload figure's body (attribute ``payload_body``: ``[outputs] payload_body``, default ``trunk``)."""
    return str(results.attrs.get("payload_body", DEFAULT_PAYLOAD_BODY))


TRUNK = "bodies/trunk"
# a run's line style where colours name the series: 8 that can be told apart (a sweep's cases), then they repeat
_Style = str | tuple[int, tuple[int, ...]]  # a matplotlib line style: a name or (offset, dash pattern)
_LINESTYLES: tuple[_Style, ...] = (
    "-", "--", ":", "-.", (0, (5, 1)), (0, (3, 1, 1, 1, 1, 1)), (0, (1, 3)), (0, (8, 3, 2, 3)),
)
_LEGEND_INSIDE = 5  # [-] more legend entries than this go outside the axes, on the right
_LEGEND_ROWS = 12  # [-] entries per legend column beside the axes (what a row of axes holds at the small font)
LOAD_KINETIC = "energy/load_kinetic"


@dataclass(frozen=True)
class _Run:
    """One Results to draw, with its legend label and its index (its colour or line style)."""

    results: Results
    label: str
    index: int


def figure_size(rows: int) -> tuple[float, float]:
    """Size (width, height) [in] of a figure with ``rows`` rows of axes."""
    return FIGURE_WIDTH, max(rows, 1) * ROW_HEIGHT + TITLE_HEIGHT


def seat_title(results: Results) -> str:
    """The title of the seat figure: the weighted r.m.s. accelerations and their vector sum, 3 significant digits.

    Raises:
        ResultsError: The results hold no seat acceleration (or fewer than two samples).
    """
    values = seat_comfort_values(results)
    if values is None:
        raise ResultsError(
            f"{results.source}: dataset {comfort_dataset(results)!r}: needs at least two samples for ISO 2631-1 values"
        )
    return (
        "Seat acceleration, ISO 2631-1 weighted r.m.s.: "
        f"a_wx = {values['a_wx']:.3g}, a_wy = {values['a_wy']:.3g}, a_wz = {values['a_wz']:.3g}, "
        f"a_v = {values['a_v']:.3g} m/s$^2$"
    )


def _compare_seat_title(runs: Sequence[_Run], comfort: Mapping[int, Mapping[str, float] | None]) -> str:
    """The seat figure's title for several runs: every run's a_v (its a_w per axis are in the legends)."""
    values = []
    for run in runs:
        run_values = comfort[run.index]
        values.append(f"{run.label} {run_values['a_v']:.3g}" if run_values else f"{run.label} n/a")
    return f"Seat acceleration, ISO 2631-1 weighted r.m.s. a_v [m/s$^2$]: {', '.join(values)}"


def _joint_types(results: Results) -> dict[str, str]:
    """Joint name -> URDF joint type, from the model URDF text in the attributes (empty if absent or unreadable)."""
    text = results.attrs.get("model")
    if not isinstance(text, str):
        return {}
    try:
        root = ET.fromstring(text)
    except ET.ParseError:
        return {}
    return {joint.get("name", ""): joint.get("type", "") for joint in root.iter("joint")}


def _load_unit(results: Results, name: str, joint: str, joint_types: Mapping[str, str]) -> str:
    """Unit of a generalized force on a joint coordinate: the dataset's ``unit`` attribute, else from its type."""
    unit = results.dataset_attrs(name).get("unit")
    if isinstance(unit, str):
        return unit
    kind = joint_types.get(joint)
    if kind == "prismatic":
        return "N"
    if kind in ("revolute", "continuous"):
        return "N m"
    return "N or N m"


def _draw(
    ax: Axes,
    runs: Sequence[_Run],
    name: str,
    values: Callable[[np.ndarray], np.ndarray],
    *,
    series: str | None = None,
    series_index: int = 0,
    label: Callable[[_Run], str | None] | None = None,
) -> None:
    """Draw one time series of every run that has it.

    A single series per axes takes the run's colour; several series (``series`` given) take the series' colour and
    the run's line style. The legend then names each series once (the main run's line) and each run once
    (:func:`_run_styles`): series + runs entries instead of series x runs.
    """
    for run in runs:
        if name not in run.results:
            continue
        style: _Style
        if series is None:
            color, style = f"C{run.index}", "-"
            text = label(run) if label else (run.label if len(runs) > 1 else None)
        else:
            color, style = f"C{series_index % 10}", _LINESTYLES[run.index % len(_LINESTYLES)]
            text = series if run.index == 0 else f"_{series} ({run.label})"
        ax.plot(run.results.time, values(run.results[name]), color=color, linestyle=style, linewidth=0.9, label=text)


def _run_styles(ax: Axes, runs: Sequence[_Run]) -> None:
    """Legend entries for the runs' line styles of a several-series axes (empty lines: no data, no limits)."""
    if len(runs) > 1:
        for run in runs:
            ax.plot([], [], color="0.3", linestyle=_LINESTYLES[run.index % len(_LINESTYLES)], linewidth=0.9,
                    label=run.label)


def _readable_limits(ax: Axes) -> None:
    """No offset in tick labels; a nearly constant series gets a y range of +-0.1 % around its value.

    Without this, matplotlib labels a force of 1.3655719915e6 N that varies by 1e-6 N as "1e-6 + 1.365571991e6".
    """
    if ax.get_yscale() != "linear":
        return
    ax.ticklabel_format(axis="y", useOffset=False)
    data = [np.asarray(line.get_ydata(), dtype=float) for line in ax.get_lines()]
    values = np.concatenate(data) if data else np.empty(0)
    values = values[np.isfinite(values)]
    if values.size == 0:
        return
    centre, scale = 0.5 * (values.max() + values.min()), float(np.max(np.abs(values)))
    if scale > 0.0 and values.max() - values.min() < 1e-6 * scale:
        ax.set_ylim(centre - 1e-3 * scale, centre + 1e-3 * scale)


def _finish(fig: Figure, axes: Iterable[Axes], title: str) -> Figure:
    """Grid, legends where there are labels, time labels on the bottom row, the title."""
    for ax in axes:
        ax.grid(True, linewidth=0.3)
        _readable_limits(ax)
        entries = sum(not str(line.get_label()).startswith("_") for line in ax.get_lines())
        if entries > _LEGEND_INSIDE:  # beside the axes, in columns of at most _LEGEND_ROWS entries
            ax.legend(fontsize="small", loc="center left", bbox_to_anchor=(1.0, 0.5),
                      ncols=math.ceil(entries / _LEGEND_ROWS))
        elif entries:
            ax.legend(fontsize="small", loc="best")
    fig.suptitle(title, fontsize="medium")
    return fig


def _component(index: int) -> Callable[[np.ndarray], np.ndarray]:
    """Column ``index`` of a ``(n, k)`` time series."""
    return lambda values: values[:, index]


def _label_time(axes: np.ndarray) -> None:
    """Time label and tick labels on the lowest visible axes of each column of a shared-x grid."""
    for col in range(axes.shape[1]):
        visible = [ax for ax in axes[:, col] if ax.axison]
        if visible:
            visible[-1].set_xlabel("t [s]")
            visible[-1].xaxis.set_tick_params(labelbottom=True)


def _new_figure(rows: int, cols: int = 1) -> tuple[Figure, np.ndarray]:
    """A figure sized for ``rows`` rows and its axes array of shape ``(rows, cols)``."""
    fig = Figure(figsize=figure_size(rows), dpi=DPI, layout="constrained")
    axes = fig.subplots(max(rows, 1), cols, squeeze=False, sharex="col")
    return fig, axes


def _seat_figure(runs: Sequence[_Run], joint_types: Mapping[str, str]) -> Figure | None:
    main = runs[0].results
    if seat_comfort_values(main) is None:
        return None
    comfort = {run.index: seat_comfort_values(run.results) for run in runs}
    fig, axes = _new_figure(3)
    for i, axis in enumerate("xyz"):
        ax = axes[i, 0]

        def label(run: _Run, axis: str = axis) -> str:
            values = comfort[run.index]
            number = f"a_w{axis} = {values['a_w' + axis]:.3g} m/s$^2$" if values else "a_w n/a"
            return f"{run.label}: {number}" if len(runs) > 1 else number

        _draw(ax, runs, comfort_dataset(main), _component(i), label=label)
        ax.set_ylabel(f"$a_{axis}$ [m/s$^2$]")
    _label_time(axes)
    return _finish(fig, list(axes.ravel()), seat_title(main) if len(runs) == 1 else _compare_seat_title(runs, comfort))


def _trunk_figure(runs: Sequence[_Run], joint_types: Mapping[str, str]) -> Figure | None:
    main = runs[0].results
    body = _payload_body(main)
    position, velocity, acceleration = (f"bodies/{body}/com_{kind}" for kind in ("position", "velocity",
                                                                                  "acceleration"))
    if position not in main or velocity not in main:
        return None
    fig = Figure(figsize=figure_size(2), dpi=DPI, layout="constrained")
    grid = fig.add_gridspec(2, 2)
    ax_z = fig.add_subplot(grid[0, 0])
    ax_v = fig.add_subplot(grid[1, 0], sharex=ax_z)
    ax_phase = fig.add_subplot(grid[:, 1] if acceleration not in main else grid[0, 1])
    axes = [ax_z, ax_v, ax_phase]
    _draw(ax_z, runs, position, _component(2))
    ax_z.set_ylabel("$z_{c7}$ [m]")
    _draw(ax_v, runs, velocity, _component(2))
    ax_v.set_ylabel("$\\dot z_{c7}$ [m/s]")
    ax_v.set_xlabel("t [s]")
    for run in runs:
        if position in run.results and velocity in run.results:
            ax_phase.plot(
                run.results[position][:, 2],
                run.results[velocity][:, 2],
                color=f"C{run.index}",
                linewidth=0.9,
                label=run.label if len(runs) > 1 else None,
            )
    ax_phase.set_xlabel("$z_{c7}$ [m]")
    ax_phase.set_ylabel("$\\dot z_{c7}$ [m/s]")
    ax_phase.set_title("phase portrait", fontsize="small")
    if acceleration in main:
        ax_a = fig.add_subplot(grid[1, 1], sharex=ax_z)
        _draw(ax_a, runs, acceleration, _component(2))
        ax_a.set_ylabel("$\\ddot z_{c7}$ [m/s$^2$]")
        ax_a.set_xlabel("t [s]")
        axes.append(ax_a)
    title = "Trunk (c7)" if body == DEFAULT_PAYLOAD_BODY else f"Payload body {body!r}"
    return _finish(fig, axes, f"{title} centre of gravity, vertical")


ROUND_OFF = 1e-9
"""A drive load below this fraction of the largest drive load of the runs is round-off and is drawn as zero [-]."""


def _largest_drive_load(runs: Sequence[_Run]) -> float:
    """The largest |drives/<j>/load| of every drive of every run [N] or [N m] (0 without any)."""
    peaks = [
        float(np.max(np.abs(run.results[name])))
        for run in runs
        for name in (f"drives/{joint}/load" for joint in run.results.group("drives"))
        if name in run.results and len(run.results[name])
    ]
    return max(peaks, default=0.0)


def _drive_figure(runs: Sequence[_Run], joint_types: Mapping[str, str]) -> Figure | None:
    main = runs[0].results
    joints = [joint for joint in main.group("drives") if f"drives/{joint}/load" in main]
    if not joints:
        return None
    round_off = ROUND_OFF * _largest_drive_load(runs)
    fig, axes = _new_figure(len(joints))
    for ax, joint in zip(axes[:, 0], joints, strict=True):
        name = f"drives/{joint}/load"
        _draw(ax, runs, name, lambda y: np.where(np.abs(y) <= round_off, 0.0, y))
        ax.set_ylabel(f"{joint} load [{_load_unit(main, name, joint, joint_types)}]")
    _label_time(axes)
    return _finish(fig, list(axes.ravel()), "Drive loads (force or torque the drive delivers)")


def _friction_figure(runs: Sequence[_Run], joint_types: Mapping[str, str]) -> Figure | None:
    main = runs[0].results
    kinds = ("normal_force", "friction")
    joints = [j for j in main.group("joints") if any(f"joints/{j}/{kind}" in main for kind in kinds)]
    if not joints:
        return None
    fig, axes = _new_figure(len(joints), 2)
    for row, joint in enumerate(joints):
        for col, kind in enumerate(kinds):
            ax, name = axes[row, col], f"joints/{joint}/{kind}"
            if name not in main:
                ax.set_axis_off()
                continue
            _draw(ax, runs, name, lambda y: y)
            if kind == "normal_force":
                ax.set_ylabel(f"{joint} normal force [N]")
            else:
                ax.set_ylabel(f"{joint} friction [{_load_unit(main, name, joint, joint_types)}]")
    _label_time(axes)
    return _finish(fig, list(axes.ravel()), "Joint friction: effective normal force and friction force or torque")


def _overlay_names(results: Results, prefix: str, leaf: str | None) -> list[tuple[str, str]]:
    """(element, dataset) of every ``<prefix>/<element>/<leaf>`` (or ``<prefix>/<element>``) in the results."""
    names = []
    for element in results.group(prefix):
        name = f"{prefix}/{element}/{leaf}" if leaf else f"{prefix}/{element}"
        if name in results:
            names.append((element, name))
    return names


def _overlay_figure(
    runs: Sequence[_Run],
    prefix: str,
    leaf: str | None,
    values: Callable[[np.ndarray], np.ndarray],
    ylabel: str,
    title: str,
    extra: Sequence[str] = (),
) -> tuple[Figure, np.ndarray] | None:
    """One axes with one series per element ``<prefix>/<element>/<leaf>`` (or ``<prefix>/<element>``).

    Below it, one axes per dataset of ``extra`` that the main results hold (drawn as they are, labelled by the
    caller). Returns the figure and its axes array, shape (rows, 1).
    """
    main = runs[0].results
    names = _overlay_names(main, prefix, leaf)
    if not names:
        return None
    below = [name for name in extra if name in main]
    fig, axes = _new_figure(1 + len(below))
    for i, (element, name) in enumerate(names):
        _draw(axes[0, 0], runs, name, values, series=element, series_index=i)
    _run_styles(axes[0, 0], runs)
    for ax, name in zip(axes[1:, 0], below, strict=True):
        _draw(ax, runs, name, _identity)
    axes[0, 0].set_ylabel(ylabel)
    _label_time(axes)
    return _finish(fig, list(axes.ravel()), title), axes


def lifted_off(results: Results) -> list[tuple[str, float]]:
    """The supports whose vertical force is exactly zero at some sample, with the first such time.

    A unilateral support (tire, outrigger pad) that would pull transmits nothing, so F_z = 0 exactly means lifted off.

    Args:
        results: The results.

    Returns:
        (support name, first time with F_z = 0 [s]) in the order of ``results.group("supports")``.
    """
    found = []
    for support in results.group("supports"):
        name = f"supports/{support}/force"
        if name in results:
            off = np.flatnonzero(results[name][:, 2] == 0.0)
            if off.size:
                found.append((support, float(results.time[off[0]])))
    return found


def support_events(results: Results) -> list[tuple[float, str, str]]:
    """The lift-off and touch-down events of a run, from the attribute ``support_events``.

    Args:
        results: The results.

    Returns:
        (time [s], support, "lift-off" or "touch-down") in the attribute's order; empty without the attribute.
    """
    events = results.attrs.get("support_events", [])
    return [(float(e["time"]), str(e["support"]), str(e["event"])) for e in events] if isinstance(events, list) else []


EVENT_GID = "support-event"  # gid of an event line: "support-event:<support>:<event>"
STABILITY_MARGIN = "stability/margin"
MIN_SUPPORT_FORCE = "stability/min_support_force"
_EVENT_TEXTS = 16  # [-] at most this many event groups get a text (a chattering support has more); all get lines
TIPPING_RULE = 0.75  # [-] EN 12999 / ISO 4305: the overturning moment at most 75 % of the restoring one


def _mark_contact(ax: Axes, results: Results, supports: Sequence[str]) -> None:
    """Shade where each support is off the ground (``supports/<s>/contact`` false) and line its events.

    The colours are those of the supports' series (series index = position in ``supports``).
    """
    color = {name: f"C{i % 10}" for i, name in enumerate(supports)}
    for name in supports:
        contact = f"supports/{name}/contact"
        if contact not in results or len(results.time) < 2:
            continue
        off = ~np.asarray(results[contact], dtype=bool).reshape(len(results.time))
        edges = np.flatnonzero(np.diff(np.concatenate([[False], off, [False]]).astype(np.int8)))
        for first, end in zip(edges[::2], edges[1::2], strict=True):  # off from sample first to sample end - 1
            t0, t1 = results.time[first], results.time[min(end, len(results.time) - 1)]
            ax.axvspan(float(t0), float(t1), color=color[name], alpha=0.12, linewidth=0.0)
    events = support_events(results)
    for time, support, event in events:
        line = ax.axvline(time, color=color.get(support, "k"), linestyle="--" if event == "lift-off" else ":",
                          linewidth=0.8, label="_event")
        line.set_gid(f"{EVENT_GID}:{support}:{event}")
    # one text per group of events of one kind closer than 1 % of the time axis (they would overprint)
    close = 0.01 * float(results.time[-1] - results.time[0]) if len(results.time) > 1 else 0.0
    groups: list[tuple[float, str, list[str]]] = []
    for time, support, event in sorted(events):
        if groups and groups[-1][1] == event and time - groups[-1][0] <= close:
            groups[-1][2].append(support)
        else:
            groups.append((time, event, [support]))
    for time, event, names in groups[:_EVENT_TEXTS]:
        ax.text(time, 0.98, f"{', '.join(names)} {event} ", transform=ax.get_xaxis_transform(), rotation=90,
                fontsize="x-small", ha="right", va="top", color=color.get(names[0], "k"))


def _supports_figure(runs: Sequence[_Run], joint_types: Mapping[str, str]) -> Figure | None:
    main = runs[0].results
    off = lifted_off(main)
    title = "Support forces, vertical"
    if off:
        title += "; lifted off (F_z = 0): " + ", ".join(f"{name} from t = {t:.4g} s" for name, t in off)
    events = support_events(main)
    if events:
        title += f"; {len(events)} contact events (lines)"
    drawn = _overlay_figure(runs, "supports", "force", _component(2), "$F_z$ [N]", title,
                            extra=(STABILITY_MARGIN, MIN_SUPPORT_FORCE))
    if drawn is None:
        return None
    fig, axes = drawn
    _mark_contact(axes[0, 0], main, [element for element, _ in _overlay_names(main, "supports", "force")])
    below = iter(axes[1:, 0])
    if STABILITY_MARGIN in main:
        ax = next(below)
        margin = np.asarray(main[STABILITY_MARGIN], dtype=float)
        if np.any(np.isfinite(margin) & (margin > 0.0)):
            ax.set_yscale("log", nonpositive="mask")
            for axis_ticks in (ax.yaxis.set_major_formatter, ax.yaxis.set_minor_formatter):
                axis_ticks(LogFormatter(labelOnlyBase=False))  # "2", "3", "1e+04" rather than "2 x 10^0"
        ax.axhline(1.0, color="k", linewidth=0.8, label="_tipping")
        ax.axhline(1.0 / TIPPING_RULE, color="k", linestyle="--", linewidth=0.8, label="_rule")
        ax.set_ylabel("stability margin [-]")
        ax.set_title("static stability margin about the critical tipping line (1: tips; dashed: 1 / 0.75, "
                     "EN 12999)", fontsize="small")
    if MIN_SUPPORT_FORCE in main:
        ax = next(below)
        ax.axhline(0.0, color="k", linewidth=0.8, label="_zero")
        ax.set_ylabel("min support $F_z$ [N]")
        ax.set_title("minimum vertical support force (unilateral supports)", fontsize="small")
    return fig


def _energy_figure(runs: Sequence[_Run], joint_types: Mapping[str, str]) -> Figure | None:
    drawn = _overlay_figure(runs, "energy", None, lambda e: e, "energy [J]", "Energies")
    return drawn[0] if drawn is not None else None


@dataclass(frozen=True)
class _Panel:
    """One column of a per-element figure: the dataset ``<prefix>/<element>/<leaf>`` drawn as ``values`` of it."""

    leaf: str
    ylabel: str
    values: Callable[[np.ndarray], np.ndarray]
    log: bool = False  # logarithmic y axis (when the main run has positive values), LOG_DECADES below the peak


LOG_DECADES = 6  # [-] a log axis spans this many decades below its peak: round-off noise further down is clipped


def _identity(values: np.ndarray) -> np.ndarray:
    return values


def _per_element_figure(runs: Sequence[_Run], prefix: str, panels: Sequence[_Panel], title: str) -> Figure | None:
    """One row per element with any ``<prefix>/<element>/<leaf>`` of the panels, one column per panel."""
    main = runs[0].results
    elements = [e for e in main.group(prefix) if any(f"{prefix}/{e}/{panel.leaf}" in main for panel in panels)]
    if not elements:
        return None
    fig, axes = _new_figure(len(elements), len(panels))
    for row, element in enumerate(elements):
        for col, panel in enumerate(panels):
            ax, name = axes[row, col], f"{prefix}/{element}/{panel.leaf}"
            shown = panel.values(main[name]) if name in main else np.empty(0)
            if shown.size == 0:
                ax.set_axis_off()
                continue
            _draw(ax, runs, name, panel.values)
            if panel.log and np.any(shown > 0.0):
                ax.set_yscale("log", nonpositive="mask")
                values = np.concatenate([np.asarray(line.get_ydata(), dtype=float) for line in ax.get_lines()])
                positive = values[values > 0.0]
                ax.set_ylim(bottom=max(float(positive.min()), float(positive.max()) * 10.0**-LOG_DECADES))
            ax.set_ylabel(f"{element} {panel.ylabel}")
    _label_time(axes)
    return _finish(fig, list(axes.ravel()), title)


def _ropes_figure(runs: Sequence[_Run], joint_types: Mapping[str, str]) -> Figure | None:
    return _per_element_figure(runs, "ropes", [_Panel("tension", "tension [N]", _identity)], "Rope tensions")


def _loop_force(force: np.ndarray) -> np.ndarray:
    """Norm of the force part of a cut-joint reaction: its first (up to) three components [N]."""
    return np.linalg.norm(force.reshape(len(force), -1)[:, :3], axis=1)


def _loop_moment(force: np.ndarray) -> np.ndarray:
    """Norm of the moment part of a cut-joint reaction: its components after the third [N m] (empty if none)."""
    rest = force.reshape(len(force), -1)[:, 3:]
    return np.linalg.norm(rest, axis=1) if rest.shape[1] else np.empty(0)


def _loops_figure(runs: Sequence[_Run], joint_types: Mapping[str, str]) -> Figure | None:
    main = runs[0].results
    loops = main.group("loops")
    forces = [f"loops/{loop}/force" for loop in loops if f"loops/{loop}/force" in main]
    panels = []
    if forces:
        panels.append(_Panel("force", "|force| [N]", _loop_force))
    if any(np.any(_loop_moment(main[name]) != 0.0) for name in forces):  # a spherical cut joint has no moment
        panels.append(_Panel("force", "|moment| [N m]", _loop_moment))
    if any(f"loops/{loop}/residual" in main for loop in loops):
        panels.append(_Panel("residual", "residual [m]", _identity, log=True))
    title = "Cut-joint (loop closure) reactions and closure residuals"
    return _per_element_figure(runs, "loops", panels, title) if panels else None


def _sway_degrees(index: int) -> Callable[[np.ndarray], np.ndarray]:
    """Angle ``index`` (0: x-z plane, 1: y-z plane) of a ``(n, 2)`` sway series [rad], in [deg]."""
    return lambda sway: np.degrees(sway[:, index])


def _peaks(runs: Sequence[_Run], name: str, peak: Callable[[np.ndarray], float], unit: str) -> str:
    """``peak X unit``, or ``peak: label X unit, ...`` for several runs (3 significant digits)."""
    values = [(run.label, peak(run.results[name])) for run in runs if name in run.results]
    if len(runs) == 1:
        return f"peak {values[0][1]:.3g} {unit}"
    return "peak: " + ", ".join(f"{label} {value:.3g} {unit}" for label, value in values)


def _loads_figure(runs: Sequence[_Run], joint_types: Mapping[str, str]) -> Figure | None:
    main = runs[0].results
    ropes = [rope for rope in main.group("ropes") if f"ropes/{rope}/sway" in main]
    kinetic = LOAD_KINETIC in main
    if not ropes and not kinetic:
        return None
    fig, axes = _new_figure(len(ropes) + int(kinetic))
    for ax, rope in zip(axes[:, 0], ropes, strict=False):
        name = f"ropes/{rope}/sway"
        for i, plane in enumerate(("x-z plane", "y-z plane")):
            _draw(ax, runs, name, _sway_degrees(i), series=plane, series_index=i)
        _run_styles(ax, runs)
        ax.set_ylabel(f"{rope} sway [deg]")
        ax.set_title(f"{rope}: angle to the vertical, {_peaks(runs, name, peak_sway, 'deg')}", fontsize="small")
    if kinetic:
        ax = axes[-1, 0]
        _draw(ax, runs, LOAD_KINETIC, _identity)
        ax.set_ylabel("load $E_{kin}$ [J]")
        ax.set_title(f"load kinetic energy, {_peaks(runs, LOAD_KINETIC, lambda e: float(np.max(e)), 'J')}",
                     fontsize="small")
    _label_time(axes)
    return _finish(fig, list(axes.ravel()), "Load: rope sway angles and kinetic energy")


def _rate_unit(joint: str, joint_types: Mapping[str, str]) -> str:
    """The unit of a joint's rate from its URDF type (a command without a ``units`` attribute)."""
    kind = joint_types.get(joint)
    return "m/s" if kind == "prismatic" else "rad/s" if kind in ("revolute", "continuous") else "m/s or rad/s"


def _units(results: Results, name: str) -> str:
    """The dataset's ``units`` attribute as text (one per column joined), or empty."""
    units = results.dataset_attrs(name).get("units", "")
    return ", ".join(dict.fromkeys(units)) if isinstance(units, list | tuple) else str(units)


def _control_figure(runs: Sequence[_Run], joint_types: Mapping[str, str]) -> Figure | None:
    main = runs[0].results
    commands = [f"control/commands/{drive}" for drive in main.group("control/commands")]
    sensors = [name for name in main.names() if name.startswith("control/sensors/")]
    rows = [*commands, *sensors]
    if not rows:
        return None
    fig, axes = _new_figure(len(rows))
    for ax, name in zip(axes[:, 0], rows, strict=True):
        width = main.shape(name)[1] if len(main.shape(name)) == 2 else 0  # (sensors are scalars or vectors)
        columns = list(main.dataset_attrs(name).get("columns", [])) or [str(k) for k in range(width)]
        if width:
            for k in range(width):
                _draw(ax, runs, name, _component(k), series=columns[k], series_index=k)
            _run_styles(ax, runs)
        else:
            _draw(ax, runs, name, _identity, series="command" if name in commands else None)
        drive = name.removeprefix("control/commands/")
        speed = f"joints/{drive}/velocity"
        if name in commands and not width and speed in main and _units(main, name) == _units(main, speed):
            ax.plot(main.time, main[speed], color="0.3", linestyle="--", linewidth=0.9, label="drive speed")
        if width or name in commands:
            ax.legend(loc="best", fontsize="small")
        unit = _units(main, name) or (_rate_unit(drive, joint_types) if name in commands else "-")
        ax.set_ylabel(f"{name.removeprefix('control/')} [{unit}]", fontsize="small")
    _label_time(axes)
    return _finish(fig, list(axes.ravel()), "Controller: commands (held between instants) and the sensors it read")


_FIGURES: tuple[tuple[str, Callable[[Sequence[_Run], Mapping[str, str]], Figure | None]], ...] = (
    ("seat_acceleration.png", _seat_figure),
    ("trunk_cog.png", _trunk_figure),
    ("drive_loads.png", _drive_figure),
    ("joint_friction.png", _friction_figure),
    ("supports.png", _supports_figure),
    ("ropes.png", _ropes_figure),
    ("loops.png", _loops_figure),
    ("energy.png", _energy_figure),
    ("loads.png", _loads_figure),
    ("control.png", _control_figure),
)
FIGURE_NAMES = tuple(name for name, _ in _FIGURES)


def _default_label(results: Results, index: int) -> str:
    """The file stem a Results was read from, else ``run <index>``."""
    return Path(results.source).stem if results.source != "<results>" else f"run {index}"


def figures(
    results: Results,
    *,
    compare: Sequence[Results] = (),
    labels: Sequence[str] | None = None,
) -> dict[str, Figure]:
    """Draw the figures the data allows (module docstring), without writing them.

    Args:
        results: The main results; which figures exist and which elements they show follows from its datasets.
        compare: Further results drawn on the same axes.
        labels: Legend labels of ``results`` and then of each of ``compare`` (``1 + len(compare)`` of them);
            default: the file stems, or ``run 0``, ``run 1`` ...

    Returns:
        File name -> matplotlib Figure (Agg), in the order of :data:`FIGURE_NAMES`; empty for results without samples.

    Raises:
        ResultsError: ``labels`` has the wrong length.
    """
    everything = [results, *compare]
    if labels is not None and len(labels) != len(everything):
        raise ResultsError(
            f"{results.source}: plot labels={list(labels)!r}: need {len(everything)} (the results and each compare)"
        )
    names = list(labels) if labels is not None else [_default_label(r, i) for i, r in enumerate(everything)]
    runs = [_Run(r, name, i) for i, (r, name) in enumerate(zip(everything, names, strict=True))]
    if len(results.time) == 0:
        return {}
    joint_types = _joint_types(results)
    drawn: dict[str, Figure] = {}
    for file_name, build in _FIGURES:
        fig = build(runs, joint_types)
        if fig is not None:
            drawn[file_name] = fig
    return drawn


def plot(
    results: Results,
    out_dir: str | Path,
    *,
    compare: Sequence[Results] = (),
    labels: Sequence[str] | None = None,
) -> list[Path]:
    """Write the figures the data allows as PNG files (see :func:`figures`), atomically, and return their paths.

    Args:
        results: The main results.
        out_dir: Directory for the figures (created if missing).
        compare: Further results drawn on the same axes.
        labels: Legend labels of ``results`` and then of each of ``compare``.

    Returns:
        The paths written, in the order of :data:`FIGURE_NAMES`.

    Raises:
        ResultsError: ``labels`` has the wrong length, or the directory or a file cannot be written.
    """
    drawn = figures(results, compare=compare, labels=labels)
    directory = Path(out_dir)
    try:
        directory.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise ResultsError(f"{directory}: cannot create the plot directory: {exc.strerror or exc}") from exc
    written: list[Path] = []
    for file_name, fig in drawn.items():
        target = directory / file_name
        with atomic_output(target) as tmp:
            fig.savefig(tmp, format="png", dpi=DPI)
        written.append(target)
    return written
