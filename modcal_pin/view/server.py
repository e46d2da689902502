"""The view on a live meshcat server, always shut down.

:func:`serve` starts ``meshcat.servers.zmqserver`` as a child in its own process group, draws the
view, yields the URL and always kills the group on leaving (the server would outlive its parent
otherwise; on Linux it is also told to die with its parent, so even a killed parent takes it
along). meshcat's own window prints and blocks forever on a dead server, so :class:`ServerWindow`
(zmq with timeouts) replaces it; ``vis.wait()`` and ``get_image()`` are never used (they hang or
wedge the server).
"""

from __future__ import annotations

import contextlib
import logging
import os
import selectors
import subprocess
import sys
import time
import warnings
from collections.abc import Iterator
from pathlib import Path
from typing import TYPE_CHECKING, NoReturn

with warnings.catch_warnings():
    warnings.simplefilter("ignore", DeprecationWarning)  # meshcat imports zmq's deprecated ioloop
    import meshcat
    import umsgpack
    import zmq

from ..exceptions import ModcalError
from .options import ViewOptions
from .processes import die_with_parent, kill_process_group
from .scene import prepare_scene

if TYPE_CHECKING:
    from ..measurements.measurement_set import MeasurementSet
    from ..robot.model import KinematicModel
    from .html import MeshcatCommand

log = logging.getLogger(__name__)


class ServerWindow:
    """A meshcat window talking to a server over zmq, with timeouts."""

    def __init__(self, zmq_url: str, web_url: str, timeout_s: float):
        self.zmq_url, self.web_url, self.timeout_s = zmq_url, web_url, timeout_s
        self.socket: zmq.Socket = zmq.Context.instance().socket(zmq.REQ)
        for option in (zmq.RCVTIMEO, zmq.SNDTIMEO):
            self.socket.setsockopt(option, int(timeout_s * 1000))
        self.socket.setsockopt(zmq.LINGER, 0)
        self.socket.connect(zmq_url)

    def _request(self, frames) -> bytes:
        try:
            self.socket.send_multipart(frames)
            return self.socket.recv()
        except zmq.ZMQError as err:
            raise ModcalError(
                f"the meshcat server at {self.zmq_url} did not answer within "
                f"{self.timeout_s:g} s ({err})"
            ) from None

    def send(self, command: MeshcatCommand) -> None:
        cmd = command.lower()
        reply = self._request(
            [cmd["type"].encode("utf-8"), cmd["path"].encode("utf-8"), umsgpack.packb(cmd)]
        )
        if reply != b"ok":
            raise ModcalError(
                f"the meshcat server refused a {cmd['type']} command: {reply[:200]!r}"
            )

    def get_scene(self) -> str:
        return self._request([b"get_scene"]).decode("utf-8")

    def get_image(self) -> NoReturn:
        raise ModcalError(
            "images are not captured from the live server (that can wedge it); use render_png"
        )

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
        env = dict(
            os.environ,
            PYTHONWARNINGS="ignore::DeprecationWarning",
            PYTHONPATH=os.pathsep.join(
                p
                for p in (str(Path(meshcat.__file__).parent.parent), os.environ.get("PYTHONPATH"))
                if p
            ),
        )
        self.process: subprocess.Popen[bytes] | None = subprocess.Popen(
            [sys.executable, "-u", "-m", "meshcat.servers.zmqserver"],
            stdin=subprocess.DEVNULL,
            stdout=subprocess.PIPE,
            stderr=subprocess.DEVNULL,
            env=env,
            start_new_session=True,
            preexec_fn=die_with_parent if sys.platform.startswith("linux") else None,
        )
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
        process = self.process
        if process is None or process.stdout is None:
            raise ModcalError("the meshcat server is not running")
        with selectors.DefaultSelector() as selector:
            selector.register(process.stdout, selectors.EVENT_READ)
            while not {"zmq_url", "web_url"} <= urls.keys():
                left = deadline - time.monotonic()
                if left <= 0:
                    raise ModcalError(
                        f"the meshcat server did not start within {self.timeout_s:g} s"
                    )
                if not selector.select(left):
                    continue
                chunk = os.read(process.stdout.fileno(), 4096)
                if not chunk:
                    raise ModcalError(
                        f"the meshcat server exited at start-up (exit code {process.wait()})"
                    )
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

    def __enter__(self) -> LiveServer:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


@contextlib.contextmanager
def serve(
    nominal: KinematicModel,
    calibrated: KinematicModel | None = None,
    data: MeasurementSet | None = None,
    options: ViewOptions = ViewOptions(),
    timeout_s: float = 30.0,
) -> Iterator[str]:
    """Start a meshcat server, draw the view, yield its URL; the server is always shut down on exit.

    ``with serve(model, calibrated, data) as url: ...`` (the caller shows ``url`` and waits). On
    leaving the block, normally or by any exception (KeyboardInterrupt included), the server's
    process group is killed. Bad input fails before any start.
    """
    scene = prepare_scene(nominal, calibrated, data, options)
    with LiveServer(timeout_s) as server:
        scene.draw(server.vis)
        log.info("view served at %s", server.web_url)
        yield server.web_url
