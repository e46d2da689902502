"""A xacro robot description expanded to URDF text with the real ``xacro`` package (ROS's own).

``$(find PKG)`` is resolved in the ``package_dirs`` folders first (a folder named PKG, or a folder
holding one), then by ``ament_index_python`` when a ROS environment provides it. xacro's own
warnings go to the log; its errors become a :class:`~modcal_pin.exceptions.ModcalError` naming the
file.
"""

from __future__ import annotations

import contextlib
import importlib
import io
import logging
import os
import re
import sys
import types
from collections.abc import Iterable
from pathlib import Path

from ..exceptions import InvalidValueError, ModcalError
from ..robot.loading import Frames, Lock, from_urdf_text
from ..robot.model import KinematicModel
from ..robot.packages import default_package_dirs

log = logging.getLogger(__name__)

XACRO_SUFFIX = ".xacro"
ARGUMENT = re.compile(r"^([A-Za-z_][A-Za-z0-9_]*):=(.*)$", re.DOTALL)
SHIM = "ament_index_python.packages"


def is_xacro(path: str | os.PathLike) -> bool:
    """Whether ``path`` names a xacro file (``robot.xacro``, ``robot.urdf.xacro``)."""
    return str(path).lower().endswith(XACRO_SUFFIX)


def is_argument(token: str) -> bool:
    """Whether a command-line token is a xacro ``name:=value`` argument."""
    return ARGUMENT.match(token) is not None


def parse_arguments(tokens: Iterable[str]) -> dict[str, str]:
    """``name:=value`` tokens as a mapping (a name given twice is an error)."""
    out: dict[str, str] = {}
    for token in tokens:
        match = ARGUMENT.match(token)
        if match is None:
            raise InvalidValueError(
                f"xacro argument {token!r}: expected name:=value (e.g. ur_type:=ur5e)"
            )
        if match.group(1) in out:
            raise InvalidValueError(f"xacro argument {match.group(1)!r} is given twice")
        out[match.group(1)] = match.group(2)
    return out


def _share_directory(package_dirs: tuple[str, ...], fallback):
    def find(package: str) -> str:
        for folder in package_dirs:
            here = Path(folder)
            for candidate in (here / package, here):
                if candidate.name == package and candidate.is_dir():
                    return str(candidate.resolve())
        if fallback is not None:
            return fallback(package)
        raise ModcalError(
            f"$(find {package}): no folder named {package!r} in the --package-dir folders "
            f"({', '.join(package_dirs) or 'none given'}) and no ROS "
            "environment (ament_index_python)"
        )

    return find


@contextlib.contextmanager
def _find_in(package_dirs: tuple[str, ...]):
    """Inside: ``$(find PKG)`` looks in ``package_dirs`` first (a module shim for
    ament_index_python)."""
    try:
        real = importlib.import_module(SHIM)
        fallback = real.get_package_share_directory
    except ImportError:
        real, fallback = None, None
    shim = types.ModuleType(SHIM)
    shim.get_package_share_directory = _share_directory(package_dirs, fallback)  # type: ignore[attr-defined]
    saved = {name: sys.modules.get(name) for name in ("ament_index_python", SHIM)}
    if real is None:
        sys.modules["ament_index_python"] = types.ModuleType("ament_index_python")
    sys.modules[SHIM] = shim
    try:
        yield
    finally:
        for name, module in saved.items():
            if module is None:
                sys.modules.pop(name, None)
            else:
                sys.modules[name] = module


def expand_xacro(
    path: str | os.PathLike,
    arguments: dict[str, str] | None = None,
    package_dirs: Iterable[str] | None = None,
) -> str:
    """The URDF text xacro makes of the file at ``path`` with ``arguments`` {name: value}
    (``$(arg name)``); ``package_dirs`` resolve ``$(find PKG)``."""
    try:
        import xacro
    except ImportError:
        raise ModcalError(
            f"{path}: reading a .xacro file needs the xacro package (pip install xacro)"
        ) from None
    path = Path(path)
    if not path.is_file():
        raise ModcalError(f"xacro file {str(path)!r} does not exist")
    dirs = tuple(str(d) for d in (package_dirs or ()))
    messages = io.StringIO()
    try:
        with _find_in(dirs), contextlib.redirect_stderr(messages):
            document = xacro.process_file(str(path), mappings=dict(arguments or {}))
            text = document.toprettyxml(indent="  ")
    except ModcalError as err:
        raise ModcalError(f"xacro {str(path)!r}: {err}") from None
    except Exception as err:  # xacro raises its own, expat and substitution errors alike
        why = " ".join(str(err).split()) or type(err).__name__
        raise ModcalError(f"xacro could not expand {str(path)!r}: {why}") from None
    finally:
        for line in messages.getvalue().splitlines():
            if line.strip():
                log.warning("xacro: %s", line.strip())
    return text


def load_xacro(
    path: str | os.PathLike,
    frames: Frames,
    arguments: dict[str, str] | None = None,
    package_dirs: Iterable[str] | None = None,
    lock: Lock = None,
) -> KinematicModel:
    """A :class:`~modcal_pin.robot.model.KinematicModel` of the URDF a xacro file expands to; its
    ``source_urdf`` is the expanded text (what a calibrated URDF is written from); ``lock`` as in
    :func:`~modcal_pin.robot.loading.load_model`."""
    dirs = tuple(package_dirs) if package_dirs else default_package_dirs(path)
    text = expand_xacro(path, arguments, dirs)
    return from_urdf_text(text, frames, dirs, source=str(path), lock=lock)
