"""Calibrating a kit: one set of instance errors fitted to the measurements of several assemblies.

Each assembly was mounted anew, so each has its own device frame and, unless the data measure
the leaf frames themselves (``known_marker``), its own marker offsets. The fit is the robot's
(:mod:`modcal_pin.engine.fitting` on :mod:`modcal_pin.engine.solver`): the same blocked Jacobian
reduction, gauge handling (registrations first), robust losses, tolerances as a prior, noise
estimated from the residuals and covariance; only the parameterisation differs
(:mod:`modcal_pin.kit.parameterisation`). A starting kit with a covariance adds its information as
a prior, so that a new assembly adds to what was known.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..engine.diagnostics import (
    NEGLIGIBLE,
    Combination,
    ErrorStats,
    error_stats,
    null_space_combinations,
)
from ..engine.fitting import (
    Fit,
    NoiseToEstimate,
    fit,
    noise_report,
    registered_start,
    single_threaded_blas,
)
from ..engine.options import IdentifyOptions
from ..engine.solver import Solver
from ..engine.subspace import registration_first
from ..exceptions import InvalidValueError
from .kit_file import Kit
from .kit_layout import KitLayout
from .parameterisation import KitMeasurements, KitParameterisation, information_prior
from .timor_entries import TimorInstance


@dataclass(frozen=True)
class KitProblem:
    """What a kit calibration needs: the mountings measured (:class:`KitMeasurements`), what is
    measured ("pose" or "position"; None: what the first data set holds), the kit to start from
    (its covariance, if any, becomes a prior) and whether the data measure the leaf frames
    themselves (``known_marker``) rather than a marker at an unknown offset on each."""

    entries: tuple[KitMeasurements, ...]
    measure: str | None = None
    start: Kit = field(default_factory=Kit)
    known_marker: bool = False


@dataclass(frozen=True)
class AssemblyFit:
    """One assembly's registration (T_device_base) and RMS errors: ``before`` the starting kit with
    the closed-form registration (Kabsch on the positions), ``after`` the calibrated kit with the
    fitted one; ``validation`` the same two on held-out rows of the same mounting, when given."""

    name: str
    registration: np.ndarray
    before: ErrorStats
    after: ErrorStats
    validation: tuple[ErrorStats, ErrorStats] | None


@dataclass(frozen=True)
class KitCalibration:
    """The calibrated ``kit`` (values, std, identified flags, free directions, covariance) and how
    the fit went; ``sockets`` says per instance socket (``serial face``; for a Timor instance
    ``serial connector ID`` and ``serial joint ID``, the joint's placement) whether the data
    calibrated each of its components on its own (``calibrated``), some only in combinations with
    other parameters (``partly``), or none at all (``not``)."""

    kit: Kit
    layout: KitLayout
    assemblies: tuple[AssemblyFit, ...]
    n_identifiable: int
    unidentifiable: tuple[Combination, ...]
    sockets: dict
    iterations: int
    converged: bool
    stop_reason: str
    sigma_scale: float
    noise: dict
    warnings: tuple[str, ...]


def calibrate_kit(problem: KitProblem, options: IdentifyOptions | None = None) -> KitCalibration:
    """Fit the instance errors to ``problem``'s mountings with the settings of ``options`` (the
    robot's: noise estimated unless given, ``max_std`` at the residuals' own noise level, the
    tolerances as a prior, robust losses)."""
    options = options or IdentifyOptions()
    entries = list(problem.entries)
    if not entries:
        raise InvalidValueError("calibrate_kit needs at least one assembly with measurements")
    _check_types(entries, problem.start)
    measure = problem.measure or entries[0].data.measure
    entries = [_as_measure(e, measure) for e in entries]
    names = problem.start.covariance[0] if problem.start.covariance else ()
    layout = KitLayout.of([e.assembly for e in entries], names)
    if not layout.size:
        raise InvalidValueError(
            "the assemblies have no joints, so nothing of their instances can be calibrated"
        )
    param = KitParameterisation(entries, layout, measure, problem.known_marker)
    param.known = information_prior(problem.start, layout)
    with single_threaded_blas():
        solver = Solver(param, options)
        start = solver.state(*param.start(problem.start))
        registered = registered_start(solver, start)
        solver.keep_within(_first_order_directions(solver, registered))
        estimate = NoiseToEstimate(
            options.noise_m is None and param.position_sigma is None, options.noise_rad is None
        )
        fitted = fit(solver, registered, estimate)
    return _result(solver, fitted, problem, registered)


def _first_order_directions(solver: Solver, registered) -> np.ndarray:
    """The directions the data (and a start kit's information) identify to first order at the
    nominal kit (no instance errors), with the registrations of ``registered``: the subspace every
    fit of this problem keeps to."""
    param: KitParameterisation = solver.parameterisation  # type: ignore[assignment]
    kit_blocks = len(param.kit_layout.keys)
    T, off = registered.T.copy(), registered.offsets.copy()
    T[:kit_blocks], off[:kit_blocks] = np.eye(4), 0.0
    nominal = solver.state(T, off)
    problem = solver.identifying(solver.reduced(nominal), nominal)  # with what a start kit knew
    free = np.ones(solver.layout.size, bool)
    return registration_first(
        problem.R, solver.layout.is_registration, free, solver.options.rank_rtol
    ).basis


def _as_measure(entry: KitMeasurements, measure: str) -> KitMeasurements:
    held_out = entry.held_out.as_measure(measure) if entry.held_out is not None else None
    return KitMeasurements(entry.assembly, entry.data.as_measure(measure), held_out)


def _check_types(entries: list[KitMeasurements], start: Kit) -> None:
    """One serial is one physical instance: its type agrees across assemblies and the start kit."""
    types: dict = {}
    for entry in entries:
        ka = entry.assembly
        for serial, kind in ka.types().items():
            known = start.type_of(serial) or types.get(serial)
            if known is not None and known != kind:
                raise InvalidValueError(
                    f"serial {serial!r} is a {kind} in assembly {ka.assembly.name!r} but a "
                    f"{known} in the kit or another assembly; one serial is one physical instance"
                )
            types[serial] = kind


def _assembly_fits(
    solver: Solver, fitted: Fit, problem: KitProblem, registered
) -> tuple[AssemblyFit, ...]:
    """Per mounting: the fitted device frame, the RMS errors before (the start kit with its
    registration fitted alone) and after, and on the held-out rows."""
    param: KitParameterisation = solver.parameterisation  # type: ignore[assignment]
    state, out = fitted.state, []
    for a, (part, entry) in enumerate(zip(param.parts, problem.entries)):
        measure = param.measure
        before = error_stats(registered.linearization.predicted[part.slice], part.data, measure)
        after = error_stats(state.linearization.predicted[part.slice], part.data, measure)
        validation = None
        if entry.held_out is not None:
            held_out = entry.held_out.as_measure(measure)
            before_held, after_held = (
                error_stats(param.predict(s.model, s.T, a, held_out), held_out, measure)
                for s in (registered, state)
            )
            validation = (before_held, after_held)
        device = state.T[param.base_blocks[a]]
        out.append(AssemblyFit(part.assembly.assembly.name, device, before, after, validation))
    return tuple(out)


def _result(solver: Solver, fitted: Fit, problem: KitProblem, registered) -> KitCalibration:
    param: KitParameterisation = solver.parameterisation  # type: ignore[assignment]
    layout, sub, n_kit = param.kit_layout, fitted.subspace, param.kit_layout.size
    null = _free_directions(sub.null[:, :n_kit] if sub.null.size else np.zeros((0, n_kit)))
    identified = np.linalg.norm(null, axis=0) < NEGLIGIBLE if null.size else np.ones(n_kit, bool)
    names = layout.names
    free = tuple({names[i]: float(c) for i, c in enumerate(row) if abs(c) > 1e-9} for row in null)
    kit = fitted.state.model
    start = problem.start
    calibrated = Kit(
        {**start.modules, **kit.modules},
        {**start.connectors, **kit.connectors},
        {n: float(s) for n, s in zip(names, fitted.std[:n_kit])},
        {n: bool(f) for n, f in zip(names, identified)},
        free,
        (names, fitted.covariance[:n_kit, :n_kit]),
        _merged_timor(start, kit),
    )
    return KitCalibration(
        calibrated,
        layout,
        _assembly_fits(solver, fitted, problem, registered),
        len(sub.robot_singular_values),
        null_space_combinations(null, names),
        _socket_states(layout, identified, sub.basis[:n_kit]),
        sigma_scale=float(np.sqrt(fitted.sigma2)),
        noise=noise_report(solver, fitted),
        warnings=tuple(fitted.warnings()),
        **{k: fitted.summary[k] for k in ("iterations", "converged", "stop_reason")},
    )


def _merged_timor(start: Kit, fitted: Kit) -> dict[str, TimorInstance]:
    """The fitted Timor instances over the start kit's, element by element (what the fit did not
    use keeps its start value)."""
    out = dict(start.timor)
    for serial, new in fitted.timor.items():
        old = start.timor.get(serial, TimorInstance(new.module))
        out[serial] = TimorInstance(
            new.module,
            {**old.connectors, **new.connectors},
            {**old.joints, **new.joints},
            {**old.offsets, **new.offsets},
        )
    return out


def _free_directions(null_kit: np.ndarray) -> np.ndarray:
    """Orthonormal directions (rows) of the instance parameters the data could not see: the span of
    the kit's part of the null space (a null direction may pair an instance with the registrations,
    which absorb it in the measured mountings but not in another assembly)."""
    if not null_kit.size:
        return null_kit
    _, s, Vt = np.linalg.svd(null_kit, full_matrices=False)
    return Vt[s > 1e-6 * max(s.max(), 1e-300)]


def _socket_states(layout: KitLayout, identified: np.ndarray, basis: np.ndarray) -> dict:
    """Per instance socket: calibrated component by component, partly (only in combinations), or
    not."""
    seen = np.linalg.norm(basis, axis=1) > 1e-6  # in some identified combination
    sockets = {}
    for key, c in layout.columns.items():
        if key[0] in ("socket", "timor_connector", "timor_joint"):
            flags = identified[c : c + 6]
            what = {"timor_connector": " connector", "timor_joint": " joint"}.get(key[0], "")
            sockets[f"{key[1]}{what} {key[2]}"] = (
                "calibrated" if flags.all() else "partly" if seen[c : c + 6].any() else "not"
            )
    return sockets
