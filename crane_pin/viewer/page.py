"""The replay's page: crane-pin's panel (title, time, the plot panel) in meshcat's page, live or self-contained.

The page (:func:`replay_page`) puts a plot panel beside the scene: the chosen outputs over time, a cursor at the
animation's time, click or drag to seek; it plays on open, ``#t=9.0`` opens it at that simulated time and
``#t=9.0&paused`` paused there. The plotted data are embedded (at most ``MAX_PLOT_BUCKETS`` min/max pairs per
column), so the file needs no network. The live viewer serves the same page: its server injects the panel into
meshcat's page (``/static/``), from the file that :func:`crane_pin.viewer.view` writes for it. The template, styles
and script are the package data ``crane_pin.viz`` (viz/).
"""

from __future__ import annotations

import html as html_escape
import json
import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from string import Template

import meshcat
import numpy as np

from crane_pin.errors import CranePinError, ResultsError, where
from crane_pin.resources import viz_dir
from crane_pin.results import atomic_output
from crane_pin.viewer.protocols import ResultsLike
from crane_pin.viewer.scene import frame_count
from crane_pin.viewer.server import inject_overlay

__all__ = [
    "MAX_PLOT_BUCKETS",
    "PlotSeries",
    "default_plots",
    "overlay_html",
    "page_title",
    "plot_series",
    "replay_page",
    "write_html",
]

PAGE_TEMPLATE = "replay.html"
PAGE_STYLES = "replay.css"
PAGE_SCRIPT = "replay.js"
MAX_PLOT_BUCKETS = 2000  # plotted series keep the min and max of each of at most this many buckets


def page_title(model_name: str) -> str:
    """The title of a replay page (and of the live server's page)."""
    return f"crane-pin replay: {model_name}"


def _read_viz(name: str) -> str:
    """One file of the page's template, styles or script (package data ``crane_pin.viz``)."""
    return (viz_dir() / name).read_text(encoding="utf-8")


@dataclass(frozen=True)
class PlotSeries:
    """One output plotted beside the scene.

    Attributes:
        label: The dataset (and column), e.g. ``points/seat/acceleration``.
        unit: Its unit, if the results file says ("" otherwise).
        columns: Names of the plotted columns (``x``, ``y``, ``z`` or ``[k]``; ``""`` for a 1-D dataset).
        time: Sample times [s], shape ``(m,)``.
        values: Values, shape ``(m, n_columns)``.
    """

    label: str
    unit: str
    columns: tuple[str, ...]
    time: np.ndarray
    values: np.ndarray


def _envelope(time: np.ndarray, values: np.ndarray, buckets: int) -> tuple[np.ndarray, np.ndarray]:
    """At most ``2 buckets`` samples that keep each column's min and max per bucket (in the order they occur)."""
    n = len(time)
    if n <= 2 * buckets:
        return time, values
    edges = np.linspace(0, n, buckets + 1).astype(int)
    starts, stops = edges[:-1], edges[1:]
    times = np.column_stack([time[starts], time[stops - 1]]).reshape(-1)
    out = np.empty((2 * buckets, values.shape[1]))
    for k, (a, b) in enumerate(zip(starts, stops, strict=True)):
        chunk = values[a:b]
        low, high = chunk.argmin(axis=0), chunk.argmax(axis=0)
        first = np.where(low <= high, chunk.min(axis=0), chunk.max(axis=0))
        second = np.where(low <= high, chunk.max(axis=0), chunk.min(axis=0))
        out[2 * k], out[2 * k + 1] = first, second
    return times, out


def default_plots(results: ResultsLike) -> list[str]:
    """The seat acceleration (or the first output point's), the largest drive load, and a controller's commands.

    The commands are ``control/commands/<drive>`` of a controller in the loop; its sensor reads
    (``control/sensors/...``) are plotted with ``--plot``.
    """
    names = list(results.names())
    chosen = []
    points = [n for n in names if n.startswith("points/") and n.endswith("/acceleration")]
    if points:
        chosen.append("points/seat/acceleration" if "points/seat/acceleration" in points else points[0])
    drives = [n for n in names if n.startswith("drives/") and n.endswith("/load")]
    if drives:
        chosen.append(max(drives, key=lambda n: float(np.max(np.abs(results[n]))) if len(results[n]) else 0.0))
    chosen += [n for n in names if n.startswith("control/commands/")]
    return chosen


def plot_series(results: ResultsLike, specs: Sequence[str] | None = None) -> list[PlotSeries]:
    """The series to plot: ``DATASET`` (every column) or ``DATASET:COLUMN`` (an index, or x, y, z).

    Args:
        results: The results.
        specs: What to plot; None for :func:`default_plots`.

    Returns:
        One series per spec, each at most ``2 MAX_PLOT_BUCKETS`` samples long (min/max envelope).

    Raises:
        ResultsError: A dataset is not in the results, or is not a time series of scalars or vectors.
        CranePinError: A column is out of range or malformed.
    """
    source = results.source
    series = []
    for spec in default_plots(results) if specs is None else specs:
        name, sep, column = spec.rpartition(":") if ":" in spec else (spec, "", "")
        data = np.asarray(results[name], dtype=float)
        if data.ndim == 1:
            data = data[:, None]
            labels: tuple[str, ...] = ("",)
        elif data.ndim == 2:
            labels = ("x", "y", "z") if data.shape[1] == 3 else tuple(f"[{k}]" for k in range(data.shape[1]))
        else:
            raise ResultsError(f"{where(source, f'dataset {name!r}', 'shape', data.shape)}: cannot plot (n, a, b)")
        attrs = getattr(results, "dataset_attrs", None)
        meta = attrs(name) if callable(attrs) else {}
        units = meta.get("units", meta.get("unit", ""))  # one per column (a list) or one for all
        per_column = list(units) if isinstance(units, (list, tuple)) else [str(units)] * data.shape[1]
        if sep:
            key = column.strip()
            index = "xyz".index(key) if key in ("x", "y", "z") and data.shape[1] == 3 else (
                int(key) if key.isdigit() else -1
            )
            if not 0 <= index < data.shape[1]:
                raise CranePinError(
                    f"{where(source, f'view --plot {spec!r}', 'column', key)}: must be 0..{data.shape[1] - 1}"
                    + (" or x, y, z" if data.shape[1] == 3 else "")
                )
            data, labels = data[:, [index]], (labels[index],)
            per_column = per_column[index : index + 1] if len(per_column) > index else []
        unit = str(per_column[0]) if per_column and len(set(map(str, per_column))) == 1 else ""
        time = np.asarray(results["time"], dtype=float)
        reduced_time, reduced = _envelope(time, data, MAX_PLOT_BUCKETS)
        series.append(PlotSeries(spec if sep else name, unit, labels, reduced_time, reduced))
    return series


