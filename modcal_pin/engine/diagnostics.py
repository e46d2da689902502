"""How good a fit is: error statistics, flagged rows, and the combinations the data cannot see.

Position errors are Euclidean distances [m] per row, orientation errors rotation angles [rad],
both between what the device measured and what the model (seen through a registration) predicts.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from ..measurements.joint_values import data_values
from ..measurements.measurement_set import MeasurementSet
from ..robot.model import KinematicModel
from ..robot.spatial import rotation_angle
from .objective import robust_spread
from .registration import Registration

OUTLIER_PROBABILITY = 1e-3  # a clean row is flagged with this probability (Gaussian noise)


@dataclass(frozen=True)
class ErrorStats:
    """Prediction errors over a data set: position [m] (norm per row) and orientation [rad]
    (angle)."""

    n: int
    rms_position_m: float
    max_position_m: float
    rms_orientation_rad: float | None = None
    max_orientation_rad: float | None = None

    def as_dict(self) -> dict:
        out: dict[str, float | None] = {
            "n": self.n,
            "rms_position_m": self.rms_position_m,
            "max_position_m": self.max_position_m,
        }
        if self.rms_orientation_rad is not None:
            out["rms_orientation_rad"] = self.rms_orientation_rad
            out["max_orientation_rad"] = self.max_orientation_rad
        return out


def error_stats(
    predicted: np.ndarray, data: MeasurementSet, measure: str, angles: np.ndarray | None = None
) -> ErrorStats:
    """Position and orientation errors of predicted transforms (N, 4, 4) against measurements;
    ``angles``: the rows' rotation errors [rad] when known."""
    dpos = np.linalg.norm(data.positions - predicted[:, :3, 3], axis=1)
    rms, worst = float(np.sqrt(np.mean(dpos**2))), float(dpos.max())
    if measure != "pose" or data.rotations is None:
        return ErrorStats(len(data), rms, worst)
    angle = (
        rotation_angle(np.swapaxes(predicted[:, :3, :3], 1, 2) @ data.rotations)
        if angles is None
        else angles
    )
    return ErrorStats(len(data), rms, worst, float(np.sqrt(np.mean(angle**2))), float(angle.max()))


def predict(
    model: KinematicModel, data: MeasurementSet, registration: Registration | None = None
) -> np.ndarray:
    """What the device would measure (N, 4, 4) at the data's joint values: T_device_base
    T_base_frame(q) T_frame_marker, with the identity registration when none is given."""
    values = data_values(model, data)
    poses = model.frame_placements(values, data.frame_index_for(model.frames))
    if registration is None:
        return poses
    keys, point_index = data.point_keys(model.frames)
    return registration.predict(poses, registration.index_of(keys)[point_index])


def evaluate(
    model: KinematicModel,
    data: MeasurementSet,
    measure: str | None = None,
    registration: Registration | None = None,
) -> ErrorStats:
    """How well ``model`` predicts ``data`` (e.g. held-out validation measurements), seen through
    ``registration`` when the data are in a device frame (a calibration's ``registration``)."""
    measure = measure or data.measure
    data = data.as_measure(measure)
    return error_stats(predict(model, data, registration), data, measure)


def breakdown(
    model: KinematicModel,
    data: MeasurementSet,
    measure: str | None = None,
    registration: Registration | None = None,
) -> dict[str, dict[str, ErrorStats]]:
    """:func:`evaluate` per measured frame (``per_frame``) and, when the rows carry marker labels,
    per marker (``per_marker``, keyed ``frame:marker``)."""
    measure = measure or data.measure
    data = data.as_measure(measure)
    predicted = predict(model, data, registration)
    frames = np.asarray(model.frames, dtype=object)[data.frame_index_for(model.frames)]
    out = {
        "per_frame": {
            str(f): error_stats(
                predicted[frames == f], data.subset(np.flatnonzero(frames == f)), measure
            )
            for f in dict.fromkeys(frames)
        }
    }
    if data.markers:
        keys, index = data.point_keys(model.frames)
        out["per_marker"] = {
            key: error_stats(
                predicted[index == k], data.subset(np.flatnonzero(index == k)), measure
            )
            for k, key in enumerate(keys)
        }
    return out


