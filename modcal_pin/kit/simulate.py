"""A random true kit, to rehearse a calibration campaign on simulated assemblies."""

from __future__ import annotations

import numpy as np

from ..assembly.catalog import Catalog
from ..exceptions import InvalidValueError
from .kit_file import Kit


def random_kit(
    types: dict[str, str],
    catalog: Catalog,
    rng: np.random.Generator,
    error_m: float = 1e-3,
    error_rad: float = 1e-3,
    offset_rad: float = 1e-3,
    offset_m: float | None = None,
) -> Kit:
    """Errors drawn from zero-mean normals for the instances ``types`` {serial: catalog type}: every
    socket of a module gets a twist (translations std ``error_m`` [m], rotations ``error_rad``
    [rad]), an actuated module a joint offset (``offset_rad``, or ``offset_m`` for a prismatic one,
    default ``error_m``), every connector a twist."""
    for name, value in (("error_m", error_m), ("error_rad", error_rad), ("offset_rad", offset_rad)):
        if not (np.isfinite(value) and value >= 0):
            raise InvalidValueError(f"{name} = {value!r}; it must be a number >= 0")
    offset_m = error_m if offset_m is None else offset_m
    std = np.array([error_m] * 3 + [error_rad] * 3)
    modules, connectors = {}, {}
    for serial, kind in sorted(types.items()):
        if kind in catalog.modules:
            template = catalog.module(kind)
            sockets = {s.face: rng.normal(0.0, 1.0, 6) * std for s in template.sockets}
            actuated = template.actuated_socket
            offset = (
                0.0
                if actuated is None
                else float(
                    rng.normal(0.0, offset_m if actuated.actuated == "prismatic" else offset_rad)
                )
            )
            modules[serial] = (kind, sockets, offset)
        else:
            catalog.connector(kind, f"serial {serial}")
            connectors[serial] = (kind, rng.normal(0.0, 1.0, 6) * std)
    return Kit(modules, connectors)
