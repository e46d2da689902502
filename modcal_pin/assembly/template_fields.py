"""The fields of a catalog template, checked: numbers, vectors, inertials and shapes.

Each reader names the template and field at fault and what is allowed (lengths in metres, masses
in kilograms, inertias in kg m^2 about the centre of mass, angles in radians).
"""

from __future__ import annotations

import math
from collections.abc import Mapping

import numpy as np

from ..exceptions import InvalidValueError
from .urdf_writer import Inertial, Shape


def check_keys(data: Mapping, allowed: set, where: str, form: str | None = None) -> None:
    """An InvalidValueError naming the keys of ``data`` that are not ``allowed`` (in the ``form``
    given)."""
    unknown = sorted(map(str, set(data) - allowed))
    if unknown:
        what = f" for the {form} form" if form else ""
        raise InvalidValueError(
            f"{where}: unknown keys {unknown}{what}; allowed: {sorted(allowed)}"
        )


def number(value: object, where: str, minimum: float | None = None) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise InvalidValueError(f"{where} = {value!r}; it must be a finite number")
    if minimum is not None and value < minimum:
        raise InvalidValueError(f"{where} = {value!r}; it must be >= {minimum}")
    return float(value)


def vector(
    value: object, n: int, where: str, default: tuple[float, ...] | None = None
) -> tuple[float, ...]:
    if value is None and default is not None:
        return tuple(default)
    if not (isinstance(value, list) and len(value) == n):
        raise InvalidValueError(f"{where} = {value!r}; it must be a list of {n} numbers")
    return tuple(number(v, where) for v in value)


def inertial(spec: object, where: str, required: bool) -> Inertial | None:
    if spec is None and not required:
        return None
    if not isinstance(spec, dict) or set(spec) - {"mass", "com", "inertia"}:
        raise InvalidValueError(
            f"{where}: 'inertial' must be {{mass: KG, com: [x, y, z], inertia: "
            "{ixx, iyy, izz, ixy, ixz, iyz}}} (kg, m, kg m^2)"
        )
    mass = number(spec.get("mass"), f"{where}: mass", minimum=0.0)
    com = vector(spec.get("com"), 3, f"{where}: com", (0.0, 0.0, 0.0))
    raw = spec.get("inertia")
    names = ("ixx", "iyy", "izz", "ixy", "ixz", "iyz")
    if not isinstance(raw, dict) or set(raw) - set(names) or not {"ixx", "iyy", "izz"} <= set(raw):
        raise InvalidValueError(
            f"{where}: inertia must be {{ixx, iyy, izz[, ixy, ixz, iyz]}} [kg m^2]"
        )
    ixx, iyy, izz, ixy, ixz, iyz = (number(raw.get(k, 0.0), f"{where}: inertia {k}") for k in names)
    inertia = np.array([[ixx, ixy, ixz], [ixy, iyy, iyz], [ixz, iyz, izz]])
    eig = np.linalg.eigvalsh(inertia)
    if mass > 0 and (eig.min() <= 0 or 2 * eig.max() > eig.sum() * (1 + 1e-9)):
        raise InvalidValueError(
            f"{where}: inertia {inertia.tolist()} is not physical (it must be positive "
            "definite and satisfy the triangle inequality)"
        )
    inertia.setflags(write=False)
    return Inertial(mass, com, inertia)


def shapes(spec: object, where: str) -> tuple[Shape, ...]:
    if spec is None:
        return ()
    if not isinstance(spec, list):
        raise InvalidValueError(f"{where}: 'geometry' must be a list of shapes")
    shapes = []
    for k, item in enumerate(spec):
        here = f"{where}: geometry[{k}]"
        if not isinstance(item, dict):
            raise InvalidValueError(f"{here} must be a mapping with 'shape: box|cylinder|sphere'")
        kind = str(item.get("shape"))
        extra = {"box": {"size"}, "cylinder": {"radius", "length"}, "sphere": {"radius"}}.get(kind)
        if extra is None:
            raise InvalidValueError(f"{here}: shape {kind!r}; allowed: box, cylinder, sphere")
        check_keys(item, {"shape", "xyz", "rpy", "rgba"} | extra, here)
        if kind == "box":
            size = vector(item.get("size"), 3, f"{here}: size")
        elif kind == "cylinder":
            size = (
                number(item.get("radius"), f"{here}: radius", 0.0),
                number(item.get("length"), f"{here}: length", 0.0),
            )
        else:
            size = (number(item.get("radius"), f"{here}: radius", 0.0),)
        xyz = vector(item.get("xyz"), 3, f"{here}: xyz", (0.0, 0.0, 0.0))
        rpy = vector(item.get("rpy"), 3, f"{here}: rpy", (0.0, 0.0, 0.0))
        rgba = vector(item.get("rgba"), 4, f"{here}: rgba", (0.7, 0.7, 0.7, 1.0))
        origin = rpy_transform(xyz, rpy)
        origin.setflags(write=False)
        shapes.append(Shape(kind, size, origin, rgba))
    return tuple(shapes)


def rpy_transform(xyz: tuple[float, ...], rpy: tuple[float, ...]) -> np.ndarray:
    """URDF convention: R = Rz(yaw) Ry(pitch) Rx(roll)."""
    r, p, y = rpy
    cr, sr, cp, sp, cy, sy = (
        math.cos(r),
        math.sin(r),
        math.cos(p),
        math.sin(p),
        math.cos(y),
        math.sin(y),
    )
    T = np.eye(4)
    T[:3, :3] = [
        [cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
        [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
        [-sp, cp * sr, cp * cr],
    ]
    T[:3, 3] = xyz
    return T
