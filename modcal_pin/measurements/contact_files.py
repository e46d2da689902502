"""The contact CSV (docs/measurements.md, "Contacts"): a ``kind`` column (``plane``, ``flush``,
``point``, ``distance``), a ``target`` column (the plane, point or pair name), the joint columns,
for flush rows an ``axis`` column (``x``, ``-x``, ``y``, ``-y``, ``z``, ``-z``: the tool axis along
the plane's normal), for distance rows a ``distance_m`` column (in the position unit), and an
optional ``frame`` column. Units and renamed columns as for tracker files
(:class:`~modcal_pin.measurements.measurement_files.CsvOptions`).
"""

from __future__ import annotations

import os

import numpy as np

from ..exceptions import InvalidValueError, ModcalError, UnknownNameError
from .contacts import ContactSet
from .csv_columns import csv_table, parse_number, rename_columns
from .measurement_files import ANGLE_UNITS, LENGTH_UNITS, CsvOptions
from .measurement_set import FRAME_COLUMN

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
    """The contacts of a CSV file; errors name the file, the row and the column."""
    options = options or CsvOptions()
    try:
        with open(path, newline="", encoding="utf-8-sig") as handle:
            text = handle.read()
    except (OSError, UnicodeDecodeError) as err:
        raise ModcalError(f"cannot read contact file {str(path)!r}: {err}") from None
    try:
        return _parse(text, options)
    except (InvalidValueError, UnknownNameError) as err:
        raise type(err)(f"{path}: {err}") from None


def _parse(text: str, options: CsvOptions) -> ContactSet:
    header, rows = csv_table(text, "contact file")
    header, _ = rename_columns(header, options.columns)
    index = {h: k for k, h in enumerate(header)}
    for needed in (KIND_COLUMN, TARGET_COLUMN):
        if needed not in index:
            raise InvalidValueError(f"contact file has no {needed!r} column; header: {header}")
    joints = [h for h in header if h not in CONTACT_COLUMNS]
    units = options.units()
    prismatic = set(options.prismatic_joints)
    scale = np.array(
        [
            LENGTH_UNITS[units["prismatic_unit"]]
            if j in prismatic
            else ANGLE_UNITS[units["revolute_unit"]]
            for j in joints
        ]
    )
    length = LENGTH_UNITS[units["position_unit"]]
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
