"""The replay's server: meshcat's bridge bound to 127.0.0.1, run as a subprocess, and the live servers of a process.

meshcat's own server (``meshcat-server``, ``meshcat.Visualizer()``) serves HTTP on every interface. The server that
this module starts is meshcat's bridge with its HTTP/websocket server bound to 127.0.0.1 only (ZeroMQ is on
127.0.0.1 too), run as a subprocess and stopped with :func:`shutdown` (``Visualizer.close()`` of meshcat 0.3.2 is
broken). Its page is meshcat's, with crane-pin's panel put in (:func:`inject_overlay`) from the overlay file that
:func:`crane_pin.viewer.view` writes for it.
"""

from __future__ import annotations

import atexit
import html as html_escape
import os
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path
from typing import IO, Any

import meshcat
import tornado.ioloop
import tornado.web
import zmq
from meshcat.servers.zmqserver import (
    VIEWER_HTML,
    VIEWER_ROOT,
    StaticFileHandlerNoCache,
    WebSocketHandler,
    ZMQWebSocketBridge,
)
from meshcat.visualizer import ViewerWindow

from crane_pin.errors import CranePinError
from crane_pin.results import atomic_output

__all__ = [
    "LOOPBACK",
    "OVERLAY_FILE",
    "LoopbackWindow",
    "inject_overlay",
    "live_server",
    "set_overlay",
    "serve_forever",
    "shutdown",
    "start_server",
]

LOOPBACK = "127.0.0.1"
REPLY_TIMEOUT_MS = 120_000  # [ms] a server that does not answer within this is dead
PARENT_CHECK_MS = 1000  # [ms] how often the server checks that the process that started it still runs
OVERLAY_FILE = "overlay.html"  # what the live server injects into meshcat's page
_SERVER_CODE = "import sys; from crane_pin.viewer.server import _run_server; _run_server(sys.argv[1:])"


def inject_overlay(page: str, overlay: str, title: str) -> str:
    """Put an overlay before meshcat's page's last ``</body>`` and the title into its ``<title>``.

    Args:
        page: meshcat 0.3.2's page (its ``index.html``, or ``static_html()`` of a recorded scene).
        overlay: The HTML to insert.
        title: The page's title.

    Returns:
        The page with the overlay.

    Raises:
        CranePinError: ``page`` is not meshcat 0.3.2's page (no ``<title>MeshCat</title>`` or ``</body>``).
    """
    if "</body>" not in page or "<title>MeshCat</title>" not in page:
        raise CranePinError("meshcat static_html(): not the page of meshcat 0.3.2 (no <title>MeshCat</title>, </body>)")
    page = page.replace("<title>MeshCat</title>", f"<title>{html_escape.escape(title)}</title>", 1)
    head, _, tail = page.rpartition("</body>")
    return f"{head}{overlay}</body>{tail}"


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
            page = inject_overlay(page, body, title)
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


def live_server(port: int | None = None) -> meshcat.Visualizer:
    """The live server of this process on ``port`` (any one it runs for None), emptied; else a new one.

    Servers that have exited are forgotten first. The server is kept in the process's live servers, which
    :func:`serve_forever` waits for.

    Args:
        port: The HTTP port; None for a server this process already runs, else the first free port from 7000 up.

    Returns:
        The visualizer, its scene deleted when it was reused.

    Raises:
        CranePinError: A new server cannot start (e.g. the port is in use).
    """
    for stale in [vis for vis in _live.values() if vis.window.server_proc.poll() is not None]:
        shutdown(stale)
    live = _live.get(port) if port is not None else next(iter(_live.values()), None)
    if live is None:
        live = start_server(port)
        _live[_port_of(live)] = live
    else:
        live.delete()
    return live


def set_overlay(vis: meshcat.Visualizer, title: str, overlay: str) -> None:
    """Give a live server's page a title and an overlay (written atomically: a page served meanwhile is whole).

    Args:
        vis: A visualizer from :func:`start_server` or :func:`live_server`.
        title: The page's title.
        overlay: The HTML the server puts before meshcat's ``</body>`` (:func:`inject_overlay`).
    """
    with atomic_output(vis.window.overlay) as tmp:
        tmp.write_text(title + "\n" + overlay, encoding="utf-8")
