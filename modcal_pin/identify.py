"""Identification of the error parameters by iterated linear least squares (the paper's section 4.4).

Each iteration linearises the noise-weighted residuals at the current model, solves for a step
kept in the identifiable subspace of the nominal regressor (``dz = V_r lstsq(A V_r, y)``, DESIGN
section 3) and composes it onto the current block transforms. Parameters are compared in a
metric where one ``length_unit_m`` of translation weighs as much as one radian; the unidentifiable
directions are left at zero in that metric (the paper's minimum-norm solution in mm and rad
with ``length_unit_m=1e-3``).
"""

from __future__ import annotations

import logging
import time
from collections.abc import Callable
from dataclasses import dataclass, replace

import numpy as np

from .errors import ErrorGeometry, ErrorLayout, ErrorParameters
from .exceptions import InvalidValueError
from .kinematics import FRAMES, JACOBIANS, Linearization, Linearizer
from .measurements import MEASURES, MeasurementSet
from .model import KinematicModel
from .spatial import error_transform, rotation_angle

log = logging.getLogger(__name__)

LOSSES = ("linear", "huber", "soft_l1")
DAMPINGS = ("none", "lm")


@dataclass(frozen=True)
class IdentifyOptions:
    """Solver settings. Noise levels weight the residuals (standard deviations: ``noise_m`` per
    position axis [m], ``noise_rad`` per rotation axis [rad]); ``step_tol`` bounds the step norm in
    the ``length_unit_m`` metric; ``rank_rtol`` is the singular-value threshold relative to the largest.
    ``update`` "rigid" composes steps with Exp, "first_order" with the paper's I + hat(x).
    ``loss`` "huber" or "soft_l1" down-weights measurements beyond ``loss_scale`` standard deviations;
    ``damping`` "lm" adds Levenberg-Marquardt damping to the subspace step."""

    noise_m: float = 1e-4
    noise_rad: float = 1e-3
    max_iterations: int = 50
    step_tol: float = 1e-10
    cost_rtol: float = 1e-12
    rank_rtol: float = 1e-9
    length_unit_m: float = 1.0
    update: str = "rigid"
    frame: str = "local"
    jacobian: str = "regressor"
    damping: str = "none"
    loss: str = "linear"
    loss_scale: float = 3.0

    def __post_init__(self):
        for name in ("noise_m", "noise_rad", "length_unit_m", "loss_scale"):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and np.isfinite(value) and value > 0):
                raise InvalidValueError(f"{name} = {value!r}; it must be a positive number")
        for name in ("step_tol", "cost_rtol", "rank_rtol"):
            value = getattr(self, name)
            if not (np.isfinite(value) and 0 <= value < 1):
                raise InvalidValueError(f"{name} = {value!r}; it must be in [0, 1)")
        if not (isinstance(self.max_iterations, int) and self.max_iterations >= 1):
            raise InvalidValueError(f"max_iterations = {self.max_iterations!r}; it must be an integer >= 1")
        for name, allowed in (("update", ("rigid", "first_order")), ("frame", FRAMES),
                              ("jacobian", JACOBIANS), ("damping", DAMPINGS), ("loss", LOSSES)):
            if getattr(self, name) not in allowed:
                raise InvalidValueError(f"{name} = {getattr(self, name)!r}; allowed: {allowed}")
        if self.update == "first_order" and self.jacobian != "adjoint":
            raise InvalidValueError("first-order updates make non-rigid models; they need jacobian='adjoint'")

    @classmethod
    def paper(cls, **changes) -> "IdentifyOptions":
        """The paper's setting: mm and rad weighed alike, first-order updates, base-frame eq. 30,
        stop at ||x|| < 1e-5 (mm, rad)."""
        base = cls(noise_m=1e-3, noise_rad=1.0, length_unit_m=1e-3, update="first_order", frame="world",
                   jacobian="adjoint", step_tol=1e-5, cost_rtol=0.0)
        return replace(base, **changes)


@dataclass(frozen=True)
class ErrorStats:
    """Prediction errors over a data set: position [m] (norm per row) and orientation [rad] (angle)."""

    n: int
    rms_position_m: float
    max_position_m: float
    rms_orientation_rad: float | None = None
    max_orientation_rad: float | None = None

    def as_dict(self) -> dict:
        out = {"n": self.n, "rms_position_m": self.rms_position_m, "max_position_m": self.max_position_m}
        if self.rms_orientation_rad is not None:
            out["rms_orientation_rad"] = self.rms_orientation_rad
            out["max_orientation_rad"] = self.max_orientation_rad
        return out


@dataclass(frozen=True)
class Combination:
    """A direction of parameter space the data cannot see: ``sum(coef * parameter) `` is free."""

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


@dataclass(frozen=True, eq=False)
class CalibrationResult:
    """Everything an identification found; ``calibrated`` is the identified model."""

    nominal: KinematicModel
    calibrated: KinematicModel
    layout: ErrorLayout
    parameters: ErrorParameters
    std: np.ndarray
    identifiable: np.ndarray
    measure: str
    options: IdentifyOptions
    n_parameters: int
    n_identifiable: int
    singular_values: np.ndarray
    unidentifiable: tuple[Combination, ...]
    iterations: int
    converged: bool
    stop_reason: str
    step_norms: tuple[float, ...]
    costs: tuple[float, ...]
    time_s: float
    before: ErrorStats
    after: ErrorStats
    sigma_scale: float


