"""Measured poses or points and the joint values they were taken at; the measurement CSV.

CSV (DESIGN section 5; full reference in docs/measurements.md): a header row; one column per joint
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
import json
import math
import os
import re
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import yaml

from .exceptions import InvalidValueError, ModcalError, UnknownNameError
from .files import write_atomic
from .spatial import matrix_to_quaternion, quaternion_to_matrix, rpy_to_matrix

POSITION_COLUMNS = ("x", "y", "z")
QUATERNION_COLUMNS = ("qx", "qy", "qz", "qw")
RPY_COLUMNS = ("roll", "pitch", "yaw")
PHI_COLUMNS = ("phix", "phiy", "phiz")   # FIGAROH's names for roll, pitch, yaw
ORIENTATIONS = (("quaternion", QUATERNION_COLUMNS), ("roll-pitch-yaw", RPY_COLUMNS), ("phi", PHI_COLUMNS))
FRAME_COLUMN = "frame"
MARKER_COLUMN = "marker"
SIGMA_COLUMN = "sigma"
SIGMA_COLUMNS = ("sigma_x", "sigma_y", "sigma_z")
RESERVED_COLUMNS = (POSITION_COLUMNS + QUATERNION_COLUMNS + RPY_COLUMNS + PHI_COLUMNS
                    + (FRAME_COLUMN, MARKER_COLUMN, SIGMA_COLUMN) + SIGMA_COLUMNS)
INDEXED_COLUMN = re.compile(r"^(x|y|z|qx|qy|qz|qw|roll|pitch|yaw|phix|phiy|phiz)(\d+)$")
LENGTH_UNITS = {"m": 1.0, "mm": 1e-3}
ANGLE_UNITS = {"rad": 1.0, "deg": math.pi / 180.0}
MEASURES = ("pose", "position")
COLUMN_MAP_KEYS = ("columns", "length_unit", "angle_unit", "sigma_unit", "markers")


@dataclass(frozen=True, eq=False)
class MeasurementSet:
    """N measurements, read-only, SI units.

    ``joint_names`` / ``joint_values`` (N, J): the joint readings of each row; ``positions`` (N, 3)
    [m] and, for poses, ``rotations`` (N, 3, 3): the measured point in the measurement-device frame;
    ``frames``: the measured frame of each row (empty when the file has no ``frame`` column);
    ``markers``: the marker label of each row when several markers on one body are measured (else
    empty); ``position_sigma`` (N, 3) [m]: per-row, per-axis standard deviation of the measured
    position in the device frame, or None.
    """

    joint_names: tuple[str, ...]
    joint_values: np.ndarray
    positions: np.ndarray
    rotations: np.ndarray | None = None
    frames: tuple[str, ...] = ()
    markers: tuple[str, ...] = ()
    position_sigma: np.ndarray | None = None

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
        if self.position_sigma is not None:
            sigma = np.array(self.position_sigma, dtype=float)
            if sigma.shape != (n, 3):
                raise InvalidValueError(f"position sigma has shape {sigma.shape}; expected ({n}, 3)")
            if not np.all(np.isfinite(sigma) & (sigma > 0)):
                bad = np.argwhere(~(np.isfinite(sigma) & (sigma > 0)))[0]
                raise InvalidValueError(f"position sigma of row {bad[0] + 1} is {sigma[bad[0]].tolist()} m; every "
                                        "standard deviation must be finite and > 0")
            arrays["position_sigma"] = sigma
        if self.frames and len(self.frames) != n:
            raise InvalidValueError(f"{len(self.frames)} frame names for {n} measurements")
        if self.markers and len(self.markers) != n:
            raise InvalidValueError(f"{len(self.markers)} marker labels for {n} measurements")
        bad_labels = [m for m in self.markers if not isinstance(m, str) or not m]
        if bad_labels:
            raise InvalidValueError(f"marker label {bad_labels[0]!r}; marker labels must be non-empty strings")
        for key, array in arrays.items():
            array.setflags(write=False)
            object.__setattr__(self, key, array)
        object.__setattr__(self, "frames", tuple(self.frames))
        object.__setattr__(self, "markers", tuple(self.markers))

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

    def _with(self, positions, rotations, position_sigma, rows=slice(None)) -> "MeasurementSet":
        pick = (lambda labels: tuple(np.asarray(labels, dtype=object)[rows]) if labels else ())
        return MeasurementSet(self.joint_names, self.joint_values[rows], positions, rotations,
                              pick(self.frames), pick(self.markers), position_sigma)

    def as_measure(self, measure: str) -> "MeasurementSet":
        """These measurements as full poses or positions only (dropping orientations)."""
        if measure not in MEASURES:
            raise InvalidValueError(f"measure {measure!r}; allowed: {MEASURES}")
        if measure == self.measure:
            return self
        if measure == "pose":
            raise InvalidValueError("cannot calibrate with full poses: the data hold positions only (no "
                                    f"{', '.join(QUATERNION_COLUMNS)} or {', '.join(RPY_COLUMNS)} columns); "
                                    "use --measure position")
        return self._with(self.positions, None, self.position_sigma)

    def subset(self, rows) -> "MeasurementSet":
        rows = np.asarray(rows)
        rotations = None if self.rotations is None else self.rotations[rows]
        sigma = None if self.position_sigma is None else self.position_sigma[rows]
        return self._with(self.positions[rows], rotations, sigma, rows)

    def transformed(self, T) -> "MeasurementSet":
        """These measurements expressed in another frame; ``T`` (4, 4) rigid: the current frame in the new one.

        Positions become ``R p + t``, rotations ``R R_m``. Per-axis sigmas become the standard deviations
        along the new axes (exact for isotropic rows; correlations between axes are dropped).
        """
        T = np.asarray(T, dtype=float)
        if T.shape != (4, 4) or not np.all(np.isfinite(T)):
            raise InvalidValueError(f"transform has shape {T.shape}; expected a finite (4, 4) rigid transform")
        R, t = T[:3, :3], T[:3, 3]
        if (not np.allclose(R @ R.T, np.eye(3), atol=1e-9) or np.linalg.det(R) < 0
                or not np.array_equal(T[3], [0.0, 0.0, 0.0, 1.0])):
            raise InvalidValueError("transform is not rigid: its rotation block must be orthonormal with "
                                    "determinant +1 and its last row (0, 0, 0, 1)")
        rotations = None if self.rotations is None else R @ self.rotations
        sigma = self.position_sigma
        if sigma is not None:
            isotropic = np.all(sigma == sigma[:, :1], axis=1, keepdims=True)
            sigma = np.where(isotropic, sigma, np.sqrt(sigma ** 2 @ (R ** 2).T))
        return self._with(self.positions @ R.T + t, rotations, sigma)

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

    def point_keys(self, measured_frames) -> tuple[tuple[str, ...], np.ndarray]:
        """The distinct measured points in first-appearance order, and each row's index into them.

        A point's key is its frame name, or ``"frame:marker"`` when the rows carry marker labels.
        """
        names = list(measured_frames)
        frames = [names[k] for k in self.frame_index_for(names)]
        keys = [f"{f}:{m}" for f, m in zip(frames, self.markers)] if self.markers else frames
        order = {key: k for k, key in enumerate(dict.fromkeys(keys))}
        return tuple(order), np.array([order[key] for key in keys], dtype=int)


def _marker_selection(markers) -> list[int] | None:
    """Indexed-marker numbers from ints or digit strings, ascending; None for all markers."""
    if markers is None:
        return None
    if isinstance(markers, (str, int)):
        markers = [markers]
    chosen = []
    for m in markers:
        text = str(m).strip() if isinstance(m, (str, int)) and not isinstance(m, bool) else ""
        if not text.isdigit() or int(text) < 1:
            raise InvalidValueError(f"marker {m!r}; markers are selected by their number 1, 2, ... "
                                    "(the i of xi, yi, zi)")
        chosen.append(int(text))
    if not chosen or len(set(chosen)) != len(chosen):
        raise InvalidValueError(f"marker selection {list(markers)}: give one or more distinct marker numbers")
    return sorted(chosen)


def _orientation(names: set, suffix: str, label) -> tuple[str, ...] | None:
    """The orientation columns of one point (suffix "" or the marker number), or None."""
    found = []
    for kind, columns in ORIENTATIONS:
        wanted = [c + suffix for c in columns]
        present = [c for c in wanted if c in names]
        if present and len(present) < len(wanted):
            raise InvalidValueError(f"measurement header has only part of the {kind} columns {wanted}{label}: "
                                    f"it has {present}, lacks {[c for c in wanted if c not in names]}")
        if present:
            found.append(tuple(wanted))
    if len(found) > 1:
        raise InvalidValueError(f"measurement header has two orientations{label}: {list(found[0])} and "
                                f"{list(found[1])}; give one (quaternion or roll, pitch, yaw)")
    return found[0] if found else None


def _layout(header: list[str], markers) -> tuple[list, set]:
    """The measured points of a header: [(label or None, position columns, orientation columns)], claimed names."""
    names = set(header)
    indexed = {}
    for h in header:
        match = INDEXED_COLUMN.match(h)
        if match:
            indexed.setdefault(int(match.group(2)), []).append(h)
    plain = [h for h in header if h in POSITION_COLUMNS + QUATERNION_COLUMNS + RPY_COLUMNS + PHI_COLUMNS]
    claimed = set(plain) | {c for cols in indexed.values() for c in cols}
    if not indexed:
        if markers is not None:
            raise InvalidValueError(f"markers {markers} are selected but the header has no indexed marker columns "
                                    f"(x1, y1, z1, ...); it has {header}")
        missing = [c for c in POSITION_COLUMNS if c not in names]
        if missing:
            raise InvalidValueError(f"measurement header lacks column(s) {missing}; it has {header}")
        return [(None, POSITION_COLUMNS, _orientation(names, "", ""))], claimed
    if plain:
        raise InvalidValueError(f"measurement header mixes plain columns {plain} with indexed marker columns "
                                f"{sorted(claimed - set(plain))}; use x, y, z (one marker a row) or x1, y1, z1, ...")
    if MARKER_COLUMN in names:
        raise InvalidValueError(f"measurement header has both a '{MARKER_COLUMN}' column and indexed marker columns "
                                "(x1, y1, z1, ...); use one form")
    numbers = sorted(indexed)
    if numbers != list(range(1, len(numbers) + 1)):
        raise InvalidValueError(f"indexed markers are numbered {numbers}; they must be numbered contiguously from 1 "
                                "(x1, y1, z1, then x2, y2, z2, ...)")
    points = []
    for i in numbers:
        missing = [f"{c}{i}" for c in POSITION_COLUMNS if f"{c}{i}" not in names]
        if missing:
            raise InvalidValueError(f"marker {i} lacks column(s) {missing}; it has {indexed[i]}")
        orientation = _orientation(names, str(i), f" of marker {i}")
        points.append((str(i), tuple(f"{c}{i}" for c in POSITION_COLUMNS), orientation))
    if markers is not None:
        absent = [m for m in markers if m not in numbers]
        if absent:
            raise InvalidValueError(f"selected marker(s) {absent} are not in the file; available markers: {numbers}")
        points = [p for p in points if int(p[0]) in markers]
    with_orientation = [p[0] for p in points if p[2] is not None]
    if with_orientation and len(with_orientation) < len(points):
        raise InvalidValueError(f"markers {with_orientation} have orientation columns but markers "
                                f"{[p[0] for p in points if p[2] is None]} do not; give all or none")
    if len(points) == 1:
        points = [(None,) + points[0][1:]]
    return points, claimed


def _rename(header: list[str], columns) -> tuple[list[str], dict]:
    """The header with ``columns`` {canonical: file column} applied, and canonical -> file name."""
    if columns is None:
        return header, {}
    if not isinstance(columns, Mapping):
        raise InvalidValueError(f"column mapping is a {type(columns).__name__}; expected "
                                "{canonical name: file column}")
    for canonical, name in columns.items():
        if not isinstance(canonical, str) or not canonical.strip() or not isinstance(name, str) or not name.strip():
            raise InvalidValueError(f"column mapping {canonical!r}: {name!r}; names must be non-empty strings")
    renames = {}
    for canonical, name in columns.items():
        name = name.strip()
        if name not in header:
            raise InvalidValueError(f"column mapping {canonical!r} -> {name!r}: the file has no column {name!r}; "
                                    f"its header: {header}")
        if name in renames:
            raise InvalidValueError(f"column mapping maps both {renames[name]!r} and {canonical.strip()!r} to the file "
                                    f"column {name!r}; map each file column once")
        renames[name] = canonical.strip()
    renamed = [renames.get(h, h) for h in header]
    for h in set(renamed):
        if renamed.count(h) > 1:
            raise InvalidValueError(f"column mapping names a column {h!r} but the file already has a column {h!r}; "
                                    f"header after mapping: {renamed}")
    return renamed, {canonical: name for name, canonical in renames.items() if canonical != name}


def _parse_float(text: str, row: int, column: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise InvalidValueError(f"row {row}, column {column}: {text!r} is not a number") from None
    if not math.isfinite(value):
        raise InvalidValueError(f"row {row}, column {column}: {text!r} is not a finite number")
    return value


def _check_unit(kind: str, unit, allowed: dict) -> None:
    if unit not in allowed:
        raise InvalidValueError(f"{kind} unit {unit!r}; allowed: {list(allowed)}")


def read_csv(source, *, length_unit: str = "m", angle_unit: str = "rad", prismatic_joints=(), columns=None,
             markers=None, sigma_unit: str | None = None) -> MeasurementSet:
    """Read a measurement CSV (a path or an open text file); see docs/measurements.md.

    ``length_unit`` ("m" or "mm") applies to positions and the ``prismatic_joints`` columns;
    ``angle_unit`` ("rad" or "deg") to roll, pitch, yaw and the other joint columns; ``sigma_unit``
    (default ``length_unit``) to the sigma columns. ``columns`` {canonical name: file column} renames
    file columns first; ``markers`` (numbers) selects indexed markers. Rows are numbered from 1 after
    the header; errors from a path name it.
    """
    _check_unit("length", length_unit, LENGTH_UNITS)
    _check_unit("angle", angle_unit, ANGLE_UNITS)
    _check_unit("sigma", length_unit if sigma_unit is None else sigma_unit, LENGTH_UNITS)
    if isinstance(source, (str, os.PathLike)):
        try:
            with open(source, newline="", encoding="utf-8-sig") as handle:
                text = handle.read()
        except (OSError, UnicodeDecodeError) as err:
            raise ModcalError(f"cannot read measurement file {str(source)!r}: {err}") from None
        try:
            return _parse(text, length_unit, angle_unit, prismatic_joints, columns, markers, sigma_unit)
        except (InvalidValueError, UnknownNameError) as err:
            raise type(err)(f"{source}: {err}") from None
    return _parse(source.read(), length_unit, angle_unit, prismatic_joints, columns, markers, sigma_unit)


def _parse(text, length_unit, angle_unit, prismatic_joints, columns, markers, sigma_unit) -> MeasurementSet:
    rows = [r for r in csv.reader(io.StringIO(text)) if any(cell.strip() for cell in r)]
    if not rows:
        raise InvalidValueError("measurement file is empty; expected a header row and data rows")
    header = [h.strip() for h in rows[0]]
    if len(set(header)) != len(header):
        raise InvalidValueError(f"measurement header repeats a column: {header}")
    header, source_name = _rename(header, columns)
    points, claimed = _layout(header, _marker_selection(markers))
    names = set(header)
    sigma_cols = [c for c in (SIGMA_COLUMN,) + SIGMA_COLUMNS if c in names]
    if sigma_cols and sigma_cols not in ([SIGMA_COLUMN], list(SIGMA_COLUMNS)):
        raise InvalidValueError(f"measurement header has sigma columns {sigma_cols}; give either '{SIGMA_COLUMN}' "
                                f"(all axes) or all of {list(SIGMA_COLUMNS)}")
    if len(rows) < 2:
        raise InvalidValueError("measurement file has a header but no data rows")
    claimed |= set(sigma_cols) | {FRAME_COLUMN, MARKER_COLUMN}
    joint_names = [h for h in header if h not in claimed]
    col = {h: k for k, h in enumerate(header)}
    label = {h: (f"{source_name[h]!r} (mapped to {h!r})" if h in source_name else repr(h)) for h in header}

    def numbers(row, number, names_):
        return [_parse_float(row[col[c]], number, label[c]) for c in names_]

    def labels(row, number, column):
        value = row[col[column]].strip()
        if not value:
            raise InvalidValueError(f"row {number}: empty {label[column]} field")
        return value

    joints, positions, orients, sigmas, frames, marker_labels = [], [], [], [], [], []
    for number, row in enumerate(rows[1:], start=1):
        if len(row) != len(header):
            raise InvalidValueError(f"row {number} has {len(row)} fields; the header has {len(header)}")
        joints.append(numbers(row, number, joint_names))
        positions.append([numbers(row, number, p[1]) for p in points])
        if points[0][2] is not None:
            orients.append([numbers(row, number, p[2]) for p in points])
        if sigma_cols:
            sigmas.append(numbers(row, number, sigma_cols))
            bad = [c for c, v in zip(sigma_cols, sigmas[-1]) if v <= 0]
            if bad:
                raise InvalidValueError(f"row {number}, column {label[bad[0]]}: {row[col[bad[0]]].strip()!r} is not "
                                        "> 0; a standard deviation must be positive")
        if FRAME_COLUMN in col:
            frames.append(labels(row, number, FRAME_COLUMN))
        if MARKER_COLUMN in col:
            marker_labels.append(labels(row, number, MARKER_COLUMN))
    n, k = len(joints), len(points)
    positions = np.array(positions).reshape(n * k, 3) * LENGTH_UNITS[length_unit]
    if length_unit == "m" and np.max(np.abs(positions)) > 50.0:
        raise InvalidValueError(f"measured positions reach {np.max(np.abs(positions)):g} m; they look like "
                                "millimetres (files are in metres; use --units mm)")
    rotations = _rotations(orients, points, angle_unit, label) if orients else None
    sigma = None
    if sigmas:
        sigma_scale = LENGTH_UNITS[length_unit if sigma_unit is None else sigma_unit]
        sigma = np.repeat(np.broadcast_to(np.array(sigmas) * sigma_scale, (n, 3)), k, axis=0)
        if sigma_scale == 1.0 and np.max(sigma) > 1.0:
            raise InvalidValueError(f"position sigmas reach {np.max(sigma):g} m; they look like millimetres "
                                    "(give the sigma unit mm)")
    values = np.array(joints, dtype=float).reshape(n, len(joint_names))
    scale = np.array([LENGTH_UNITS[length_unit] if j in set(prismatic_joints) else ANGLE_UNITS[angle_unit]
                      for j in joint_names])
    if k > 1:
        marker_labels = [p[0] for p in points] * n
    return MeasurementSet(tuple(joint_names), np.repeat(values * scale, k, axis=0), positions, rotations,
                          tuple(f for f in frames for _ in range(k)), tuple(marker_labels), sigma)


def _rotations(values: list, points, angle_unit: str, label: dict) -> np.ndarray:
    """Rotation matrices (N k, 3, 3) from the orientation values (per file row, per point) of the points' columns."""
    rotations = []
    for p, (_, _, columns) in enumerate(points):
        v, names = np.array([row[p] for row in values]), ", ".join(label[c] for c in columns)
        if len(columns) == 4:
            norm = np.linalg.norm(v, axis=1)
            bad = np.flatnonzero(np.abs(norm - 1.0) > 1e-3)
            if bad.size:
                raise InvalidValueError(f"row {bad[0] + 1}: quaternion ({names}) has norm "
                                        f"{norm[bad[0]]:.6g}; expected a unit quaternion")
            rotations.append(quaternion_to_matrix(v))
        else:
            worst = np.unravel_index(np.argmax(np.abs(v)), v.shape)
            if angle_unit == "rad" and abs(v[worst]) > 2 * math.pi + 1e-6:
                raise InvalidValueError(f"row {worst[0] + 1}, column {label[columns[worst[1]]]}: {v[worst]:g} rad; "
                                        f"angles ({names}) look like degrees (use --angle-units deg)")
            rotations.append(rpy_to_matrix(v * ANGLE_UNITS[angle_unit]))
    return np.stack(rotations, axis=1).reshape(-1, 3, 3)


