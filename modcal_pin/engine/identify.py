"""Identification of the error parameters by iterated linear least squares (the paper's section 4.4).

The unknowns are the robot's error blocks and the registration (device frame, marker offsets;
:mod:`modcal_pin.engine.registration`). An identification runs in three steps:

1. a closed-form registration of the measurements against the nominal robot;
2. the registration fitted alone (the nominal robot's ``before`` figures);
3. everything together. Each iteration linearises the noise-weighted residuals at the current
   point, re-evaluates the identifiable subspace there with the registration served first
   (:mod:`modcal_pin.engine.subspace`), solves for a step in it (``dz = V lstsq(A V, y)``) and composes
   it onto the current block transforms (:mod:`modcal_pin.engine.solver`).

Parameters are compared in a metric where one ``length_unit_m`` of translation weighs as much as
one radian; the robot's unidentifiable directions are left at zero in that metric (the paper's
minimum-norm solution in mm and rad with ``length_unit_m=1e-3``).
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Callable
from dataclasses import dataclass, replace

import numpy as np
from threadpoolctl import ThreadpoolController

from ..exceptions import InvalidValueError, counted
from ..measurements.joint_values import data_values
from ..measurements.measurement_set import MeasurementSet
from ..robot.model import KinematicModel
from .defaults import DEFAULT_MAX_STD
from .diagnostics import (
    NEGLIGIBLE,
    Combination,
    ErrorStats,
    Outlier,
    error_stats,
    evaluate,
    find_outliers,
    null_space_combinations,
)
from .error_model import ErrorLayout, ErrorParameters, registration_blocks
from .misfit import Misfit, likely_causes, verdict
from .objective import LOSSES
from .observability import Observability, indices
from .posterior import posterior
from .priors import Tolerances
from .redundancy import check_redundancy, distinct_rows, structural_rank
from .registration import Registration, initial_registration
from .residuals import FRAMES, JACOBIANS
from .solver import ITERATION_LIMIT, Solver, State
from .variance_components import estimated_fit, group_noise, noise_groups, rescale_once

__all__ = [
    "CalibrationResult",
    "Combination",
    "ErrorStats",
    "IdentifyOptions",
    "Outlier",
    "evaluate",
    "identify",
]

DAMPINGS = ("none", "lm")
SUBSPACES = ("current", "start")
START_NOISE_M = 1e-4  # where an estimated noise level starts [m per axis]
START_NOISE_RAD = 1e-3  # [rad per axis]


# the BLAS and OpenMP libraries loaded with numpy and Pinocchio, found once: threadpoolctl's scan
# of the loaded libraries (10-15 ms) would otherwise be the first identification's
_BLAS = ThreadpoolController()


@dataclass(frozen=True)
class IdentifyOptions:
    """Solver settings. Noise levels weight the residuals (standard deviations: ``noise_m`` per
    position axis [m], ``noise_rad`` per rotation axis [rad]); None (the default) estimates that
    noise from the residuals, per measured point (:mod:`modcal_pin.engine.variance_components`), starting
    from :data:`START_NOISE_M` / :data:`START_NOISE_RAD`; ``step_tol`` bounds the step norm in
    the ``length_unit_m`` metric; ``rank_rtol`` is the singular-value threshold relative to the largest.
    ``update`` "rigid" composes steps with Exp, "first_order" with the paper's I + hat(x).
    ``jacobian`` "adjoint" (the paper's eq. 30 on forward kinematics of all rows at once) or
    "regressor" (Pinocchio's frame kinematic regressor, row by row: the same Jacobian, slower).
    ``loss`` "huber", "soft_l1" or "cauchy" down-weights rows beyond ``loss_scale`` robust standard
    deviations of the residuals (:mod:`modcal_pin.engine.objective`); ``damping`` "lm" adds
    Levenberg-Marquardt damping to the subspace step. ``subspace`` "current" re-evaluates the
    identifiable subspace at every iteration's point; "start" keeps the one of the starting point
    (the paper's first-order iterations need it: their non-rigid models are not a point to
    re-evaluate at). ``max_std``: a direction the data determine no better than this standard
    deviation (in the solver metric: m or rad, at the residuals' own noise level) is left
    unidentified, at its nominal value; 0 keeps every numerically identifiable direction.
    ``tolerances``: the robot's tolerances (:mod:`modcal_pin.engine.priors`), which judge the corrections
    and, with ``prior`` (the default), are a Gaussian prior at the nominal; ``prior=False`` is plain
    least squares."""

    noise_m: float | None = None
    noise_rad: float | None = None
    max_iterations: int = 50
    step_tol: float = 1e-10
    cost_rtol: float = 1e-12
    rank_rtol: float = 1e-9
    length_unit_m: float = 1.0
    update: str = "rigid"
    frame: str = "local"
    jacobian: str = "adjoint"
    damping: str = "none"
    loss: str = "linear"
    loss_scale: float = 3.0
    subspace: str = "current"
    max_std: float = DEFAULT_MAX_STD
    tolerances: Tolerances = Tolerances()
    prior: bool = True

    def __post_init__(self):
        if not (
            isinstance(self.max_std, (int, float))
            and np.isfinite(self.max_std)
            and self.max_std >= 0
        ):
            raise InvalidValueError(
                f"max_std = {self.max_std!r}; it must be a number >= 0 (0: no limit)"
            )
        for name in ("noise_m", "noise_rad", "length_unit_m", "loss_scale"):
            value = getattr(self, name)
            if value is None and name.startswith("noise"):
                continue
            if not (isinstance(value, (int, float)) and np.isfinite(value) and value > 0):
                raise InvalidValueError(f"{name} = {value!r}; it must be a positive number")
        for name in ("step_tol", "cost_rtol", "rank_rtol"):
            value = getattr(self, name)
            if not (np.isfinite(value) and 0 <= value < 1):
                raise InvalidValueError(f"{name} = {value!r}; it must be in [0, 1)")
        if not (isinstance(self.max_iterations, int) and self.max_iterations >= 1):
            raise InvalidValueError(
                f"max_iterations = {self.max_iterations!r}; it must be an integer >= 1"
            )
        for name, allowed in (
            ("update", ("rigid", "first_order")),
            ("frame", FRAMES),
            ("jacobian", JACOBIANS),
            ("damping", DAMPINGS),
            ("loss", LOSSES),
            ("subspace", SUBSPACES),
        ):
            if getattr(self, name) not in allowed:
                raise InvalidValueError(f"{name} = {getattr(self, name)!r}; allowed: {allowed}")
        if not isinstance(self.tolerances, Tolerances):
            raise InvalidValueError(
                f"tolerances = {self.tolerances!r}; give a modcal_pin.Tolerances value"
            )
        if self.update == "first_order" and self.jacobian != "adjoint":
            raise InvalidValueError(
                "first-order updates make non-rigid models; they need jacobian='adjoint'"
            )

    @property
    def weighting_noise(self) -> tuple[float, float]:
        """(m, rad): the noise levels that weight the residuals at the start (the given ones, else
        the starting values of the estimation)."""
        return (
            START_NOISE_M if self.noise_m is None else self.noise_m,
            START_NOISE_RAD if self.noise_rad is None else self.noise_rad,
        )

    @classmethod
    def paper(cls, **changes) -> IdentifyOptions:
        """The paper's setting: mm and rad weighed alike, first-order updates, base-frame eq. 30,
        stop at ||x|| < 1e-5 (mm, rad), the subspace of the starting point, structural rank only."""
        base = cls(
            noise_m=1e-3,
            noise_rad=1.0,
            length_unit_m=1e-3,
            update="first_order",
            frame="world",
            jacobian="adjoint",
            step_tol=1e-5,
            cost_rtol=0.0,
            subspace="start",
            max_std=0.0,
            prior=False,
        )
        return replace(base, **changes)


@dataclass(frozen=True, eq=False)
class CalibrationResult:
    """Everything an identification found; ``calibrated`` is the identified robot.

    ``layout`` / ``parameters`` / ``std`` / ``identifiable``: the robot's error blocks; ``registration``
    the fitted device frame and markers (``registration_before``: fitted alone to the nominal
    robot); ``full_layout`` the robot and registration parameters, in the order of ``covariance``
    (SI units). ``before`` is the nominal robot after registration, ``before_raw`` with none;
    ``n_identifiable`` counts the registration's parameters too. ``outliers`` are rows beyond the
    robust threshold; ``warnings`` say what looked doubtful (limits grazed, low redundancy).
    ``position_std_m`` (N,): the predicted position standard deviation at each calibration row
    (norm over the axes; :func:`predicted_position_std` gives it at any configuration).
    ``observability``: the robot's O1-O5 and D at the final point, over its identified directions
    (:mod:`modcal_pin.engine.observability`; the poses counted are the distinct configurations).
    """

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
    n_equations: int
    singular_values: np.ndarray
    unidentifiable: tuple[Combination, ...]
    iterations: int
    converged: bool
    stop_reason: str
    step_norms: tuple[float, ...]
    costs: tuple[float, ...]
    time_s: float
    before: ErrorStats
    before_raw: ErrorStats
    after: ErrorStats
    sigma_scale: float
    registration: Registration
    registration_before: Registration
    registration_std: dict
    full_layout: ErrorLayout
    covariance: np.ndarray
    block_offsets: np.ndarray
    outliers: tuple[Outlier, ...]
    warnings: tuple[str, ...]
    known_base: bool
    known_marker: bool
    position_std_m: np.ndarray
    point_keys: tuple[str, ...]
    point_index: np.ndarray
    observability: Observability
    noise: dict = dataclasses.field(default_factory=dict)
    misfit: Misfit = Misfit(False, (), {})
    cost_shares: dict = dataclasses.field(default_factory=dict)

    def position_std_summary(self) -> dict:
        """Per measured point: RMS and max over the calibration rows of the predicted position
        standard deviation [m] (the norm over the three axes)."""
        out = {}
        for k, key in enumerate(self.point_keys):
            std = self.position_std_m[self.point_index == k]
            out[key] = {"rms_m": float(np.sqrt(np.mean(std**2))), "max_m": float(std.max())}
        return out


def identify(
    model: KinematicModel,
    data: MeasurementSet,
    layout: ErrorLayout,
    options: IdentifyOptions | None = None,
    measure: str | None = None,
    progress: Callable[[int, float, float], None] | None = None,
    *,
    known_base: bool = False,
    known_marker: bool = False,
) -> CalibrationResult:
    """Identify the robot's error parameters of ``layout`` and the registration from ``data``.

    By default the device frame and the marker offsets (one per measured point) are unknown and
    estimated with the robot, and never written into it. ``known_base``: the data are in the
    robot's root frame (e.g. simulated), so the first joints' placements are calibrated in full;
    ``known_marker``: the measured point is the measured frame's origin (its mount is then the
    layout's tool block). ``measure``: "pose" or "position" (default: what the data hold);
    ``progress`` is called after each iteration with (iteration, weighted cost, step norm).
    Raises :class:`ModcalError` for joint readings beyond their limits and for data with no more
    equations than identifiable parameters.
    """
    options = options or IdentifyOptions()
    measure = measure or data.measure
    if any(b.is_registration for b in layout.blocks):
        raise InvalidValueError(
            "give identify() the robot's layout; the registration is set by known_base and "
            "known_marker"
        )
    data = data.as_measure(measure)  # checks the measure too
    options.tolerances.check_patterns(layout)
    started = time.perf_counter()
    warnings = list(model.check_limits(data_values(model, data)))
    keys, _ = data.point_keys(model.frames)
    full = registration_blocks(
        layout,
        () if known_marker else keys,
        base=not known_base,
        translation_only=measure == "position",
    )
    # BLAS single-threaded: the solver's matrices are tall and thin (n <= a few hundred columns), where
    # threads gain little on an idle machine and lose badly on a busy one (a 24,000 x 61 QR: 0.044 s on
    # one thread, 0.80 s on two threads while another process kept a core busy)
    with _BLAS.limit(limits=1):
        return _identify(
            model,
            data,
            layout,
            full,
            options,
            measure,
            progress,
            started,
            warnings,
            known_base,
            known_marker,
        )


def _identify(
    model,
    data,
    layout,
    full,
    options,
    measure,
    progress,
    started,
    warnings,
    known_base,
    known_marker,
):
    """The three steps of :func:`identify` once its input is checked."""
    solver = Solver(model, data, full, options, measure, progress)
    reg_mask = full.is_registration
    state = solver.state(solver.geometry.nominal_transforms.copy(), np.zeros(len(full.blocks)))
    before_raw = error_stats(state.lin.predicted, data, measure)
    if reg_mask.any():
        state = solver.state(
            _registered_start(solver, state, data, measure, known_base, known_marker), state.off
        )
        state, _ = solver.run(state, reg_mask)
    before, registration_before = (
        error_stats(state.lin.predicted, data, measure),
        solver.registration(state.T),
    )
    needed = structural_rank(solver, state, data)
    warnings += check_redundancy(solver, state, data, needed)
    state, summary = solver.run(state, np.ones(full.size, bool))
    groups = noise_groups(
        solver.linearizer.point_index,
        solver.linearizer.keys,
        solver.linearizer.k,
        options.noise_m is None and data.position_sigma is None,
        options.noise_rad is None,
    )
    rounds = 0
    if (
        groups and summary["stop_reason"] != ITERATION_LIMIT
    ):  # reweighted fits may go on where this one stopped
        state, summary, rounds = estimated_fit(solver, state, summary, groups)
    elif groups:  # a fit cut short is reported where it stopped, with the noise its residuals show
        rescale_once(solver, state, groups)
    noise = _noise(solver, groups, options, data, rounds)
    if not summary["converged"]:
        warnings.append(
            f"the identification did not converge ({summary['stop_reason']}, "
            f"{counted(summary['iterations'], 'iteration')}): the result is the last point reached, not "
            'a minimum; allow more iterations, try damping="lm", or check the data (the report\'s '
            "costs and step norms)"
        )
    elapsed = time.perf_counter() - started
    result = _result(
        solver,
        state,
        summary,
        model,
        data,
        layout,
        measure,
        elapsed,
        before,
        before_raw,
        registration_before,
        warnings,
        known_base,
        known_marker,
    )
    shares = {"data": solver.objective.cost(state.lin.residuals), "prior": solver.prior_cost(state)}
    result = replace(result, noise=noise, cost_shares=shares)
    result = replace(result, misfit=_misfit(solver, state, model, data, result))
    if not result.misfit.gross:
        result = replace(result, warnings=result.warnings + result.misfit.findings)
    if result.converged and result.n_identifiable < needed:
        result = replace(
            result,
            warnings=result.warnings
            + (
                f"the data identify {result.n_identifiable} parameters where well-spread poses identify {needed} here: "
                f"{needed - result.n_identifiable} more directions stay at their nominal values (the report's "
                "'unidentifiable'), so the calibration holds near the measured configurations only; measure poses that "
                "move every joint across its range",
            ),
        )
    return result


def _noise(
    solver: Solver, groups, options: IdentifyOptions, data: MeasurementSet, rounds: int
) -> dict:
    """The noise levels that weighted the final fit: estimated per group, or as given."""
    given: dict[str, float | str] = {}
    if options.noise_m is not None and data.position_sigma is None:
        given["position"] = options.noise_m
    if data.position_sigma is not None:
        given["position"] = "per-row sigmas of the data"
    if options.noise_rad is not None and solver.linearizer.k == 6:
        given["orientation"] = options.noise_rad
    return {
        "estimated": group_noise(solver, groups),
        "given": given,
        "rounds": rounds,
        "units": "m per position axis, rad per rotation axis",
    }


def _misfit(
    solver: Solver,
    state: State,
    model: KinematicModel,
    data: MeasurementSet,
    result: CalibrationResult,
) -> Misfit:
    """The verdict on the fit (:mod:`modcal_pin.engine.misfit`), with the likely causes when gross."""
    lin = solver.linearizer
    groups = noise_groups(lin.point_index, lin.keys, lin.k, True, True)
    found = verdict(
        groups,
        state.lin.residuals,
        solver.objective.w,
        result.noise,
        solver.layout,
        solver.values(state),
        solver.options.tolerances,
    )
    if not found.gross:
        return found
    causes = likely_causes(model, data, result.measure, result.known_base)
    if not result.converged:
        causes.insert(
            0,
            f"the fit stopped before converging ({result.stop_reason}): a start too far off, or too "
            "few iterations (--max-iterations, --damping lm)",
        )
    return replace(found, findings=found.findings + tuple(causes))


def _registered_start(
    solver: Solver,
    state: State,
    data: MeasurementSet,
    measure: str,
    known_base: bool,
    known_marker: bool,
) -> np.ndarray:
    """Block transforms with the registration blocks set to the closed-form registration."""
    lin = solver.linearizer
    start = initial_registration(
        state.lin.predicted,
        data.positions,
        data.rotations if measure == "pose" else None,
        lin.point_index,
        lin.keys,
        base=not known_base,
        markers=not known_marker,
    )
    T = state.T.copy()
    if solver.base_block is not None:
        T[solver.base_block] = start.base
    for key, k in solver.marker_blocks.items():
        T[k] = start.marker(key)
    return T


def _result(
    solver: Solver,
    state: State,
    summary: dict,
    model,
    data,
    layout,
    measure,
    elapsed,
    before,
    before_raw,
    registration_before,
    warnings,
    known_base,
    known_marker,
) -> CalibrationResult:
    """Statistics, covariance and diagnostics at the final point."""
    full, scale = solver.layout, solver.scale
    problem = solver.reduced(state)
    sub = solver.start_subspace or solver.subspace(problem, np.ones(full.size, bool))
    sigma2, covariance_z = posterior(solver, state, problem, sub.basis)
    cov = sub.basis @ covariance_z @ sub.basis.T * np.outer(scale, scale)
    std_full = np.sqrt(np.maximum(np.diag(cov), 0.0))
    identifiable = (
        np.linalg.norm(sub.null, axis=0) < NEGLIGIBLE if sub.null.size else np.ones(full.size, bool)
    )
    robot = ~full.is_registration
    params = solver.geometry.parameters(state.T, state.off)
    registration = solver.registration(state.T)
    names = full.names
    reg_std = {names[i]: float(std_full[i]) for i in np.flatnonzero(full.is_registration)}
    outliers = find_outliers(
        state.lin.residuals,
        solver.objective.w,
        state.lin.predicted,
        data,
        measure,
        solver.linearizer.keys,
        solver.linearizer.point_index,
    )
    position_std = np.empty(solver.linearizer.rows)
    for rows, J in solver.jacobian_blocks(
        state, 3
    ):  # position rows (pose data: marker frame; the same norm)
        Jt = np.transpose(J, (2, 1, 0)).reshape(full.size, -1)  # (n, 3 len): one matrix product
        variance = np.sum((cov @ Jt) * Jt, axis=0).reshape(3, -1).sum(axis=0)
        position_std[rows] = np.sqrt(np.maximum(variance, 0.0))
    return CalibrationResult(
        nominal=model,
        calibrated=state.model,
        layout=layout,
        parameters=ErrorParameters(layout, params.values[robot]),
        std=_frozen(std_full[robot]),
        identifiable=_frozen(identifiable[robot]),
        measure=measure,
        options=solver.options,
        n_parameters=layout.size,
        n_identifiable=sub.rank,
        n_equations=problem.m,
        singular_values=_frozen(sub.singular_values),
        unidentifiable=null_space_combinations(sub.null * scale, names),
        time_s=elapsed,
        before=before,
        before_raw=before_raw,
        after=error_stats(state.lin.predicted, data, measure),
        sigma_scale=float(np.sqrt(sigma2)),
        registration=registration,
        registration_before=registration_before,
        registration_std=reg_std,
        full_layout=full,
        covariance=_frozen(cov),
        block_offsets=_frozen(state.off),
        outliers=outliers,
        warnings=tuple(warnings),
        known_base=known_base,
        known_marker=known_marker,
        position_std_m=_frozen(position_std),
        point_keys=solver.linearizer.keys,
        point_index=_frozen(solver.linearizer.point_index),
        observability=indices(sub.robot_singular_values, distinct_rows(solver.linearizer.values)),
        **summary,
    )


def _frozen(array: np.ndarray) -> np.ndarray:
    array = np.array(array)
    array.setflags(write=False)
    return array