def error_stats(predicted: np.ndarray, data: MeasurementSet, measure: str) -> ErrorStats:
    """Position and orientation errors of predicted transforms (N, 4, 4) against measurements."""
    dpos = np.linalg.norm(data.positions - predicted[:, :3, 3], axis=1)
    stats = dict(n=len(data), rms_position_m=float(np.sqrt(np.mean(dpos ** 2))), max_position_m=float(dpos.max()))
    if measure == "pose":
        angle = rotation_angle(np.swapaxes(predicted[:, :3, :3], 1, 2) @ data.rotations)
        stats.update(rms_orientation_rad=float(np.sqrt(np.mean(angle ** 2))), max_orientation_rad=float(angle.max()))
    return ErrorStats(**stats)


def evaluate(model: KinematicModel, data: MeasurementSet, measure: str | None = None) -> ErrorStats:
    """How well ``model`` predicts ``data`` (e.g. held-out validation measurements)."""
    measure = measure or data.measure
    data = data.as_measure(measure)
    values = data.values_for(model.joints, model.joint_kinds)
    predicted = model.frame_placements(values, data.frame_index_for(model.frames))
    return error_stats(predicted, data, measure)


def null_space_combinations(null_si: np.ndarray, names, tol: float = 1e-9) -> tuple[Combination, ...]:
    """The rows of a null-space basis (d, n) brought to reduced row-echelon form and named."""
    M = np.array(null_si, dtype=float)
    d, n = M.shape
    if d == 0:
        return ()
    cutoff = tol * max(np.abs(M).max(), 1.0)
    row = 0
    for col in range(n):
        if row == d:
            break
        p = row + int(np.argmax(np.abs(M[row:, col])))
        if abs(M[p, col]) <= cutoff:
            continue
        M[[row, p]] = M[[p, row]]
        M[row] /= M[row, col]
        for other in range(d):
            if other != row:
                M[other] -= M[other, col] * M[row]
        row += 1
    combos = []
    for r in M[:row]:
        terms = tuple((names[i], float(c)) for i, c in enumerate(r) if abs(c) > 1e-7)
        combos.append(Combination(terms))
    return tuple(combos)


class _Objective:
    """Weighted, optionally robust, residual vector and Jacobian in the scaled parameter metric."""

    def __init__(self, linearizer: Linearizer, options: IdentifyOptions, scale: np.ndarray):
        sigma = [options.noise_m] * 3 + ([options.noise_rad] * 3 if linearizer.k == 6 else [])
        self.w = 1.0 / np.array(sigma)
        self.options, self.scale = options, scale

    def robust_weights(self, r: np.ndarray) -> np.ndarray:
        e = np.linalg.norm(r * self.w, axis=1)
        c = self.options.loss_scale
        if self.options.loss == "huber":
            return np.where(e <= c, 1.0, c / np.maximum(e, 1e-300))
        if self.options.loss == "soft_l1":
            return 1.0 / np.sqrt(1.0 + (e / c) ** 2)
        return np.ones_like(e)

    def cost(self, r: np.ndarray) -> float:
        e2 = np.sum((r * self.w) ** 2, axis=1)
        c = self.options.loss_scale
        if self.options.loss == "huber":
            e = np.sqrt(e2)
            return float(np.sum(np.where(e <= c, e2, 2 * c * e - c * c)))
        if self.options.loss == "soft_l1":
            return float(np.sum(2 * c * c * (np.sqrt(1 + e2 / (c * c)) - 1)))
        return float(np.sum(e2))

    def system(self, lin: Linearization) -> tuple[np.ndarray, np.ndarray]:
        root = np.sqrt(self.robust_weights(lin.residuals))[:, None]
        y = (lin.residuals * self.w * root).reshape(-1)
        A = (lin.jacobian * (self.w[None, :, None] * root[:, :, None])).reshape(y.size, -1)
        return y, A * self.scale


