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

Beside the model (:class:`SceneExtras`, under ``/meshcat/crane-pin``): ropes and slings as lines between their end
points (a unit segment along x, placed at end A, turned onto ``B - A`` and scaled by ``|B - A|`` in every frame), the
supports as markers (the ground is lowered by the markers' diameter so that they show), and optionally one arrow per
support force, of length ``|f| n_s / W * FORCE_ARROW_PER_SHARE`` [m] (``W`` the weight of the whole model, ``n_s`` the
number of supports: a support that carries its even share of the weight draws 1.5 m). End points come from forward
kinematics of the frame configurations, so a rope always meets the bodies it joins.

The page (:func:`replay_page`) puts a plot panel beside the scene: the chosen outputs over time, a cursor at the
animation's time, click or drag to seek; it plays on open, ``#t=9.0`` opens it at that simulated time and
``#t=9.0&paused`` paused there. The plotted data are embedded (at most ``MAX_PLOT_BUCKETS`` min/max pairs per
column), so the file needs no network. The live viewer serves the same page: its server injects the panel into
meshcat's page (``/static/``), from the file that :func:`view` writes for it.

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
import shutil
import subprocess
import sys
import tempfile
import webbrowser
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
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
EXTRAS_NODE = "crane-pin"  # ropes, supports and forces live at /meshcat/crane-pin/...
ROPE_COLOR = 0x202020
SLING_COLOR = 0x8B4513
SUPPORT_COLOR = 0xC0392B
FORCE_COLOR = 0x1F6FD0
SUPPORT_MARKER = 0.08  # [m] marker radius
FORCE_ARROW_PER_SHARE = 1.5  # [m] arrow length of a support force equal to its even share of the weight
FORCE_HEAD = 0.12  # [m] length of an arrow's head
MAX_PLOT_BUCKETS = 2000  # plotted series keep the min and max of each of at most this many buckets
OVERLAY_FILE = "overlay.html"  # what the live server injects into meshcat's page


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

    def __contains__(self, name: object) -> bool:
        """Whether a dataset of that name exists."""

    def names(self) -> list[str]:
        """All dataset names."""


# ---------------------------------------------------------------------------------------------------------------------
# Server bound to 127.0.0.1


class _LoopbackApplication(tornado.web.Application):
    """A tornado application that listens on 127.0.0.1 whatever address it is asked for."""

    def listen(self, port: int, address: str | None = None, **kwargs: Any) -> Any:
        """Listen on ``127.0.0.1:port``; ``address`` is ignored."""
        return super().listen(port, LOOPBACK, **kwargs)


class _ReplayPageHandler(tornado.web.RequestHandler):
    """meshcat's viewer page with crane-pin's panel (the overlay file :func:`view` writes) injected."""

    def initialize(self, overlay: Path | None) -> None:
        """Tornado's per-request setup: the overlay file (None or missing: meshcat's page as it is)."""
        self.overlay = overlay

    def get(self, *args: Any) -> None:
        """Serve the page, never cached (a new replay replaces the overlay)."""
        page = (Path(VIEWER_ROOT) / VIEWER_HTML).read_text(encoding="utf-8")
        if self.overlay is not None and self.overlay.is_file():
            title, _sep, body = self.overlay.read_text(encoding="utf-8").partition("\n")
            page = _inject(page, body, title)
        self.set_header("Cache-Control", "no-store, no-cache, must-revalidate, max-age=0")
        self.set_header("Content-Type", "text/html; charset=utf-8")
        self.write(page)


class _LoopbackBridge(ZMQWebSocketBridge):
    """meshcat's ZeroMQ/websocket bridge with the same routes, served on 127.0.0.1 only."""

    overlay: Path | None = None  # set before construction (make_app runs in the base class's __init__)

    def make_app(self) -> tornado.web.Application:
        """Meshcat's routes (viewer files, websocket) on a loopback-only application; its page with the panel."""
        return _LoopbackApplication(
            [
                (r"/static/(index\.html)?", _ReplayPageHandler, {"overlay": self.overlay}),
                (r"/static/(.*)", StaticFileHandlerNoCache, {"path": VIEWER_ROOT, "default_filename": VIEWER_HTML}),
                (r"/", WebSocketHandler, {"bridge": self}),
            ]
        )


