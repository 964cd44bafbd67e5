"""Meshcat replay of a simulation: a live server on 127.0.0.1, or a self-contained HTML page.

The visual geometry of the model is loaded with pinocchio's ``MeshcatVisualizer`` under the node
``/meshcat/model/visuals/<geometry name>``; the motion is one meshcat animation whose frame ``k`` shows the
configuration at the simulated time

    t_k = t_0 + k / fps,   k = 0 .. floor((t_end - t_0) fps),

so the clip plays in real time (1 s of clip = 1 s simulated). Between two samples ``t_i <= t_k < t_(i+1)`` of the
results the configuration is interpolated on the configuration manifold (``pin.interpolate``, a geodesic for
free-flyer and spherical joints, linear for revolute and prismatic joints):

    q(t_k) = interpolate(q_i, q_(i+1), (t_k - t_i) / (t_(i+1) - t_i)),

which is exact at every sample. Each geometry node of frame ``k`` carries the placement ``oMg = oMi(q(t_k)) iMg``
from ``pin.updateGeometryPlacements``. A grey ground box whose top is at z = 0, lighting without distance falloff and
a camera scaled to the reach of the model make a crane readable.

meshcat's own server (``meshcat-server``, ``meshcat.Visualizer()``) serves HTTP on every interface. The server that
this module starts is meshcat's bridge with its HTTP/websocket server bound to 127.0.0.1 only (ZeroMQ is on
127.0.0.1 too), run as a subprocess and stopped with :func:`shutdown` (``Visualizer.close()`` of meshcat 0.3.2 is
broken).
"""

from __future__ import annotations

import atexit
import html as html_escape
import json
import math
import os
import subprocess
import sys
import tempfile
import webbrowser
from collections.abc import Mapping
from pathlib import Path
from string import Template
from typing import IO, Any, Protocol

import meshcat
import meshcat.geometry as mg
import numpy as np
import pinocchio as pin
import tornado.ioloop
import tornado.web
import zmq
from meshcat.animation import Animation
from meshcat.servers.zmqserver import (
    VIEWER_HTML,
    VIEWER_ROOT,
    StaticFileHandlerNoCache,
    WebSocketHandler,
    ZMQWebSocketBridge,
)
from meshcat.visualizer import ViewerWindow
from pinocchio.visualize import MeshcatVisualizer

from crane_pin.errors import CranePinError, ResultsError, where
from crane_pin.model import CraneModel, load_model_text
from crane_pin.resources import viz_dir
from crane_pin.results import atomic_output

__all__ = [
    "LOOPBACK",
    "MODEL_NODE",
    "CommandSink",
    "LoopbackWindow",
    "ResultsLike",
    "frame_configurations",
    "replay",
    "replay_page",
    "serve_forever",
    "shutdown",
    "start_server",
    "view",
    "write_html",
]

LOOPBACK = "127.0.0.1"
MODEL_NODE = "model"  # visuals live at /meshcat/model/visuals/<name>
GROUND_NODE = "ground"
GROUND_COLOR = 0x8C8C8C
GROUND_THICKNESS = 0.02  # [m]
GROUND_GAP = 0.001  # [m] top of the ground below z = 0, so that meshcat's grid (at z = 0) stays visible
SKY_TOP = [0.74, 0.82, 0.90]
SKY_BOTTOM = [0.97, 0.97, 0.97]
CAMERA_DIRECTION = np.array([0.9, -1.5, 0.8])  # world frame, from the target towards the camera
REPLY_TIMEOUT_MS = 120_000  # [ms] a server that does not answer within this is dead
PARENT_CHECK_MS = 1000  # [ms] how often the server checks that the process that started it still runs
PAGE_TEMPLATE = "replay.html"
PAGE_STYLES = "replay.css"
PAGE_SCRIPT = "replay.js"
_SERVER_CODE = "import sys; from crane_pin.viewer import _run_server; _run_server(sys.argv[1:])"


class CommandSink(Protocol):
    """What meshcat needs of a window: ``send`` takes a meshcat command (``cmd.lower()`` is its msgpack dict)."""

    def send(self, command: Any) -> Any:
        """Deliver one command."""


class ResultsLike(Protocol):
    """What :func:`view` reads of a :class:`crane_pin.results.Results`."""

    def __getitem__(self, name: str) -> np.ndarray:
        """The time series ``name``."""

    @property
    def attrs(self) -> Mapping[str, Any]:
        """Attributes of the run; ``attrs["model"]`` is the URDF text."""

    @property
    def source(self) -> str:
        """The file the results came from (for messages)."""


