"""Poses and geometries of a Timor module set, checked, as URDF shapes.

A pose is a 4 x 4 homogeneous matrix [m] (or a list of them, multiplied left to right, as Timor
reads them); left out, it is the identity. A geometry is ``{type, parameters, pose}``: ``box``
(x, y, z: full lengths [m]), ``cylinder`` (r, z: radius and length along z, centred), ``sphere``
(r) or ``mesh`` (``file`` relative to the set's folder, a ``package://`` prefix allowed, and a
``scale``: one number or three); a list of them is a composed geometry.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from ..exceptions import InvalidValueError, ModcalError
from .template_fields import check_keys, number
from .urdf_writer import Shape

_PARAMETERS = {"box": ("x", "y", "z"), "cylinder": ("r", "z"), "sphere": ("r",)}
_ORTHONORMAL = 1e-6  # |R^T R - I| allowed in a file's rotation (files carry 1e-16 round-off)


def pose(value: object, where: str) -> np.ndarray:
    """A rigid transform (4, 4) from a Timor pose; the identity when ``value`` is None."""
    if value is None:
        return np.eye(4)
    try:
        T = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        T = np.empty(0)
    if T.ndim == 3 and T.shape[1:] == (4, 4) and len(T):
        T = np.linalg.multi_dot(list(T)) if len(T) > 1 else T[0]
    if T.shape != (4, 4) or not np.all(np.isfinite(T)):
        raise InvalidValueError(
            f"{where} = {value!r}; a pose is a 4 x 4 homogeneous matrix of numbers (rows)"
        )
    R = T[:3, :3]
    if not np.allclose(T[3], [0, 0, 0, 1], atol=1e-9) or not np.allclose(
        R.T @ R, np.eye(3), atol=_ORTHONORMAL
    ):
        raise InvalidValueError(
            f"{where} = {T.tolist()} is not a rigid transform: its last row must be [0, 0, 0, 1] "
            "and its rotation orthonormal"
        )
    T = T + 0.0
    T.setflags(write=False)
    return T


def geometries(spec: object, where: str, folder: Path) -> tuple[Shape, ...]:
    """The shapes of a body's ``visual`` or ``collision`` entry (None: no shape)."""
    if spec is None:
        return ()
    items = spec if isinstance(spec, list) else [spec]
    return tuple(_shape(item, f"{where}[{k}]", folder) for k, item in enumerate(items))


def _shape(item: object, where: str, folder: Path) -> Shape:
    if not isinstance(item, dict):
        raise InvalidValueError(f"{where} must be a mapping {{type, parameters, pose}}")
    check_keys(item, {"type", "parameters", "pose"}, where)
    kind, parameters = item.get("type"), item.get("parameters", {})
    if not isinstance(parameters, dict):
        raise InvalidValueError(f"{where}: 'parameters' must be a mapping")
    origin = pose(item.get("pose"), f"{where}: pose")
    if kind == "mesh":
        check_keys(parameters, {"file", "scale"}, f"{where}: parameters")
        return Shape(
            "mesh",
            _scale(parameters.get("scale", 1.0), where),
            origin,
            mesh=_mesh(parameters.get("file"), where, folder),
        )
    names = _PARAMETERS.get(str(kind))
    if names is None:
        raise InvalidValueError(
            f"{where}: geometry type {kind!r}; allowed: box, cylinder, sphere, mesh"
        )
    check_keys(parameters, set(names), f"{where}: parameters")
    size = tuple(number(parameters.get(n), f"{where}: {n}", minimum=0.0) for n in names)
    return Shape(str(kind), size, origin)


def _scale(value: object, where: str) -> tuple[float, ...]:
    values = value if isinstance(value, list) else [value]
    scale = tuple(number(v, f"{where}: scale") for v in values)
    if len(scale) not in (1, 3):
        raise InvalidValueError(f"{where}: scale {value!r}; give one number or three")
    return scale * 3 if len(scale) == 1 else scale


def _mesh(value: object, where: str, folder: Path) -> str:
    if not isinstance(value, str) or not value:
        raise InvalidValueError(f"{where}: mesh 'file' {value!r} is not a file name")
    path = folder / value.removeprefix("package://")
    if not path.is_file():
        raise ModcalError(f"{where}: mesh file {str(path)!r} does not exist")
    return str(path.resolve())


def finite_or_inf(value: object, where: str) -> float:
    """A number that may be +-inf (an unlimited joint), else finite."""
    if isinstance(value, float) and math.isinf(value):
        return value
    return number(value, where)