def _run_server(argv: list[str]) -> None:
    """Body of the server subprocess: ``argv`` is ``[parent pid, port or "", overlay file or ""]``.

    Prints the two URLs, then serves until terminated or until its parent is gone (a parent killed by a signal runs
    no atexit handler, and a server nobody owns must not stay behind).
    """
    parent = int(argv[0])
    port = int(argv[1]) if len(argv) > 1 and argv[1] else None
    _LoopbackBridge.overlay = Path(argv[2]) if len(argv) > 2 and argv[2] else None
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
        overlay: The file whose panel the server puts into its page (first line: the page title); in a temporary
            folder removed with the server.
    """

    def __init__(self, port: int | None = None) -> None:
        label = f"meshcat server on {LOOPBACK}:{port if port is not None else 'auto'}"
        if port is not None and not 0 < port < 65536:
            raise CranePinError(f"view: port={port!r}: must be in 1..65535")
        self.overlay_dir = Path(tempfile.mkdtemp(prefix="crane-pin-view-"))
        self.overlay = self.overlay_dir / OVERLAY_FILE
        args = [sys.executable, "-u", "-c", _SERVER_CODE, str(os.getpid()), "" if port is None else str(port),
                str(self.overlay)]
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
        shutil.rmtree(self.overlay_dir, ignore_errors=True)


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
    n_frames = frame_count(float(time[0]), float(time[-1]), fps)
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


def frame_count(t_start: float, t_end: float, fps: float) -> int:
    """Number of animation frames of a clip from ``t_start`` to ``t_end`` [s]: ``floor((t_end - t_start) fps) + 1``."""
    return int(math.floor((t_end - t_start) * fps + 1e-9)) + 1


@dataclass(frozen=True)
class PointRef:
    """A point fixed on a body: the pinocchio joint that moves it and its position in that joint's frame [m]."""

    joint: int
    local: np.ndarray

    def world(self, data: pin.Data) -> np.ndarray:
        """The point in the world [m] at the kinematics in ``data``."""
        return np.asarray(data.oMi[self.joint].act(self.local)) if self.joint > 0 else self.local


@dataclass(frozen=True)
class SceneExtras:
    """What the replay draws beside the model's geometry.

    Attributes:
        segments: Ropes and slings: ``(name, kind, end A, end B)``, kind ``"rope"`` or ``"sling"``.
        markers: Supports: ``(name, point)``.
        forces: Support forces: ``(name, point, force)``, force [N] in world axes at the sample times, ``(n, 3)``.
        weight: The share of the weight the arrows are scaled to [N]: the model's weight over the number of supports.
    """

    segments: tuple[tuple[str, str, PointRef, PointRef], ...] = ()
    markers: tuple[tuple[str, PointRef], ...] = ()
    forces: tuple[tuple[str, PointRef, np.ndarray], ...] = ()
    weight: float = 1.0

    @property
    def n_nodes(self) -> int:
        """Number of animated nodes (one per segment and marker, two per arrow: shaft and head)."""
        return len(self.segments) + len(self.markers) + 2 * len(self.forces)


def _segment_pose(a: np.ndarray, b: np.ndarray, axis: np.ndarray) -> tuple[np.ndarray, float]:
    """Placement (4x4, no scale) that turns ``axis`` onto ``b - a`` with its origin at ``a``, and ``|b - a|`` [m]."""
    delta = b - a
    length = float(np.linalg.norm(delta))
    rotation = (
        pin.Quaternion.FromTwoVectors(axis, delta / length).matrix() if length > 1e-12 else np.eye(3)
    )
    pose = np.eye(4)
    pose[:3, :3] = rotation
    pose[:3, 3] = a
    return pose, length


def _extras_nodes(extras: SceneExtras) -> tuple[list[str], list[str], list[str]]:
    """Node paths of the segments, markers and force arrows (arrows: shaft and head)."""
    base = f"{EXTRAS_NODE}"
    segments = [f"{base}/{kind}s/{name}" for name, kind, _, _ in extras.segments]
    markers = [f"{base}/supports/{name}" for name, _ in extras.markers]
    forces = [f"{base}/forces/{name}" for name, _, _ in extras.forces]
    return segments, markers, forces


def _load_extras(vis: meshcat.Visualizer, extras: SceneExtras) -> None:
    """The geometry of ropes (unit segments along x), support markers and force arrows (shaft along x, head along y)."""
    segments, markers, forces = _extras_nodes(extras)
    unit = mg.PointsGeometry(np.array([[0.0, 1.0], [0.0, 0.0], [0.0, 0.0]]))
    for node, (_, kind, _, _) in zip(segments, extras.segments, strict=True):
        color = ROPE_COLOR if kind == "rope" else SLING_COLOR
        vis[node].set_object(mg.Line(unit, mg.LineBasicMaterial(color=color, linewidth=2.0)))
    for node in markers:
        vis[node].set_object(mg.Sphere(SUPPORT_MARKER), mg.MeshLambertMaterial(color=SUPPORT_COLOR))
    for node in forces:
        vis[f"{node}/shaft"].set_object(mg.Line(unit, mg.LineBasicMaterial(color=FORCE_COLOR, linewidth=2.0)))
        head = mg.Cylinder(FORCE_HEAD, radiusTop=0.0, radiusBottom=0.4 * FORCE_HEAD)
        vis[f"{node}/head"].set_object(head, mg.MeshLambertMaterial(color=FORCE_COLOR))


