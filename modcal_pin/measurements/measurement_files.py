"""The measurement CSV read into a MeasurementSet (columns renamed first when a column map says so,
:mod:`modcal_pin.measurements.column_maps`) and written back.

CSV (full reference in docs/measurements.md; the column names in
:mod:`modcal_pin.measurements.csv_columns`): a header row; one column per joint named as in the
URDF (rad, or m for prismatic joints); the measured position ``x, y, z`` [m]; for full poses also
the orientation, as the quaternion ``qx, qy, qz, qw`` or as ``roll, pitch, yaw``
(R = Rz(yaw) Ry(pitch) Rx(roll)); an optional ``frame`` column naming the measured frame of each
row when several frames are measured; an optional ``marker`` column labelling the marker of each
row when several markers on one body are measured; optional ``sigma`` or ``sigma_x, sigma_y,
sigma_z`` [m], the standard deviation of each measured position; an optional ``payload_kg``, the
payload mass [kg] each row was measured with (joint compliance). Instead of ``x, y, z``, a file
may give k markers per row as ``x1, y1, z1`` ... ``xk, yk, zk`` (with ``qx1``.., ``roll1``.. or
``phix1``.. orientations). Other numeric columns are kept and ignored by calibration. Positions
and orientations are of the measured point or marker in the measurement-device frame.
"""

from __future__ import annotations

import csv
import io
import math
import os
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, fields
from typing import Any, TextIO

import numpy as np

from ..exceptions import InvalidValueError, ModcalError, UnknownNameError, counted
from ..files import write_atomic
from ..robot.spatial import matrix_to_quaternion, quaternion_to_matrix, rpy_to_matrix
from .csv_columns import (
    INDEXED_COLUMN,
    MARKER_COLUMN,
    PAYLOAD_COLUMN,
    POSITION_COLUMNS,
    QUATERNION_COLUMNS,
    RESERVED_COLUMNS,
    SIGMA_COLUMN,
    SIGMA_COLUMNS,
    Point,
    csv_table,
    marker_selection,
    measured_points,
    parse_number,
    rename_columns,
)
from .measurement_set import FRAME_COLUMN, MeasurementSet

LENGTH_UNITS = {"m": 1.0, "mm": 1e-3}
ANGLE_UNITS = {"rad": 1.0, "deg": math.pi / 180.0}
# the unit of each kind of column, and the shorthand that sets it when it is not given itself
UNIT_KINDS = {
    "position_unit": "length_unit",
    "prismatic_unit": "length_unit",
    "revolute_unit": "angle_unit",
    "orientation_unit": "angle_unit",
}
UNIT_DEFAULTS = {"length_unit": "m", "angle_unit": "rad"}
QUATERNION_TOLERANCE = 1e-3  # |norm - 1| allowed in a measured quaternion (normalised when read)
MAX_DISTANCE_M = 50.0  # a measured point farther from the device than this: not metres


def check_unit(kind: str, unit: object, allowed: Mapping[str, float]) -> None:
    """An InvalidValueError naming the ``kind`` of unit unless ``unit`` is one of ``allowed``."""
    if unit not in allowed:
        raise InvalidValueError(f"{kind} unit {unit!r}; allowed: {list(allowed)}")


def column_units(options: Mapping[str, str | None]) -> dict[str, str]:
    """The unit of each kind of column (:data:`UNIT_KINDS`) that ``options`` set: the kind's own key
    (``position_unit``) when given, else its shorthand (``length_unit``); kinds neither sets are
    left out."""
    out = {}
    for kind, shorthand in UNIT_KINDS.items():
        unit = options.get(kind)
        unit = options.get(shorthand) if unit is None else unit
        if unit is not None:
            out[kind] = unit
    return out