def read_column_map(path) -> dict:
    """``read_csv`` keyword arguments from a YAML (or ``*.json``) column-mapping file.

    Keys: ``columns`` {canonical name: file column}, ``length_unit``, ``angle_unit``, ``sigma_unit``,
    ``markers``; only the keys given are returned.
    """
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8-sig")
    except (OSError, UnicodeDecodeError) as err:
        raise ModcalError(f"cannot read column-mapping file {str(path)!r}: {err}") from None
    try:
        content = json.loads(text) if path.suffix.lower() == ".json" else yaml.safe_load(text)
    except (yaml.YAMLError, json.JSONDecodeError) as err:
        raise InvalidValueError(f"column-mapping file {str(path)!r} is not valid YAML/JSON: "
                                f"{' '.join(str(err).split())}") from None
    if not isinstance(content, Mapping):
        raise InvalidValueError(f"column-mapping file {str(path)!r} must hold a mapping with keys from "
                                f"{list(COLUMN_MAP_KEYS)}")
    unknown = [key for key in content if key not in COLUMN_MAP_KEYS]
    if unknown:
        raise InvalidValueError(f"column-mapping file {str(path)!r}: unknown key {unknown[0]!r}; allowed: "
                                f"{list(COLUMN_MAP_KEYS)}")
    out = {}
    try:
        if "columns" in content:
            columns = content["columns"]
            if not isinstance(columns, Mapping):
                raise InvalidValueError(f"'columns' is a {type(columns).__name__}; expected "
                                        "{canonical name: file column}")
            out["columns"] = {_map_name(key): _map_name(value) for key, value in columns.items()}
        for key, allowed in (("length_unit", LENGTH_UNITS), ("angle_unit", ANGLE_UNITS), ("sigma_unit", LENGTH_UNITS)):
            if key in content:
                _check_unit(key.split("_")[0], content[key], allowed)
                out[key] = content[key]
        if "markers" in content:
            out["markers"] = _marker_selection(content["markers"])
    except InvalidValueError as err:
        raise InvalidValueError(f"column-mapping file {str(path)!r}: {err}") from None
    return out


def _map_name(value) -> str:
    """A column name from YAML: strings as they are, integers (a column named ``1``) as text."""
    if isinstance(value, bool) or not isinstance(value, (str, int)):
        raise InvalidValueError(f"column name {value!r} is not a string (quote it)")
    return str(value)


def write_csv(path, data: MeasurementSet) -> None:
    """Write measurements as CSV in SI units (floats exactly, via repr), atomically.

    Columns: joints, ``frame`` and ``marker`` (when present), ``x, y, z``, ``qx, qy, qz, qw`` (poses),
    ``sigma_x, sigma_y, sigma_z`` [m] (when present).
    """
    clash = [j for j in data.joint_names if j in RESERVED_COLUMNS or INDEXED_COLUMN.match(j)]
    if clash:
        raise InvalidValueError(f"joint name(s) {clash} are reserved measurement columns; rename the joints")
    header = (list(data.joint_names) + ([FRAME_COLUMN] if data.frames else [])
              + ([MARKER_COLUMN] if data.markers else []) + list(POSITION_COLUMNS))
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
    write_atomic(path, out.getvalue())
