"""The view as a PNG: the static page screenshot by real headless Chromium, offline.

For the screenshot the page's controls are hidden and its scene commands run synchronously before
the load event (:mod:`.chromium` has the flags and the offline setup).
"""

from __future__ import annotations

import logging
import os
import re
import tempfile
from dataclasses import dataclass, replace
from pathlib import Path

from ..exceptions import ModcalError
from ..files import write_atomic
from ..measurements.measurement_set import MeasurementSet
from ..robot.model import KinematicModel
from .chromium import find_chromium, screenshot
from .html import check_output, scene_html
from .options import ViewInfo, ViewOptions

log = logging.getLogger(__name__)

HIDE_CONTROLS = "<style>.dg { display: none !important; }</style>"
_FETCH_COMMAND = re.compile(
    r'fetch\("data:application/octet-binary;base64,([A-Za-z0-9+/=]*)"\)\s*'
    r"\.then\(res => res\.arrayBuffer\(\)\)\s*"
    r"\.then\(buffer => viewer\.handle_command_bytearray\(new Uint8Array\(buffer\)\)\);"
)
_RUN_COMMAND = (
    "<script>function modcalCommand(b64) { const s = atob(b64); "
    "const a = new Uint8Array(s.length); "
    "for (let i = 0; i < s.length; i++) a[i] = s.charCodeAt(i); "
    "viewer.handle_command_bytearray(a); }"
    "</script>"
)


def screenshot_page(html: str) -> str:
    """meshcat's static page made for a screenshot: controls hidden, every scene command run
    synchronously and in order before the load event (meshcat's ``fetch`` calls finish later)."""
    html, n = _FETCH_COMMAND.subn(lambda m: f'modcalCommand("{m.group(1)}");', html)
    if n == 0 or "</head>" not in html:
        raise ModcalError(
            "unexpected meshcat static HTML (no scene commands found); cannot prepare the "
            "screenshot"
        )
    return html.replace("</head>", HIDE_CONTROLS + _RUN_COMMAND + "</head>", 1)


@dataclass(frozen=True)
class Renderer:
    """Headless Chromium as the PNG's renderer: its ``executable`` (None: found on PATH or at
    /usr/bin/chromium) and the time a screenshot may take [s]."""

    executable: str | None = None
    timeout_s: float = 120.0


def render_png(
    path: str | os.PathLike,
    nominal: KinematicModel,
    calibrated: KinematicModel | None = None,
    data: MeasurementSet | None = None,
    options: ViewOptions = ViewOptions(),
    renderer: Renderer | None = None,
) -> ViewInfo:
    """Render the view to a PNG (``options.width`` x ``options.height``) in headless Chromium,
    offline, as ``renderer`` says (default: Chromium found on PATH, 120 s).

    When Chromium is missing, a ModcalError says how to install it. The PNG is written atomically.
    """
    renderer = Renderer() if renderer is None else renderer
    path = check_output(path)
    executable = find_chromium(renderer.executable)  # before the work, if it is missing
    html, info = scene_html(nominal, calibrated, data, options)
    with tempfile.TemporaryDirectory(prefix="modcal-view-") as tmp:
        page = Path(tmp) / "view.html"
        page.write_text(screenshot_page(html), encoding="utf-8")
        png = screenshot(page, options.width, options.height, executable, renderer.timeout_s)
    write_atomic(path, png)
    log.info("wrote %s", path)
    return replace(info, png_path=str(path))
