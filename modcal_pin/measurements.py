"""Measured poses or points and the joint values they were taken at; the measurement CSV.

CSV (DESIGN section 5): a header row; one column per joint named as in the URDF (rad, or m for
prismatic joints); the measured position ``x, y, z`` [m]; for full poses also the orientation
quaternion ``qx, qy, qz, qw``; an optional ``frame`` column naming the measured frame of each row
when several frames are measured. Other numeric columns are kept and ignored by calibration.
Positions and orientations are of the measured frame in the measurement (base) frame.
"""

from __future__ import annotations

import csv
import io
import math
import os
from dataclasses import dataclass

import numpy as np

from .exceptions import InvalidValueError, ModcalError, UnknownNameError
from .files import write_atomic
from .spatial import matrix_to_quaternion, quaternion_to_matrix

POSITION_COLUMNS = ("x", "y", "z")
QUATERNION_COLUMNS = ("qx", "qy", "qz", "qw")
FRAME_COLUMN = "frame"
LENGTH_UNITS = {"m": 1.0, "mm": 1e-3}
ANGLE_UNITS = {"rad": 1.0, "deg": math.pi / 180.0}
MEASURES = ("pose", "position")


@dataclass(frozen=True, eq=False)
class MeasurementSet:
    """N measurements, read-only, SI units.

    ``joint_names`` / ``joint_values`` (N, J): the joint readings of each row; ``positions`` (N, 3)
    [m] and, for poses, ``rotations`` (N, 3, 3): the measured frame in the measurement frame;
    ``frames``: the measured frame of each row (empty when the file has no ``frame`` column).
    """

    joint_names: tuple[str, ...]
    joint_values: np.ndarray
    positions: np.ndarray
    rotations: np.ndarray | None = None
    frames: tuple[str, ...] = ()

    def __post_init__(self):
        values = np.array(self.joint_values, dtype=float)
        positions = np.array(self.positions, dtype=float)
        n = positions.shape[0] if positions.ndim == 2 else -1
        if positions.ndim != 2 or positions.shape[1] != 3:
            raise InvalidValueError(f"positions have shape {positions.shape}; expected (N, 3)")
        if values.shape != (n, len(self.joint_names)):
            raise InvalidValueError(f"joint values have shape {values.shape}; expected ({n}, {len(self.joint_names)})")
        if len(set(self.joint_names)) != len(self.joint_names):
            raise InvalidValueError(f"joint names repeat: {list(self.joint_names)}")
        for name, array in (("joint values", values), ("positions", positions)):
            if not np.all(np.isfinite(array)):
                raise InvalidValueError(f"{name} contain NaN or infinity")
        arrays = {"joint_values": values, "positions": positions}
        if self.rotations is not None:
            rotations = np.array(self.rotations, dtype=float)
            if rotations.shape != (n, 3, 3) or not np.all(np.isfinite(rotations)):
                raise InvalidValueError(f"rotations have shape {rotations.shape}; expected ({n}, 3, 3), finite")
            arrays["rotations"] = rotations
        if self.frames and len(self.frames) != n:
            raise InvalidValueError(f"{len(self.frames)} frame names for {n} measurements")
        for key, array in arrays.items():
            array.setflags(write=False)
            object.__setattr__(self, key, array)
        object.__setattr__(self, "frames", tuple(self.frames))

    def __len__(self) -> int:
        return self.positions.shape[0]

    @property
    def measure(self) -> str:
        return "position" if self.rotations is None else "pose"

    @property
    def transforms(self) -> np.ndarray:
        """Measured transforms (N, 4, 4); poses only."""
        if self.rotations is None:
            raise InvalidValueError("these measurements are positions only; no orientations")
        T = np.tile(np.eye(4), (len(self), 1, 1))
        T[:, :3, :3], T[:, :3, 3] = self.rotations, self.positions
        return T

    def as_measure(self, measure: str) -> "MeasurementSet":
        """These measurements as full poses or positions only (dropping orientations)."""
        if measure not in MEASURES:
            raise InvalidValueError(f"measure {measure!r}; allowed: {MEASURES}")
        if measure == self.measure:
            return self
        if measure == "pose":
            raise InvalidValueError("cannot calibrate with full poses: the data hold positions only "
                                    f"(no {', '.join(QUATERNION_COLUMNS)} columns); use --measure position")
        return MeasurementSet(self.joint_names, self.joint_values, self.positions, None, self.frames)

    def subset(self, rows) -> "MeasurementSet":
        rows = np.asarray(rows)
        frames = tuple(np.asarray(self.frames, dtype=object)[rows]) if self.frames else ()
        rotations = None if self.rotations is None else self.rotations[rows]
        return MeasurementSet(self.joint_names, self.joint_values[rows], self.positions[rows], rotations, frames)

    def values_for(self, joints, kinds=None) -> np.ndarray:
        """Joint values (N, len(joints)) in the order of ``joints``; every joint must be present.

        With ``kinds`` (revolute/continuous/prismatic per joint) the values are checked for plausible units.
        """
        missing = [j for j in joints if j not in self.joint_names]
        if missing:
            raise UnknownNameError(f"measurements lack the joint column(s) {missing}; the robot's chain needs "
                                   f"{list(joints)}; the data have {list(self.joint_names)}")
        values = self.joint_values[:, [self.joint_names.index(j) for j in joints]]
        for k, kind in enumerate(kinds or ()):
            worst = float(np.max(np.abs(values[:, k]))) if len(values) else 0.0
            if kind in ("revolute", "continuous") and worst > 4 * math.pi:
                raise InvalidValueError(f"joint {joints[k]!r} reaches {worst:g} rad; values look like degrees "
                                        "(joint columns are radians; use --angle-units deg)")
            if kind == "prismatic" and worst > 50.0:
                raise InvalidValueError(f"prismatic joint {joints[k]!r} reaches {worst:g} m; values look like "
                                        "millimetres (use --units mm)")
        return values

    def frame_index_for(self, measured_frames) -> np.ndarray:
        """Row -> index into ``measured_frames``; rows without a frame column use the only frame."""
        measured_frames = list(measured_frames)
        if not self.frames:
            if len(measured_frames) != 1:
                raise InvalidValueError(f"several frames are measured ({measured_frames}) but the data have no "
                                        f"'{FRAME_COLUMN}' column saying which row is which")
            return np.zeros(len(self), dtype=int)
        unknown = sorted(set(self.frames) - set(measured_frames))
        if unknown:
            raise UnknownNameError(f"data rows name frame(s) {unknown} that are not measured; measured "
                                   f"frames: {measured_frames}")
        lookup = {name: k for k, name in enumerate(measured_frames)}
        return np.array([lookup[f] for f in self.frames], dtype=int)


