"""The view in a browser: a self-contained HTML file, a live meshcat server, a PNG by headless Chromium.

* :func:`write_html`: meshcat's static page (viewer JavaScript and scene inlined; opens offline).
  It is made without a server: :class:`SceneRecorder` is a meshcat "window" that keeps the scene
  tree in memory exactly as meshcat's zmq server does and writes the same document.
* :func:`serve`: starts ``meshcat.servers.zmqserver`` as a child in its own process group, draws the
  view, yields the URL and always kills the group on exit (the server outlives a SIGTERM of its
  parent otherwise; on Linux it is also told to die with its parent). meshcat's own window prints
  and blocks forever on a dead server, so :class:`ServerWindow` (zmq with timeouts) replaces it;
  ``vis.wait()`` and ``get_image()`` are never used (they hang or wedge the server).
* :func:`render_png`: the static page screenshot by real headless Chromium with the flags checked on
  Debian's Chromium: ``--headless --no-sandbox --disable-gpu
  --enable-unsafe-swiftshader`` keep WebGL on SwiftShader (``--use-gl=swiftshader`` would disable
  it), the rest stop background traffic; a fresh ``--user-data-dir`` each time, removed afterwards;
  every request goes to an unreachable proxy and no host name resolves, so the page must be
  self-contained. For the screenshot the scene commands run synchronously before the load event.
"""

from __future__ import annotations

import base64
import contextlib
import logging
import os
import re
import selectors
import signal
import subprocess
import sys
import tempfile
import threading
import time
import warnings
from dataclasses import replace
from pathlib import Path

with warnings.catch_warnings():
    warnings.simplefilter("ignore", DeprecationWarning)   # meshcat imports zmq's deprecated ioloop
    import meshcat
    import umsgpack
    import zmq
    from meshcat.servers.tree import SceneTree, find_node, walk

from .chromium import find_chromium, screenshot
from ..exceptions import ModcalError
from ..files import write_atomic
from .processes import die_with_parent, kill_process_group
from .scene import ViewInfo, ViewOptions, build_scene, prepare_scene

log = logging.getLogger(__name__)

VIEWER_JS = Path(meshcat.__file__).parent / "viewer" / "dist" / "main.min.js"
COMMANDS = ("set_transform", "set_object", "delete", "set_property", "set_animation")
HIDE_CONTROLS = "<style>.dg { display: none !important; }</style>"
_FETCH_COMMAND = re.compile(r'fetch\("data:application/octet-binary;base64,([A-Za-z0-9+/=]*)"\)\s*'
                            r'\.then\(res => res\.arrayBuffer\(\)\)\s*'
                            r'\.then\(buffer => viewer\.handle_command_bytearray\(new Uint8Array\(buffer\)\)\);')
_RUN_COMMAND = ("<script>function modcalCommand(b64) { const s = atob(b64); const a = new Uint8Array(s.length); "
                "for (let i = 0; i < s.length; i++) a[i] = s.charCodeAt(i); viewer.handle_command_bytearray(a); }"
                "</script>")


# -- static HTML without a server -------------------------------------------------------------------
def _command_script(data: bytes) -> str:
    return """
fetch("data:application/octet-binary;base64,{}")
    .then(res => res.arrayBuffer())
    .then(buffer => viewer.handle_command_bytearray(new Uint8Array(buffer)));
    """.format(base64.b64encode(data).decode("utf-8"))


def static_html(tree) -> str:
    """The self-contained page of a scene tree: the same document as meshcat's server ``get_scene``."""
    commands = ""
    for node in walk(tree):
        blobs = [node.object] + list(node.properties) + [node.transform, node.animation]
        commands += "".join(_command_script(b) for b in blobs if b is not None)
    return """
                <!DOCTYPE html>
                <html>
                    <head> <meta charset=utf-8> <title>MeshCat</title> </head>
                    <body>
                        <div id="meshcat-pane">
                        </div>
                        <script>
                            {mainminjs}
                        </script>
                        <script>
                            var viewer = new MeshCat.Viewer(document.getElementById("meshcat-pane"));
                            {commands}
                        </script>
                         <style>
                            body {{margin: 0; }}
                            #meshcat-pane {{
                                width: 100vw;
                                height: 100vh;
                                overflow: hidden;
                            }}
                        </style>
                        <script id="embedded-json"></script>
                    </body>
                </html>
            """.format(mainminjs=VIEWER_JS.read_text(encoding="utf-8"), commands=commands)


