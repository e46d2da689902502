"""The contact CSV (docs/measurements.md, "Contacts"): a ``kind`` column (``plane``, ``flush``,
``point``, ``distance``), a ``target`` column (the plane, point or pair name), the joint columns,
for flush rows an ``axis`` column (``x``, ``-x``, ``y``, ``-y``, ``z``, ``-z``: the tool axis along
the plane's normal), for distance rows a ``distance_m`` column (in the position unit), and an
optional ``frame`` column. Units and renamed columns as for tracker files
(:class:`~modcal_pin.measurements.measurement_files.CsvOptions`).
"""

from __future__ import annotations

import csv
import io
import os

import numpy as np

from ..exceptions import InvalidValueError, ModcalError, UnknownNameError
from .contacts import ContactSet
from .csv_columns import INDEXED_COLUMN, RESERVED_COLUMNS, csv_table, parse_number, rename_columns
from .measurement_files import LENGTH_UNITS, CsvOptions, joint_scale, read_csv
from .measurement_set import FRAME_COLUMN, MeasurementSet

KIND_COLUMN, TARGET_COLUMN, AXIS_COLUMN, DISTANCE_COLUMN = "kind", "target", "axis", "distance_m"
CONTACT_COLUMNS = (KIND_COLUMN, TARGET_COLUMN, AXIS_COLUMN, DISTANCE_COLUMN, FRAME_COLUMN)


def is_contact_file(path: str | os.PathLike, options: CsvOptions | None = None) -> bool:
    """Whether the CSV at ``path`` holds contacts (its header, renamed, has a ``kind`` column)."""
    try:
        with open(path, encoding="utf-8-sig") as handle:
            first = handle.readline()
    except (OSError, UnicodeDecodeError):
        return False
    header = [h.strip() for h in first.split(",")]
    renamed, _ = rename_columns(header, (options or CsvOptions()).columns)
    return KIND_COLUMN in renamed


def read_contacts(path: str | os.PathLike, options: CsvOptions | None = None) -> ContactSet:
    """The contacts of a CSV file (every row has a kind); errors name the file, the row and the
    column."""
    tracker, contacts = read_touches(path, options)
    if tracker is not None:
        raise InvalidValueError(f"{path}: {len(tracker)} row(s) have no kind: tracker rows")
    return contacts


def read_touches(
    path: str | os.PathLike, options: CsvOptions | None = None
) -> tuple[MeasurementSet | None, ContactSet]:
    """A contact file's contacts and, when some of its rows have no ``kind``, those rows read as
    tracker measurements (:func:`~modcal_pin.measurements.measurement_files.read_csv`; None when
    there are none). Errors name the file, the row and the column."""
    options = options or CsvOptions()
    try:
        with open(path, newline="", encoding="utf-8-sig") as handle:
            text = handle.read()
    except (OSError, UnicodeDecodeError) as err:
        raise ModcalError(f"cannot read contact file {str(path)!r}: {err}") from None
    try:
        header, rows = csv_table(text, "contact file")
        names, _ = rename_columns(header, options.columns)
        kind = names.index(KIND_COLUMN) if KIND_COLUMN in names else None
        blank = [kind is not None and kind < len(r) and not r[kind].strip() for r in rows[1:]]
        tracked = [r for r, b in zip(rows[1:], blank) if b]
        touched = [r for r, b in zip(rows[1:], blank) if not b]
        tracker_columns = [h for h in names if h not in CONTACT_COLUMNS[:4]]
        contact_columns = [h for h in names if h == FRAME_COLUMN or not _tracker_column(h)]
        contacts = _parse(_table(header, names, touched, contact_columns), options)
        tracker = (
            read_csv(io.StringIO(_table(header, names, tracked, tracker_columns)), options)
            if tracked
            else None
        )
    except (InvalidValueError, UnknownNameError) as err:
        raise type(err)(f"{path}: {err}") from None
    return tracker, contacts


def _tracker_column(name: str) -> bool:
    return name in RESERVED_COLUMNS or INDEXED_COLUMN.match(name) is not None


def _table(header: list[str], names: list[str], rows: list[list[str]], keep: list[str]) -> str:
    """CSV text of ``rows`` with the columns whose (renamed) ``names`` are in ``keep``."""
    index = [k for k, name in enumerate(names) if name in keep]
    out = io.StringIO()
    writer = csv.writer(out, lineterminator="\n")
    writer.writerow([header[k] for k in index])
    writer.writerows([[row[k] if k < len(row) else "" for k in index] for row in rows])
    return out.getvalue()


def _parse(text: str, options: CsvOptions) -> ContactSet:
    header, rows = csv_table(text, "contact file")
    header, _ = rename_columns(header, options.columns)
    index = {h: k for k, h in enumerate(header)}
    for needed in (KIND_COLUMN, TARGET_COLUMN):
        if needed not in index:
            raise InvalidValueError(f"contact file has no {needed!r} column; header: {header}")
    joints = [h for h in header if h not in CONTACT_COLUMNS]
    scale = joint_scale(options, joints)
    length = LENGTH_UNITS[options.units()["position_unit"]]
    kinds, targets, axes, distances, frames, values = [], [], [], [], [], []
    for number, row in enumerate(rows[1:], start=1):
        if len(row) != len(header):
            raise InvalidValueError(
                f"row {number} has {len(row)} fields; the header has {len(header)}"
            )
        cell = {h: row[k].strip() for h, k in index.items()}
        if not cell[KIND_COLUMN]:
            raise InvalidValueError(
                f"row {number}: no kind; a contact file holds contacts only (tracker rows go in "
                "a measurement file of their own)"
            )
        kinds.append(cell[KIND_COLUMN])
        targets.append(cell[TARGET_COLUMN])
        axes.append(cell.get(AXIS_COLUMN, ""))
        distance = cell.get(DISTANCE_COLUMN, "")
        distances.append(
            parse_number(distance, number, repr(DISTANCE_COLUMN)) * length if distance else np.nan
        )
        frames.append(cell.get(FRAME_COLUMN, ""))
        values.append([parse_number(cell[j], number, repr(j)) for j in joints])
    values_si = np.array(values, dtype=float).reshape(len(values), len(joints)) * scale
    return ContactSet(
        tuple(joints),
        values_si,
        tuple(kinds),
        tuple(targets),
        tuple(axes),
        np.array(distances),
        tuple(frames) if FRAME_COLUMN in index else (),
    )


def contacts_text(contacts: ContactSet) -> str:
    """Contacts as the CSV :func:`read_contacts` reads (SI, floats exactly)."""
    header = [KIND_COLUMN, TARGET_COLUMN, AXIS_COLUMN, DISTANCE_COLUMN, *contacts.joint_names]
    if contacts.frames:
        header.append(FRAME_COLUMN)
    lines = [",".join(header)]
    assert contacts.distance_m is not None
    for n in range(len(contacts)):
        distance = contacts.distance_m[n]
        cells = [contacts.kinds[n], contacts.targets[n], contacts.axes[n]]
        cells.append(repr(float(distance)) if np.isfinite(distance) else "")
        cells += [repr(float(v)) for v in contacts.joint_values[n]]
        if contacts.frames:
            cells.append(contacts.frames[n])
        lines.append(",".join(cells))
    return "\n".join(lines) + "\n"
