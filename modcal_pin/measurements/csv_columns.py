"""The measurement CSV's table and columns: the header and rows of its text, its numbers; the
reserved names (positions, orientations, frame, marker, sigmas), indexed markers (``x1, y1, z1``,
...), a header's measured points, and file columns renamed to the canonical names
(docs/measurements.md)."""

from __future__ import annotations

import csv
import io
import math
import re
from collections.abc import Iterable, Mapping

from ..exceptions import InvalidValueError
from .measurement_set import FRAME_COLUMN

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
PAYLOAD_COLUMN = "payload_kg"  # the row's payload mass [kg] (joint compliance)
RESERVED_COLUMNS = (
    POSITION_COLUMNS
    + QUATERNION_COLUMNS
    + RPY_COLUMNS
    + PHI_COLUMNS
    + (FRAME_COLUMN, MARKER_COLUMN, SIGMA_COLUMN, PAYLOAD_COLUMN)
    + SIGMA_COLUMNS
)
INDEXED_COLUMN = re.compile(r"^(x|y|z|qx|qy|qz|qw|roll|pitch|yaw|phix|phiy|phiz)(\d+)$")


def marker_selection(markers: Iterable[str | int] | str | int | None) -> list[int] | None:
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


def _orientation(names: set[str], suffix: str, label: str) -> tuple[str, ...] | None:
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


# a measured point of a row: (marker label or None, position columns, orientation columns or None)
Point = tuple[str | None, tuple[str, ...], tuple[str, ...] | None]


def measured_points(header: list[str], markers: list[int] | None) -> tuple[list[Point], set[str]]:
    """The measured points of a header (:data:`Point`) and the column names they claim."""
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
    return _indexed_points(names, indexed, markers), claimed


def _indexed_points(
    names: set[str], indexed: dict[int, list[str]], markers: list[int] | None
) -> list[Point]:
    """The points of indexed marker columns ``indexed`` {number: its columns}, ``markers``
    chosen."""
    numbers = sorted(indexed)
    if numbers != list(range(1, len(numbers) + 1)):
        raise InvalidValueError(
            f"indexed markers are numbered {numbers}; they must be numbered contiguously from 1 "
            "(x1, y1, z1, then x2, y2, z2, ...)"
        )
    points: list[Point] = []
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
        points = [(None, points[0][1], points[0][2])]
    return points


def rename_columns(
    header: list[str], columns: Mapping[str, str] | None
) -> tuple[list[str], dict[str, str]]:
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


def parse_number(text: str, row: int, column: str) -> float:
    """The finite number in a CSV cell; an InvalidValueError naming the row and ``column``
    otherwise."""
    try:
        value = float(text)
    except ValueError:
        raise InvalidValueError(f"row {row}, column {column}: {text!r} is not a number") from None
    if not math.isfinite(value):
        raise InvalidValueError(f"row {row}, column {column}: {text!r} is not a finite number")
    return value