# ---------------------------------------------------------------------------------------------------------------------
# Server bound to 127.0.0.1


class _LoopbackApplication(tornado.web.Application):
    """A tornado application that listens on 127.0.0.1 whatever address it is asked for."""

    def listen(self, port: int, address: str | None = None, **kwargs: Any) -> Any:
        """Listen on ``127.0.0.1:port``; ``address`` is ignored."""
        return super().listen(port, LOOPBACK, **kwargs)


class _LoopbackBridge(ZMQWebSocketBridge):
    """meshcat's ZeroMQ/websocket bridge with the same routes, served on 127.0.0.1 only."""

    def make_app(self) -> tornado.web.Application:
        """The two routes of meshcat (viewer files, websocket) on a loopback-only application."""
        return _LoopbackApplication(
            [
                (r"/static/(.*)", StaticFileHandlerNoCache, {"path": VIEWER_ROOT, "default_filename": VIEWER_HTML}),
                (r"/", WebSocketHandler, {"bridge": self}),
            ]
        )


def _run_server(argv: list[str]) -> None:
    """Body of the server subprocess: ``argv`` is ``[parent pid]`` or ``[parent pid, port]``.

    Prints the two URLs, then serves until terminated or until its parent is gone (a parent killed by a signal runs
    no atexit handler, and a server nobody owns must not stay behind).
    """
    parent = int(argv[0])
    port = int(argv[1]) if len(argv) > 1 else None
    bridge = _LoopbackBridge(host=LOOPBACK, port=port)
    print(f"zmq_url={bridge.zmq_url}", flush=True)
    print(f"web_url={bridge.web_url}", flush=True)

    def stop_if_orphaned() -> None:
        if os.getppid() != parent:
            bridge.ioloop.stop()

    tornado.ioloop.PeriodicCallback(stop_if_orphaned, PARENT_CHECK_MS).start()
    try:
        bridge.run()
    except KeyboardInterrupt:
        pass


def _stop_process(process: subprocess.Popen[bytes]) -> None:
    """Terminate a server process and reap it (kill it if it does not end within 5 s)."""
    if process.poll() is None:
        process.terminate()
        try:
            process.wait(timeout=5.0)
        except subprocess.TimeoutExpired:
            process.kill()
    process.wait()


def _last_line(log: IO[bytes]) -> str:
    """The last non-blank line of a log file (the exception of a crashed server)."""
    log.seek(0)
    lines = [line.strip() for line in log.read().decode("utf-8", "replace").splitlines() if line.strip()]
    return lines[-1] if lines else "no message"


class LoopbackWindow(ViewerWindow):
    """A meshcat window whose server is a subprocess listening on 127.0.0.1 only.

    Unlike meshcat's ``ViewerWindow`` it prints nothing, fails with a one-line :class:`CranePinError` when the server
    cannot start (e.g. the port is taken), and is stopped by :meth:`shutdown`.

    Args:
        port: The HTTP port; None for the first free one from 7000 up (meshcat's default).

    Attributes:
        server_proc: The server subprocess.
        zmq_url: The ZeroMQ address of the server (``tcp://127.0.0.1:6000`` or the next free port).
        web_url: The page to open in a browser (``http://127.0.0.1:7000/static/``).
    """

    def __init__(self, port: int | None = None) -> None:
        label = f"meshcat server on {LOOPBACK}:{port if port is not None else 'auto'}"
        if port is not None and not 0 < port < 65536:
            raise CranePinError(f"view: port={port!r}: must be in 1..65535")
        args = [sys.executable, "-u", "-c", _SERVER_CODE, str(os.getpid())] + ([str(port)] if port is not None else [])
        # stderr goes to a file: a pipe nobody reads would block a long-running server once it is full
        self._log = tempfile.TemporaryFile()
        process = subprocess.Popen(
            args, stdin=subprocess.DEVNULL, stdout=subprocess.PIPE, stderr=self._log, start_new_session=True
        )
        self.server_proc = process
        atexit.register(self._stop_server)
        urls: dict[str, str] = {}
        assert process.stdout is not None
        while len(urls) < 2:
            line = process.stdout.readline()
            if not line:
                process.wait()
                reason = _last_line(self._log)
                self._stop_server()
                atexit.unregister(self._stop_server)
                raise CranePinError(f"{label}: did not start: {reason}")
            key, _, value = line.decode("utf-8").strip().partition("=")
            if key in ("zmq_url", "web_url"):
                urls[key] = value
        self.zmq_url = urls["zmq_url"]
        self.web_url = urls["web_url"]
        self.connect_zmq()

    def connect_zmq(self) -> None:
        """Connect the request socket, with a reply timeout so that a dead server raises instead of hanging."""
        self.zmq_socket = self.context.socket(zmq.REQ)
        self.zmq_socket.setsockopt(zmq.RCVTIMEO, REPLY_TIMEOUT_MS)
        self.zmq_socket.setsockopt(zmq.LINGER, 0)
        self.zmq_socket.connect(self.zmq_url)

    def shutdown(self) -> None:
        """Close the socket, stop the server process and wait until it has exited."""
        self.zmq_socket.close(linger=0)
        self._stop_server()
        atexit.unregister(self._stop_server)

    def _stop_server(self) -> None:
        """Stop the server process (also run at interpreter exit) and close its log."""
        _stop_process(self.server_proc)
        if self.server_proc.stdout is not None:
            self.server_proc.stdout.close()
        self._log.close()