def _extras_frame(
    extras: SceneExtras, data: pin.Data, forces: np.ndarray
) -> list[tuple[str, np.ndarray, list[float]]]:
    """``(node, placement 4x4, scale)`` of every extra node at the kinematics in ``data``.

    Args:
        extras: What to draw.
        data: Kinematics of the frame's configuration.
        forces: The support forces at the frame's time [N], shape ``(n_forces, 3)``.
    """
    segments, markers, arrows = _extras_nodes(extras)
    placed: list[tuple[str, np.ndarray, list[float]]] = []
    x_axis, y_axis = np.array([1.0, 0.0, 0.0]), np.array([0.0, 1.0, 0.0])
    for node, (_, _, end_a, end_b) in zip(segments, extras.segments, strict=True):
        pose, length = _segment_pose(end_a.world(data), end_b.world(data), x_axis)
        placed.append((node, pose, [max(length, 1e-9), 1.0, 1.0]))
    for node, (_, point) in zip(markers, extras.markers, strict=True):
        pose = np.eye(4)
        pose[:3, 3] = point.world(data)
        placed.append((node, pose, [1.0, 1.0, 1.0]))
    for node, (_, point), force in zip(arrows, [(n, p) for n, p, _ in extras.forces], forces, strict=True):
        start = point.world(data)
        tip = start + force * (FORCE_ARROW_PER_SHARE / extras.weight)
        pose, length = _segment_pose(start, tip, x_axis)
        placed.append((f"{node}/shaft", pose, [max(length - FORCE_HEAD, 1e-9), 1.0, 1.0]))
        head, _ = _segment_pose(start, tip, y_axis)  # meshcat's cylinder runs along y, centred
        head[:3, 3] = tip - head[:3, 1] * (FORCE_HEAD / 2)
        visible = 1.0 if length > FORCE_HEAD else 1e-9
        placed.append((f"{node}/head", head, [visible, visible, visible]))
    return placed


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
    extras: SceneExtras | None = None,
) -> meshcat.Visualizer:
    """Load a model's visual geometry into Meshcat and record the animation of ``q(t)``.

    Frames are at ``t_k = t_0 + k / fps`` of simulated time, configurations interpolated between samples (see
    :func:`frame_configurations`); the clip's frame rate is ``fps``, so it plays in real time. The animation is set
    with ``play=False``: :func:`view`'s page starts it (at ``#t=...``); meshcat's own controls play it too. The scene
    shows the configuration of frame 0 before playing. ``extras`` (ropes, supports, forces) follow the same frames:
    their end points by forward kinematics of the frame's configuration, the forces interpolated linearly in time.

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
        extras: Ropes, slings, support markers and force arrows to draw (see :class:`SceneExtras`).

    Returns:
        The visualizer holding the scene: ``vis.url()`` for a server, ``vis.static_html()`` for a page.

    Raises:
        ResultsError: ``time`` or ``q`` is malformed (see :func:`frame_configurations`).
        CranePinError: ``fps`` is not positive, or the server cannot start.
    """
    frame_times, frame_q = frame_configurations(model, time, q, fps, source=source)
    extras = extras if extras is not None else SceneExtras()
    frame_forces = np.zeros((len(frame_times), len(extras.forces), 3))
    for k, (_, _, force) in enumerate(extras.forces):
        for axis in range(3):
            frame_forces[:, k, axis] = np.interp(frame_times, time, force[:, axis])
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
    _load_extras(vis, extras)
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
        for node, pose, scale in _extras_frame(extras, data, frame_forces[k]):
            frame[node].set_transform(pose)
            frame[node].set_property("scale", "vector3", scale)
    # frame 0 as the still pose; its transform also carries mesh scales, which the animation (position and
    # quaternion tracks) leaves untouched
    viz.display(frame_q[0])
    pin.forwardKinematics(model, data, frame_q[0])
    for node, pose, scale in _extras_frame(extras, data, frame_forces[0]):
        vis[node].set_transform(pose @ np.diag([*scale, 1.0]))
    _dress_scene(vis, reach, ground_height)
    vis.set_animation(animation, play=False)
    return vis


