"""The calibration report: a JSON-ready dict of what was identified and how well."""

from __future__ import annotations

import dataclasses

import numpy as np

from .. import __version__
from ..engine.error_model import ErrorLayout
from ..engine.identify import CalibrationResult, ErrorStats
from ..engine.priors import Tolerances
from ..engine.result import RobotFit
from ..measurements.measurement_set import MeasurementSet
from .calibration import calibration_of
from .origin_changes import origin_changes
from .residual_rows import rows_dict

REPORT_VERSION = 1  # raised when a key changes meaning or goes away (adding keys keeps it)


def registration_dict(result: CalibrationResult) -> dict:
    """The fitted registration: ``base.matrix`` (T_device_base), ``markers.<key>.xyz`` [m] (and
    ``matrix``), what was estimated, and the standard deviations of its parameters."""
    out = result.registration.fitted.as_dict()
    out["estimated"] = {
        "base": not result.registration.known_base,
        "markers": not result.registration.known_marker,
    }
    out["std"] = dict(result.registration.std)
    return out


def _unit(layout: ErrorLayout, k: int) -> str:
    """The unit of parameter ``k`` of ``layout``."""
    if layout.is_compliance[k]:
        block = next(b for b, sl in zip(layout.blocks, layout.slices) if sl.start == k)
        return "m/N" if block.prismatic else "rad/(N m)"
    return "m" if layout.is_length[k] else "rad"


def _parameters(result: CalibrationResult) -> list[dict]:
    """The robot's error parameters of a calibration (:func:`parameter_entries`)."""
    return parameter_entries(result.fit, result.options.tolerances)


def parameter_entries(fit: RobotFit, tolerances: Tolerances) -> list[dict]:
    """The robot's error parameters: name, value, std, tolerance (the prior's std), unit, and
    whether identifiable on its own."""
    layout = fit.layout
    tolerance = tolerances.std(layout)
    return [
        {
            "name": name,
            "value": float(fit.parameters.values[k]),
            "std": float(fit.std[k]),
            "tolerance": float(tolerance[k]),
            "unit": _unit(layout, k),
            "identifiable": bool(fit.identifiable[k]),
        }
        for k, name in enumerate(layout.names)
    ]


def compliance_dict(result: CalibrationResult) -> dict | None:
    """The joint compliances (None without): ``payload_frame``, ``joints`` {joint: c} of the
    calibration (what :func:`~modcal_pin.output.calibration.load_calibration` reads), ``std``
    {joint: std}, ``in_combination`` (joints whose compliance the data determine only together
    with other parameters: see ``unidentifiable`` combinations), ``unidentifiable`` (joints
    whose gravity torque never changed in the data: no value is given for them) and the
    ``payload`` fitted with ({mass_kg, com_m}, when one was given; rows with ``payload_kg`` carry
    their own mass). rad/(N m), m/N for prismatic joints."""
    found = result.fit.compliances
    if found is None:
        return None
    layout, std = result.fit.layout, result.fit.std
    rows = [
        (b.name, sl.start) for b, sl in zip(layout.blocks, layout.slices) if b.kind == "compliance"
    ]
    return {
        **found.as_dict(),
        "std": {joint: float(std[k]) for joint, k in rows if joint in found.values},
        "in_combination": [
            joint for joint, k in rows if joint in found.values and not result.fit.identifiable[k]
        ],
        "unidentifiable": [joint for joint, _ in rows if joint not in found.values],
        **(
            {}
            if result.fit.payload is None
            else {
                "payload": {
                    "mass_kg": result.fit.payload.mass_kg,
                    "com_m": list(result.fit.payload.com_m),
                }
            }
        ),
        "units": "rad/(N m) (m/N for prismatic joints); each joint bends by -c tau(q) under its "
        "gravity torque tau (URDF inertias, gravity along the root frame's -z)",
    }


def prior_dict(result: CalibrationResult) -> dict:
    """The prior: whether it was used, the tolerances, and the data's and the prior's shares of
    the final cost (weighted squares)."""
    shares = result.statistics.cost_shares
    total = sum(shares.values()) or 1.0
    return {
        "used": bool(result.options.prior and result.fit.calibrated.rigid),
        "tolerances": result.options.tolerances.as_dict(),
        "cost": dict(shares),
        "prior_share": shares.get("prior", 0.0) / total,
    }


def breakdown_dict(before: dict, after: dict) -> dict:
    """Per frame and per marker figures before and after, from two
    :func:`~modcal_pin.engine.diagnostics.breakdown` results."""
    return {
        kind: {
            key: {"before": before[kind][key].as_dict(), "after": stats.as_dict()}
            for key, stats in after[kind].items()
        }
        for kind in after
    }