def start_server(port: int | None = None) -> meshcat.Visualizer:
    """Start a meshcat server on 127.0.0.1 and connect a visualizer to it.

    Args:
        port: The HTTP port; None for the first free one from 7000 up.

    Returns:
        The visualizer; ``vis.url()`` is the page, :func:`shutdown` stops the server.

    Raises:
        CranePinError: The server cannot start (e.g. the port is in use).
    """
    return meshcat.Visualizer(window=LoopbackWindow(port))


def shutdown(vis: meshcat.Visualizer) -> None:
    """Stop the server behind ``vis`` and wait for it to exit (no-op for a recorder or an external server).

    Args:
        vis: A visualizer from :func:`start_server`, :func:`replay` or ``meshcat.Visualizer()``.
    """
    window = vis.window
    if isinstance(window, LoopbackWindow):
        window.shutdown()
    elif isinstance(getattr(window, "server_proc", None), subprocess.Popen):
        _stop_process(window.server_proc)
    for port, live in list(_live.items()):
        if live.window is window:
            del _live[port]


_live: dict[int, meshcat.Visualizer] = {}  # live servers started by view(), by HTTP port


def _port_of(vis: meshcat.Visualizer) -> int:
    """The HTTP port of a visualizer's page (``http://127.0.0.1:7000/static/`` -> 7000)."""
    return int(vis.url().rsplit(":", 1)[1].split("/", 1)[0])


def serve_forever(vis: meshcat.Visualizer | None = None) -> None:
    """Block while the server(s) run; on return or Ctrl-C (KeyboardInterrupt, re-raised) stop them.

    Args:
        vis: The visualizer whose server to wait for; None for every live server that :func:`view` started.
    """
    targets = [vis] if vis is not None else list(_live.values())
    try:
        for target in targets:
            process = getattr(target.window, "server_proc", None)
            if isinstance(process, subprocess.Popen):
                process.wait()
    finally:
        for target in targets:
            shutdown(target)


# ---------------------------------------------------------------------------------------------------------------------
# Recording the replay


