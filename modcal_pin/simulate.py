"""Simulated calibration experiments: random errors, random configurations, noisy measurements.

All randomness comes from the ``rng`` (a ``numpy.random.Generator``) the caller passes in.
"""

from __future__ import annotations

import numpy as np

from .error_model import ErrorLayout, ErrorParameters
from .exceptions import InvalidValueError
from .joint_values import follow_leaders
from .measurements import MEASURES, MeasurementSet
from .model import KinematicModel
from .spatial import exp6


def _check_scale(name: str, value: float) -> float:
    if not (np.isfinite(value) and value >= 0):
        raise InvalidValueError(f"{name} = {value!r}; it must be a number >= 0")
    return float(value)


HUGE_LIMIT_RAD = 4 * np.pi   # a revolute limit beyond two turns is no stop (xacro's +-999999 for a free joint)
HUGE_LIMIT_M = 50.0          # nor a prismatic one beyond 50 m (a mobile base's virtual joints)
FREE_RANGE = {"revolute": np.pi, "continuous": np.pi, "prismatic": 1.0}   # rad, rad, m: [-r, r] where no stop


def sampling_limits(model: KinematicModel) -> tuple[np.ndarray, np.ndarray]:
    """The ranges (rad, m) random configurations are drawn in, per chain joint: its URDF limits
    where they are real stops. A bound that is absent, infinite or huge (beyond
    :data:`HUGE_LIMIT_RAD` / :data:`HUGE_LIMIT_M`) is replaced by the free range's (:data:`FREE_RANGE`:
    +-pi for revolute and continuous joints, +-1 m for prismatic ones); when a single real bound
    lies beyond the free range's other end, the range is the free range's width from it; limits
    with no width (lower = upper, URDF's default) are the free range."""
    lo, hi = model.joint_limits()
    for k, kind in enumerate(model.joint_kinds):
        huge, free = (HUGE_LIMIT_M if kind == "prismatic" else HUGE_LIMIT_RAD), FREE_RANGE[kind]
        low_real, high_real = (bool(np.isfinite(v) and abs(v) <= huge) for v in (lo[k], hi[k]))
        if low_real and high_real and hi[k] <= lo[k]:
            low_real = high_real = False
        lo[k], hi[k] = (lo[k] if low_real else -free), (hi[k] if high_real else free)
        if hi[k] <= lo[k]:   # one real bound beyond the other end of the free range
            lo[k], hi[k] = (lo[k], lo[k] + 2 * free) if low_real else (hi[k] - 2 * free, hi[k])
    return lo, hi


def random_configurations(model: KinematicModel, n: int, rng: np.random.Generator) -> np.ndarray:
    """``n`` chain-joint value vectors (n, J) drawn uniformly within :func:`sampling_limits` (the
    joint limits where they are real stops; +-pi or +-1 m for a joint without), mimic joints following
    their leaders."""
    if not (isinstance(n, (int, np.integer)) and n >= 1):
        raise InvalidValueError(f"number of configurations {n!r}; it must be an integer >= 1")
    lo, hi = sampling_limits(model)
    return follow_leaders(model, rng.uniform(lo, hi, size=(int(n), model.n_joints)))


def random_errors(layout: ErrorLayout, rng: np.random.Generator, error_m: float = 1e-3, error_rad: float = 1e-3,
                  offset_rad: float = 0.0, offset_m: float | None = None) -> ErrorParameters:
    """Errors drawn from zero-mean normals: translations with std ``error_m`` [m], rotations
    ``error_rad`` [rad], joint offsets ``offset_rad`` (revolute) or ``offset_m`` (prismatic, default
    ``error_m``)."""
    error_m, error_rad, offset_rad = (_check_scale(n, v) for n, v in
                                      (("error_m", error_m), ("error_rad", error_rad), ("offset_rad", offset_rad)))
    offset_m = error_m if offset_m is None else _check_scale("offset_m", offset_m)
    std = []
    for b in layout.blocks:
        std += [error_m] * 3 + [error_rad] * 3
        if b.offset:
            std.append(offset_m if b.prismatic else offset_rad)
    return ErrorParameters(layout, rng.normal(0.0, 1.0, layout.size) * np.array(std))


def simulate_measurements(truth: KinematicModel, values: np.ndarray, rng: np.random.Generator,
                          measure: str = "pose", noise_m: float = 0.0, noise_rad: float = 0.0) -> MeasurementSet:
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
        rotations = np.array([R @ exp6(np.r_[0.0, 0.0, 0.0, w])[:3, :3] for R, w in zip(T[:, :3, :3], spins)])
    frames = tuple(truth.frames[i] for i in frame_index) if n_frames > 1 else ()
    return MeasurementSet(truth.joints, rows, positions, rotations, frames)