def _numbers(values: np.ndarray) -> str:
    """A JSON array of numbers with 7 significant digits (the plot's resolution; keeps the page small)."""
    return "[" + ",".join("null" if not math.isfinite(v) else f"{v:.7g}" for v in values.tolist()) + "]"


def _replay_json(
    *, model_name: str, t_start: float, t_end: float, fps: float, n_tracks: int, series: Sequence[PlotSeries]
) -> str:
    """The page's data: times, frame rate, animated node count and the plotted series (escaped for <script>)."""
    head = json.dumps(
        {
            "model": model_name, "t_start": t_start, "t_end": t_end, "fps": fps,
            "n_frames": frame_count(t_start, t_end, fps), "n_tracks": n_tracks,
        }
    )
    plots = ",".join(
        "{" + f'"label":{json.dumps(s.label)},"unit":{json.dumps(s.unit)},"columns":{json.dumps(list(s.columns))},'
        f'"t":{_numbers(s.time)},"y":[{",".join(_numbers(s.values[:, k]) for k in range(s.values.shape[1]))}]' + "}"
        for s in series
    )
    return (head[:-1] + f',"series":[{plots}]' + "}").replace("</", "<\\/")


def overlay_html(
    *,
    model_name: str,
    t_start: float,
    t_end: float,
    fps: float = 30.0,
    n_tracks: int = 0,
    series: Sequence[PlotSeries] = (),
) -> str:
    """crane-pin's panel for meshcat's page: title, time, plots, styles, data and script (viz/ templates).

    Args:
        model_name: The model's name (URDF ``<robot name>``).
        t_start: First sample time [s].
        t_end: Last sample time [s].
        fps: Animation frames per second of simulated time [1/s].
        n_tracks: Number of animated nodes (the page starts once all are loaded).
        series: The plotted outputs.

    Returns:
        The HTML to insert before meshcat's ``</body>``.
    """
    title = page_title(model_name)
    return Template(_read_viz(PAGE_TEMPLATE)).substitute(
        styles=_read_viz(PAGE_STYLES),
        script=_read_viz(PAGE_SCRIPT),
        title=html_escape.escape(title),
        model=html_escape.escape(model_name),
        t_start=f"{t_start:.6g}",
        t_end=f"{t_end:.6g}",
        replay_json=_replay_json(
            model_name=model_name, t_start=t_start, t_end=t_end, fps=fps, n_tracks=n_tracks, series=series
        ),
    )


def replay_page(
    scene_html: str,
    *,
    model_name: str,
    t_start: float,
    t_end: float,
    fps: float = 30.0,
    n_tracks: int = 0,
    series: Sequence[PlotSeries] = (),
) -> str:
    """Put crane-pin's panel (title, time, plots), styles and script into meshcat's static page.

    Args:
        scene_html: ``vis.static_html()`` of a recorded scene (meshcat 0.3.2's page).
        model_name: The model's name (URDF ``<robot name>``).
        t_start: First sample time [s].
        t_end: Last sample time [s].
        fps: Animation frames per second of simulated time [1/s].
        n_tracks: Number of animated nodes.
        series: The plotted outputs.

    Returns:
        The self-contained page.

    Raises:
        CranePinError: ``scene_html`` is not meshcat's page (no ``<title>`` or ``</body>``).
    """
    overlay = overlay_html(
        model_name=model_name, t_start=t_start, t_end=t_end, fps=fps, n_tracks=n_tracks, series=series
    )
    return inject_overlay(scene_html, overlay, page_title(model_name))


def write_html(
    vis: meshcat.Visualizer,
    path: str | Path,
    *,
    model_name: str,
    t_start: float,
    t_end: float,
    fps: float = 30.0,
    n_tracks: int = 0,
    series: Sequence[PlotSeries] = (),
) -> Path:
    """Write the self-contained replay page of a recorded scene, atomically (temporary file + ``os.replace``).

    Args:
        vis: A visualizer connected to a server (its scene is read with ``static_html()``).
        path: The HTML file to write; its directory must exist.
        model_name: The model's name, shown in the page.
        t_start: First sample time [s].
        t_end: Last sample time [s].
        fps: Animation frames per second of simulated time [1/s].
        n_tracks: Number of animated nodes.
        series: The plotted outputs.

    Returns:
        The path written.

    Raises:
        ResultsError: The file cannot be written.
    """
    page = replay_page(
        vis.static_html(), model_name=model_name, t_start=t_start, t_end=t_end, fps=fps, n_tracks=n_tracks,
        series=series,
    )
    target = Path(path)
    with atomic_output(target) as tmp:
        tmp.write_text(page, encoding="utf-8")
    return target