@dataclass(frozen=True)
class Outlier:
    """A data row (0-based; several markers in one file row count as several rows) whose residual
    is beyond the robust threshold: its measured ``point`` (frame, or ``frame:marker``), position
    error [m], orientation error [rad] (pose data) and ``score``, its RMS residual in robust
    standard deviations."""

    row: int
    point: str
    position_m: float
    orientation_rad: float | None
    score: float

    def as_dict(self) -> dict:
        out = {
            "row": self.row,
            "point": self.point,
            "position_m": self.position_m,
            "score": self.score,
        }
        if self.orientation_rad is not None:
            out["orientation_rad"] = self.orientation_rad
        return out


def chi2_cdf(x: float, k: int) -> float:
    """The chi-square law's distribution function with ``k`` degrees of freedom: the regularised
    lower incomplete gamma function P(k/2, x/2), by its power series."""
    if x <= 0:
        return 0.0
    a, h = 0.5 * k, 0.5 * x
    term = total = 1.0 / a
    n = 0
    while term > 1e-17 * total:
        n += 1
        term *= h / (a + n)
        total += term
    return min(1.0, math.exp(a * math.log(h) - h - math.lgamma(a)) * total)


@lru_cache(maxsize=64)
def chi2_quantile(p: float, k: int) -> float:
    """The ``p`` quantile of the chi-square law with ``k`` degrees of freedom (kept per ``p``,
    ``k``): Newton's steps on the distribution function from the Wilson-Hilferty approximation
    (from the mean in a far left tail), each kept within the bracket the earlier ones found, and
    halving the bracket where a step would leave it."""
    a, c = 0.5 * k, 2.0 / (9.0 * k)
    cube_root = 1.0 - c + _normal_quantile(p) * math.sqrt(c)
    lo, hi, x = 0.0, math.inf, k * cube_root**3 if cube_root > 0.1 else float(k)  # (else: mean)
    for _ in range(200):
        below = chi2_cdf(x, k) - p
        lo, hi = (x, hi) if below < 0 else (lo, x)
        density = math.exp((a - 1.0) * math.log(0.5 * x) - 0.5 * x - math.lgamma(a)) / 2.0
        step = x - below / density if density > 0 else math.nan
        if not lo < step < hi:  # (a NaN fails too)
            step = 0.5 * (lo + hi) if math.isfinite(hi) else 2.0 * x
        if abs(step - x) <= 1e-14 * x:
            return step
        x = step
    return x


def _normal_quantile(p: float) -> float:
    """The ``p`` quantile of the unit normal law: Newton's steps on ``log Phi``, concave, so they
    close in from below after the first (at most 10 at a time, so ``Phi`` stays a number); the
    upper half by symmetry, where ``1 - p`` is exact and ``erfc`` holds the small tail's digits."""
    if p > 0.5:
        return -_normal_quantile(1.0 - p)
    z, target = 0.0, math.log(p)
    for _ in range(100):
        tail = 0.5 * math.erfc(-z / math.sqrt(2.0))
        density = math.exp(-0.5 * z * z) / math.sqrt(2.0 * math.pi)
        step = max(min((math.log(tail) - target) * tail / density, 10.0), -10.0)
        z -= step
        if abs(step) <= 1e-15 * max(abs(z), 1.0):
            break
    return z


