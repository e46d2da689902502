"""The measurement CSV read into a MeasurementSet (columns renamed first when a column map says so,
:mod:`modcal_pin.measurements.column_maps`) and written back.

CSV (full reference in docs/measurements.md): a header row; one column per joint
named as in the URDF (rad, or m for prismatic joints); the measured position ``x, y, z`` [m]; for full
poses also the orientation, as the quaternion ``qx, qy, qz, qw`` or as ``roll, pitch, yaw``
(R = Rz(yaw) Ry(pitch) Rx(roll)); an optional ``frame`` column naming the measured frame of each row
when several frames are measured; an optional ``marker`` column labelling the marker of each row when
several markers on one body are measured; optional ``sigma`` or ``sigma_x, sigma_y, sigma_z`` [m],
the standard deviation of each measured position. Instead of ``x, y, z``, a file may give k markers
per row as ``x1, y1, z1`` ... ``xk, yk, zk`` (with ``qx1``.., ``roll1``.. or ``phix1``.. orientations).
Other numeric columns are kept and ignored by calibration. Positions and orientations are of the
measured point or marker in the measurement-device frame.
"""

from __future__ import annotations

import csv
import io
import math
import os
import re
from collections.abc import Mapping

import numpy as np

from ..exceptions import InvalidValueError, ModcalError, UnknownNameError, counted
from ..files import write_atomic
from ..robot.spatial import matrix_to_quaternion, quaternion_to_matrix, rpy_to_matrix
from .measurement_set import FRAME_COLUMN, MeasurementSet

POSITION_COLUMNS = ("x", "y", "z")
QUATERNION_COLUMNS = ("qx", "qy", "qz", "qw")
RPY_COLUMNS = ("roll", "pitch", "yaw")
PHI_COLUMNS = ("phix", "phiy", "phiz")  # FIGAROH's names for roll, pitch, yaw
ORIENTATIONS = (
    ("quaternion", QUATERNION_COLUMNS),
    ("roll-pitch-yaw", RPY_COLUMNS),
    ("phi", PHI_COLUMNS),
)
MARKER_COLUMN = "marker"
SIGMA_COLUMN = "sigma"
SIGMA_COLUMNS = ("sigma_x", "sigma_y", "sigma_z")
RESERVED_COLUMNS = (
    POSITION_COLUMNS
    + QUATERNION_COLUMNS
    + RPY_COLUMNS
    + PHI_COLUMNS
    + (FRAME_COLUMN, MARKER_COLUMN, SIGMA_COLUMN)
    + SIGMA_COLUMNS
)
INDEXED_COLUMN = re.compile(r"^(x|y|z|qx|qy|qz|qw|roll|pitch|yaw|phix|phiy|phiz)(\d+)$")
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


def marker_selection(markers) -> list[int] | None:
    """Indexed-marker numbers from ints or digit strings, ascending; None for all markers."""
    if markers is None:
        return None
    if isinstance(markers, (str, int)):
        markers = [markers]
    chosen = []
    for m in markers:
        text = str(m).strip() if isinstance(m, (str, int)) and not isinstance(m, bool) else ""
        if not text.isdigit() or int(text) < 1:
            raise InvalidValueError(
                f"marker {m!r}; markers are selected by their number 1, 2, ... "
                "(the i of xi, yi, zi)"
            )
        chosen.append(int(text))
    if not chosen or len(set(chosen)) != len(chosen):
        raise InvalidValueError(
            f"marker selection {list(markers)}: give one or more distinct marker numbers"
        )
    return sorted(chosen)


def _orientation(names: set, suffix: str, label) -> tuple[str, ...] | None:
    """The orientation columns of one point (suffix "" or the marker number), or None."""
    found = []
    for kind, columns in ORIENTATIONS:
        wanted = [c + suffix for c in columns]
        present = [c for c in wanted if c in names]
        if present and len(present) < len(wanted):
            raise InvalidValueError(
                f"measurement header has only part of the {kind} columns {wanted}{label}: "
                f"it has {present}, lacks {[c for c in wanted if c not in names]}"
            )
        if present:
            found.append(tuple(wanted))
    if len(found) > 1:
        raise InvalidValueError(
            f"measurement header has two orientations{label}: {list(found[0])} and "
            f"{list(found[1])}; give one (quaternion or roll, pitch, yaw)"
        )
    return found[0] if found else None