class SceneRecorder:
    """A meshcat window that records the scene in memory (as ``ZMQWebSocketBridge.handle_zmq`` does).

    ``vis = meshcat.Visualizer(window=SceneRecorder())``; then ``vis.static_html()`` is the page.
    """

    web_url = None

    def __init__(self):
        self.tree = SceneTree()

    def send(self, command) -> None:
        cmd = command.lower()
        kind, path = cmd["type"], [p for p in cmd["path"].split("/") if p]
        if kind not in COMMANDS:
            raise ModcalError(f"meshcat command {kind!r} cannot be recorded; allowed: {COMMANDS}")
        data = umsgpack.packb(cmd)
        if kind == "delete":
            if path:
                find_node(self.tree, path[:-1]).pop(path[-1], None)
            else:
                self.tree = SceneTree()
            return
        node = find_node(self.tree, path)
        if kind == "set_transform":
            node.transform = data
        elif kind == "set_object":
            node.object, node.properties = data, []
        elif kind == "set_property":
            node.properties.append(data)
        else:
            node.animation = data

    def get_scene(self) -> str:
        return static_html(self.tree)

    def get_image(self):
        raise ModcalError("an offline meshcat scene has no browser to capture; use render_png")


def scene_html(nominal, calibrated=None, data=None, options: ViewOptions = ViewOptions()) -> tuple[str, ViewInfo]:
    """The view as a self-contained HTML page, and what was drawn."""
    vis = meshcat.Visualizer(window=SceneRecorder())
    info = build_scene(vis, nominal, calibrated, data, options)
    return vis.static_html(), info


def _check_output(path) -> Path:
    path = Path(path)
    folder = path.parent if str(path.parent) else Path(".")
    if not folder.is_dir():
        raise ModcalError(f"cannot write {str(path)!r}: folder {str(folder)!r} does not exist")
    return path


def write_html(path, nominal, calibrated=None, data=None, options: ViewOptions = ViewOptions()) -> ViewInfo:
    """Write the view as a self-contained HTML file (opens offline in a browser), atomically."""
    path = _check_output(path)
    html, info = scene_html(nominal, calibrated, data, options)
    write_atomic(path, html)
    log.info("wrote %s (%.1f MB)", path, len(html) / 1e6)
    return replace(info, html_path=str(path))


# -- the live server --------------------------------------------------------------------------------
class ServerWindow:
    """A meshcat window talking to a server over zmq, with timeouts."""

    def __init__(self, zmq_url: str, web_url: str, timeout_s: float):
        self.zmq_url, self.web_url, self.timeout_s = zmq_url, web_url, timeout_s
        self.socket = zmq.Context.instance().socket(zmq.REQ)
        for option in (zmq.RCVTIMEO, zmq.SNDTIMEO):
            self.socket.setsockopt(option, int(timeout_s * 1000))
        self.socket.setsockopt(zmq.LINGER, 0)
        self.socket.connect(zmq_url)

    def _request(self, frames) -> bytes:
        try:
            self.socket.send_multipart(frames)
            return self.socket.recv()
        except zmq.ZMQError as err:
            raise ModcalError(f"the meshcat server at {self.zmq_url} did not answer within "
                              f"{self.timeout_s:g} s ({err})") from None

    def send(self, command) -> None:
        cmd = command.lower()
        reply = self._request([cmd["type"].encode("utf-8"), cmd["path"].encode("utf-8"), umsgpack.packb(cmd)])
        if reply != b"ok":
            raise ModcalError(f"the meshcat server refused a {cmd['type']} command: {reply[:200]!r}")

    def get_scene(self) -> str:
        return self._request([b"get_scene"]).decode("utf-8")

    def get_image(self):
        raise ModcalError("images are not captured from the live server (that can wedge it); use render_png")

    def close(self) -> None:
        self.socket.close(linger=0)