def _parse_float(text: str, row: int, column: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise InvalidValueError(f"row {row}, column {column!r}: {text!r} is not a number") from None
    if not math.isfinite(value):
        raise InvalidValueError(f"row {row}, column {column!r}: {text!r} is not a finite number")
    return value


def read_csv(source, *, length_unit: str = "m", angle_unit: str = "rad", prismatic_joints=()) -> MeasurementSet:
    """Read a measurement CSV (a path or an open text file).

    ``length_unit`` ("m" or "mm") applies to x, y, z and to the ``prismatic_joints`` columns;
    ``angle_unit`` ("rad" or "deg") to the other joint columns. Rows are numbered from 1 after the header.
    """
    if length_unit not in LENGTH_UNITS:
        raise InvalidValueError(f"length unit {length_unit!r}; allowed: {list(LENGTH_UNITS)}")
    if angle_unit not in ANGLE_UNITS:
        raise InvalidValueError(f"angle unit {angle_unit!r}; allowed: {list(ANGLE_UNITS)}")
    if isinstance(source, (str, os.PathLike)):
        try:
            with open(source, newline="", encoding="utf-8-sig") as handle:
                text = handle.read()
        except (OSError, UnicodeDecodeError) as err:
            raise ModcalError(f"cannot read measurement file {str(source)!r}: {err}") from None
    else:
        text = source.read()
    rows = list(csv.reader(io.StringIO(text)))
    rows = [r for r in rows if any(cell.strip() for cell in r)]
    if not rows:
        raise InvalidValueError("measurement file is empty; expected a header row and data rows")
    header = [h.strip() for h in rows[0]]
    if len(set(header)) != len(header):
        raise InvalidValueError(f"measurement header repeats a column: {header}")
    missing = [c for c in POSITION_COLUMNS if c not in header]
    if missing:
        raise InvalidValueError(f"measurement header lacks column(s) {missing}; it has {header}")
    has_quat = [c in header for c in QUATERNION_COLUMNS]
    if any(has_quat) and not all(has_quat):
        raise InvalidValueError(f"measurement header has only part of the quaternion columns {QUATERNION_COLUMNS}")
    if len(rows) < 2:
        raise InvalidValueError("measurement file has a header but no data rows")
    fixed = set(POSITION_COLUMNS) | set(QUATERNION_COLUMNS) | {FRAME_COLUMN}
    joint_names = [h for h in header if h not in fixed]
    col = {h: k for k, h in enumerate(header)}
    joints, positions, quats, frames = [], [], [], []
    for number, row in enumerate(rows[1:], start=1):
        if len(row) != len(header):
            raise InvalidValueError(f"row {number} has {len(row)} fields; the header has {len(header)}")
        joints.append([_parse_float(row[col[j]], number, j) for j in joint_names])
        positions.append([_parse_float(row[col[c]], number, c) for c in POSITION_COLUMNS])
        if all(has_quat):
            q = [_parse_float(row[col[c]], number, c) for c in QUATERNION_COLUMNS]
            norm = math.sqrt(sum(v * v for v in q))
            if abs(norm - 1.0) > 1e-3:
                raise InvalidValueError(f"row {number}: quaternion (qx, qy, qz, qw) has norm {norm:.6g}; expected a "
                                        "unit quaternion")
            quats.append(q)
        if FRAME_COLUMN in col:
            name = row[col[FRAME_COLUMN]].strip()
            if not name:
                raise InvalidValueError(f"row {number}: empty '{FRAME_COLUMN}' field")
            frames.append(name)
    values = np.array(joints, dtype=float).reshape(len(joints), len(joint_names))
    scale = np.array([LENGTH_UNITS[length_unit] if j in set(prismatic_joints) else ANGLE_UNITS[angle_unit]
                      for j in joint_names])
    positions = np.array(positions) * LENGTH_UNITS[length_unit]
    if length_unit == "m" and np.max(np.abs(positions)) > 50.0:
        raise InvalidValueError(f"measured positions reach {np.max(np.abs(positions)):g} m; they look like "
                                "millimetres (files are in metres; use --units mm)")
    rotations = quaternion_to_matrix(np.array(quats)) if quats else None
    return MeasurementSet(tuple(joint_names), values * scale, positions, rotations, tuple(frames))


def write_csv(path, data: MeasurementSet) -> None:
    """Write measurements as CSV in SI units (floats exactly, via repr), atomically."""
    header = list(data.joint_names) + ([FRAME_COLUMN] if data.frames else []) + list(POSITION_COLUMNS)
    quats = None
    if data.rotations is not None:
        header += list(QUATERNION_COLUMNS)
        quats = matrix_to_quaternion(data.rotations)
    out = io.StringIO()
    writer = csv.writer(out, lineterminator="\n")
    writer.writerow(header)
    for n in range(len(data)):
        row = [repr(float(v)) for v in data.joint_values[n]]
        if data.frames:
            row.append(data.frames[n])
        row += [repr(float(v)) for v in data.positions[n]]
        if quats is not None:
            row += [repr(float(v)) for v in quats[n]]
        writer.writerow(row)
    write_atomic(path, out.getvalue())