def _layout(header: list[str], markers) -> tuple[list, set]:
    """The measured points of a header: [(label or None, position columns, orientation columns)], claimed names."""
    names = set(header)
    indexed: dict[int, list[str]] = {}
    for h in header:
        match = INDEXED_COLUMN.match(h)
        if match:
            indexed.setdefault(int(match.group(2)), []).append(h)
    plain = [
        h for h in header if h in POSITION_COLUMNS + QUATERNION_COLUMNS + RPY_COLUMNS + PHI_COLUMNS
    ]
    claimed = set(plain) | {c for cols in indexed.values() for c in cols}
    if not indexed:
        if markers is not None:
            raise InvalidValueError(
                f"markers {markers} are selected but the header has no indexed marker columns "
                f"(x1, y1, z1, ...); it has {header}"
            )
        missing = [c for c in POSITION_COLUMNS if c not in names]
        if missing:
            raise InvalidValueError(
                f"measurement header lacks column(s) {missing}; it has {header}"
            )
        return [(None, POSITION_COLUMNS, _orientation(names, "", ""))], claimed
    if plain:
        raise InvalidValueError(
            f"measurement header mixes plain columns {plain} with indexed marker columns "
            f"{sorted(claimed - set(plain))}; use x, y, z (one marker a row) or x1, y1, z1, ..."
        )
    if MARKER_COLUMN in names:
        raise InvalidValueError(
            f"measurement header has both a '{MARKER_COLUMN}' column and indexed marker columns "
            "(x1, y1, z1, ...); use one form"
        )
    numbers = sorted(indexed)
    if numbers != list(range(1, len(numbers) + 1)):
        raise InvalidValueError(
            f"indexed markers are numbered {numbers}; they must be numbered contiguously from 1 "
            "(x1, y1, z1, then x2, y2, z2, ...)"
        )
    points: list[tuple[str | None, tuple[str, ...], tuple[str, ...] | None]] = []
    for i in numbers:
        missing = [f"{c}{i}" for c in POSITION_COLUMNS if f"{c}{i}" not in names]
        if missing:
            raise InvalidValueError(f"marker {i} lacks column(s) {missing}; it has {indexed[i]}")
        orientation = _orientation(names, str(i), f" of marker {i}")
        points.append((str(i), tuple(f"{c}{i}" for c in POSITION_COLUMNS), orientation))
    if markers is not None:
        absent = [m for m in markers if m not in numbers]
        if absent:
            raise InvalidValueError(
                f"selected marker(s) {absent} are not in the file; available markers: {numbers}"
            )
        points = [p for p in points if int(str(p[0])) in markers]
    with_orientation = [p[0] for p in points if p[2] is not None]
    if with_orientation and len(with_orientation) < len(points):
        raise InvalidValueError(
            f"markers {with_orientation} have orientation columns but markers "
            f"{[p[0] for p in points if p[2] is None]} do not; give all or none"
        )
    if len(points) == 1:
        points = [(None,) + points[0][1:]]
    return points, claimed


def _rename(header: list[str], columns) -> tuple[list[str], dict]:
    """The header with ``columns`` {canonical: file column} applied, and canonical -> file name."""
    if columns is None:
        return header, {}
    if not isinstance(columns, Mapping):
        raise InvalidValueError(
            f"column mapping is a {type(columns).__name__}; expected "
            "{canonical name: file column}"
        )
    for canonical, name in columns.items():
        if (
            not isinstance(canonical, str)
            or not canonical.strip()
            or not isinstance(name, str)
            or not name.strip()
        ):
            raise InvalidValueError(
                f"column mapping {canonical!r}: {name!r}; names must be non-empty strings"
            )
    renames: dict[str, str] = {}
    for canonical, name in columns.items():
        name = name.strip()
        if name not in header:
            raise InvalidValueError(
                f"column mapping {canonical!r} -> {name!r}: the file has no column {name!r}; "
                f"its header: {header}"
            )
        if name in renames:
            raise InvalidValueError(
                f"column mapping maps both {renames[name]!r} and {canonical.strip()!r} to the file "
                f"column {name!r}; map each file column once"
            )
        renames[name] = canonical.strip()
    renamed = [renames.get(h, h) for h in header]
    for h in set(renamed):
        if renamed.count(h) > 1:
            raise InvalidValueError(
                f"column mapping names a column {h!r} but the file already has a column {h!r}; "
                f"header after mapping: {renamed}"
            )
    return renamed, {canonical: name for name, canonical in renames.items() if canonical != name}


def parse_number(text: str, row: int, column: str) -> float:
    """The finite number in a CSV cell; an InvalidValueError naming the row and ``column`` otherwise."""
    try:
        value = float(text)
    except ValueError:
        raise InvalidValueError(f"row {row}, column {column}: {text!r} is not a number") from None
    if not math.isfinite(value):
        raise InvalidValueError(f"row {row}, column {column}: {text!r} is not a finite number")
    return value