def frame_configurations(
    model: pin.Model, time: np.ndarray, q: np.ndarray, fps: float, *, source: str = "replay"
) -> tuple[np.ndarray, np.ndarray]:
    """Resample a trajectory to animation frames at ``fps`` frames per second of simulated time.

    Frame ``k`` is at ``t_k = t_0 + k / fps`` for ``k = 0 .. floor((t_end - t_0) fps)``; its configuration is
    ``pin.interpolate(model, q_i, q_(i+1), (t_k - t_i) / (t_(i+1) - t_i))`` with ``t_i <= t_k < t_(i+1)`` (exact at
    the samples, geodesic on SO(3)/SE(3) for free-flyer joints).

    Args:
        model: The pinocchio model whose configurations ``q`` are.
        time: Sample times [s], shape ``(n,)``, strictly increasing.
        q: Configurations, shape ``(n, nq)``.
        fps: Frames per second of simulated time [1/s], > 0.
        source: Label for error messages (the results file).

    Returns:
        ``(frame_times, frame_q)``: shapes ``(m,)`` [s] and ``(m, nq)``, ``m = floor((t_end - t_0) fps) + 1``.

    Raises:
        ResultsError: ``time`` or ``q`` has the wrong shape, is not finite, or ``time`` does not increase strictly.
        CranePinError: ``fps`` is not a finite positive number.
    """
    time = np.asarray(time, dtype=np.float64)
    q = np.asarray(q, dtype=np.float64)
    if not (math.isfinite(fps) and fps > 0.0):
        raise CranePinError(f"{where(source, 'replay', 'fps', fps)}: must be a finite number > 0")
    if time.ndim != 1 or time.shape[0] == 0:
        raise ResultsError(f"{where(source, 'dataset time', 'shape', time.shape)}: must be (n,) with n >= 1")
    if q.shape != (time.shape[0], model.nq):
        raise ResultsError(
            f"{where(source, 'dataset q', 'shape', q.shape)}: must be (n, nq) = ({time.shape[0]}, {model.nq})"
        )
    if not (np.all(np.isfinite(time)) and np.all(np.isfinite(q))):
        raise ResultsError(f"{source}: datasets time, q: must be finite")
    if np.any(np.diff(time) <= 0.0):
        raise ResultsError(f"{source}: dataset time: must increase strictly")
    n_frames = int(math.floor((time[-1] - time[0]) * fps + 1e-9)) + 1
    frame_times = time[0] + np.arange(n_frames) / fps
    # a frame at (or, by rounding, a hair past) the last sample shows the last sample
    below = np.clip(np.searchsorted(time, frame_times, side="right") - 1, 0, time.shape[0] - 1)
    frame_q = np.empty((n_frames, model.nq))
    for k, (t, i) in enumerate(zip(frame_times, below, strict=True)):
        if i == time.shape[0] - 1:
            frame_q[k] = q[i]
        else:
            frame_q[k] = pin.interpolate(model, q[i], q[i + 1], (t - time[i]) / (time[i + 1] - time[i]))
    return frame_times, frame_q


def _geometry_nodes(viz: MeshcatVisualizer, visual_model: pin.GeometryModel) -> list[str]:
    """The meshcat node path of every visual geometry, in geometry-id order."""
    return [viz.getViewerNodeName(obj, pin.GeometryType.VISUAL) for obj in visual_model.geometryObjects]


def _dress_scene(vis: meshcat.Visualizer, reach: float, ground_height: float = 0.0) -> None:
    """Ground, background, lights and camera for a model whose geometry stays within ``reach`` [m] of the origin.

    The ground's top is at ``ground_height`` [m] (where the supports stand).
    """
    half = max(5.0, 1.5 * reach)
    ground = vis[GROUND_NODE]
    ground.set_object(mg.Box([2.0 * half, 2.0 * half, GROUND_THICKNESS]), mg.MeshLambertMaterial(color=GROUND_COLOR))
    top = ground_height - GROUND_GAP - GROUND_THICKNESS / 2
    ground.set_transform(pin.SE3(np.eye(3), np.array([0.0, 0.0, top])).homogeneous)
    vis["/Background"].set_property("top_color", SKY_TOP)
    vis["/Background"].set_property("bottom_color", SKY_BOTTOM)
    # meshcat's point lights fade out at 10 m; a crane is larger: no falloff, placed above the scene
    height = 2.0 * max(reach, 1.0)
    for name, sign in (("PointLightNegativeX", 1.0), ("PointLightPositiveX", -1.0)):
        light = vis[f"/Lights/{name}/<object>"]
        light.set_property("distance", 0.0)
        light.set_property("position", [sign * height, sign * height, height])
    vis["/Lights/FillLight/<object>"].set_property("intensity", 0.5)
    # the camera lives in meshcat's y-up frame: world (x, y, z) is (x, z, -y) there
    eye = CAMERA_DIRECTION / np.linalg.norm(CAMERA_DIRECTION) * 1.4 * max(reach, 1.0)
    camera = vis["/Cameras/default/rotated/<object>"]
    camera.set_property("position", [eye[0], eye[2], -eye[1]])
    camera.set_property("far", float(max(100.0, 10.0 * reach)))


