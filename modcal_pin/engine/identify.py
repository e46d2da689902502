"""Identification of the error parameters by iterated linear least squares (the paper's section
4.4).

The unknowns are the robot's error blocks and the registration (device frame, marker offsets;
:mod:`modcal_pin.engine.registration`). An identification runs in three steps:

1. a closed-form registration of the measurements against the nominal robot;
2. the registration fitted alone (the nominal robot's ``before`` figures);
3. everything together. Each iteration linearises the noise-weighted residuals at the current point,
   re-evaluates the identifiable subspace there with the registration served first
   (:mod:`modcal_pin.engine.subspace`), solves for a step in it (``dz = V lstsq(A V, y)``) and
   composes it onto the current block transforms (:mod:`modcal_pin.engine.solver`).

Parameters are compared in a metric where one ``length_unit_m`` of translation weighs as much as
one radian; the robot's unidentifiable directions are left at zero in that metric (the paper's
minimum-norm solution in mm and rad with ``length_unit_m=1e-3``).
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, replace

import numpy as np

from ..exceptions import InvalidValueError
from ..measurements.joint_values import data_values
from ..measurements.measurement_set import MeasurementSet
from ..robot.gravity import Payload
from ..robot.model import KinematicModel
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
from .error_geometry import ErrorParameters
from .error_model import ErrorLayout, registration_blocks
from .fitting import (
    Fit,
    NoiseToEstimate,
    fit,
    noise_report,
    nominal_state,
    registered_start,
    single_threaded_blas,
)
from .misfit import Misfit, likely_causes, robot_corrections, verdict
from .noise_groups import noise_groups
from .observability import indices
from .options import IdentifyOptions
from .parameterisation import State
from .redundancy import check_redundancy, distinct_rows, structural_rank
from .result import (
    CalibrationResult,
    Convergence,
    FitStatistics,
    RegistrationFit,
    RobotFit,
    Validation,
)
from .robot_parameterisation import RobotParameterisation
from .solver import Solver

__all__ = [
    "CalibrationResult",
    "Combination",
    "ErrorStats",
    "IdentifyOptions",
    "Outlier",
    "Problem",
    "evaluate",
    "identify",
]


@dataclass(frozen=True)
class Problem:
    """What an identification of a robot needs: the nominal ``model``, the ``data``, the robot's
    error ``layout`` (:func:`~modcal_pin.engine.error_model.error_layout`), what is measured and
    what of the registration is known.

    ``measure``: "pose" or "position" (None: what the data hold). By default the device frame and
    the marker offsets (one per measured point) are unknown and estimated with the robot, and
    never written into it. ``known_base``: the data are in the robot's root frame (e.g.
    simulated), so the first joints' placements are calibrated in full; ``known_marker``: the
    measured point is the measured frame's origin (its mount is then the layout's tool block).
    ``payload``: the load on the first measured frame, for the layout's compliance blocks
    (:func:`~modcal_pin.engine.error_model.compliance_blocks`); rows with a ``payload_kg`` carry
    their own mass."""

    model: KinematicModel
    data: MeasurementSet
    layout: ErrorLayout
    measure: str | None = None
    known_base: bool = False
    known_marker: bool = False
    payload: Payload | None = None

    def checked(self) -> Problem:
        """The problem with its measure settled and its data in that measure (errors named)."""
        if any(b.is_registration for b in self.layout.blocks):
            raise InvalidValueError(
                "give identify() the robot's layout; the registration is set by known_base and "
                "known_marker"
            )
        return replace(self, measure=self.kind, data=self.data.as_measure(self.kind))

    @property
    def kind(self) -> str:
        """What is measured: ``measure``, else what the data hold."""
        return self.measure or self.data.measure

    def full_layout(self) -> ErrorLayout:
        """The robot's blocks followed by the unknown registration's."""
        keys, _ = self.data.point_keys(self.model.frames)
        return registration_blocks(
            self.layout,
            () if self.known_marker else keys,
            base=not self.known_base,
            translation_only=self.kind == "position",
        )


def identify(
    problem: Problem,
    options: IdentifyOptions | None = None,
    progress: Callable[[int, float, float], None] | None = None,
) -> CalibrationResult:
    """Identify the robot's error parameters of ``problem.layout`` and the registration from
    ``problem.data``. ``progress`` is called after each iteration with (iteration, weighted cost,
    step norm). Raises :class:`ModcalError` for joint readings beyond their limits and for data
    with no more equations than identifiable parameters."""
    options = options or IdentifyOptions()
    problem = problem.checked()
    options.tolerances.check_patterns(problem.layout)
    started = time.perf_counter()
    with single_threaded_blas():
        parameterisation = RobotParameterisation(
            problem.model,
            problem.data,
            problem.full_layout(),
            options,
            problem.kind,
            problem.payload,
        )
        solver = Solver(parameterisation, options, progress)
        result = _identify(problem, solver)
    elapsed = time.perf_counter() - started
    return replace(result, convergence=replace(result.convergence, time_s=elapsed))


def _identify(problem: Problem, solver: Solver) -> CalibrationResult:
    """The steps of :func:`identify` once its input is checked."""
    model, data, options = problem.model, problem.data, solver.options
    warnings = list(model.check_limits(data_values(model, data)))
    nominal = nominal_state(solver)
    start = registered_start(solver, nominal)
    needed = structural_rank(solver, start, data)
    solver.know_rank(needed)
    warnings += check_redundancy(solver, start, data, needed)
    estimate = NoiseToEstimate(
        options.noise_m is None and data.position_sigma is None, options.noise_rad is None
    )
    fitted = fit(solver, start, estimate)
    warnings += fitted.warnings()
    statistics = _statistics(problem, solver, fitted, (nominal, start))
    misfit = _misfit(problem, solver, fitted, statistics.noise)
    if not misfit.gross:
        warnings += misfit.findings
    if fitted.summary["converged"] and statistics.n_identifiable < needed:
        warnings.append(
            f"the data identify {statistics.n_identifiable} parameters where well-spread poses "
            f"identify {needed} here: {needed - statistics.n_identifiable} more directions stay at "
            "their nominal values (the report's 'unidentifiable'), so the calibration holds near "
            "the measured configurations only; measure poses that move every joint across its range"
        )
    return CalibrationResult(
        problem.kind,
        options,
        _robot_fit(problem, solver, fitted),
        _registration_fit(problem, solver, fitted, start),
        statistics,
        Convergence(**fitted.summary, time_s=0.0),
        Validation(misfit, tuple(warnings)),
    )


def _misfit(problem: Problem, solver: Solver, fitted: Fit, noise: dict) -> Misfit:
    """The verdict on the fit (:mod:`modcal_pin.engine.misfit`), with the likely causes when
    gross."""
    param, state = solver.parameterisation, fitted.state
    groups = noise_groups(param.point_index, param.keys, param.k, True, True)
    corrections = robot_corrections(solver.layout, solver.values(state), solver.options.tolerances)
    found = verdict(groups, state.linearization.residuals, solver.objective.w, noise, corrections)
    if not found.gross:
        return found
    causes = likely_causes(problem.model, problem.data, problem.kind, problem.known_base)
    if not fitted.summary["converged"]:
        causes.insert(
            0,
            f"the fit stopped before converging ({fitted.summary['stop_reason']}): a start too far "
            "off, or too few iterations (--max-iterations, --damping lm)",
        )
    return replace(found, findings=found.findings + tuple(causes))


def _position_std(solver: Solver, fitted: Fit) -> np.ndarray:
    """The predicted position standard deviation at each data row [m] (norm over the axes; pose
    data: in the marker frame, the same norm): ``|L^T J_t|`` per row with ``L L^T`` the
    covariance (its nonzero eigen-directions)."""
    lam, U = np.linalg.eigh(fitted.covariance)
    keep = lam > lam[-1] * 1e-15 if lam.size and lam[-1] > 0 else np.zeros(lam.size, bool)
    factor = U[:, keep] * np.sqrt(lam[keep])  # (n, r)
    position_std = np.zeros(solver.parameterisation.rows)
    for rows, J in solver.translation_rows(fitted.state):
        projected = factor.T @ np.transpose(J, (2, 1, 0)).reshape(len(factor), -1)  # (r, 3 len)
        variance = np.einsum("ij,ij->j", projected, projected).reshape(3, -1).sum(axis=0)
        position_std[rows] = np.sqrt(variance)
    return position_std


def _robot_fit(problem: Problem, solver: Solver, fitted: Fit) -> RobotFit:
    """The robot's part of the result at the final point."""
    state, null, robot = fitted.state, fitted.subspace.null, ~solver.layout.is_registration
    identifiable = (
        np.linalg.norm(null, axis=0) < NEGLIGIBLE
        if null.size
        else np.ones(solver.layout.size, bool)
    )
    return RobotFit(
        nominal=problem.model,
        calibrated=state.model,
        layout=problem.layout,
        parameters=ErrorParameters(problem.layout, solver.values(state)[robot]),
        std=_frozen(fitted.std[robot]),
        identifiable=_frozen(identifiable[robot]),
        unidentifiable=null_space_combinations(null * solver.scale, solver.layout.names),
        block_offsets=_frozen(state.offsets),
        payload=problem.payload,
    )


