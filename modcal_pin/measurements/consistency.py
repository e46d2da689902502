"""Measurements checked against the robot they are of, before any fit: the chain joints' columns,
the frames named, the joint limits, and the length unit judged by how far the measured points move.

The spread of a point set (RMS distance from its centroid) does not depend on the frame it is
expressed in, so the measured positions (in an unknown device frame, of a marker near the measured
frame) and the nominal robot's positions of the measured frames at the same joint values must
spread alike, up to the kinematic errors and the marker offsets; millimetres read as metres spread
a thousand times more.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..exceptions import InvalidValueError, counted
from ..robot.model import KinematicModel
from .joint_values import data_values
from .measurement_set import MeasurementSet

UNIT_RATIO = (
    30.0  # measured / nominal spread beyond this (or below its inverse): a length-unit mistake
)
MIN_SPREAD_M = 0.05  # nominal spreads below this are not compared (the measured frame hardly moves)


def spread(points: np.ndarray) -> float:
    """RMS distance [m] of points (N, 3) from their centroid."""
    points = np.asarray(points, dtype=float)
    return float(np.sqrt(np.mean(np.sum((points - points.mean(axis=0)) ** 2, axis=1))))


def check_measurements(model: KinematicModel, data: MeasurementSet) -> list[str]:
    """Check ``data`` against ``model``: every chain joint has a column (in plausible units), every
    row's frame is measured, no reading is beyond a joint limit
    (:meth:`KinematicModel.check_limits`), and the measured positions spread like the nominal
    robot's at the same joint values (a length unit mistake otherwise). Raises
    :class:`InvalidValueError` / :class:`UnknownNameError`; returns the limit warnings."""
    values = data_values(model, data)
    index = data.frame_index_for(model.frames)
    warnings = model.check_limits(values)
    if len(data) < 3:
        return warnings
    nominal = spread(model.frame_placements(values, index)[:, :3, 3])
    measured = spread(data.positions)
    if nominal < MIN_SPREAD_M:
        return warnings
    ratio = measured / nominal
    where = (
        f"the measured positions spread {measured:.4g} m (RMS about their centroid) where the "
        f"nominal robot's measured frames spread {nominal:.4g} m at the same joint values"
    )
    if ratio > UNIT_RATIO:
        raise InvalidValueError(
            f"{where}, {ratio:.0f} times more: the positions look like millimetres (or "
            'another unit) read as metres; read them with position_unit="mm" or convert '
            "the file to metres"
        )
    if ratio < 1 / UNIT_RATIO:
        raise InvalidValueError(
            f"{where}, {1 / ratio:.0f} times less: the positions look like metres read as "
            'millimetres; read them with position_unit="m" or convert '
            "the file"
        )
    return warnings


@dataclass(frozen=True)
class DroppedRow:
    """A data row (0-based; several markers of one file row count as several rows) left out because
    ``joint`` read ``value`` (rad, or m for a prismatic joint), past its limits [``lower``,
    ``upper``] by more than the tolerance (the joint past them by the most, when several are)."""

    row: int
    joint: str
    value: float
    lower: float
    upper: float

    @property
    def text(self) -> str:
        return (
            f"data row {self.row} ({self.joint} {self.value:.6g}, "
            f"limits [{self.lower:.6g}, {self.upper:.6g}])"
        )

    def as_dict(self) -> dict[str, object]:
        return {
            "row": self.row,
            "joint": self.joint,
            "value": self.value,
            "lower": self.lower,
            "upper": self.upper,
        }


def drop_out_of_limits(
    model: KinematicModel, data: MeasurementSet
) -> tuple[MeasurementSet, tuple[DroppedRow, ...]]:
    """``data`` without the rows whose reading of a chain joint lies past its URDF limits by more
    than the tolerance (:meth:`KinematicModel.check_limits` refuses those), and the rows left out.
    Rows past a limit by less stay (check_limits warns about them). No row left is an
    :class:`InvalidValueError`."""
    values = data_values(model, data)
    lo, hi = model.joint_limits()
    beyond = model.limit_excess(values) / model.limit_tolerances()
    rows = np.flatnonzero(np.max(beyond, axis=1, initial=0.0) > 1.0)
    if rows.size == len(data):
        raise InvalidValueError(
            f"every one of the {len(data)} data rows reads a joint past its limits; check the "
            "joint columns' units and names against the robot (`modcal frames ROBOT`)"
        )
    worst = np.argmax(beyond[rows], axis=1) if rows.size else np.zeros(0, dtype=int)
    dropped = tuple(
        DroppedRow(int(r), model.joints[k], float(values[r, k]), float(lo[k]), float(hi[k]))
        for r, k in zip(rows, worst)
    )
    keep = np.setdiff1d(np.arange(len(data)), rows)
    return (data.subset(keep) if rows.size else data), dropped


def dropped_summary(dropped: tuple[DroppedRow, ...], limit: int = 10) -> str:
    """One line naming the dropped rows (the first ``limit`` of them)."""
    shown = "; ".join(d.text for d in dropped[:limit]) + ("; ..." if len(dropped) > limit else "")
    return f"dropped {counted(len(dropped), 'row')} with a joint past its limits: {shown}"