def replay(
    model: pin.Model,
    visual_model: pin.GeometryModel,
    time: np.ndarray,
    q: np.ndarray,
    *,
    window: CommandSink | None = None,
    fps: float = 30.0,
    zmq_url: str | None = None,
    source: str = "replay",
    ground_height: float = 0.0,
) -> meshcat.Visualizer:
    """Load a model's visual geometry into Meshcat and record the animation of ``q(t)``.

    Frames are at ``t_k = t_0 + k / fps`` of simulated time, configurations interpolated between samples (see
    :func:`frame_configurations`); the clip's frame rate is ``fps``, so it plays in real time. The animation is set
    with ``play=False`` (press play in the page's Animations panel, or the space bar in :func:`view`'s page). The
    scene shows the configuration of frame 0 before playing.

    Args:
        model: The pinocchio model.
        visual_model: Its visual geometry (``pin.buildGeomFromUrdfString(model, urdf, pin.GeometryType.VISUAL)``).
        time: Sample times [s], shape ``(n,)``, strictly increasing.
        q: Configurations, shape ``(n, model.nq)``.
        window: Any object with ``send(cmd)``, e.g. a recorder in tests; then no server is started or contacted.
        fps: Animation frames per second of simulated time [1/s].
        zmq_url: Connect to a running meshcat server at this ZeroMQ address instead of starting one (ignored with
            ``window``). With neither, a server on 127.0.0.1 is started (:func:`start_server`).
        source: Label for error messages (the results file).
        ground_height: Height of the ground's top [m] (the lowest support point of a crane).

    Returns:
        The visualizer holding the scene: ``vis.url()`` for a server, ``vis.static_html()`` for a page.

    Raises:
        ResultsError: ``time`` or ``q`` is malformed (see :func:`frame_configurations`).
        CranePinError: ``fps`` is not positive, or the server cannot start.
    """
    _, frame_q = frame_configurations(model, time, q, fps, source=source)
    if window is not None:
        vis = meshcat.Visualizer(window=window)
    elif zmq_url is not None:
        vis = meshcat.Visualizer(zmq_url=zmq_url)
    else:
        vis = start_server()
    viz = MeshcatVisualizer(model, None, visual_model)
    viz.initViewer(viewer=vis)
    viz.loadViewerModel(rootNodeName=MODEL_NODE)
    nodes = _geometry_nodes(viz, visual_model)
    data = model.createData()
    geometry_data = pin.GeometryData(visual_model)
    animation = Animation(default_framerate=fps)
    reach = 0.0
    for k, qk in enumerate(frame_q):
        pin.forwardKinematics(model, data, qk)
        pin.updateGeometryPlacements(model, data, visual_model, geometry_data)
        frame = animation.at_frame(vis, k)
        for node, placement in zip(nodes, geometry_data.oMg, strict=True):
            frame[node].set_transform(placement.homogeneous)
            reach = max(reach, float(np.linalg.norm(placement.translation)))
    # frame 0 as the still pose; its transform also carries mesh scales, which the animation (position and
    # quaternion tracks) leaves untouched
    viz.display(frame_q[0])
    _dress_scene(vis, reach, ground_height)
    vis.set_animation(animation, play=False)
    return vis


# ---------------------------------------------------------------------------------------------------------------------
# The page and the CLI verb


def _read_viz(name: str) -> str:
    """One file of the page's template, styles or script (package data ``crane_pin.viz``)."""
    return (viz_dir() / name).read_text(encoding="utf-8")


def replay_page(scene_html: str, *, model_name: str, t_start: float, t_end: float) -> str:
    """Put crane-pin's title, info panel, styles and script into meshcat's static page.

    Args:
        scene_html: ``vis.static_html()`` of a recorded scene (meshcat 0.3.2's page).
        model_name: The model's name (URDF ``<robot name>``).
        t_start: First sample time [s].
        t_end: Last sample time [s].

    Returns:
        The self-contained page.

    Raises:
        CranePinError: ``scene_html`` is not meshcat's page (no ``<title>`` or ``</body>``).
    """
    title = f"crane-pin replay: {model_name}"
    if "</body>" not in scene_html or "<title>MeshCat</title>" not in scene_html:
        raise CranePinError("meshcat static_html(): not the page of meshcat 0.3.2 (no <title>MeshCat</title>, </body>)")
    overlay = Template(_read_viz(PAGE_TEMPLATE)).substitute(
        styles=_read_viz(PAGE_STYLES),
        script=_read_viz(PAGE_SCRIPT),
        title=html_escape.escape(title),
        model=html_escape.escape(model_name),
        t_start=f"{t_start:.6g}",
        t_end=f"{t_end:.6g}",
        replay_json=json.dumps({"model": model_name, "t_start": t_start, "t_end": t_end}).replace("</", "<\\/"),
    )
    page = scene_html.replace("<title>MeshCat</title>", f"<title>{html_escape.escape(title)}</title>", 1)
    head, _, tail = page.rpartition("</body>")
    return f"{head}{overlay}</body>{tail}"