def identify(model: KinematicModel, data: MeasurementSet, layout: ErrorLayout,
             options: IdentifyOptions | None = None, measure: str | None = None,
             progress: Callable[[int, float, float], None] | None = None) -> CalibrationResult:
    """Identify the error parameters of ``layout`` on ``model`` from ``data``.

    ``measure``: "pose" or "position" (default: what the data hold); ``progress`` is called after
    each iteration with (iteration, weighted cost, step norm). Returns a :class:`CalibrationResult`;
    ``converged`` says whether a stopping criterion was met within ``options.max_iterations``.
    """
    options = options or IdentifyOptions()
    measure = measure or data.measure
    if measure not in MEASURES:
        raise InvalidValueError(f"measure {measure!r}; allowed: {MEASURES}")
    started = time.perf_counter()
    geometry = ErrorGeometry(model, layout)
    linearizer = Linearizer(geometry, data, measure, options.frame, options.jacobian)
    scale = np.where(layout.is_length, options.length_unit_m, 1.0)
    objective = _Objective(linearizer, options, scale)
    first_order = options.update == "first_order"
    base_index = next((k for k, b in enumerate(layout.blocks) if b.kind == "base"), None)

    def state_model(T, off):
        return geometry.build(T, off, rigid=not first_order)

    def linearize(current, T, off):
        return linearizer.evaluate(current, off, None if base_index is None else T[base_index])

    T = geometry.nominal_transforms.copy()
    off = np.zeros(len(layout.blocks))
    current = model
    lin = linearize(current, T, off)
    before = error_stats(lin.predicted, data.as_measure(measure), measure)
    y, A = objective.system(lin)
    if not (np.all(np.isfinite(y)) and np.all(np.isfinite(A))):
        raise InvalidValueError("residuals or Jacobian are not finite at the nominal model; check the data")
    _, sv, Vt = np.linalg.svd(A, full_matrices=False)
    rank = int(np.sum(sv > options.rank_rtol * sv[0])) if sv.size and sv[0] > 0 else 0
    Vr = Vt[:rank].T
    cost = objective.cost(lin.residuals)
    costs, steps = [cost], []
    damping = 1e-3
    converged, reason = False, "reached the iteration limit"
    iterations = 0
    for iterations in range(1, options.max_iterations + 1):
        y, A = objective.system(lin)
        B = A @ Vr
        H, g = B.T @ B, B.T @ y
        gauss_newton = np.linalg.lstsq(B, y, rcond=None)[0]
        accepted = False
        shrink = 1.0
        for _attempt in range(30):
            if options.damping == "lm":
                z = np.linalg.solve(H + damping * np.diag(np.maximum(np.diag(H), 1e-300)), g)
            else:
                z = gauss_newton * shrink
            dz = Vr @ z
            dx = dz * scale
            T_try, off_try = _compose(T, off, dx, layout, first_order)
            model_try = state_model(T_try, off_try)
            lin_try = linearize(model_try, T_try, off_try)
            cost_try = objective.cost(lin_try.residuals)
            if np.isfinite(cost_try) and (cost_try <= cost * (1 + 1e-9) + 1e-300 or first_order):
                accepted = True
                damping = max(damping / 10, 1e-12)
                break
            damping *= 10
            shrink *= 0.5
        steps.append(float(np.linalg.norm(dz)))
        if not accepted:
            converged, reason = False, "no step reduced the cost"
            break
        previous = cost
        T, off, current, lin, cost = T_try, off_try, model_try, lin_try, cost_try
        costs.append(cost)
        log.debug("iteration %d: step %.3e, cost %.6e", iterations, steps[-1], cost)
        if progress is not None:
            progress(iterations, cost, steps[-1])
        if steps[-1] <= options.step_tol:
            converged, reason = True, "step below tolerance"
            break
        if abs(previous - cost) <= options.cost_rtol * max(previous, 1e-300):
            converged, reason = True, "cost change below tolerance"
            break
    elapsed = time.perf_counter() - started

    params = geometry.parameters(T, off)
    y, A = objective.system(lin)
    dof = max(y.size - rank, 1)
    sigma2 = float(y @ y) / dof
    std = np.zeros(layout.size)
    if rank:
        B = A @ Vr
        cov_z = np.linalg.pinv(B.T @ B) * sigma2
        cov = Vr @ cov_z @ Vr.T
        std = np.sqrt(np.maximum(np.diag(cov), 0.0)) * scale
    null_scaled = Vt[rank:]
    identifiable = np.linalg.norm(null_scaled, axis=0) < 1e-6 if null_scaled.size else np.ones(layout.size, bool)
    names = layout.names
    return CalibrationResult(
        nominal=model, calibrated=current, layout=layout, parameters=params, std=_frozen(std),
        identifiable=_frozen(identifiable), measure=measure, options=options, n_parameters=layout.size,
        n_identifiable=rank, singular_values=_frozen(sv), unidentifiable=null_space_combinations(null_scaled * scale, names),
        iterations=iterations, converged=converged, stop_reason=reason, step_norms=tuple(steps),
        costs=tuple(costs), time_s=elapsed, before=before,
        after=error_stats(lin.predicted, data.as_measure(measure), measure),
        sigma_scale=float(np.sqrt(sigma2)))


def _compose(T: np.ndarray, off: np.ndarray, dx: np.ndarray, layout: ErrorLayout, first_order: bool):
    """Block transforms and offsets after a step ``dx``: ``T_b <- T_b Exp(dx_b)``, ``dq_b += ddq_b``."""
    T_new = T.copy()
    off_new = off.copy()
    for k, (b, sl) in enumerate(zip(layout.blocks, layout.slices)):
        step = dx[sl]
        if np.any(step[:6]):
            T_new[k] = T[k] @ error_transform(step[:6], first_order)
        if b.offset:
            off_new[k] = off[k] + step[6]
    return T_new, off_new


def _frozen(array: np.ndarray) -> np.ndarray:
    array = np.array(array)
    array.setflags(write=False)
    return array
