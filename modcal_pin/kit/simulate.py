"""A random true kit and its assemblies measured, to rehearse a calibration campaign."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..assembly.aim import Assembly
from ..assembly.catalog import Catalog
from ..assembly.timor_set import Module
from ..exceptions import InvalidValueError
from ..measurements.measurement_set import MeasurementSet
from ..measurements.probe import random_configurations
from ..planning.simulate import simulate_measurements
from ..robot.loading import from_urdf_text
from ..robot.model import KinematicModel
from ..robot.spatial import exp6
from .compile import compile_with_kit
from .kit_file import Kit
from .timor_entries import TimorInstance


@dataclass(frozen=True)
class ErrorSizes:
    """Standard deviations of random instance errors: socket and connector translations
    ``error_m`` [m] and rotations ``error_rad`` [rad], joint offsets ``offset_rad`` (revolute) and
    ``offset_m`` (prismatic; None: ``error_m``)."""

    error_m: float = 1e-3
    error_rad: float = 1e-3
    offset_rad: float = 1e-3
    offset_m: float | None = None


def random_kit(
    types: dict[str, str],
    catalog: Catalog,
    rng: np.random.Generator,
    sizes: ErrorSizes = ErrorSizes(),
) -> Kit:
    """Errors drawn from zero-mean normals of ``sizes`` for the instances ``types`` {serial:
    catalog type}: every socket of a module gets a twist, an actuated module a joint offset,
    every connector a twist."""
    error_m, error_rad, offset_rad = sizes.error_m, sizes.error_rad, sizes.offset_rad
    for name, value in (("error_m", error_m), ("error_rad", error_rad), ("offset_rad", offset_rad)):
        if not (np.isfinite(value) and value >= 0):
            raise InvalidValueError(f"{name} = {value!r}; it must be a number >= 0")
    offset_m = error_m if sizes.offset_m is None else sizes.offset_m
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


def random_timor_kit(
    instances: dict[str, Module], rng: np.random.Generator, sizes: ErrorSizes = ErrorSizes()
) -> Kit:
    """Errors drawn as :func:`random_kit` does for Timor module ``instances`` {serial: module}:
    a twist per connector and per joint placement, an offset per moving joint."""
    std = np.array([sizes.error_m] * 3 + [sizes.error_rad] * 3)
    offset_m = sizes.error_m if sizes.offset_m is None else sizes.offset_m
    timor = {}
    for serial, module in sorted(instances.items()):
        moving = [j for j in module.joints if j.type != "fixed"]
        timor[serial] = TimorInstance(
            module.id,
            {c: rng.normal(0.0, 1.0, 6) * std for c in module.connector_ids},
            {j.id: rng.normal(0.0, 1.0, 6) * std for j in module.joints},
            {
                j.id: float(
                    rng.normal(0.0, offset_m if j.type == "prismatic" else sizes.offset_rad)
                )
                for j in moving
            },
        )
    return Kit(timor=timor)


@dataclass(frozen=True)
class Mounting:
    """How an assembly is measured in a rehearsal: ``poses`` random configurations within the joint
    limits, per-axis noise ``noise_m`` [m] / ``noise_rad`` [rad], the device frame ``device``
    (T_device_base, 4 x 4) and the marker offset on every leaf frame (T_frame_marker, 4 x 4)."""

    poses: int
    noise_m: float = 5e-5
    noise_rad: float = 1e-4
    device: np.ndarray = field(default_factory=lambda: np.eye(4))
    marker: np.ndarray = field(default_factory=lambda: np.eye(4))


def simulate_mounting(
    truth: Kit, assembly: Assembly, catalog: Catalog, mounting: Mounting, rng: np.random.Generator
) -> MeasurementSet:
    """What a tracker records of ``assembly`` built from the instances of ``truth``, mounted as
    ``mounting`` says: full poses of a marker on each leaf frame, in the device frame, with noise
    (positions ``+ N(0, noise_m^2)`` per axis, rotations ``R Exp(N(0, noise_rad^2))``)."""
    compiled, _ = compile_with_kit(assembly, catalog, truth)
    return measure_mounting(
        from_urdf_text(compiled.urdf, list(compiled.leaf_frames)), mounting, rng
    )


def measure_mounting(
    model: KinematicModel, mounting: Mounting, rng: np.random.Generator
) -> MeasurementSet:
    """What a tracker records of the true ``model`` (its measured frames) mounted as ``mounting``
    says, as :func:`simulate_mounting`."""
    exact = simulate_measurements(model, random_configurations(model, mounting.poses, rng), rng)
    T = mounting.device @ exact.transforms @ mounting.marker
    spins = rng.normal(0.0, mounting.noise_rad, (len(T), 3))
    rotations = T[:, :3, :3] @ np.array([exp6(np.r_[0.0, 0.0, 0.0, w])[:3, :3] for w in spins])
    positions = T[:, :3, 3] + rng.normal(0.0, mounting.noise_m, (len(T), 3))
    return MeasurementSet(exact.joint_names, exact.joint_values, positions, rotations, exact.frames)