@dataclass(frozen=True)
class CsvOptions:
    """How to read a measurement CSV: units, prismatic joints, renamed columns, chosen markers.

    Each kind of column has its unit: ``position_unit`` ("m" or "mm") the positions,
    ``prismatic_unit`` ("m" or "mm") the ``prismatic_joints`` columns, ``revolute_unit`` ("rad" or
    "deg") the other joint columns (revolute and continuous joints), ``orientation_unit`` ("rad" or
    "deg") roll, pitch, yaw, and ``sigma_unit`` (default: the position unit) the sigma columns. The
    shorthands ``length_unit`` (positions and prismatic joints) and ``angle_unit`` (revolute joints
    and orientation angles) set the kinds not given on their own. ``columns`` {canonical name: file
    column} renames file columns first; ``markers`` (numbers) selects indexed markers. A column map
    file gives these values: ``CsvOptions(**read_column_map(path))``.
    """

    length_unit: str = "m"
    angle_unit: str = "rad"
    prismatic_joints: Sequence[str] = ()
    columns: Mapping[str, str] | None = None
    markers: Sequence[str | int] | str | int | None = None
    sigma_unit: str | None = None
    position_unit: str | None = None
    prismatic_unit: str | None = None
    revolute_unit: str | None = None
    orientation_unit: str | None = None

    def __post_init__(self) -> None:
        self.units()  # every unit checked when the options are made

    @classmethod
    def from_mapping(cls, values: Mapping[str, Any]) -> CsvOptions:
        """Options from {field name: value}, e.g. a column map's (:func:`read_column_map`); an
        unknown name is an error listing the fields."""
        allowed = [f.name for f in fields(cls)]
        unknown = sorted(set(values) - set(allowed))
        if unknown:
            raise InvalidValueError(f"CSV option(s) {unknown}; allowed: {allowed}")
        return cls(**values)

    def units(self) -> dict[str, str]:
        """The unit of every kind of column (:data:`UNIT_KINDS`) and ``sigma_unit``, checked."""
        check_unit("length", self.length_unit, LENGTH_UNITS)
        check_unit("angle", self.angle_unit, ANGLE_UNITS)
        units = column_units({name: getattr(self, name) for name in (*UNIT_KINDS, *UNIT_DEFAULTS)})
        for kind, unit in units.items():
            allowed = LENGTH_UNITS if UNIT_KINDS[kind] == "length_unit" else ANGLE_UNITS
            check_unit(kind.split("_")[0], unit, allowed)
        units["sigma_unit"] = units["position_unit"] if self.sigma_unit is None else self.sigma_unit
        check_unit("sigma", units["sigma_unit"], LENGTH_UNITS)
        return units


def joint_scale(options: CsvOptions, joints: Sequence[str]) -> np.ndarray:
    """Per joint column, the factor to SI (m for the prismatic joints, rad for the others) of its
    unit in ``options``."""
    units, prismatic = options.units(), set(options.prismatic_joints)
    return np.array(
        [
            LENGTH_UNITS[units["prismatic_unit"]]
            if j in prismatic
            else ANGLE_UNITS[units["revolute_unit"]]
            for j in joints
        ]
    )


def read_csv(
    source: str | os.PathLike | TextIO, options: CsvOptions | None = None
) -> MeasurementSet:
    """Read a measurement CSV (a path or an open text file) as :class:`CsvOptions` say (default:
    SI units, no prismatic joints); see docs/measurements.md. Rows are numbered from 1 after the
    header; errors from a path name it."""
    options = CsvOptions() if options is None else options
    if not isinstance(options, CsvOptions):
        raise InvalidValueError(
            f"read_csv options must be a CsvOptions; got a {type(options).__name__}"
        )
    if isinstance(source, (str, os.PathLike)):
        try:
            with open(source, newline="", encoding="utf-8-sig") as handle:
                text = handle.read()
        except (OSError, UnicodeDecodeError) as err:
            raise ModcalError(f"cannot read measurement file {str(source)!r}: {err}") from None
        try:
            return _parse(text, options)
        except (InvalidValueError, UnknownNameError) as err:
            raise type(err)(f"{source}: {err}") from None
    return _parse(source.read(), options)


def _parse(text: str, options: CsvOptions) -> MeasurementSet:
    header, rows = csv_table(text)
    header, source_name = rename_columns(header, options.columns)
    points, claimed = measured_points(header, marker_selection(options.markers))
    names = set(header)
    sigma_cols = [c for c in (SIGMA_COLUMN,) + SIGMA_COLUMNS if c in names]
    if sigma_cols and sigma_cols not in ([SIGMA_COLUMN], list(SIGMA_COLUMNS)):
        raise InvalidValueError(
            f"measurement header has sigma columns {sigma_cols}; give either '{SIGMA_COLUMN}' "
            f"(all axes) or all of {list(SIGMA_COLUMNS)}"
        )
    if len(rows) < 2:
        raise InvalidValueError("measurement file has a header but no data rows")
    claimed |= set(sigma_cols) | {FRAME_COLUMN, MARKER_COLUMN, PAYLOAD_COLUMN}
    table = _Table(header, source_name)
    joint_names = [h for h in header if h not in claimed]
    read = _read_rows(table, rows[1:], joint_names, points, sigma_cols)
    units = options.units()
    n, k = len(read.joints), len(points)
    measured = _positions_m(read.positions, points, table.label, units["position_unit"])
    rotations = (
        _rotations(read.orientations, points, units["orientation_unit"], table.label)
        if read.orientations
        else None
    )
    sigma = _sigmas_m(read.sigmas, n, k, units["sigma_unit"]) if read.sigmas else None
    values = np.array(read.joints, dtype=float).reshape(n, len(joint_names))
    scale = joint_scale(options, joint_names)
    markers = [str(p[0]) for p in points] * n if k > 1 else read.markers
    return MeasurementSet(
        tuple(joint_names),
        np.repeat(values * scale, k, axis=0),
        measured,
        rotations,
        tuple(f for f in read.frames for _ in range(k)),
        tuple(markers),
        sigma,
        np.repeat(read.payloads, k) if read.payloads else None,
    )


