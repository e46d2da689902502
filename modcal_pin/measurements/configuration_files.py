"""Configuration CSVs: the joint columns of a measurement file, without measurements.

``modcal select-poses`` writes one (a header of chain-joint names, one row per configuration, rad
or m) for the measurement rig to replay; ``simulate --configurations`` and ``select-poses --keep``
read one. Reading takes the model's chain-joint columns by name and ignores any other column, so a
measurement file is also a configuration file.
"""

from __future__ import annotations

import csv
import io
import os
from collections.abc import Sequence
from typing import TYPE_CHECKING

import numpy as np

from ..exceptions import InvalidValueError, ModcalError, UnknownNameError
from ..robot.model import KinematicModel
from .joint_values import chain_values, needed_columns
from .measurement_files import csv_table, parse_number

if TYPE_CHECKING:
    from numpy.typing import ArrayLike


def read_configurations(path: str | os.PathLike, model: KinematicModel) -> np.ndarray:
    """Chain-joint values (N, J) [rad, m] of ``model`` from the CSV at ``path``; errors name the
    file, the row (from 1 after the header), the column and the value."""
    try:
        with open(path, newline="", encoding="utf-8-sig") as handle:
            text = handle.read()
    except (OSError, UnicodeDecodeError) as err:
        raise ModcalError(f"cannot read configuration file {str(path)!r}: {err}") from None
    try:
        values = _parse(text, model)
        model.check_limits(values)
    except InvalidValueError as err:
        raise InvalidValueError(f"{path}: {err}") from None
    return values


def _parse(text: str, model: KinematicModel) -> np.ndarray:
    """The chain-joint values of the CSV text (a mimic joint without a column follows its
    leader's)."""
    header, rows = csv_table(text, "configuration file")
    try:
        own, leaders = needed_columns(model, header)
    except UnknownNameError:
        missing = [j for j in model.joints if j not in header]
        raise InvalidValueError(
            f"no column for joint(s) {missing}; the header has {header}, and every chain joint "
            f"needs one: {list(model.joints)}"
        ) from None
    joints = own + leaders
    if len(rows) < 2:
        raise InvalidValueError("the file has a header but no configurations")
    columns = [header.index(j) for j in joints]
    values = np.empty((len(rows) - 1, len(joints)))
    for number, row in enumerate(rows[1:], start=1):
        if len(row) != len(header):
            raise InvalidValueError(
                f"row {number} has {len(row)} fields; the header has {len(header)}"
            )
        for k, c in enumerate(columns):
            values[number - 1, k] = parse_number(row[c], number, repr(joints[k]))
    return chain_values(model, joints, values)


def configurations_text(joints: Sequence[str], values: ArrayLike) -> str:
    """The CSV text of chain-joint ``values`` (N, J) [rad, m] under the ``joints`` names, exactly
    (repr)."""
    values = np.asarray(values, dtype=float)
    if values.ndim != 2 or values.shape[1] != len(joints):
        raise InvalidValueError(
            f"configurations have shape {values.shape}; expected (N, {len(joints)})"
        )
    out = io.StringIO()
    writer = csv.writer(out, lineterminator="\n")
    writer.writerow(list(joints))
    writer.writerows([repr(float(v)) for v in row] for row in values)
    return out.getvalue()