def _registration_fit(
    problem: Problem, solver: Solver, fitted: Fit, start: State
) -> RegistrationFit:
    """The registration's part: fitted, fitted alone to the nominal (at ``start``), its std."""
    param: RobotParameterisation = solver.parameterisation  # type: ignore[assignment]
    names, registration = solver.layout.names, np.flatnonzero(solver.layout.is_registration)
    return RegistrationFit(
        fitted=param.registration(fitted.state.T),
        before=param.registration(start.T),
        std={names[i]: float(fitted.std[i]) for i in registration},
        known_base=problem.known_base,
        known_marker=problem.known_marker,
    )


def _errors(state: State, data: MeasurementSet, measure: str) -> ErrorStats:
    """The errors of ``state``'s predictions; of a rigid model's pose rows, the rotation angles
    are their residuals' rotation norms (those of ``R_pred^T R_meas``)."""
    lin = state.linearization
    rigid = measure == "pose" and lin.residuals.shape[1] == 6 and state.model.rigid
    angles = np.linalg.norm(lin.residuals[:, 3:], axis=1) if rigid else None
    return error_stats(lin.predicted, data, measure, angles)


def _statistics(problem: Problem, solver: Solver, fitted: Fit, starts: tuple) -> FitStatistics:
    """Errors, noise, covariance and diagnostics at the final point; ``starts``: the nominal and
    the registered starting states."""
    param: RobotParameterisation = solver.parameterisation  # type: ignore[assignment]
    data, measure, state, sub = problem.data, problem.kind, fitted.state, fitted.subspace
    nominal, start = starts
    lin, final = param.linearizer, state.linearization
    before = _errors(start, data, measure)
    return FitStatistics(
        before=before,
        before_raw=before if start is nominal else _errors(nominal, data, measure),
        after=_errors(state, data, measure),
        sigma_scale=float(np.sqrt(fitted.sigma2)),
        noise=noise_report(solver, fitted),
        cost_shares={
            "data": solver.objective.cost(final.residuals),
            "prior": solver.prior_cost(state),
        },
        outliers=find_outliers(
            final.residuals,
            solver.objective.w,
            final.predicted,
            data,
            measure,
            (lin.keys, lin.point_index),
        ),
        full_layout=solver.layout,
        covariance=_frozen(fitted.covariance),
        n_identifiable=sub.rank,
        n_equations=solver.reduced(state).m,
        singular_values=_frozen(sub.singular_values),
        position_std_m=_frozen(_position_std(solver, fitted)),
        point_keys=lin.keys,
        point_index=_frozen(lin.point_index),
        observability=indices(sub.robot_singular_values, distinct_rows(lin.values)),
    )


def _frozen(array: np.ndarray) -> np.ndarray:
    array = np.array(array)
    array.setflags(write=False)
    return array