def find_outliers(
    residuals: np.ndarray,
    weights: np.ndarray,
    predicted: np.ndarray,
    data: MeasurementSet,
    measure: str,
    points: tuple[tuple[str, ...], np.ndarray],
) -> tuple[Outlier, ...]:
    """Rows whose standardised residual is beyond what Gaussian noise gives with probability
    :data:`OUTLIER_PROBABILITY`. Residuals (N, k) are divided by their sigmas (``weights`` =
    1/sigma) and by a robust (MAD) estimate of their spread, so a few bad rows cannot hide
    themselves (``points``: the measured points and each row's index into them); a row must also be
    beyond the threshold in the given sigmas (residuals far below the stated noise are never
    flagged)."""
    keys, point_index = points
    z = residuals * weights
    k = z.shape[1]
    raw2 = np.sum(z**2, axis=1)
    score2 = raw2 / robust_spread(z) ** 2
    threshold = chi2_quantile(1.0 - OUTLIER_PROBABILITY, k)
    rows = np.flatnonzero((score2 > threshold) & (raw2 > threshold))
    rows = rows[np.argsort(-score2[rows])]
    dpos = np.linalg.norm(data.positions[rows] - predicted[rows, :3, 3], axis=1)
    angle = (
        rotation_angle(np.swapaxes(predicted[rows, :3, :3], 1, 2) @ data.rotations[rows])
        if measure == "pose" and data.rotations is not None
        else None
    )
    return tuple(
        Outlier(
            int(i),
            keys[point_index[i]],
            float(dpos[j]),
            None if angle is None else float(angle[j]),
            float(np.sqrt(score2[i] / k)),
        )
        for j, i in enumerate(rows)
    )


@dataclass(frozen=True)
class Combination:
    """A direction of parameter space the data cannot see: ``sum(coef * parameter)`` is free."""

    coefficients: tuple[tuple[str, float], ...]

    @property
    def text(self) -> str:
        parts = []
        for k, (name, c) in enumerate(self.coefficients):
            sign = "-" if c < 0 else "+"
            mag = abs(c)
            term = name if abs(mag - 1.0) < 1e-9 else f"{mag:.6g}*{name}"
            parts.append(("-" if sign == "-" else "") + term if k == 0 else f" {sign} {term}")
        return "".join(parts)


NEGLIGIBLE = (
    1e-2  # null-space coefficients below this (after normalising) are left out of the words
)


def null_space_combinations(
    null_si: np.ndarray, names: Sequence[str], tol: float = 1e-9
) -> tuple[Combination, ...]:
    """The rows of a null-space basis (d, n) brought to reduced row-echelon form and named.

    The basis rows are scaled to a largest entry of 1 first and a pivot must exceed ``tol`` times
    the largest entry left (a relative cut-off, whatever the units of the basis); each combination
    is then scaled so that its largest coefficient is +-1. Away from the nominal robot (axes tilted
    by the calibration) the exact combinations pick up coefficients of the order of the errors;
    terms under :data:`NEGLIGIBLE` are left out."""
    M = np.array(null_si, dtype=float)
    d, n = M.shape
    if d == 0:
        return ()
    M /= np.maximum(np.abs(M).max(axis=1, keepdims=True), np.finfo(float).tiny)
    cutoff = tol * np.abs(M).max()
    row = 0
    for col in range(n):
        if row == d:
            break
        p = row + int(np.argmax(np.abs(M[row:, col])))
        if abs(M[p, col]) <= cutoff:
            continue
        M[[row, p]] = M[[p, row]]
        M[row] /= M[row, col]
        factors = M[:, col].copy()
        factors[row] = 0.0
        M -= factors[:, None] * M[row]  # the column cleared in every other row
        row += 1
    combos, said = [], set()
    for r in M[:row]:
        r = r / np.abs(r).max()
        terms = tuple((names[i], float(c)) for i, c in enumerate(r) if abs(c) > NEGLIGIBLE)
        sign = 1.0 if terms and terms[0][1] > 0 else -1.0
        words = tuple((name, round(sign * c, 4)) for name, c in terms)
        if words not in said:  # two rows that differ only in negligible terms say one thing
            said.add(words)
            combos.append(Combination(terms))
    return tuple(combos)
