"""Simulated calibration experiments: random errors and noisy measurements (random configurations
are :func:`modcal_pin.measurements.probe.random_configurations`).

All randomness comes from the ``rng`` (a ``numpy.random.Generator``) the caller passes in.
"""

from __future__ import annotations

import numpy as np

from ..engine.error_geometry import ErrorParameters
from ..engine.error_model import ErrorLayout
from ..exceptions import InvalidValueError
from ..measurements.measurement_set import MEASURES, MeasurementSet
from ..robot.model import KinematicModel
from ..robot.spatial import exp6


def _check_scale(name: str, value: float) -> float:
    if not (np.isfinite(value) and value >= 0):
        raise InvalidValueError(f"{name} = {value!r}; it must be a number >= 0")
    return float(value)


def random_errors(
    layout: ErrorLayout,
    rng: np.random.Generator,
    error_m: float = 1e-3,
    error_rad: float = 1e-3,
    offset_rad: float = 0.0,
    offset_m: float | None = None,
) -> ErrorParameters:
    """Errors drawn from zero-mean normals: translations with std ``error_m`` [m], rotations
    ``error_rad`` [rad], joint offsets ``offset_rad`` (revolute) or ``offset_m`` (prismatic, default
    ``error_m``)."""
    error_m, error_rad, offset_rad = (
        _check_scale(n, v)
        for n, v in (("error_m", error_m), ("error_rad", error_rad), ("offset_rad", offset_rad))
    )
    offset_m = error_m if offset_m is None else _check_scale("offset_m", offset_m)
    std = []
    for b in layout.blocks:
        std += [error_m] * 3 + [error_rad] * 3
        if b.offset:
            std.append(offset_m if b.prismatic else offset_rad)
    return ErrorParameters(layout, rng.normal(0.0, 1.0, layout.size) * np.array(std))


def simulate_measurements(
    truth: KinematicModel,
    values: np.ndarray,
    rng: np.random.Generator,
    measure: str = "pose",
    noise_m: float = 0.0,
    noise_rad: float = 0.0,
) -> MeasurementSet:
    """What a tracker would record of ``truth`` at chain-joint ``values`` (N, J).

    One row per configuration and measured frame (a ``frame`` column when there are several).
    Noise: position ``+ N(0, noise_m^2)`` per axis [m]; orientation ``R Exp(N(0, noise_rad^2))``
    per axis [rad], in the measured frame.
    """
    if measure not in MEASURES:
        raise InvalidValueError(f"measure {measure!r}; allowed: {MEASURES}")
    noise_m, noise_rad = _check_scale("noise_m", noise_m), _check_scale("noise_rad", noise_rad)
    values = truth.check_values(values)
    n_frames = len(truth.frames)
    rows = np.repeat(values, n_frames, axis=0)
    frame_index = np.tile(np.arange(n_frames), len(values))
    T = truth.frame_placements(rows, frame_index)
    positions = T[:, :3, 3] + rng.normal(0.0, noise_m, (len(rows), 3))
    rotations = None
    if measure == "pose":
        spins = rng.normal(0.0, noise_rad, (len(rows), 3))
        rotations = np.array(
            [R @ exp6(np.r_[0.0, 0.0, 0.0, w])[:3, :3] for R, w in zip(T[:, :3, :3], spins)]
        )
    frames = tuple(truth.frames[i] for i in frame_index) if n_frames > 1 else ()
    return MeasurementSet(truth.joints, rows, positions, rotations, frames)
