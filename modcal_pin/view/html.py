"""The view as a self-contained HTML file: meshcat's static page, viewer JavaScript and scene
inlined.

It is made without a server: :class:`SceneRecorder` is a meshcat "window" that keeps the scene tree
in memory exactly as meshcat's zmq server does and writes the same document, which opens offline.
"""

from __future__ import annotations

import base64
import logging
import os
import warnings
from dataclasses import replace
from pathlib import Path
from typing import TYPE_CHECKING, NoReturn, Protocol

with warnings.catch_warnings():
    warnings.simplefilter("ignore", DeprecationWarning)  # meshcat imports zmq's deprecated ioloop
    import meshcat
    import umsgpack
    from meshcat.servers.tree import SceneTree, find_node, walk

from ..exceptions import ModcalError
from ..files import write_atomic
from .legend import with_legend
from .options import ViewInfo, ViewOptions
from .scene import build_scene

if TYPE_CHECKING:
    from ..measurements.measurement_set import MeasurementSet
    from ..robot.model import KinematicModel

log = logging.getLogger(__name__)

VIEWER_JS = Path(meshcat.__file__).parent / "viewer" / "dist" / "main.min.js"
COMMANDS = ("set_transform", "set_object", "delete", "set_property", "set_animation")


class MeshcatCommand(Protocol):
    """What a meshcat window is sent (``meshcat.commands.SetObject``, ``SetTransform``, ...)."""

    def lower(self) -> dict: ...


# -- static HTML without a server ------------------------------------------------------------------
def _command_script(data: bytes) -> str:
    return """
fetch("data:application/octet-binary;base64,{}")
    .then(res => res.arrayBuffer())
    .then(buffer => viewer.handle_command_bytearray(new Uint8Array(buffer)));
    """.format(base64.b64encode(data).decode("utf-8"))


def static_html(tree: SceneTree) -> str:
    """The self-contained page of a scene tree: the same document as meshcat's server
    ``get_scene``."""
    commands = ""
    for node in walk(tree):
        blobs = [node.object] + list(node.properties) + [node.transform, node.animation]
        commands += "".join(_command_script(b) for b in blobs if b is not None)
    page = """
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
            """  # noqa: E501 (meshcat's own page, byte for byte)
    return page.format(mainminjs=VIEWER_JS.read_text(encoding="utf-8"), commands=commands)


class SceneRecorder:
    """A meshcat window that records the scene in memory (as ``ZMQWebSocketBridge.handle_zmq``
    does).

    ``vis = meshcat.Visualizer(window=SceneRecorder())``; then ``vis.static_html()`` is the page.
    """

    web_url = None

    def __init__(self):
        self.tree = SceneTree()

    def send(self, command: MeshcatCommand) -> None:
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

    def get_image(self) -> NoReturn:
        raise ModcalError("an offline meshcat scene has no browser to capture; use render_png")


def scene_html(
    nominal: KinematicModel,
    calibrated: KinematicModel | None = None,
    data: MeasurementSet | None = None,
    options: ViewOptions = ViewOptions(),
) -> tuple[str, ViewInfo]:
    """The view as a self-contained HTML page, and what was drawn."""
    vis = meshcat.Visualizer(window=SceneRecorder())
    info = build_scene(vis, nominal, calibrated, data, options)
    return with_legend(vis.static_html(), nominal.name, info, options), info


def check_output(path: str | os.PathLike) -> Path:
    path = Path(path)
    folder = path.parent if str(path.parent) else Path(".")
    if not folder.is_dir():
        raise ModcalError(f"cannot write {str(path)!r}: folder {str(folder)!r} does not exist")
    return path


def write_html(
    path: str | os.PathLike,
    nominal: KinematicModel,
    calibrated: KinematicModel | None = None,
    data: MeasurementSet | None = None,
    options: ViewOptions = ViewOptions(),
) -> ViewInfo:
    """Write the view as a self-contained HTML file (opens offline in a browser), atomically."""
    path = check_output(path)
    html, info = scene_html(nominal, calibrated, data, options)
    write_atomic(path, html)
    log.info("wrote %s (%.1f MB)", path, len(html) / 1e6)
    return replace(info, html_path=str(path))


# -- the live server -------------------------------------------------------------------------------