# ---------------------------------------------------------------------------------------------------------------------
# The page and the CLI verb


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
    """The seat acceleration (or the first output point's) and the drive load with the largest peak."""
    names = list(results.names())
    chosen = []
    points = [n for n in names if n.startswith("points/") and n.endswith("/acceleration")]
    if points:
        chosen.append("points/seat/acceleration" if "points/seat/acceleration" in points else points[0])
    drives = [n for n in names if n.startswith("drives/") and n.endswith("/load")]
    if drives:
        chosen.append(max(drives, key=lambda n: float(np.max(np.abs(results[n]))) if len(results[n]) else 0.0))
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
    title = f"crane-pin replay: {model_name}"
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


def _inject(page: str, overlay: str, title: str) -> str:
    """Put the overlay before the page's last ``</body>`` and the title into its ``<title>``."""
    if "</body>" not in page or "<title>MeshCat</title>" not in page:
        raise CranePinError("meshcat static_html(): not the page of meshcat 0.3.2 (no <title>MeshCat</title>, </body>)")
    page = page.replace("<title>MeshCat</title>", f"<title>{html_escape.escape(title)}</title>", 1)
    head, _, tail = page.rpartition("</body>")
    return f"{head}{overlay}</body>{tail}"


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
    return _inject(scene_html, overlay, f"crane-pin replay: {model_name}")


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


def scene_extras(
    crane: CraneModel, load: Any, results: ResultsLike, *, forces: bool = True, gravity: float = 9.81
) -> SceneExtras:
    """Ropes, slings, supports and (optionally) support-force arrows of a crane, for :func:`replay`.

    Args:
        crane: The model (with the load's bodies, if the scenario hangs one: :func:`crane_pin.rigging.attach_load`).
        load: The :class:`crane_pin.rigging.LoadBodies` of the load, or None.
        results: The results (``supports/<s>/force`` for the arrows).
        forces: Draw an arrow per support force found in the results.
        gravity: |g| [m/s^2] for the weight the arrows are scaled to.

    Returns:
        What to draw; the arrows are scaled to each support's even share of the model's weight.
    """
    links = crane.links
    segments: list[tuple[str, str, PointRef, PointRef]] = []

    def point(link: str, xyz: Any) -> PointRef:
        joint, local = crane.point_in_joint(link, (float(xyz[0]), float(xyz[1]), float(xyz[2])))
        return PointRef(joint, np.asarray(local, dtype=float))

    for rope in crane.tags.ropes:
        if load is not None and rope.name == load.rope.name:
            end_link, end_xyz = load.rope_end
        elif rope.link_b in links:
            end_link, end_xyz = rope.link_b, rope.xyz_b
        else:  # a rope to a load body the scenario does not hang
            continue
        segments.append((rope.name, "rope", point(rope.link_a, rope.xyz_a), point(end_link, end_xyz)))
    if load is not None and load.slings:
        for sling in load.slings:
            segments.append((sling.name, "sling", point("hook", (0.0, 0.0, 0.0)), point("load", sling.corner)))
    markers = tuple((spec.name, point(spec.link, spec.xyz)) for spec in crane.tags.supports)
    arrows = tuple(
        (name, ref, np.asarray(results[f"supports/{name}/force"], dtype=float))
        for name, ref in markers
        if forces and f"supports/{name}/force" in results
    )
    share = max(crane.total_mass * gravity / max(len(markers), 1), 1e-9)
    return SceneExtras(tuple(segments), markers, arrows, share)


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
        from crane_pin.errors import ScenarioError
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
    ground = _ground_height(crane, q[0]) - (2.0 * SUPPORT_MARKER if extras.markers else 0.0)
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
    for stale in [vis for vis in _live.values() if vis.window.server_proc.poll() is not None]:
        shutdown(stale)
    live = _live.get(port) if port is not None else next(iter(_live.values()), None)
    if live is None:
        live = start_server(port)
        _live[_port_of(live)] = live
    else:
        live.delete()
    replay(
        crane.pin_model, crane.visual_model, time, q, window=live.window, fps=fps, source=source,
        ground_height=ground, extras=extras,
    )
    with atomic_output(live.window.overlay) as tmp:  # the server injects it into its page
        title = f"crane-pin replay: {crane.name}"
        tmp.write_text(title + "\n" + overlay_html(**page_args), encoding="utf-8")
    url = str(live.url())
    print(f"crane-pin view: {crane.name} at {url} (Ctrl-C to stop)", flush=True)
    if open_browser:
        webbrowser.open(url, new=2)
    return url