class LiveServer:
    """A meshcat server child process and a ``meshcat.Visualizer`` (``vis``) connected to it.

    ``timeout_s`` bounds the start-up and every request (a ModcalError instead of a hang).
    :meth:`close` (also on leaving a ``with`` block) kills the server's process group.
    """

    def __init__(self, timeout_s: float = 30.0):
        self.timeout_s = float(timeout_s)
        self.vis = self.window = None
        env = dict(os.environ, PYTHONWARNINGS="ignore::DeprecationWarning",
                   PYTHONPATH=os.pathsep.join(p for p in (str(Path(meshcat.__file__).parent.parent),
                                                          os.environ.get("PYTHONPATH")) if p))
        self.process = subprocess.Popen(
            [sys.executable, "-u", "-m", "meshcat.servers.zmqserver"], stdin=subprocess.DEVNULL,
            stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, env=env, start_new_session=True,
            preexec_fn=die_with_parent if sys.platform.startswith("linux") else None)
        try:
            self.zmq_url, self.web_url = self._read_urls()
            self.window = ServerWindow(self.zmq_url, self.web_url, self.timeout_s)
            self.vis = meshcat.Visualizer(window=self.window)
        except BaseException:
            self.close()
            raise
        log.info("meshcat server (pid %d) at %s", self.process.pid, self.web_url)

    def _read_urls(self) -> tuple[str, str]:
        urls: dict[str, str] = {}
        deadline = time.monotonic() + self.timeout_s
        buffer = b""
        with selectors.DefaultSelector() as selector:
            selector.register(self.process.stdout, selectors.EVENT_READ)
            while not {"zmq_url", "web_url"} <= urls.keys():
                left = deadline - time.monotonic()
                if left <= 0:
                    raise ModcalError(f"the meshcat server did not start within {self.timeout_s:g} s")
                if not selector.select(left):
                    continue
                chunk = os.read(self.process.stdout.fileno(), 4096)
                if not chunk:
                    raise ModcalError(f"the meshcat server exited at start-up (exit code {self.process.wait()})")
                *lines, buffer = (buffer + chunk).split(b"\n")
                for line in lines:
                    key, _, value = line.decode("utf-8", "replace").strip().partition("=")
                    if key in ("zmq_url", "web_url"):
                        urls[key] = value
        return urls["zmq_url"], urls["web_url"]

    @property
    def pid(self) -> int | None:
        return None if self.process is None else self.process.pid

    def close(self) -> None:
        """Close the connection and kill the server's process group; safe to call twice."""
        if self.window is not None:
            with contextlib.suppress(Exception):
                self.window.close()
        self.vis = self.window = None
        proc, self.process = self.process, None
        if proc is None:
            return
        kill_process_group(proc)
        log.info("meshcat server (pid %d) stopped", proc.pid)

    def __enter__(self) -> "LiveServer":
        return self

    def __exit__(self, *exc) -> None:
        self.close()


@contextlib.contextmanager
def _sigterm_as_exit():
    """Inside: SIGTERM raises SystemExit, so cleanup runs (main thread, and only if nobody handles it)."""
    install = (threading.current_thread() is threading.main_thread()
               and signal.getsignal(signal.SIGTERM) == signal.SIG_DFL)

    def handler(signum, frame):
        raise SystemExit(128 + signum)

    if install:
        signal.signal(signal.SIGTERM, handler)
    try:
        yield
    finally:
        if install:
            signal.signal(signal.SIGTERM, signal.SIG_DFL)


@contextlib.contextmanager
def serve(nominal, calibrated=None, data=None, options: ViewOptions = ViewOptions(), timeout_s: float = 30.0):
    """Start a meshcat server, draw the view, yield its URL; the server is always shut down on exit.

    ``with serve(model, calibrated, data) as url: ...`` (the caller shows ``url`` and waits). On
    leaving the block, normally or by any exception (KeyboardInterrupt included), the server's
    process group is killed; inside it, SIGTERM also leads there. Bad input fails before any start.
    """
    scene = prepare_scene(nominal, calibrated, data, options)
    with _sigterm_as_exit(), LiveServer(timeout_s) as server:
        scene.draw(server.vis)
        log.info("view served at %s", server.web_url)
        yield server.web_url


def screenshot_page(html: str) -> str:
    """meshcat's static page made for a screenshot: controls hidden, every scene command run
    synchronously and in order before the load event (meshcat's ``fetch`` calls finish later)."""
    html, n = _FETCH_COMMAND.subn(lambda m: f'modcalCommand("{m.group(1)}");', html)
    if n == 0 or "</head>" not in html:
        raise ModcalError("unexpected meshcat static HTML (no scene commands found); cannot prepare the screenshot")
    return html.replace("</head>", HIDE_CONTROLS + _RUN_COMMAND + "</head>", 1)


def render_png(path, nominal, calibrated=None, data=None, options: ViewOptions = ViewOptions(),
               chromium: str | None = None, timeout_s: float = 120.0) -> ViewInfo:
    """Render the view to a PNG (``options.width`` x ``options.height``) in headless Chromium, offline.

    ``chromium``: its executable (default: found on PATH or /usr/bin/chromium); when missing, a
    ModcalError says how to install it. The PNG is written atomically.
    """
    path = _check_output(path)
    executable = find_chromium(chromium)         # before the work, if it is missing
    html, info = scene_html(nominal, calibrated, data, options)
    with tempfile.TemporaryDirectory(prefix="modcal-view-") as tmp:
        page = Path(tmp) / "view.html"
        page.write_text(screenshot_page(html), encoding="utf-8")
        png = screenshot(page, options.width, options.height, executable, timeout_s)
    write_atomic(path, png)
    log.info("wrote %s", path)
    return replace(info, png_path=str(path))
