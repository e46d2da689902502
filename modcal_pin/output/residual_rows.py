"""Per-row residuals of a calibration, before and after, for the report's ``rows`` section.

A row is a measured point of one data row (several markers in one file row are several rows, as in
``outliers``). Position residuals are Euclidean distances [m] between measured and predicted
points, orientation residuals rotation angles [rad]; ``before`` is the nominal robot seen through
the registration fitted alone, ``after`` the calibrated robot through the final registration (at
the joint values gravity bent, when the calibration has compliances). Joint values are the
readings.
"""

from __future__ import annotations

import numpy as np

from ..engine.diagnostics import predict
from ..engine.identify import CalibrationResult
from ..measurements.joint_values import data_values
from ..measurements.measurement_set import MeasurementSet
from ..robot.spatial import rotation_angle


def _errors(
    predicted: np.ndarray, data: MeasurementSet, measure: str
) -> tuple[np.ndarray, np.ndarray | None]:
    """Position distance (N,) [m] and, for poses, rotation angle (N,) [rad] of each row."""
    position = np.linalg.norm(data.positions - predicted[:, :3, 3], axis=1)
    if measure != "pose" or data.rotations is None:
        return position, None
    return position, rotation_angle(np.swapaxes(predicted[:, :3, :3], 1, 2) @ data.rotations)


def json_floats(values: np.ndarray) -> list:
    """JSON-ready floats, rounded to 12 significant digits (pm and nrad stay exact; the file stays
    small)."""
    return [float(f"{v:.12g}") for v in np.asarray(values, dtype=float).reshape(-1)]


def data_rows(result: CalibrationResult, data: MeasurementSet, outliers: bool = True) -> dict:
    """The rows of ``data`` scored by ``result``: joint values (in ``result.fit.nominal.joints``
    order, rad or m), measured point, residuals before and after, and (``outliers``) whether each
    row is one of the result's flagged outliers."""
    model, measure = result.fit.nominal, result.measure
    data = data.as_measure(measure)
    keys, point_index = data.point_keys(model.frames)
    before = _errors(predict(model, data, result.registration.before), data, measure)
    after = _errors(
        predict(result.fit.calibrated, result.fit.bent(data), result.registration.fitted),
        data,
        measure,
    )
    values = data_values(model, data)
    out: dict = {
        "n": len(data),
        "point": [keys[k] for k in point_index],
        "joint_values": [json_floats(row) for row in values],
        "position_before_m": json_floats(before[0]),
        "position_after_m": json_floats(after[0]),
    }
    if before[1] is not None and after[1] is not None:
        out["orientation_before_rad"] = json_floats(before[1])
        out["orientation_after_rad"] = json_floats(after[1])
    if outliers:
        flagged = np.zeros(len(data), bool)
        flagged[[o.row for o in result.statistics.outliers]] = True
        out["outlier"] = [bool(f) for f in flagged]
    return out


def rows_dict(
    result: CalibrationResult, data: MeasurementSet, held_out: MeasurementSet | None = None
) -> dict:
    """The report's ``rows``: ``joints`` (the chain joints, the order of every ``joint_values`` row)
    and their ``joint_units`` ("rad" or "m"), ``calibration`` (the rows fitted, ``outlier`` flags
    included) and ``validation`` (held-out rows)."""
    model = result.fit.nominal
    out = {
        "joints": list(model.joints),
        "joint_units": ["m" if k == "prismatic" else "rad" for k in model.joint_kinds],
        "calibration": data_rows(result, data),
    }
    if held_out is not None:
        out["validation"] = data_rows(result, held_out, outliers=False)
    return out
