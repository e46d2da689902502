"""Where a URDF's ``package://`` and relative mesh URIs point on this machine."""

from __future__ import annotations

import os
from pathlib import Path


def default_package_dirs(urdf_path: str | os.PathLike | None) -> tuple[str, ...]:
    """Folders searched for ``package://NAME/...``: the URDF's folder and its ancestors, then
    ROS_PACKAGE_PATH."""
    dirs: list[str] = []
    if urdf_path is not None:
        here = Path(urdf_path).resolve().parent
        dirs.extend(str(p) for p in (here, *here.parents))
    dirs.extend(p for p in os.environ.get("ROS_PACKAGE_PATH", "").split(os.pathsep) if p)
    return tuple(dict.fromkeys(dirs))


def resolve_uri(uri: str, package_dirs: tuple[str, ...], base_dir: str | None = None) -> str | None:
    """Absolute path of a mesh ``uri`` (``package://``, ``file://`` or relative), or None if not
    found."""
    if uri.startswith("package://"):
        package, _, rest = uri[len("package://") :].partition("/")
        for folder in package_dirs:
            for candidate in (
                Path(folder) / package / rest,
                Path(folder) / rest if Path(folder).name == package else None,
            ):
                if candidate is not None and candidate.is_file():
                    return str(candidate)
        return None
    if uri.startswith("file://"):
        path = Path(uri[len("file://") :])
    else:
        path = Path(uri)
        if not path.is_absolute() and base_dir is not None:
            path = Path(base_dir) / path
    return str(path) if path.is_file() else None