def check_unit(kind: str, unit, allowed: dict) -> None:
    if unit not in allowed:
        raise InvalidValueError(f"{kind} unit {unit!r}; allowed: {list(allowed)}")


def column_units(options: Mapping) -> dict[str, str]:
    """The unit of each kind of column (:data:`UNIT_KINDS`) that ``options`` set: the kind's own key
    (``position_unit``) when given, else its shorthand (``length_unit``); kinds neither sets are left out."""
    out = {}
    for kind, shorthand in UNIT_KINDS.items():
        unit = options.get(kind)
        unit = options.get(shorthand) if unit is None else unit
        if unit is not None:
            out[kind] = unit
    return out


def read_csv(
    source,
    *,
    length_unit: str = "m",
    angle_unit: str = "rad",
    prismatic_joints=(),
    columns=None,
    markers=None,
    sigma_unit: str | None = None,
    position_unit: str | None = None,
    prismatic_unit: str | None = None,
    revolute_unit: str | None = None,
    orientation_unit: str | None = None,
) -> MeasurementSet:
    """Read a measurement CSV (a path or an open text file); see docs/measurements.md.

    Each kind of column has its unit: ``position_unit`` ("m" or "mm") the positions,
    ``prismatic_unit`` ("m" or "mm") the ``prismatic_joints`` columns, ``revolute_unit`` ("rad" or
    "deg") the other joint columns (revolute and continuous joints), ``orientation_unit`` ("rad" or
    "deg") roll, pitch, yaw, and ``sigma_unit`` (default: the position unit) the sigma columns. The
    shorthands ``length_unit`` (positions and prismatic joints) and ``angle_unit`` (revolute joints
    and orientation angles) set the kinds not given on their own. ``columns`` {canonical name: file
    column} renames file columns first; ``markers`` (numbers) selects indexed markers. Rows are
    numbered from 1 after the header; errors from a path name it.
    """
    check_unit("length", length_unit, LENGTH_UNITS)
    check_unit("angle", angle_unit, ANGLE_UNITS)
    units = column_units(
        {
            "length_unit": length_unit,
            "angle_unit": angle_unit,
            "position_unit": position_unit,
            "prismatic_unit": prismatic_unit,
            "revolute_unit": revolute_unit,
            "orientation_unit": orientation_unit,
        }
    )
    for kind, unit in units.items():
        check_unit(
            kind.split("_")[0],
            unit,
            LENGTH_UNITS if UNIT_KINDS[kind] == "length_unit" else ANGLE_UNITS,
        )
    units["sigma_unit"] = units["position_unit"] if sigma_unit is None else sigma_unit
    check_unit("sigma", units["sigma_unit"], LENGTH_UNITS)
    if isinstance(source, (str, os.PathLike)):
        try:
            with open(source, newline="", encoding="utf-8-sig") as handle:
                text = handle.read()
        except (OSError, UnicodeDecodeError) as err:
            raise ModcalError(f"cannot read measurement file {str(source)!r}: {err}") from None
        try:
            return _parse(text, units, prismatic_joints, columns, markers)
        except (InvalidValueError, UnknownNameError) as err:
            raise type(err)(f"{source}: {err}") from None
    return _parse(source.read(), units, prismatic_joints, columns, markers)


def csv_table(text: str, what: str = "measurement file") -> tuple[list[str], list[list[str]]]:
    """The header (names stripped, each once) and the non-blank rows (header first) of the CSV text
    of a ``what``."""
    reader = csv.reader(io.StringIO(text))
    try:
        rows = [r for r in reader if any(cell.strip() for cell in r)]
    except csv.Error as err:
        raise InvalidValueError(
            f"line {reader.line_num + 1} is not CSV ({err}); expected comma-separated text"
        ) from None
    if not rows:
        raise InvalidValueError(f"{what} is empty; expected a header row and data rows")
    header = [h.strip() for h in rows[0]]
    repeated = sorted({h for h in header if header.count(h) > 1})
    if repeated:
        raise InvalidValueError(
            f"{what} header has the column(s) {repeated} more than once; each column once "
            f"(header: {header})"
        )
    return header, rows


