"""Configuration CSVs: the joint columns of a measurement file, without measurements.

``modcal select-poses`` writes one (a header of chain-joint names, one row per configuration, rad
or m) for the measurement rig to replay; ``simulate --configurations`` and ``select-poses --keep``
read one. Reading takes the model's chain-joint columns by name and ignores any other column, so a
measurement file is also a configuration file.
"""

from __future__ import annotations

import csv
import io
import math

import numpy as np

from .exceptions import InvalidValueError, ModcalError
from .files import write_atomic
from .model import KinematicModel


def read_configurations(path, model: KinematicModel) -> np.ndarray:
    """Chain-joint values (N, J) [rad, m] of ``model`` from the CSV at ``path``; errors name the file,
    the row (from 1 after the header), the column and the value."""
    try:
        with open(path, newline="", encoding="utf-8-sig") as handle:
            text = handle.read()
    except (OSError, UnicodeDecodeError) as err:
        raise ModcalError(f"cannot read configuration file {str(path)!r}: {err}") from None
    try:
        values = _parse(text, model.joints)
    except InvalidValueError as err:
        raise InvalidValueError(f"{path}: {err}") from None
    model.check_limits(values)
    return values


def _parse(text: str, joints) -> np.ndarray:
    rows = [r for r in csv.reader(io.StringIO(text)) if any(cell.strip() for cell in r)]
    if not rows:
        raise InvalidValueError("the file is empty; expected a header row of joint names and one row per configuration")
    header = [h.strip() for h in rows[0]]
    repeated = sorted({h for h in header if header.count(h) > 1})
    if repeated:
        raise InvalidValueError(f"the header repeats column(s) {repeated}")
    missing = [j for j in joints if j not in header]
    if missing:
        raise InvalidValueError(f"no column for joint(s) {missing}; the header has {header}, and every chain joint "
                                f"needs one: {list(joints)}")
    if len(rows) < 2:
        raise InvalidValueError("the file has a header but no configurations")
    columns = [header.index(j) for j in joints]
    values = np.empty((len(rows) - 1, len(joints)))
    for number, row in enumerate(rows[1:], start=1):
        if len(row) != len(header):
            raise InvalidValueError(f"row {number} has {len(row)} fields; the header has {len(header)}")
        for k, c in enumerate(columns):
            values[number - 1, k] = _number(row[c], number, joints[k])
    return values


def _number(text: str, row: int, column: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise InvalidValueError(f"row {row}, column {column!r}: {text.strip()!r} is not a number") from None
    if not math.isfinite(value):
        raise InvalidValueError(f"row {row}, column {column!r}: {text.strip()!r} is not a finite number")
    return value


def write_configurations(path, joints, values) -> None:
    """Write chain-joint ``values`` (N, J) [rad, m] under the ``joints`` names, atomically."""
    write_atomic(path, configurations_text(joints, values))


def configurations_text(joints, values) -> str:
    """The CSV text of chain-joint ``values`` (N, J) [rad, m] under the ``joints`` names, exactly (repr)."""
    values = np.asarray(values, dtype=float)
    if values.ndim != 2 or values.shape[1] != len(joints):
        raise InvalidValueError(f"configurations have shape {values.shape}; expected (N, {len(joints)})")
    out = io.StringIO()
    writer = csv.writer(out, lineterminator="\n")
    writer.writerow(list(joints))
    writer.writerows([repr(float(v)) for v in row] for row in values)
    return out.getvalue()