class _Table:
    """A renamed header: each column's index and its name in messages (the file's own name too)."""

    def __init__(self, header: list[str], source_name: dict[str, str]) -> None:
        self.width = len(header)
        self.index = {h: k for k, h in enumerate(header)}
        self.label = {
            h: (f"{source_name[h]!r} (mapped to {h!r})" if h in source_name else repr(h))
            for h in header
        }

    def numbers(self, row: list[str], number: int, columns: Sequence[str]) -> list[float]:
        return [parse_number(row[self.index[c]], number, self.label[c]) for c in columns]

    def text(self, row: list[str], number: int, column: str) -> str:
        value = row[self.index[column]].strip()
        if not value:
            raise InvalidValueError(f"row {number}: empty {self.label[column]} field")
        return value


@dataclass
class _Rows:
    """The values of the file rows, per row: joints, positions and orientations per point, sigmas,
    frame and marker labels (empty lists when the file has no such columns)."""

    joints: list[list[float]] = field(default_factory=list)
    positions: list[list[list[float]]] = field(default_factory=list)
    orientations: list[list[list[float]]] = field(default_factory=list)
    sigmas: list[list[float]] = field(default_factory=list)
    frames: list[str] = field(default_factory=list)
    markers: list[str] = field(default_factory=list)
    payloads: list[float] = field(default_factory=list)


def _read_rows(
    table: _Table,
    rows: list[list[str]],
    joint_names: list[str],
    points: list[Point],
    sigma_cols: list[str],
) -> _Rows:
    """Every data row's values, checked (field count, numbers, positive sigmas, labels given)."""
    out = _Rows()
    for number, row in enumerate(rows, start=1):
        if len(row) != table.width:
            raise InvalidValueError(
                f"row {number} has {len(row)} fields; the header has {table.width}"
            )
        out.joints.append(table.numbers(row, number, joint_names))
        out.positions.append([table.numbers(row, number, p[1]) for p in points])
        if points[0][2] is not None:
            out.orientations.append([table.numbers(row, number, p[2] or ()) for p in points])
        if sigma_cols:
            out.sigmas.append(table.numbers(row, number, sigma_cols))
            bad = [c for c, v in zip(sigma_cols, out.sigmas[-1]) if v <= 0]
            if bad:
                raise InvalidValueError(
                    f"row {number}, column {table.label[bad[0]]}: "
                    f"{row[table.index[bad[0]]].strip()!r} is not > 0; a standard deviation "
                    "must be positive"
                )
        if FRAME_COLUMN in table.index:
            out.frames.append(table.text(row, number, FRAME_COLUMN))
        if MARKER_COLUMN in table.index:
            out.markers.append(table.text(row, number, MARKER_COLUMN))
        if PAYLOAD_COLUMN in table.index:
            (mass,) = table.numbers(row, number, [PAYLOAD_COLUMN])
            if mass < 0:
                raise InvalidValueError(
                    f"row {number}, column {table.label[PAYLOAD_COLUMN]}: {mass:g} kg; a payload "
                    "mass must be 0 or more"
                )
            out.payloads.append(mass)
    return out


def _positions_m(positions: list, points, label: dict, length_unit: str) -> np.ndarray:
    """The measured positions (rows x points, 3) in metres; metres that look like millimetres (a
    point farther than ``MAX_DISTANCE_M`` from the device) are an error naming the row and
    column."""
    values = (
        np.array(positions, dtype=float).reshape(-1, len(points), 3) * LENGTH_UNITS[length_unit]
    )
    if length_unit == "m" and values.size and np.max(np.abs(values)) > MAX_DISTANCE_M:
        row, point, axis = np.unravel_index(np.argmax(np.abs(values)), values.shape)
        raise InvalidValueError(
            f"row {row + 1}, column {label[points[point][1][axis]]}: {values[row, point, axis]:g} "
            f"m, farther than {MAX_DISTANCE_M:g} m from the measuring device; the positions look "
            'like millimetres (files are in metres; read them with position_unit="mm")'
        )
    return values.reshape(-1, 3)