def _parse(text, units: dict[str, str], prismatic_joints, columns, markers) -> MeasurementSet:
    header, rows = csv_table(text)
    header, source_name = _rename(header, columns)
    points, claimed = _layout(header, marker_selection(markers))
    names = set(header)
    sigma_cols = [c for c in (SIGMA_COLUMN,) + SIGMA_COLUMNS if c in names]
    if sigma_cols and sigma_cols not in ([SIGMA_COLUMN], list(SIGMA_COLUMNS)):
        raise InvalidValueError(
            f"measurement header has sigma columns {sigma_cols}; give either '{SIGMA_COLUMN}' "
            f"(all axes) or all of {list(SIGMA_COLUMNS)}"
        )
    if len(rows) < 2:
        raise InvalidValueError("measurement file has a header but no data rows")
    claimed |= set(sigma_cols) | {FRAME_COLUMN, MARKER_COLUMN}
    joint_names = [h for h in header if h not in claimed]
    col = {h: k for k, h in enumerate(header)}
    label = {
        h: (f"{source_name[h]!r} (mapped to {h!r})" if h in source_name else repr(h))
        for h in header
    }

    def numbers(row, number, names_):
        return [parse_number(row[col[c]], number, label[c]) for c in names_]

    def labels(row, number, column):
        value = row[col[column]].strip()
        if not value:
            raise InvalidValueError(f"row {number}: empty {label[column]} field")
        return value

    joints, positions, orients, sigmas, frames, marker_labels = [], [], [], [], [], []
    for number, row in enumerate(rows[1:], start=1):
        if len(row) != len(header):
            raise InvalidValueError(
                f"row {number} has {len(row)} fields; the header has {len(header)}"
            )
        joints.append(numbers(row, number, joint_names))
        positions.append([numbers(row, number, p[1]) for p in points])
        if points[0][2] is not None:
            orients.append([numbers(row, number, p[2]) for p in points])
        if sigma_cols:
            sigmas.append(numbers(row, number, sigma_cols))
            bad = [c for c, v in zip(sigma_cols, sigmas[-1]) if v <= 0]
            if bad:
                raise InvalidValueError(
                    f"row {number}, column {label[bad[0]]}: {row[col[bad[0]]].strip()!r} is not "
                    "> 0; a standard deviation must be positive"
                )
        if FRAME_COLUMN in col:
            frames.append(labels(row, number, FRAME_COLUMN))
        if MARKER_COLUMN in col:
            marker_labels.append(labels(row, number, MARKER_COLUMN))
    n, k = len(joints), len(points)
    measured = _positions_m(positions, points, label, units["position_unit"])
    rotations = _rotations(orients, points, units["orientation_unit"], label) if orients else None
    sigma = _sigmas_m(sigmas, n, k, units["sigma_unit"]) if sigmas else None
    values = np.array(joints, dtype=float).reshape(n, len(joint_names))
    scale = np.array(
        [
            LENGTH_UNITS[units["prismatic_unit"]]
            if j in set(prismatic_joints)
            else ANGLE_UNITS[units["revolute_unit"]]
            for j in joint_names
        ]
    )
    if k > 1:
        marker_labels = [p[0] for p in points] * n
    return MeasurementSet(
        tuple(joint_names),
        np.repeat(values * scale, k, axis=0),
        measured,
        rotations,
        tuple(f for f in frames for _ in range(k)),
        tuple(marker_labels),
        sigma,
    )


def _positions_m(positions: list, points, label: dict, length_unit: str) -> np.ndarray:
    """The measured positions (rows x points, 3) in metres; metres that look like millimetres (a
    point farther than ``MAX_DISTANCE_M`` from the device) are an error naming the row and column."""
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
    """Per-row, per-axis position sigmas (n k, 3) in metres from one or three values per file row."""
    scale = LENGTH_UNITS[unit]
    sigma = np.repeat(np.broadcast_to(np.array(sigmas) * scale, (n, 3)), k, axis=0)
    if scale == 1.0 and np.max(sigma) > 1.0:
        raise InvalidValueError(
            f"position sigmas reach {np.max(sigma):g} m; they look like millimetres "
            "(give the sigma unit mm)"
        )
    return sigma


def _rotations(values: list, points, angle_unit: str, label: dict) -> np.ndarray:
    """Rotation matrices (N k, 3, 3) from the orientation values (per file row, per point) of the points' columns."""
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


def write_csv(path, data: MeasurementSet) -> None:
    """Write measurements as CSV (:func:`csv_text`), atomically."""
    write_atomic(path, csv_text(data))


def csv_text(data: MeasurementSet) -> str:
    """Measurements as CSV text in SI units (floats exactly, via repr).

    Columns: joints, ``frame`` and ``marker`` (when present), ``x, y, z``, ``qx, qy, qz, qw`` (poses),
    ``sigma_x, sigma_y, sigma_z`` [m] (when present).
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
        writer.writerow(row)
    return out.getvalue()
