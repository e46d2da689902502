"""Enough data? The equations against the identifiable parameters, and what well-spread poses would
identify."""

from __future__ import annotations

import numpy as np

from ..exceptions import InvalidValueError, ModcalError, counted
from ..measurements.joint_values import data_values
from ..measurements.measurement_set import MeasurementSet
from ..measurements.probe import probe_set, spread_configurations
from ..robot.gravity import Payload
from .compliance import Deflection
from .objective import residual_weights
from .parameterisation import State
from .residuals import Linearizer
from .robot_parameterisation import RobotParameterisation
from .solver import Solver
from .subspace import registration_first

LOW_REDUNDANCY = 2.0  # fewer equations than this many per identifiable parameter: a warning


def check_redundancy(solver: Solver, state: State, data: MeasurementSet, needed: int) -> list[str]:
    """An error when the equations cannot exceed the identifiable parameters; a warning when barely.
    ``needed``: what well-spread poses would identify (:func:`structural_rank`)."""
    problem = solver.reduced(state)
    free = np.ones(solver.layout.size, bool)
    rank = registration_first(
        problem.R, solver.layout.is_registration, free, solver.options.rank_rtol
    ).rank
    per_row, equations = solver.parameterisation.k, problem.m
    if equations <= rank:
        raise ModcalError(
            f"{counted(len(data), 'measurement')} give{'s' if len(data) == 1 else ''} {equations} "
            f"equations ({per_row} per row), no more than the "
            f"{rank} parameters they can see: nothing is left to check the fit. Well-spread poses "
            f"identify {needed} parameters here, so measure at least {needed // per_row + 1} rows; "
            f"{int(np.ceil(LOW_REDUNDANCY * needed / per_row))} or more are advisable"
        )
    lin = _robot(solver).linearizer  # distinct rows: configuration and measured point
    distinct = distinct_rows(np.column_stack([np.round(lin.values, 9), lin.point_index]))
    if distinct * per_row <= solver.layout.size:
        if distinct * per_row <= needed:
            raise ModcalError(
                f"the {len(data)} measurements are only {distinct} distinct ones (configuration "
                f"and measured point), {distinct * per_row} independent equations for the {needed} "
                f"parameters that well-spread poses identify here; measure at least "
                f"{needed // per_row + 1} different configurations"
            )
    if equations < LOW_REDUNDANCY * rank:
        return [
            f"low redundancy: {equations} equations for {rank} identifiable parameters (fewer than "
            f"{LOW_REDUNDANCY:g} per parameter); the fit may follow "
            "the noise, so measure more poses"
        ]
    return []


def distinct_rows(a: np.ndarray) -> int:
    """The number of distinct rows of a 2-D array, exactly. Rows are sorted by one key, a fixed
    combination of their columns (equal rows have equal keys: the same elementwise operations);
    when every run of equal keys holds copies of one row, the runs are the distinct rows, and
    otherwise (distinct rows sharing a key) all columns are sorted lexicographically. numpy 2's
    ``np.unique(axis=0)`` sorts every column and imports ``numpy.ma`` on first use (30-40 ms of a
    fresh process's first fit)."""
    if len(a) == 0:
        return 0
    a = np.asarray(a, dtype=float)
    key = np.zeros(len(a))
    for j in range(a.shape[1]):
        key += a[:, j] * (1.0 + 0.6180339887498949 * j)
    order = np.argsort(key, kind="stable")
    rows, sorted_keys = a[order], key[order]
    starts = np.flatnonzero(np.r_[True, sorted_keys[1:] != sorted_keys[:-1]])
    first = np.repeat(starts, np.diff(np.r_[starts, len(a)]))
    if np.all((rows == rows[first]) | (rows != rows)):  # NaN rows sort apart: their keys differ
        return len(starts)
    rows = a[np.lexsort(a.T[::-1])]
    return 1 + int(np.count_nonzero(np.any(rows[1:] != rows[:-1], axis=1)))


def structural_rank(solver: Solver, state: State, data: MeasurementSet) -> int:
    """The numerical rank at many configurations spread evenly within the joint limits, with
    the data's measured points (each as often): what enough well-spread poses would identify."""
    robot = _robot(solver)
    model, k = robot.geometry.model, robot.linearizer.k
    first = np.unique(robot.linearizer.point_index, return_index=True)[
        1
    ]  # a row of each measured point
    n = max(len(first), 4 * solver.layout.size // k + 1)
    rows = np.resize(first, n)
    pick = lambda labels: tuple(np.asarray(labels, dtype=object)[rows]) if labels else ()  # noqa: E731
    probe = probe_set(
        model,
        spread_configurations(model, n),
        "pose" if k == 6 else "position",
        pick(data.frames),
        pick(data.markers),
    )
    options = solver.options
    payload = robot.payload  # the probe rows carry the data's mean payload
    if robot.data.payload_kg is not None:
        com = (payload or Payload()).com_m
        payload = Payload(float(np.mean(robot.data.payload_kg)), com)
    deflection = robot.deflection and Deflection(
        model, robot.layout, data_values(model, probe), payload
    )
    linearizer = Linearizer(
        robot.geometry, probe, robot.linearizer.measure, options.frame, options.jacobian, deflection
    )
    jacobian = linearizer.evaluate(state.model, state.offsets, robot.registration(state.T)).jacobian
    weights = residual_weights(None, n, k, *options.weighting_noise)
    A = (jacobian * weights[:, :, None]).reshape(n * k, -1) * solver.scale
    return registration_first(
        A, solver.layout.is_registration, np.ones(A.shape[1], bool), options.rank_rtol
    ).rank


def _robot(solver: Solver) -> RobotParameterisation:
    param = solver.parameterisation
    if not isinstance(param, RobotParameterisation):
        raise InvalidValueError("internal: a robot's redundancy asked of another parameterisation")
    return param