def _fit_sections(result: CalibrationResult) -> dict:
    """What the fit found and how far to trust it: outliers, uncertainty, warnings, parameters,
    unidentifiable combinations, singular values, observability, noise, prior and misfit."""
    return {
        "outliers": [o.as_dict() for o in result.statistics.outliers],
        "uncertainty": {"position_std_m": result.statistics.position_std_summary()},
        "warnings": list(result.validation.warnings),
        "parameters": _parameters(result),
        "unidentifiable": [c.text for c in result.fit.unidentifiable],
        "singular_values": [float(s) for s in np.asarray(result.statistics.singular_values)],
        "observability": result.statistics.observability.as_dict(),
        "noise": dict(result.statistics.noise),
        "prior": prior_dict(result),
        "misfit": result.validation.misfit.as_dict(),
    }


UNITS = (
    "SI: lengths in m, angles in rad; parameters are twists (dx, dy, dz, rx, ry, rz) "
    "right-multiplied on each joint origin, dq a joint offset; registration.base.matrix is "
    "T_device_base"
)


def error_model_name(layout: ErrorLayout) -> str:
    """ "7-parameter" when a joint block carries a joint offset, else "6-parameter"."""
    offsets = any(b.offset and b.kind == "joint" for b in layout.blocks)
    return "7-parameter" if offsets else "6-parameter"


def _head(result: CalibrationResult) -> dict:
    """The report's versions, the robot and its error model, and how the fit ran."""
    return {
        "report_version": REPORT_VERSION,
        "modcal_version": __version__,
        "model": result.fit.nominal.name,
        "source": result.fit.nominal.source,
        "frames": list(result.fit.nominal.frames),
        "measure": result.measure,
        "error_model": error_model_name(result.fit.layout),
        "blocks": [{"kind": b.kind, "name": b.name} for b in result.fit.layout.blocks],
        "n_parameters": result.fit.n_parameters,
        "n_identifiable": result.statistics.n_identifiable,
        "n_equations": result.statistics.n_equations,
        "iterations": result.convergence.iterations,
        "converged": result.convergence.converged,
        "stop_reason": result.convergence.stop_reason,
        "time_s": result.convergence.time_s,
        "step_norms": list(result.convergence.step_norms),
        "sigma_scale": result.statistics.sigma_scale,
    }


def report_dict(
    result: CalibrationResult,
    validation: tuple[ErrorStats, ErrorStats] | None = None,
    extra: dict | None = None,
    data: MeasurementSet | None = None,
    held_out: MeasurementSet | None = None,
) -> dict:
    """Report keys: model, measure, n_parameters, n_identifiable (registration included),
    n_equations, iterations, converged, time_s, calibration.raw/before/after (raw: no registration;
    before: the nominal robot with the registration fitted alone), validation.before/after (when
    given), registration, outliers (0-based data rows), warnings, parameters (value, std, whether
    identifiable on its own), unidentifiable combinations, singular values, observability (O1-O5, D
    of the robot's identified directions), noise (estimated per group, or given), prior (tolerances
    and the cost shares), misfit (the verdict on the fit) and solver options; origin_changes (each
    calibrated joint's change with its std and tolerance, largest first); calibrated_origins ({URDF
    joint: xyz, quaternion (qx, qy, qz, qw), 4x4 matrix}: the calibrated ``<origin>`` of every joint
    the calibration edits, what :func:`modcal_pin.load_calibration` reads; absent for a first-order
    calibration, which has no rigid origins); report_version (:data:`REPORT_VERSION`) and
    modcal_version; with ``data`` (the calibration rows) and ``held_out``, ``rows`` (per-row
    residuals, :func:`modcal_pin.output.residual_rows.rows_dict`). Units: metres and radians
    throughout."""
    out = {
        **_head(result),
        "calibration": {
            "raw": result.statistics.before_raw.as_dict(),
            "before": result.statistics.before.as_dict(),
            "after": result.statistics.after.as_dict(),
        },
        "registration": registration_dict(result),
        **_fit_sections(result),
        "options": dataclasses.asdict(result.options),
        "units": UNITS,
    }
    compliance = compliance_dict(result)
    if compliance is not None:
        out["compliance"] = compliance
    if result.fit.calibrated.rigid:
        out["calibrated_origins"] = calibration_of(result).as_dict()
        out["origin_changes"] = [c.as_dict() for c in origin_changes(result)]
    if validation is not None:
        out["validation"] = {"before": validation[0].as_dict(), "after": validation[1].as_dict()}
    if data is not None:
        out["rows"] = rows_dict(result, data, held_out)
    if extra:
        out.update(extra)
    return out
