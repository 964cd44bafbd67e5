"""Meshcat replay of a simulation: a live server on 127.0.0.1, or a self-contained HTML page.

One module per concern (ARCHITECTURE.md, "viewer/"):

- :mod:`crane_pin.viewer.server`: meshcat's bridge bound to 127.0.0.1 as a subprocess, the live servers of a
  process, meshcat's page with crane-pin's panel put in;
- :mod:`crane_pin.viewer.scene`: the model's visuals, ropes, supports and force arrows, animated frame by frame
  (:func:`replay`);
- :mod:`crane_pin.viewer.page`: the page's panel with its plots of the outputs, and the self-contained page;
- :mod:`crane_pin.viewer.protocols`: what they read (a results-like object) and write to (a window).

:func:`view` (``crane-pin view``) puts them together. The names this package exported when it was one module are
importable from it as before.
"""

from __future__ import annotations

import webbrowser
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from crane_pin.errors import ResultsError, ScenarioError, where
from crane_pin.model import load_model_text
from crane_pin.viewer.page import (
    MAX_PLOT_BUCKETS,
    PlotSeries,
    default_plots,
    overlay_html,
    page_title,
    plot_series,
    replay_page,
    write_html,
)
from crane_pin.viewer.protocols import CommandSink, ResultsLike
from crane_pin.viewer.scene import (
    EXTRAS_NODE,
    FORCE_ARROW_PER_SHARE,
    FORCE_HEAD,
    GROUND_GAP,
    MODEL_NODE,
    SUPPORT_MARKER,
    PointRef,
    SceneExtras,
    frame_configurations,
    frame_count,
    ground_height,
    replay,
    scene_extras,
)
from crane_pin.viewer.server import (
    LOOPBACK,
    LoopbackWindow,
    live_server,
    serve_forever,
    set_overlay,
    shutdown,
    start_server,
)
from crane_pin.viewer.server import _live as _live  # the live servers view() keeps (tests wait on them)

__all__ = [
    "LOOPBACK",
    "MODEL_NODE",
    "EXTRAS_NODE",
    "GROUND_GAP",
    "FORCE_ARROW_PER_SHARE",
    "FORCE_HEAD",
    "MAX_PLOT_BUCKETS",
    "CommandSink",
    "LoopbackWindow",
    "PlotSeries",
    "PointRef",
    "ResultsLike",
    "SceneExtras",
    "default_plots",
    "frame_configurations",
    "frame_count",
    "overlay_html",
    "plot_series",
    "replay",
    "replay_page",
    "scene_extras",
    "serve_forever",
    "shutdown",
    "start_server",
    "view",
    "write_html",
]


def view(
    results: ResultsLike,
    *,
    html: str | Path | None = None,
    port: int | None = None,
    open_browser: bool = False,
    fps: float = 30.0,
    plot: Sequence[str] | None = None,
    forces: bool = True,
) -> Path | str:
    """Replay a simulation in the browser: ``crane-pin view RESULTS.h5 [--html replay.html] [--port N] [--plot ...]``.

    The model is rebuilt from the URDF text in ``results.attrs["model"]`` (with the scenario's load bodies);
    ``results["time"]`` and ``results["q"]`` give the motion (see :func:`replay`), ropes, slings and supports are
    drawn from forward kinematics, support forces as arrows (``forces``), and the plot panel shows ``plot``
    (:func:`plot_series`; default: the seat acceleration and the largest drive load).

    With ``html``: records the scene on a temporary server (on ``port`` if given), writes the self-contained page
    atomically, stops the server and returns the page's path. Without: loads the scene into a live server on
    127.0.0.1 (``port``, or the first free one from 7000; a server this process already runs on that port is reused),
    whose page carries the same panel, prints its URL and returns it; the server runs until :func:`serve_forever`
    returns (the CLI calls it and stops on Ctrl-C) or the process exits.

    Args:
        results: The results of a simulation (:class:`crane_pin.results.Results`).
        html: The page to write, or None for a live server.
        port: The server's HTTP port; None for the first free one.
        open_browser: Open the page (or the live URL) in the default web browser.
        fps: Animation frames per second of simulated time [1/s].
        plot: Outputs to plot, ``DATASET`` or ``DATASET:COLUMN``; None for the defaults, ``[]`` for none.
        forces: Draw the support forces as arrows (when the results hold them).

    Returns:
        The path of the page written, or the URL of the live server.

    Raises:
        ResultsError: The results hold no model, time or q, or they do not fit each other, or a plotted dataset is
            missing.
        ModelError: The URDF in the results cannot be loaded.
        CranePinError: The server cannot start, or a plotted column is out of range.
    """
    source = results.source
    urdf = results.attrs.get("model")
    if urdf is None:
        raise ResultsError(f"{source}: attribute 'model': missing (the URDF text of the simulated model)")
    if not isinstance(urdf, str) or not urdf.strip():
        raise ResultsError(f"{where(source, 'attribute model', 'type', type(urdf).__name__)}: must be URDF text")
    crane = load_model_text(urdf, source=f"{source}: attribute 'model'")
    scenario_text = results.attrs.get("scenario")
    load = None
    gravity = 9.81
    if isinstance(scenario_text, str) and scenario_text.strip():
        from crane_pin.scenario import loads_scenario

        try:
            scenario = loads_scenario(scenario_text, name=f"{source}: attribute 'scenario'")
        except ScenarioError:
            if "[load]" in scenario_text:  # q has the load's coordinates: the replay needs its bodies
                raise
            scenario = None  # e.g. the model file moved: only the arrows' scale falls back to 9.81 m/s^2
        if scenario is not None:
            gravity = float(np.linalg.norm(scenario.gravity))
            if scenario.load is not None:  # the load's bodies are the scenario's
                from crane_pin.rigging import attach_load

                crane, load = attach_load(crane, scenario)
    time, q = results["time"], results["q"]
    series = plot_series(results, plot)
    extras = scene_extras(crane, load, results, forces=forces, gravity=gravity)
    ground = ground_height(crane, q[0]) - (2.0 * SUPPORT_MARKER if extras.markers else 0.0)
    t_start, t_end = float(time[0]), float(time[-1])
    page_args: dict[str, Any] = dict(
        model_name=crane.name, t_start=t_start, t_end=t_end, fps=fps,
        n_tracks=crane.visual_model.ngeoms + extras.n_nodes, series=series,
    )
    if html is not None:
        vis = start_server(port)
        try:
            replay(crane.pin_model, crane.visual_model, time, q, window=vis.window, fps=fps, source=source,
                   ground_height=ground, extras=extras)
            page = write_html(vis, html, **page_args)
        finally:
            shutdown(vis)
        if open_browser:
            webbrowser.open(page.resolve().as_uri(), new=2)
        return page
    live = live_server(port)
    replay(
        crane.pin_model, crane.visual_model, time, q, window=live.window, fps=fps, source=source,
        ground_height=ground, extras=extras,
    )
    set_overlay(live, page_title(crane.name), overlay_html(**page_args))  # the server injects it into its page
    url = str(live.url())
    print(f"crane-pin view: {crane.name} at {url} (Ctrl-C to stop)", flush=True)
    if open_browser:
        webbrowser.open(url, new=2)
    return url
