"""A robot calibrated from contacts alone (:mod:`modcal_pin.measurements.contacts`): the robot's
error blocks, the tool point and the touched planes and points fitted together by the robot's
solver, the planes and points kept out of the URDF like a tracker's frame.

What contacts cannot see is named, not hidden: a single plane cannot tell its own height from the
tool's length along its normal, nor any joint origin's slide within it; those directions are the
``unidentifiable`` combinations of the result (the registration-first gauge of
:mod:`modcal_pin.engine.subspace` gives the planes and the tool point the share they can take).

The result keeps the fit's covariance (every parameter, SI; the targets' std from it:
:mod:`modcal_pin.engine.contact_targets`) and each contact row's residuals at the registered
nominal and at the end; :func:`touch_residuals` scores any touches the same way, before or after.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field, replace

import numpy as np

from ..exceptions import InvalidValueError, ModcalError
from ..measurements.contacts import ContactSet
from ..robot.model import KinematicModel
from .contact_parameterisation import ContactParameterisation, KnownTargets
from .contact_targets import Uncertainty, target_entries
from .defaults import CONTACT_MAX_STD
from .diagnostics import NEGLIGIBLE, Combination, error_stats, null_space_combinations
from .error_geometry import ErrorParameters
from .error_model import ErrorLayout
from .fitting import (
    Fit,
    NoiseToEstimate,
    fit,
    noise_report,
    nominal_state,
    registered_start,
    single_threaded_blas,
)
from .identify import Problem
from .mixed_parameterisation import MixedParameterisation
from .options import IdentifyOptions
from .parameterisation import Parameterisation, State
from .result import RobotFit
from .robot_parameterisation import RobotParameterisation
from .solver import Solver

MOMENTS = ("before", "after")  # the nominal robot with its fitted targets; the calibrated one


@dataclass(frozen=True)
class ContactProblem:
    """What a calibration from contacts needs: the nominal ``model`` (a chain from its root or from
    a base frame, :meth:`~modcal_pin.robot.model.KinematicModel.seen_from`), the ``contacts``, the
    robot's error ``layout``; ``known_marker``: the tool point is the measured frame's origin
    (else estimated); ``known``: planes and points known beforehand (else estimated);
    ``tracker``: tracker rows fitted in the same problem (a
    :class:`~modcal_pin.engine.identify.Problem` of the same model and layout, with its own
    registration), or None."""

    model: KinematicModel
    contacts: ContactSet
    layout: ErrorLayout
    known_marker: bool = False
    known: KnownTargets = field(default_factory=lambda: KnownTargets({}, {}))
    tracker: Problem | None = None


@dataclass(frozen=True, eq=False)
class ContactResult:
    """What a calibration from contacts found: the robot (``fit``), each estimated plane
    ``planes`` {name: {normal (3,), offset_m, std, identifiable}} (``n . p = offset`` in the
    chain's base frame) and point ``points`` {name: {xyz, std_m, identifiable}}, the tool points
    ``markers`` {frame: {xyz, matrix, std_m, identifiable}} (m; ``matrix``: T_frame_marker, turned
    when flush rows see the tool axis; the std and flags:
    :mod:`modcal_pin.engine.contact_targets`), the RMS residual of each kind before (the nominal
    robot, planes and points fitted to it) and after (``residuals``: {kind: {before, after}} in
    m, and rad for the flush tilts), the combinations the data cannot see (``unidentifiable``,
    the planes' and points' included; ``null_space`` (d, n): their directions over
    ``full_layout``'s parameters, SI), the noise, how the fit ran (``convergence``) and the rank
    of the problem; ``covariance`` (n, n): of every parameter of ``full_layout`` (SI: the robot,
    tips, planes and points, a tracker's registration too); ``row_residuals`` {"before",
    "after"}: each contact row's residual components (N, 3) at those two points (m, rad:
    :mod:`modcal_pin.engine.contact_parameterisation`); ``start_targets``: the planes, points and
    markers fitted to the nominal robot (the ``before``); with tracker rows, ``tracker``: their
    ``before`` and ``after`` :class:`ErrorStats` and their fitted ``registration``;
    ``warnings``: what the user should know of how the fit ended."""

    fit: RobotFit
    planes: dict
    points: dict
    markers: dict
    residuals: dict
    unidentifiable: tuple[Combination, ...]
    noise: dict
    convergence: dict
    n_identifiable: int
    n_equations: int
    full_layout: ErrorLayout
    null_space: np.ndarray
    covariance: np.ndarray
    row_residuals: dict
    start_targets: dict
    tracker: dict | None = None
    warnings: tuple[str, ...] = ()

    def robot_covariance(self) -> np.ndarray:
        """The covariance of the robot's error parameters (``fit.layout`` order) [m, rad]."""
        full = list(self.full_layout.names)
        index = [full.index(name) for name in self.fit.layout.names]
        return np.asarray(self.covariance)[np.ix_(index, index)]


def identify_contacts(
    problem: ContactProblem, options: IdentifyOptions | None = None
) -> ContactResult:
    """Fit the robot's errors, its tool point and the touched planes and points to
    ``problem.contacts``; ``options`` default to :class:`IdentifyOptions` with ``max_std``
    :data:`~modcal_pin.engine.defaults.CONTACT_MAX_STD`."""
    options = options or IdentifyOptions(max_std=CONTACT_MAX_STD)
    started = time.perf_counter()
    with single_threaded_blas():
        solver = Solver(_parameterisation(problem, options), options)
        nominal = nominal_state(solver)
        start = registered_start(solver, nominal)
        estimate = NoiseToEstimate(options.noise_m is None, options.noise_rad is None)
        fitted = fit(solver, start, estimate)
        problem_rank = fitted.subspace.rank
        equations = solver.reduced(fitted.state).m
        if equations <= problem_rank:
            raise ModcalError(
                f"{len(problem.contacts)} contacts give {equations} equations, no more than the "
                f"{problem_rank} parameters they can see; touch more often"
            )
    result = _result(problem, solver, fitted, start)
    summary = dict(fitted.summary, time_s=time.perf_counter() - started)
    return replace(result, convergence=summary)


def _parameterisation(problem: ContactProblem, options: IdentifyOptions) -> Parameterisation:
    """The contacts' parameterisation, or, with tracker rows, the two parts in one."""
    contacts = ContactParameterisation(
        problem.model,
        problem.contacts,
        problem.layout,
        options,
        problem.known_marker,
        problem.known,
    )
    if problem.tracker is None:
        return contacts
    tracker = problem.tracker.checked()
    if tracker.model is not problem.model or tracker.layout != problem.layout:
        raise InvalidValueError(
            "the tracker rows' problem must share the contacts' model and layout"
        )
    rows = RobotParameterisation(
        tracker.model, tracker.data, tracker.full_layout(), options, tracker.kind, tracker.payload
    )
    return MixedParameterisation(problem.model, problem.layout, rows, contacts)


def _contact_part(
    solver: Solver, state: State
) -> tuple[ContactParameterisation, np.ndarray, slice]:
    """The contacts' parameterisation, their block transforms at ``state`` and their rows."""
    param = solver.parameterisation
    if isinstance(param, MixedParameterisation):
        return param.contacts, param.parts(state.T, state.offsets)[1][0], slice(param.split, None)
    assert isinstance(param, ContactParameterisation)
    return param, state.T, slice(None)


def _tracker_part(problem: ContactProblem, solver: Solver, states: tuple) -> dict | None:
    """The tracker rows' figures before and after, and their registration (None without)."""
    param = solver.parameterisation
    if not isinstance(param, MixedParameterisation) or problem.tracker is None:
        return None
    tracker = problem.tracker.checked()
    start, final = states
    rows, kind = slice(0, param.split), tracker.kind
    T = param.parts(final.T, final.offsets)[0][0]
    return {
        "before": error_stats(start.linearization.predicted[rows], tracker.data, kind),
        "after": error_stats(final.linearization.predicted[rows], tracker.data, kind),
        "registration": param.tracker.registration(T),
    }


def _result(problem: ContactProblem, solver: Solver, fitted: Fit, start: State) -> ContactResult:
    """The result at ``fitted``'s final point; ``start``: the registered nominal (``before``)."""
    layout, state = solver.layout, fitted.state
    param, T, rows = _contact_part(solver, state)
    robot = ~layout.is_registration
    null = fitted.subspace.null
    identifiable = (
        np.linalg.norm(null, axis=0) < NEGLIGIBLE if null.size else np.ones(layout.size, bool)
    )
    values = solver.values(state)
    robot_fit = RobotFit(
        nominal=problem.model,
        calibrated=state.model,
        layout=problem.layout,
        parameters=ErrorParameters(problem.layout, values[robot]),
        std=_frozen(fitted.std[robot]),
        identifiable=_frozen(identifiable[robot]),
        unidentifiable=null_space_combinations(null * solver.scale, layout.names),
        block_offsets=_frozen(state.offsets),
    )
    uncertainty = Uncertainty(layout, _frozen(fitted.covariance), null, solver.scale)
    targets = target_entries(param, T, uncertainty)
    row_residuals = {
        "before": _frozen(start.linearization.residuals[rows, :3]),
        "after": _frozen(state.linearization.residuals[rows, :3]),
    }
    return ContactResult(
        robot_fit,
        targets["planes"],
        targets["points"],
        targets["markers"],
        _residuals_by_kind(problem.contacts, row_residuals["before"], row_residuals["after"]),
        robot_fit.unidentifiable,
        noise_report(solver, fitted),
        {},
        fitted.subspace.rank,
        solver.reduced(state).m,
        layout,
        _frozen(null * solver.scale),
        uncertainty.covariance,
        row_residuals,
        target_entries(param, _contact_part(solver, start)[1]),
        _tracker_part(problem, solver, (start, state)),
        tuple(fitted.warnings()),
    )


def _residuals_by_kind(contacts: ContactSet, before: np.ndarray, after: np.ndarray) -> dict:
    """{kind: {before, after}}: RMS distance [m] (``rms_m``) and, for flush rows, RMS tilt [rad]
    (``rms_rad``) of each kind's rows."""
    out = {}
    for kind in dict.fromkeys(contacts.kinds):
        rows = _rows(contacts, kind)
        out[kind] = {
            moment: _rms(kind, residuals[rows])
            for moment, residuals in (("before", before), ("after", after))
        }
    return out


def _rms(kind: str, residuals: np.ndarray) -> dict:
    length = residuals if kind == "point" else residuals[:, :1]
    out = {"rms_m": float(np.sqrt(np.mean(np.sum(length**2, axis=1))))}
    if kind == "flush":
        out["rms_rad"] = float(np.sqrt(np.mean(np.sum(residuals[:, 1:] ** 2, axis=1))))
    return out


def _frozen(array: np.ndarray) -> np.ndarray:
    array = np.array(array)
    array.setflags(write=False)
    return array


def touch_residuals(
    result: ContactResult, contacts: ContactSet, moment: str = "after"
) -> np.ndarray:
    """The residual components (N, 3) of each row of ``contacts`` (e.g. held out; m and rad, as
    :mod:`modcal_pin.engine.contact_parameterisation` defines them, a flush row's tilts about a
    frame of the plane) against ``result``: ``moment`` "after", its calibrated robot, tool points,
    planes and points; "before", the nominal robot with the planes, points and tool points fitted
    to it. A target the calibration did not estimate is an error naming it."""
    if moment not in MOMENTS:
        raise InvalidValueError(f"moment {moment!r}; allowed: {MOMENTS}")
    fit_ = result.fit
    targets = (
        result.start_targets
        if moment == "before"
        else {"planes": result.planes, "points": result.points, "markers": result.markers}
    )
    known = KnownTargets(
        {name: (np.array(p["normal"]), p["offset_m"]) for name, p in targets["planes"].items()},
        {name: np.array(p["xyz"]) for name, p in targets["points"].items()},
    )
    missing = [
        t
        for t, kind in zip(contacts.targets, contacts.kinds)
        if kind != "distance" and t not in known.planes and t not in known.points
    ]
    if missing:
        raise ModcalError(
            f"contact target(s) {sorted(set(missing))} were not estimated by the calibration "
            f"(it knows {sorted(known.planes) + sorted(known.points)})"
        )
    param = ContactParameterisation(
        fit_.nominal, contacts, fit_.layout, IdentifyOptions(), False, known
    )
    T = param.nominal_transforms.copy()
    for key, k in param.marker_blocks.items():
        T[k] = np.array(targets["markers"][key]["matrix"])
    model = fit_.nominal if moment == "before" else fit_.calibrated
    return param.evaluate(model, T, np.zeros(len(param.layout.blocks))).residuals


def contact_residuals(result: ContactResult, contacts: ContactSet, moment: str = "after") -> dict:
    """The RMS residual of each kind of ``contacts`` (e.g. held out) from
    :func:`touch_residuals` ({kind: {rms_m, rms_rad}}, m and rad)."""
    residuals = touch_residuals(result, contacts, moment)
    return {
        kind: _rms(kind, residuals[_rows(contacts, kind)]) for kind in dict.fromkeys(contacts.kinds)
    }


def _rows(contacts: ContactSet, kind: str) -> np.ndarray:
    rows = contacts.rows_of(kind)
    return rows[::2] if kind == "distance" else rows