def write_html(vis: meshcat.Visualizer, path: str | Path, *, model_name: str, t_start: float, t_end: float) -> Path:
    """Write the self-contained replay page of a recorded scene, atomically (temporary file + ``os.replace``).

    Args:
        vis: A visualizer connected to a server (its scene is read with ``static_html()``).
        path: The HTML file to write; its directory must exist.
        model_name: The model's name, shown in the page.
        t_start: First sample time [s].
        t_end: Last sample time [s].

    Returns:
        The path written.

    Raises:
        ResultsError: The file cannot be written.
    """
    page = replay_page(vis.static_html(), model_name=model_name, t_start=t_start, t_end=t_end)
    target = Path(path)
    with atomic_output(target) as tmp:
        tmp.write_text(page, encoding="utf-8")
    return target


def _ground_height(crane: CraneModel, q: np.ndarray) -> float:
    """The lowest support point at configuration q [m] (0 without supports): where the crane stands."""
    supports = crane.tags.supports
    if not supports:
        return 0.0
    data = crane.pin_model.createData()
    pin.forwardKinematics(crane.pin_model, data, q)
    heights = []
    for support in supports:
        joint, local = crane.point_in_joint(support.link, support.xyz)
        heights.append(float(data.oMi[joint].act(local)[2]))
    return min(heights)


def view(
    results: ResultsLike,
    *,
    html: str | Path | None = None,
    port: int | None = None,
    open_browser: bool = False,
    fps: float = 30.0,
) -> Path | str:
    """Replay a simulation in the browser: ``crane-pin view RESULTS.h5 [--html replay.html] [--port N]``.

    The model is rebuilt from the URDF text in ``results.attrs["model"]``; ``results["time"]`` and ``results["q"]``
    give the motion (see :func:`replay`).

    With ``html``: records the scene on a temporary server (on ``port`` if given), writes the self-contained page
    atomically, stops the server and returns the page's path. Without: loads the scene into a live server on
    127.0.0.1 (``port``, or the first free one from 7000; a server this process already runs on that port is reused),
    prints its URL and returns it; the server runs until :func:`serve_forever` returns (the CLI calls it and stops on
    Ctrl-C) or the process exits.

    Args:
        results: The results of a simulation (:class:`crane_pin.results.Results`).
        html: The page to write, or None for a live server.
        port: The server's HTTP port; None for the first free one.
        open_browser: Open the page (or the live URL) in the default web browser.
        fps: Animation frames per second of simulated time [1/s].

    Returns:
        The path of the page written, or the URL of the live server.

    Raises:
        ResultsError: The results hold no model, time or q, or they do not fit each other.
        ModelError: The URDF in the results cannot be loaded.
        CranePinError: The server cannot start.
    """
    source = results.source
    urdf = results.attrs.get("model")
    if urdf is None:
        raise ResultsError(f"{source}: attribute 'model': missing (the URDF text of the simulated model)")
    if not isinstance(urdf, str) or not urdf.strip():
        raise ResultsError(f"{where(source, 'attribute model', 'type', type(urdf).__name__)}: must be URDF text")
    crane = load_model_text(urdf, source=f"{source}: attribute 'model'")
    scenario_text = results.attrs.get("scenario")
    if isinstance(scenario_text, str) and "[load]" in scenario_text:  # the load's bodies are the scenario's
        from crane_pin.rigging import attach_load
        from crane_pin.scenario import loads_scenario

        crane, _ = attach_load(crane, loads_scenario(scenario_text, name=f"{source}: attribute 'scenario'"))
    time, q = results["time"], results["q"]
    ground = _ground_height(crane, q[0])
    if html is not None:
        vis = start_server(port)
        try:
            replay(crane.pin_model, crane.visual_model, time, q, window=vis.window, fps=fps, source=source,
                   ground_height=ground)
            page = write_html(vis, html, model_name=crane.name, t_start=float(time[0]), t_end=float(time[-1]))
        finally:
            shutdown(vis)
        if open_browser:
            webbrowser.open(page.resolve().as_uri(), new=2)
        return page
    for stale in [vis for vis in _live.values() if vis.window.server_proc.poll() is not None]:
        shutdown(stale)
    live = _live.get(port) if port is not None else next(iter(_live.values()), None)
    if live is None:
        live = start_server(port)
        _live[_port_of(live)] = live
    else:
        live.delete()
    replay(
        crane.pin_model, crane.visual_model, time, q, window=live.window, fps=fps, source=source, ground_height=ground
    )
    url = str(live.url())
    print(f"crane-pin view: {crane.name} at {url} (Ctrl-C to stop)", flush=True)
    if open_browser:
        webbrowser.open(url, new=2)
    return url
