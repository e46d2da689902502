"""Headless Chromium: finding it, and screenshots of local pages with the network shut off.

The flags were checked on Debian's Chromium: ``--headless --no-sandbox
--disable-gpu --enable-unsafe-swiftshader`` keep WebGL on SwiftShader (``--use-gl=swiftshader``
would disable it), the rest stop background traffic; a fresh ``--user-data-dir`` each time, removed
afterwards; every request goes to an unreachable proxy and no host name resolves, so a page must
be self-contained to show anything.
"""

from __future__ import annotations

import logging
import os
import shutil
import subprocess
import tempfile
import time
from pathlib import Path

from ..exceptions import InvalidValueError, ModcalError
from .processes import kill_process_group

log = logging.getLogger(__name__)

CHROMIUM_NAMES = ("chromium", "chromium-browser")
CHROMIUM_FALLBACK = "/usr/bin/chromium"
INSTALL_HINT = "install it with `apt-get install chromium` (Debian/Ubuntu) or pass its path"
BASE_FLAGS = (
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--enable-unsafe-swiftshader",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
)
OFFLINE_FLAGS = (
    "--proxy-server=127.0.0.1:9",
    "--proxy-bypass-list=<-loopback>",
    "--host-resolver-rules=MAP * ~NOTFOUND",
)
PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"


def chromium_available() -> bool:
    """Whether a Chromium executable can be found (see :func:`find_chromium`)."""
    try:
        find_chromium()
    except ModcalError:
        return False
    return True


def find_chromium(chromium: str | os.PathLike | None = None) -> str:
    """Path of the Chromium executable: ``chromium`` if given, else on PATH, else
    /usr/bin/chromium."""
    if chromium is not None:
        found = shutil.which(str(chromium))
        if found is None:
            raise ModcalError(
                f"Chromium executable {str(chromium)!r} not found or not executable; {INSTALL_HINT}"
            )
        return found
    for name in CHROMIUM_NAMES:
        on_path = shutil.which(name)
        if on_path:
            return on_path
    if os.access(CHROMIUM_FALLBACK, os.X_OK):
        return CHROMIUM_FALLBACK
    raise ModcalError(
        f"headless Chromium is needed to render a PNG but none was found (looked for "
        f"{', '.join(CHROMIUM_NAMES)} on PATH and {CHROMIUM_FALLBACK}); {INSTALL_HINT}"
    )


def screenshot_command(
    chromium: str, url: str, png: str, profile: str, width: int, height: int
) -> list[str]:
    """The Chromium command line that writes a ``width`` x ``height`` screenshot of ``url`` to
    ``png``."""
    return [
        chromium,
        *BASE_FLAGS,
        *OFFLINE_FLAGS,
        f"--user-data-dir={profile}",
        "--hide-scrollbars",
        "--force-device-scale-factor=1",
        f"--window-size={width},{height}",
        f"--screenshot={png}",
        url,
    ]


def _check_request(width: int, height: int, timeout_s: float) -> None:
    """An InvalidValueError for an image size outside 16-8192 pixels or a time-out not > 0."""
    for name, value in (("width", width), ("height", height)):
        if not (isinstance(value, int) and 16 <= value <= 8192):
            raise InvalidValueError(
                f"image {name} {value!r}; it must be an integer from 16 to 8192 pixels"
            )
    if not (isinstance(timeout_s, (int, float)) and timeout_s > 0):
        raise InvalidValueError(f"timeout {timeout_s!r}; it must be a number of seconds > 0")


def screenshot(
    html_path: str | os.PathLike,
    width: int,
    height: int,
    chromium: str | None = None,
    timeout_s: float = 60.0,
) -> bytes:
    """PNG bytes of a screenshot of a local HTML file by headless Chromium, offline.

    A ModcalError when Chromium is missing, fails, times out (its process group is killed) or
    writes no PNG.
    """
    _check_request(width, height, timeout_s)
    executable = find_chromium(chromium)
    html_path = Path(html_path).resolve()
    if not html_path.is_file():
        raise ModcalError(f"HTML file {str(html_path)!r} does not exist")
    with tempfile.TemporaryDirectory(prefix="modcal-chromium-", ignore_cleanup_errors=True) as tmp:
        png = Path(tmp) / "screenshot.png"
        command = screenshot_command(
            executable, html_path.as_uri(), str(png), str(Path(tmp) / "profile"), width, height
        )
        log.debug("running %s", " ".join(command))
        start = time.monotonic()
        proc = subprocess.Popen(
            command,
            stdin=subprocess.DEVNULL,
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            start_new_session=True,
        )
        timed_out, err = False, b""
        try:
            _, err = proc.communicate(timeout=timeout_s)
        except subprocess.TimeoutExpired:
            timed_out = True
        finally:  # on a time-out, an interrupt, and any renderer/GPU helper left behind
            kill_process_group(proc)
        data = png.read_bytes() if png.is_file() else b""
    written = data.startswith(PNG_SIGNATURE)
    if timed_out and not written:
        raise ModcalError(f"Chromium did not finish the screenshot within {timeout_s:g} s")
    if timed_out:
        log.warning(
            "Chromium wrote the screenshot but did not exit within %g s; killed it", timeout_s
        )
    elif proc.returncode != 0 or not written:
        tail = "\n".join((err or b"").decode("utf-8", "replace").strip().splitlines()[-5:])
        raise ModcalError(
            f"Chromium ({executable}) exited with code "
            f"{proc.returncode} and no PNG screenshot: {tail}"
        )
    log.info("Chromium screenshot %dx%d in %.2f s", width, height, time.monotonic() - start)
    return data