def _sigmas_m(sigmas: list, n: int, k: int, unit: str) -> np.ndarray:
    """Per-row, per-axis position sigmas (n k, 3) in metres from one or three values per file
    row."""
    scale = LENGTH_UNITS[unit]
    sigma = np.repeat(np.broadcast_to(np.array(sigmas) * scale, (n, 3)), k, axis=0)
    if scale == 1.0 and np.max(sigma) > 1.0:
        raise InvalidValueError(
            f"position sigmas reach {np.max(sigma):g} m; they look like millimetres "
            "(give the sigma unit mm)"
        )
    return sigma


def _rotations(values: list, points, angle_unit: str, label: dict) -> np.ndarray:
    """Rotation matrices (N k, 3, 3) from the orientation values (per file row, per point) of the
    points' columns."""
    rotations = []
    for p, (_, _, columns) in enumerate(points):
        v, names = np.array([row[p] for row in values]), ", ".join(label[c] for c in columns)
        if len(columns) == 4:
            norm = np.linalg.norm(v, axis=1)
            bad = np.flatnonzero(np.abs(norm - 1.0) > QUATERNION_TOLERANCE)
            if bad.size:
                raise InvalidValueError(
                    f"row {bad[0] + 1}: quaternion ({names}) has norm {norm[bad[0]]:.6g}; "
                    f"expected a unit quaternion (norm within {QUATERNION_TOLERANCE:g} of 1)"
                    + (f" ({counted(bad.size - 1, 'more row')} like it)" if bad.size > 1 else "")
                )
            rotations.append(quaternion_to_matrix(v))
        else:
            worst = np.unravel_index(np.argmax(np.abs(v)), v.shape)
            if angle_unit == "rad" and abs(v[worst]) > 2 * math.pi + 1e-6:
                raise InvalidValueError(
                    f"row {worst[0] + 1}, column {label[columns[worst[1]]]}: {v[worst]:g} rad; "
                    f'angles ({names}) look like degrees (read them with orientation_unit="deg")'
                )
            rotations.append(rpy_to_matrix(v * ANGLE_UNITS[angle_unit]))
    return np.stack(rotations, axis=1).reshape(-1, 3, 3)


def write_csv(path: str | os.PathLike, data: MeasurementSet) -> None:
    """Write measurements as CSV (:func:`csv_text`), atomically."""
    write_atomic(path, csv_text(data))


def csv_text(data: MeasurementSet) -> str:
    """Measurements as CSV text in SI units (floats exactly, via repr).

    Columns: joints, ``frame`` and ``marker`` (when present), ``x, y, z``, ``qx, qy, qz, qw``
    (poses), ``sigma_x, sigma_y, sigma_z`` [m] and ``payload_kg`` (when present).
    """
    clash = [j for j in data.joint_names if j in RESERVED_COLUMNS or INDEXED_COLUMN.match(j)]
    if clash:
        raise InvalidValueError(
            f"joint name(s) {clash} are reserved measurement columns; rename the joints"
        )
    header = (
        list(data.joint_names)
        + ([FRAME_COLUMN] if data.frames else [])
        + ([MARKER_COLUMN] if data.markers else [])
        + list(POSITION_COLUMNS)
    )
    quats = None
    if data.rotations is not None:
        header += list(QUATERNION_COLUMNS)
        quats = matrix_to_quaternion(data.rotations)
    if data.position_sigma is not None:
        header += list(SIGMA_COLUMNS)
    if data.payload_kg is not None:
        header.append(PAYLOAD_COLUMN)
    out = io.StringIO()
    writer = csv.writer(out, lineterminator="\n")
    writer.writerow(header)
    for n in range(len(data)):
        row = [repr(float(v)) for v in data.joint_values[n]]
        row += [labels[n] for labels in (data.frames, data.markers) if labels]
        row += [repr(float(v)) for v in data.positions[n]]
        if quats is not None:
            row += [repr(float(v)) for v in quats[n]]
        if data.position_sigma is not None:
            row += [repr(float(v)) for v in data.position_sigma[n]]
        if data.payload_kg is not None:
            row.append(repr(float(data.payload_kg[n])))
        writer.writerow(row)
    return out.getvalue()
