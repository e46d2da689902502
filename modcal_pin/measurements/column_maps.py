"""Column maps: a YAML (or JSON) file describing a tracker's own export, turned into the keyword
arguments of :func:`modcal_pin.measurements.measurement_files.read_csv` (column names, units,
markers; docs/measurements.md)."""

from __future__ import annotations

import json
import os
from collections.abc import Mapping
from pathlib import Path

import yaml

from ..exceptions import InvalidValueError, ModcalError
from ..yaml_files import load_yaml, yaml_problem
from .measurement_files import ANGLE_UNITS, LENGTH_UNITS, check_unit, marker_selection

COLUMN_MAP_KEYS = (
    "columns",
    "position_unit",
    "prismatic_unit",
    "revolute_unit",
    "orientation_unit",
    "length_unit",
    "angle_unit",
    "sigma_unit",
    "markers",
)
UNIT_KEYS = {
    "position_unit": LENGTH_UNITS,
    "prismatic_unit": LENGTH_UNITS,
    "revolute_unit": ANGLE_UNITS,
    "orientation_unit": ANGLE_UNITS,
    "length_unit": LENGTH_UNITS,
    "angle_unit": ANGLE_UNITS,
    "sigma_unit": LENGTH_UNITS,
}


def read_column_map(path: str | os.PathLike) -> dict:
    """``read_csv`` keyword arguments from a YAML (or ``*.json``) column-mapping file.

    Keys: ``columns`` {canonical name: file column}, the units of each kind of column
    (``position_unit``, ``prismatic_unit``, ``revolute_unit``, ``orientation_unit``, ``sigma_unit``)
    and the shorthands ``length_unit`` (positions and prismatic joints) and ``angle_unit`` (revolute
    joints and orientation angles), ``markers``; only the keys given are returned.
    """
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8-sig")
    except (OSError, UnicodeDecodeError) as err:
        raise ModcalError(f"cannot read column-mapping file {str(path)!r}: {err}") from None
    try:
        content = json.loads(text) if path.suffix.lower() == ".json" else load_yaml(text)
    except json.JSONDecodeError as err:
        raise InvalidValueError(
            f"column-mapping file {str(path)!r} is not valid YAML/JSON: {err}"
        ) from None
    except yaml.YAMLError as err:
        raise InvalidValueError(
            f"column-mapping file {str(path)!r} is not valid YAML/JSON: {yaml_problem(err)}"
        ) from None
    if not isinstance(content, Mapping):
        raise InvalidValueError(
            f"column-mapping file {str(path)!r} must hold a mapping with keys from "
            f"{list(COLUMN_MAP_KEYS)}"
        )
    unknown = [key for key in content if key not in COLUMN_MAP_KEYS]
    if unknown:
        raise InvalidValueError(
            f"column-mapping file {str(path)!r}: unknown key {unknown[0]!r}; allowed: "
            f"{list(COLUMN_MAP_KEYS)}"
        )
    out: dict[str, object] = {}
    try:
        if "columns" in content:
            columns = content["columns"]
            if not isinstance(columns, Mapping):
                raise InvalidValueError(
                    f"'columns' is a {type(columns).__name__}; expected "
                    "{canonical name: file column}"
                )
            out["columns"] = {_map_name(key): _map_name(value) for key, value in columns.items()}
        for key, allowed in UNIT_KEYS.items():
            if key in content:
                check_unit(key.split("_")[0], content[key], allowed)
                out[key] = content[key]
        if "markers" in content:
            out["markers"] = marker_selection(content["markers"])
    except InvalidValueError as err:
        raise InvalidValueError(f"column-mapping file {str(path)!r}: {err}") from None
    return out


def _map_name(value) -> str:
    """A column name from YAML: strings as they are, integers (a column named ``1``) as text."""
    if isinstance(value, bool) or not isinstance(value, (str, int)):
        raise InvalidValueError(f"column name {value!r} is not a string (quote it)")
    return str(value)
