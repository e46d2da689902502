"""Configurations drawn within the joint limits, and probe measurement sets: the data's shape at
chosen configurations, with nothing measured, for Jacobians at the nominal or any model."""

from __future__ import annotations

import numpy as np

from ..exceptions import InvalidValueError
from ..robot.model import KinematicModel
from .joint_values import follow_leaders
from .measurement_set import MeasurementSet

HUGE_LIMIT_RAD = (
    4 * np.pi
)  # a revolute limit beyond two turns is no stop (xacro's +-999999 for a free joint)
HUGE_LIMIT_M = 50.0  # nor a prismatic one beyond 50 m (a mobile base's virtual joints)
FREE_RANGE = {
    "revolute": np.pi,
    "continuous": np.pi,
    "prismatic": 1.0,
}  # rad, rad, m: [-r, r] where no stop


def sampling_limits(model: KinematicModel) -> tuple[np.ndarray, np.ndarray]:
    """The ranges (rad, m) random configurations are drawn in, per chain joint: its URDF limits
    where they are real stops. A bound that is absent, infinite or huge (beyond
    :data:`HUGE_LIMIT_RAD` / :data:`HUGE_LIMIT_M`) is replaced by the free range's
    (:data:`FREE_RANGE`: +-pi for revolute and continuous joints, +-1 m for prismatic ones); when a
    single real bound lies beyond the free range's other end, the range is the free range's width
    from it; limits with no width (lower = upper, URDF's default) are the free range."""
    lo, hi = model.joint_limits()
    for k, kind in enumerate(model.joint_kinds):
        huge, free = (HUGE_LIMIT_M if kind == "prismatic" else HUGE_LIMIT_RAD), FREE_RANGE[kind]
        low_real, high_real = (bool(np.isfinite(v) and abs(v) <= huge) for v in (lo[k], hi[k]))
        if low_real and high_real and hi[k] <= lo[k]:
            low_real = high_real = False
        lo[k], hi[k] = (lo[k] if low_real else -free), (hi[k] if high_real else free)
        if hi[k] <= lo[k]:  # one real bound beyond the other end of the free range
            lo[k], hi[k] = (lo[k], lo[k] + 2 * free) if low_real else (hi[k] - 2 * free, hi[k])
    return lo, hi


def random_configurations(model: KinematicModel, n: int, rng: np.random.Generator) -> np.ndarray:
    """``n`` chain-joint value vectors (n, J) drawn uniformly within :func:`sampling_limits` (the
    joint limits where they are real stops; +-pi or +-1 m for a joint without), mimic joints
    following their leaders."""
    if not (isinstance(n, (int, np.integer)) and n >= 1):
        raise InvalidValueError(f"number of configurations {n!r}; it must be an integer >= 1")
    lo, hi = sampling_limits(model)
    return follow_leaders(model, rng.uniform(lo, hi, size=(int(n), model.n_joints)))


def spread_configurations(model: KinematicModel, n: int) -> np.ndarray:
    """``n`` chain-joint value vectors (n, J) spread evenly and deterministically within
    :func:`sampling_limits`, mimic joints following their leaders: a Kronecker sequence, row i's
    joint j at the fraction ``frac(i * alpha_j)`` of its range, ``alpha_j`` the fractional part of
    the square root of the j-th prime (no two in a rational ratio, so the points are generic for
    every joint at once, as random ones are, without a random generator)."""
    if not (isinstance(n, (int, np.integer)) and n >= 1):
        raise InvalidValueError(f"number of configurations {n!r}; it must be an integer >= 1")
    lo, hi = sampling_limits(model)
    alpha = np.modf(np.sqrt(_primes(model.n_joints)))[0]
    fractions = np.modf(np.arange(1, int(n) + 1)[:, None] * alpha)[0]
    return follow_leaders(model, lo + fractions * (hi - lo))


def _primes(count: int) -> np.ndarray:
    """The first ``count`` primes."""
    found: list[int] = []
    candidate = 2
    while len(found) < count:
        if all(candidate % p for p in found if p * p <= candidate):
            found.append(candidate)
        candidate += 1
    return np.array(found, dtype=float)


def probe_set(
    model: KinematicModel,
    values: np.ndarray,
    measure: str,
    frames: tuple[str, ...] = (),
    markers: tuple[str, ...] = (),
) -> MeasurementSet:
    """A :class:`MeasurementSet` at chain-joint ``values`` (N, J) whose measured positions are zero
    and rotations (for ``measure="pose"``) the identity: only its configurations, frames and
    markers are meant to be read, by a linearisation."""
    n = len(values)
    rotations = np.tile(np.eye(3), (n, 1, 1)) if measure == "pose" else None
    return MeasurementSet(model.joints, values, np.zeros((n, 3)), rotations, frames, markers)
